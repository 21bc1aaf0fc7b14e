"""The observed signals of one wheel for identification, differentiable in either AD mode.

`observe` is a thin view of `jaxwheel.simulate`'s solve (`solve_one`, the one
place that calls `diffrax.diffeqsolve` for the wheel): the same vector field,
solver, step-size controller, torque breakpoints, validity masking and events,
with `outputs` restricted to the signals asked for (XLA never computes the
others) and the adjoint chosen per AD mode: `diffrax.ForwardMode()` for
`jax.jacfwd` (Gauss-Newton and Levenberg-Marquardt Jacobians, forward-mode
gradients), `diffrax.RecursiveCheckpointAdjoint()` for `jax.grad`.
"""

import diffrax
import jax.numpy as jnp

from ..simulate import solve_one
from ..status import Status
from ..state import WheelState
from ..wheel import SlippingWheel

VECTOR_SIGNALS = {"v_0": 3, "w_0": 3, "r_road_0": 3, "f_wheel_0": 3, "vContact_0": 3, "e_axis_0": 3,
                  "angles": 3, "der_angles": 3}
"""Vector trajectory fields: component k is the signal `NAME_x`, `NAME_y`, `NAME_z`
(`angles_1`, `angles_2`, `angles_3` for the Cardan angles and their rates)."""
SCALAR_SIGNALS = ("x", "y", "z", "phi_roll", "w_roll", "w_axis", "f_n", "f_lat", "f_long", "pen", "s", "w",
                  "v_slip_long", "v_slip_lat", "v_slip", "slip_ratio", "f", "vAdhesion", "vSlide", "tau", "energy")


def _components(name):
    return ("1", "2", "3") if name in ("angles", "der_angles") else ("x", "y", "z")


SIGNALS = SCALAR_SIGNALS + tuple(f"{v}_{c}" for v in VECTOR_SIGNALS for c in _components(v))
"""Every signal a measurement file may hold (the spec's names)."""


def split_signal(name: str) -> tuple[str, int | None]:
    """'v_0_x' -> ('v_0', 0); 'w_roll' -> ('w_roll', None)."""
    if name in SCALAR_SIGNALS:
        return name, None
    base, _, comp = name.rpartition("_")
    if base in VECTOR_SIGNALS and comp in _components(base):
        return base, _components(base).index(comp)
    raise ValueError(f"unknown signal {name!r}; known: {', '.join(SIGNALS)}")


def observe(
    wheel: SlippingWheel,
    state0: WheelState,
    ts,
    signals: tuple[str, ...],
    *,
    rtol: float,
    atol: float,
    max_steps: int,
    mode: str = "reverse",
):
    """The named signals of one (unbatched) wheel at the times `ts`.

    **Arguments:**

    - `wheel`, `state0`: as for `jaxwheel.simulate`; traced values pass through.
    - `ts`: output times; the solve runs from ts[0] to ts[-1].
    - `signals`: names from `SIGNALS`.
    - `rtol`, `atol`, `max_steps`: as for `simulate` (Tsit5, PID controller).
    - `mode`: 'forward' (differentiable by `jax.jacfwd`/`jax.jvp`) or 'reverse'
      (by `jax.grad`/`jax.vjp`).

    **Returns:**

    `(values, ok)`: an array (len(signals), len(ts)) and a scalar bool, True when
    the trajectory's status is `Status.success` (else the values are NaN from
    where the solve stopped).
    """
    if mode not in ("forward", "reverse"):
        raise ValueError(f"mode = {mode!r}: 'forward' or 'reverse'")
    adjoint = diffrax.ForwardMode() if mode == "forward" else diffrax.RecursiveCheckpointAdjoint()
    bases = tuple(dict.fromkeys(split_signal(n)[0] for n in signals))
    # diffrax's Tsit5 (simulate's default too), not UnrolledTsit5: for the fits' forward-mode Jacobian
    # (4 starts x 4 runs x 101 samples, jacfwd through ForwardMode) the unrolled solver measured
    # 70.6 s to compile and 0.67 s per call against 31.9 s and 0.21 s (one session, load about 4).
    out = solve_one(wheel, state0, jnp.asarray(ts), rtol, atol, max_steps=max_steps, solver=diffrax.Tsit5(),
                     outputs=bases, adjoint=adjoint)
    ok = out["status"] == Status.success
    rows = []
    for n in signals:
        base, k = split_signal(n)
        rows.append(out[base] if k is None else out[base][:, k])
    return jnp.stack(rows), ok

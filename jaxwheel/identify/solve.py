"""The wheel's ODE solved for identification: the observed signals only, in either AD mode.

`jaxwheel.simulate` fixes diffrax's default adjoint (`RecursiveCheckpointAdjoint`),
a custom VJP that only reverse mode can differentiate. Gauss-Newton and
Levenberg-Marquardt want forward-mode Jacobians (few parameters, many residuals),
so this module calls `diffrax.diffeqsolve` on the same vector field
(`jaxwheel.dynamics.vector_field`), with the same solver, step-size controller and
torque breakpoints, and the adjoint chosen per AD mode: `diffrax.ForwardMode()`
for `jax.jacfwd`, `RecursiveCheckpointAdjoint()` for `jax.grad`. Observables come
from `jaxwheel.dynamics.mechanics` and the angle continuation of
`jaxwheel.simulate`, so the values equal `simulate`'s (tests/test_identify.py
checks it to 1e-9).

The validity masking and the events of `simulate` are left out: the fitted
parameters are valid by construction (see `jaxwheel.identify.params`) and the
identification manoeuvres stay upright.
"""

import diffrax
import jax
import jax.numpy as jnp

from ..dynamics import mechanics, pack, vector_field
from ..simulate import _continue_angles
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
    the solver reached ts[-1].
    """
    if mode not in ("forward", "reverse"):
        raise ValueError(f"mode = {mode!r}: 'forward' or 'reverse'")
    adjoint = diffrax.ForwardMode() if mode == "forward" else diffrax.RecursiveCheckpointAdjoint()
    y0 = pack(wheel, state0)
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(vector_field),
        diffrax.Tsit5(),
        ts[0],
        ts[-1],
        None,
        y0,
        args=wheel,
        saveat=diffrax.SaveAt(ts=ts),
        stepsize_controller=diffrax.PIDController(rtol=rtol, atol=atol, jump_ts=wheel.tau.jump_times()),
        adjoint=adjoint,
        max_steps=max_steps,
        throw=False,
    )
    ok = sol.result == diffrax.RESULTS.successful
    ys = jnp.where(ok, sol.ys, y0)  # a failed solve holds inf: keep the gradients finite, report ok
    obs = jax.vmap(lambda t, s: mechanics(wheel, s, t))(ts, ys)
    bases = {split_signal(n)[0] for n in signals}
    if bases & {"angles", "der_angles", "phi_roll", "w_roll"}:
        angles, der_angles = _continue_angles(wheel.joint.sequence, jnp.asarray(state0.angles), obs["R"], obs["w_0"])
        obs.update(angles=angles, der_angles=der_angles, phi_roll=angles[:, 1], w_roll=der_angles[:, 1])
    rows = []
    for n in signals:
        base, k = split_signal(n)
        rows.append(obs[base] if k is None else obs[base][:, k])
    return jnp.stack(rows), ok

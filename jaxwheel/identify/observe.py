"""The observed signals of a wheel and of a car for identification, differentiable in either AD mode.

`observe` is a thin view of `jaxwheel.simulate`'s solve (`solve_one`, the one
place that calls `diffrax.diffeqsolve` for the wheel): the same vector field,
solver, step-size controller, torque breakpoints, validity masking and events,
with `outputs` restricted to the signals asked for (XLA never computes the
others) and the adjoint chosen per AD mode: `diffrax.ForwardMode()` for
`jax.jacfwd` (Gauss-Newton and Levenberg-Marquardt Jacobians, forward-mode
gradients), `diffrax.RecursiveCheckpointAdjoint()` for `jax.grad`.

`observe_vehicle` is the same for a four-wheel car: a view of `jaxwheel.vehicle.simulate.solve_one`
(the vehicle's one diffrax call) whose outputs are a test car's instruments (`VEHICLE_SIGNALS`).
"""

import diffrax
import jax.numpy as jnp

from ..simulate import solve_one
from ..solver import resolve_solver
from ..state import WheelState
from ..status import Status, VehicleStatus
from ..vehicle import simulate as vehicle_simulate
from ..vehicle.car import Vehicle
from ..wheel import SlippingWheel
from .signals import VEHICLE_SIGNALS, WHEELS, split_signal


def outputs_of(signals) -> tuple[str, ...]:
    """The trajectory fields a wheel's solve must output for these signals."""
    return tuple(dict.fromkeys(split_signal(n)[0] for n in signals))


def adjoint_for(mode: str):
    """The diffrax adjoint of an AD mode: `ForwardMode()` for 'forward' (`jax.jacfwd`, `jax.jvp`),
    the checkpointed adjoint (diffrax's default) for 'reverse' (`jax.grad`, `jax.vjp`)."""
    if mode not in ("forward", "reverse"):
        raise ValueError(f"mode = {mode!r}: 'forward' or 'reverse'")
    return diffrax.ForwardMode() if mode == "forward" else diffrax.RecursiveCheckpointAdjoint()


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
    - `signals`: names from `jaxwheel.identify.signals.WHEEL_SIGNALS`.
    - `rtol`, `atol`, `max_steps`: as for `simulate` (Tsit5, PID controller).
    - `mode`: 'forward' (differentiable by `jax.jacfwd`/`jax.jvp`) or 'reverse'
      (by `jax.grad`/`jax.vjp`).

    **Returns:**

    `(values, ok)`: an array (len(signals), len(ts)) and a scalar bool, True when
    the trajectory's status is `Status.success` (else the values are NaN from
    where the solve stopped).
    """
    adjoint = adjoint_for(mode)
    bases = outputs_of(signals)
    # diffrax's Tsit5 (simulate's default too), not UnrolledTsit5: the fits' forward-mode Jacobians
    # (jacfwd through ForwardMode) compile and run faster with it (docs/performance.md, "Fits").
    out = solve_one(
        wheel,
        state0,
        jnp.asarray(ts),
        rtol,
        atol,
        max_steps=max_steps,
        solver=diffrax.Tsit5(),
        outputs=bases,
        adjoint=adjoint,
    )
    ok = out["status"] == Status.success
    rows = []
    for n in signals:
        base, k = split_signal(n)
        rows.append(out[base] if k is None else out[base][:, k])
    return jnp.stack(rows), ok


_NEEDS = {
    "speed": ("v",),
    "v_body_x": ("v", "R"),
    "v_body_z": ("v", "R"),
    "accel_body_x": ("accel", "R"),
    "accel_body_z": ("accel", "R"),
    "omega_body_y": ("omega_body",),
    "heading": ("angles",),
    **{f"spin_rate_{w}": ("spin_rate",) for w in WHEELS},
}
"""The outputs of the vehicle's solve each vehicle signal is computed from."""


def vehicle_signal(out: dict, name: str):
    """One vehicle signal (times,) from the outputs of a vehicle's solve (`solve_one`)."""
    if name == "speed":
        return jnp.sqrt(jnp.sum(out["v"] ** 2, axis=-1))
    if name in ("v_body_x", "v_body_z", "accel_body_x", "accel_body_z"):
        vec = out["v" if name.startswith("v_") else "accel"]
        axis = 0 if name.endswith("x") else 2
        return jnp.sum(out["R"][..., :, axis] * vec, axis=-1)  # R's columns are the chassis axes
    if name == "omega_body_y":
        return out["omega_body"][..., 1]
    if name == "heading":
        return out["angles"][..., 0]
    if name.startswith("spin_rate_"):
        return out["spin_rate"][..., WHEELS.index(name[len("spin_rate_") :])]
    raise ValueError(f"unknown vehicle signal {name!r}; known: {', '.join(VEHICLE_SIGNALS)}")


def observe_vehicle(
    car: Vehicle,
    y0,
    ts,
    signals: tuple[str, ...],
    *,
    rtol: float,
    atol: float,
    max_steps: int,
    mode: str = "reverse",
    dtmax: float | None = None,
    checked=None,
):
    """The named signals (`VEHICLE_SIGNALS`) of one (unbatched) car at the times `ts`.

    **Arguments:**

    - `car`: the car, its inputs and road included; traced values pass through.
    - `y0`: its packed initial state (`jaxwheel.vehicle.simulate.initial_array`).
    - `ts`, `signals`, `rtol`, `atol`, `max_steps`, `mode`: as for `observe`.
    - `dtmax`: the largest solver step [s] (`jaxwheel.identify.problem.stable_dtmax`).
    - `checked`: None (the car's own traced checks), or the bool that replaces them
      (`jaxwheel.vehicle.simulate.solve_states`).

    **Returns:**

    `(values, ok)`: an array (len(signals), len(ts)) and a scalar bool, True when the solve
    succeeded (a wheel that lifts off and lands again counts as success).
    """
    adjoint = adjoint_for(mode)
    outputs = tuple(dict.fromkeys(k for s in signals for k in _NEEDS[s]))
    out = vehicle_simulate.solve_one(
        car,
        y0,
        ts,
        rtol,
        atol,
        max_steps=max_steps,
        solver=resolve_solver(None),
        outputs=outputs,
        adjoint=adjoint,
        dtmax=dtmax,
        checked=checked,
    )
    # a wheel that lifts off and lands again is valid physics (elastic contact), not a failed solve
    ok = (out["status"] == VehicleStatus.success) | (out["status"] == VehicleStatus.wheel_lifted_off)
    return jnp.stack([vehicle_signal(out, s) for s in signals]), ok

"""A braking run to a stop: stopping distance, time and heading as differentiable functions of the car.

`simulate_vehicle` integrates to a fixed end time; a stop is better ended when the car
has (almost) stopped: near zero speed the slip law is stiff, costs the most steps and
changes nothing. `stop` integrates until the chassis speed falls to `v_stop` (an event
located by root finding, so the stopping time and distance are differentiable in every
parameter: `jax.grad` works through it, e.g. to tune a controller).
"""

from typing import NamedTuple

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp

from .._types import Array, Float
from .._vec import quat_columns
from ..status import solve_status
from .car import Vehicle
from .control import sensors
from .simulate import check_adjoint, check_inputs, initial_array, solve_states, vehicle_solver


class Stop(NamedTuple):
    """The result of `stop` (shapes: scalars, and (n_save,) along the run)."""

    distance: Float[Array, ""]
    """Horizontal distance of the mass centre from its start when the speed reached v_stop [m]."""
    time: Float[Array, ""]
    """Time at which the speed reached v_stop [s] (t1 if it never did: then `stopped` is False)."""
    stopped: object
    """Whether the speed reached v_stop before t1 and the solve succeeded."""
    heading: Float[Array, " n"]
    """Chassis heading at the save times (after the stop: its value at the stop) [rad]."""
    speed: Float[Array, " n"]
    """Chassis speed at the save times (after the stop: v_stop) [m/s]."""
    yaw_rate: Float[Array, " n"]
    """Chassis angular velocity about world +y at the save times [rad/s]."""
    x: Float[Array, " n"]
    """Mass-centre x at the save times [m]."""
    z: Float[Array, " n"]
    """Mass-centre z at the save times [m] (+z: the car's right at zero heading)."""
    slip_ratio: Float[Array, "n 4"]
    """Each wheel's slip ratio at the save times (as `Sensors.slip_ratio`) [1]."""
    ts: Float[Array, " n"]
    """The save times [s]."""
    num_steps: object
    """Solver steps."""
    status: object
    """A `VehicleStatus` code: success (stopped, or reached t1 still moving: see `stopped`),
    wheel_lifted_off, wheel_lying_flat, max_steps_reached, invalid_parameters or solver_failed."""


def _heading(y):
    R = quat_columns(y[3:7])
    return jnp.arctan2(-R[0].z, R[0].x)


@eqx.filter_jit
def _stop(model, y0, t0, t1, v_stop, rtol, atol, n_save, max_steps, solver, adjoint):
    n_q, n_u = model.n_q, model.n_u
    ts = jnp.linspace(t0, t1, n_save)
    solved = solve_states(model, y0, ts, rtol, atol, max_steps=max_steps, solver=solver, adjoint=adjoint, v_stop=v_stop)
    y_end, t_end, valid = solved["y_end"], solved["t_end"], solved["valid"]
    ys = solved["ys"]
    done = jnp.all(jnp.isfinite(ys), axis=-1) & (ts <= t_end)
    ys = jnp.where(done[:, None], ys, y_end)
    heading = jax.vmap(_heading)(ys)
    speed = jnp.sqrt(jnp.sum(ys[:, n_q : n_q + 3] ** 2, axis=-1))

    def look(t, y):
        q, u = y[:n_q], y[n_q : n_q + n_u]
        s = sensors(model, q, u, t, model.steering_input(q, t))
        return s.yaw_rate, s.slip_ratio

    yaw_rate, slip = jax.vmap(look)(jnp.where(done, ts, t_end), ys)
    dr = y_end[jnp.array([0, 2])] - y0[jnp.array([0, 2])]
    stopped = solved["slowed"] & (t_end < t1)
    # reaching v_stop is what the solve is for: a success (or a lift-off, reported as such)
    result = diffrax.RESULTS.where(stopped, diffrax.RESULTS.successful, solved["result"])
    status = solve_status(
        result, lying_flat=solved["lying_flat"], contact_lost=jnp.any(solved["liftoff_impulse"] > 0), valid=valid
    )
    return Stop(
        jnp.sqrt(dr @ dr),
        t_end,
        stopped,
        heading,
        speed,
        yaw_rate,
        ys[:, 0],
        ys[:, 2],
        slip,
        ts,
        solved["num_steps"],
        status,
    )


def stop(
    model,
    state0,
    t1: float,
    *,
    v_stop: float = 0.5,
    n_save: int = 101,
    rtol: float = 1e-6,
    atol: float = 1e-8,
    max_steps: int = 65536,
    solver=None,
    adjoint: diffrax.AbstractAdjoint | None = None,
) -> Stop:
    """Integrate a `Vehicle` from `state0` until its speed falls to `v_stop` [m/s] (or until t1 [s]).

    The state's time is t0 = 0 (state0 from `vehicle_initial_state`); `rtol`, `atol`:
    the PID step-size controller's tolerances. The solve is `simulate_vehicle`'s
    (`jaxwheel.vehicle.simulate.solve_states`, with the v_stop event), so `solver` and
    `adjoint` are its arguments (`diffrax.ForwardMode()` for `jax.jacfwd`), and the result
    has its `status`. Parameters out of range raise `ValueError` before anything compiles.
    Traceable and differentiable (reverse mode by default).
    """
    if not isinstance(model, Vehicle):
        raise ValueError(f"stop: model must be a Vehicle, got {type(model).__name__}")
    check_inputs(model, [0.0, t1], rtol, atol, max_steps, None)
    check_adjoint(adjoint)
    if not v_stop > 0:
        raise ValueError(f"stop: v_stop = {v_stop} violates v_stop > 0")
    y0 = initial_array(model, state0)
    f = lambda x: jnp.asarray(x, dtype=float)
    return _stop(
        model,
        y0,
        f(0.0),
        f(t1),
        f(v_stop),
        f(rtol),
        f(atol),
        int(n_save),
        int(max_steps),
        vehicle_solver(solver),
        adjoint,
    )

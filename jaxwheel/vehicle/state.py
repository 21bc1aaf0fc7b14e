"""Consistent initial states: the static equilibrium of a vehicle at rest (or rolling straight).

At rest every velocity-dependent force vanishes (the slip velocities are exactly
zero, so the tires carry only f_n e_n_0), and the equilibrium is where the
generalized forces along the vertical directions vanish: for the car, its
height, roll, pitch and four suspension travels (7 equations, 7 unknowns), for
the quarter car the mount height and the travel. The unknowns are found by
Newton's method on Kane's right-hand side at u = 0, its Jacobian (the static
stiffness matrix) by forward-mode autodiff, from the closed-form guess "springs
at zero travel, every tire carrying its preload plus its wheel". For a car built
by `Vehicle.from_geometry` on flat ground that guess is already the answer.

Rolling straight at `speed` leaves the equilibrium unchanged (no rolling
resistance, no aerodynamics, and the wheels' spin adds no gyroscopic load while
the chassis does not rotate): the wheels get spin_rate = -(v . e_long_0)/lam, the
rate at which their contact points do not slip, and the car moves horizontally at
right angles to its axles (straight ahead; the unsteered wheels do not slip).
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._types import ArrayLike, Float
from .._validation import is_concrete
from .._vec import quat_columns
from .axle import contact_point
from .car import Vehicle, VehicleState
from .dynamics import static_forces
from .quarter import QuarterCar, QuarterCarState

NEWTON_ITERATIONS = 12
"""Newton steps of the equilibrium solve (quadratic convergence: machine precision after a few)."""


def static_equilibrium(model, x, z, heading, t0):
    """(q, residual): equilibrium coordinates at u = 0 and the largest remaining generalized force."""
    idx = jnp.asarray(model.equilibrium_residual)

    def residual(p):
        return static_forces(model, model.equilibrium_coordinates(p, x, z, heading), t0)[idx]

    def step(_, p):
        r, J = residual(p), jax.jacfwd(residual)(p)
        return p - jnp.linalg.solve(J, r)

    p = jax.lax.fori_loop(0, NEWTON_ITERATIONS, step, model.equilibrium_guess(x, z, t0))
    return model.equilibrium_coordinates(p, x, z, heading), jnp.max(jnp.abs(residual(p)))


@eqx.filter_jit
def _initial(model, x, z, heading, speed, t0):
    q, res = static_equilibrium(model, x, z, heading, t0)
    r_0, e_axis = model.wheel_frames(q, t0)
    cp = contact_point(model.road, r_0, e_axis, t0)
    if isinstance(model, Vehicle):
        # straight ahead: horizontal and perpendicular to the chassis z axis (the unsteered
        # wheels' e_long_0, also when the chassis pitches and rolls a little at equilibrium)
        c3 = quat_columns(q[3:7])[2]
        ahead = jnp.stack([c3.z, jnp.zeros_like(c3.z), -c3.x]) / jnp.sqrt(c3.x**2 + c3.z**2)
        v = speed * ahead
        spin = -(v[0] * cp.e_long_0.x + v[1] * cp.e_long_0.y + v[2] * cp.e_long_0.z) / cp.lam
        u = jnp.concatenate([v, jnp.zeros(3 + 4, dtype=v.dtype), spin])
    else:
        spin = -(model.speed * cp.e_long_0.x) / cp.lam
        u = jnp.concatenate([jnp.zeros(2, dtype=q.dtype), spin])
    pen = model.wheel_joints().radius - cp.lam
    return jnp.concatenate([q, u]), res, pen


def vehicle_initial_state(
    model: Vehicle | QuarterCar,
    *,
    x: Float[ArrayLike, ""] = 0.0,
    z: Float[ArrayLike, ""] = 0.0,
    heading: Float[ArrayLike, ""] = 0.0,
    speed: Float[ArrayLike, ""] = 0.0,
    t0: Float[ArrayLike, ""] = 0.0,
) -> VehicleState | QuarterCarState:
    """The static equilibrium of `model` at time t0, so that a car at rest does not bounce.

    **Arguments:**

    - `model`: a `Vehicle` or a `QuarterCar`.
    - `x`, `z`: position of the car's mass centre on the road [m] (a quarter car's is
      speed * t0, 0).
    - `heading`: yaw about world +y [rad] (0: driving toward +x; pi/2: toward -z).
    - `speed`: a car rolling straight ahead without slip [m/s] (a quarter car's guide
      speed is its own field).
    - `t0`: the start time (for a moving road) [s].

    **Returns:**

    A `VehicleState` or `QuarterCarState`. Raises `ValueError` (concrete inputs) when a
    wheel does not touch the road at equilibrium or the solve did not converge. On a
    sloped road only the vertical directions are balanced: holding the car there needs
    friction, which the slip law only gives with slip, so it creeps.
    """
    if not isinstance(model, (Vehicle, QuarterCar)):
        raise ValueError(f"vehicle_initial_state: model must be a Vehicle or a QuarterCar, got {type(model).__name__}")
    model.check()
    f = lambda v: jnp.asarray(v, dtype=float)
    y, res, pen = _initial(model, f(x), f(z), f(heading), f(speed), f(t0))
    if is_concrete(res):
        mass = model.sprung_mass if isinstance(model, QuarterCar) else model.chassis.m
        scale = float(model.g) * float(np.max(np.asarray(mass))) + 1.0  # the sprung weight [N]
        if not np.isfinite(float(res)) or float(res) > 1e-6 * scale:
            raise ValueError(
                f"vehicle_initial_state: the static equilibrium did not converge (largest force residual {float(res):.3g} N)"
            )
        if np.any(np.asarray(pen) <= 0):
            lifted = [model.wheel_names[i] for i in np.flatnonzero(np.asarray(pen) <= 0)]
            raise ValueError(
                f"vehicle_initial_state: wheel(s) {', '.join(lifted)} do not touch the road at equilibrium (pen <= 0)"
            )
    return model.unpack(y)

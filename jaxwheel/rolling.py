"""The ideal no-slip wheel (Multibody.jl's RollingWheelJoint), for comparison with the slipping one.

Strict rolling: the wheel's material point at the contact has zero velocity
(two non-holonomic tangential constraints plus the contact on y = 0). The contact
force is then whatever the constraints need. With the contact offset
delta_0 = radius * d(e_axis_0) (as in the SlipWheelJoint), v_0 = -w_0 x delta_0,
and the centre acceleration -w_dot x delta_0 - w_0 x der(delta_0) inserted in
Newton's law turns Euler's equation into one 3x3 linear system for w_dot:

    (I + m (|delta|^2 1 - delta delta^T)) w_dot
        = -w_0 x I w_0 + tau e_axis + m delta x (-w_0 x der(delta) - g).

States: x, z, the quaternion and the world angular velocity (v_0 and y follow).
Rolling is conservative, so the energy is constant without a torque.
"""

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._types import Array, ArrayLike, Float, Int
from .rotations import quat_derivative, quat_to_matrix
from .simulate import check_solve_args, require_x64, solve_status
from .state import WheelState
from .torque import AbstractTorque, ConstantTorque
from ._validation import as_real as _real
from .wheel import SlippingWheel, WheelBody

E_N = np.array([0.0, 1.0, 0.0])  # NumPy: importing jaxwheel must not initialise a JAX backend


class RollingWheel(eqx.Module):
    """A rigid wheel that rolls without slipping on y = 0.

    Takes the radius and the Cardan sequence from a `SlipWheelJoint` (its friction
    parameters are unused), so a slipping and a rolling wheel can share one joint.
    """

    radius: Float[ArrayLike, "*b"] = eqx.field(default=0.3, converter=_real)
    """Wheel radius [m]."""
    body: WheelBody = eqx.field(default_factory=WheelBody)
    """The wheel's rigid body."""
    g: Float[ArrayLike, "*b"] = eqx.field(default=9.80665, converter=_real)
    """Gravity acceleration magnitude [m/s^2]."""
    n: Float[ArrayLike, "*b 3"] = eqx.field(default=(0.0, -1.0, 0.0), converter=_real)
    """Direction of gravity [1]."""
    tau: AbstractTorque = eqx.field(default_factory=ConstantTorque)
    """Applied axle torque about e_axis_0 [N*m]."""

    def __check_init__(self):
        if np.ndim(self.radius) == 0 and not (np.isfinite(self.radius) and self.radius > 0):
            raise ValueError(f"RollingWheel: radius = {float(self.radius)!r} violates radius > 0")

    @classmethod
    def like(cls, wheel: SlippingWheel) -> "RollingWheel":
        """The no-slip counterpart of a SlippingWheel (same radius, body, gravity, torque)."""
        return cls(radius=wheel.joint.radius, body=wheel.body, g=wheel.g, n=wheel.n, tau=wheel.tau)


def _geometry(radius, q):
    R = quat_to_matrix(q)
    e_axis = R[:, 2]
    aux = jnp.cross(E_N, e_axis)
    e_long = aux / jnp.sqrt(jnp.maximum(aux @ aux, 1e-12))
    return R, e_axis, e_long, radius * jnp.cross(e_long, e_axis)


def _mechanics(wheel: RollingWheel, t, s):
    x, z, q, w_0 = s[0], s[1], s[2:6], s[6:9]
    body = wheel.body
    R, e_axis, e_long, delta = _geometry(wheel.radius, q)
    delta_dot = jax.jvp(lambda qq: _geometry(wheel.radius, qq)[3], (q,), (quat_derivative(q, w_0),))[1]
    I = body.I_long * jnp.eye(3) + (body.I_axis - body.I_long) * jnp.outer(e_axis, e_axis)
    gvec = wheel.g * wheel.n / jnp.sqrt(wheel.n @ wheel.n)
    m = body.m
    lhs = I + m * ((delta @ delta) * jnp.eye(3) - jnp.outer(delta, delta))
    rhs = -jnp.cross(w_0, I @ w_0) + wheel.tau(t) * e_axis + m * jnp.cross(delta, -jnp.cross(w_0, delta_dot) - gvec)
    w_dot = jnp.linalg.solve(lhs, rhs)
    v_0 = -jnp.cross(w_0, delta)
    acc = -jnp.cross(w_dot, delta) - jnp.cross(w_0, delta_dot)
    f_wheel = m * (acc - gvec)
    e_lat = -jnp.cross(e_long, E_N)
    deriv = jnp.concatenate([v_0[::2], quat_derivative(q, w_0), w_dot])
    r_0 = jnp.stack([x, -delta[1], z])
    energy = 0.5 * m * v_0 @ v_0 + 0.5 * w_0 @ I @ w_0 - m * gvec @ r_0
    return dict(
        deriv=deriv,
        x=x,
        y=r_0[1],
        z=z,
        v_0=v_0,
        w_0=w_0,
        e_axis_0=e_axis,
        delta_0=delta,
        vContact_0=v_0 + jnp.cross(w_0, delta),
        f_wheel_0=f_wheel,
        f_n=f_wheel @ E_N,
        f_long=-(f_wheel @ e_long),
        f_lat=-(f_wheel @ e_lat),
        w_axis=w_0 @ e_axis,
        energy=energy,
        flatness=jnp.abs(e_axis[1]),
    )


class RollingTrajectory(eqx.Module):
    """The no-slip wheel's motion at the output times (names as in `Trajectory`)."""

    ts: Float[Array, " times"]
    x: Float[Array, " times"]
    y: Float[Array, " times"]
    z: Float[Array, " times"]
    v_0: Float[Array, "times 3"]
    w_0: Float[Array, "times 3"]
    e_axis_0: Float[Array, "times 3"]
    delta_0: Float[Array, "times 3"]
    vContact_0: Float[Array, "times 3"]
    """Velocity of the wheel's material point at the contact (zero: no slip)."""
    f_wheel_0: Float[Array, "times 3"]
    """Constraint force on the wheel at the contact point [N]."""
    f_n: Float[Array, " times"]
    f_long: Float[Array, " times"]
    f_lat: Float[Array, " times"]
    w_axis: Float[Array, " times"]
    energy: Float[Array, " times"]
    status: Int[Array, ""]
    """A `Status` code (success, max_steps_reached, wheel_lying_flat, solver_failed)."""
    t_end: Float[Array, ""]
    """Time the integration reached [s]."""
    num_steps: Int[Array, ""]
    """Solver steps taken."""


@eqx.filter_jit
def _solve(wheel, y0, ts, rtol, atol, *, max_steps):
    def flat(t, y, args, **kwargs):
        return _mechanics(args, t, y)["flatness"] >= 0.99

    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(lambda t, y, args: _mechanics(args, t, y)["deriv"]),
        diffrax.Tsit5(),
        ts[0],
        ts[-1],
        None,
        y0,
        args=wheel,
        saveat=diffrax.SaveAt(subs=[diffrax.SubSaveAt(ts=ts), diffrax.SubSaveAt(t1=True)]),
        stepsize_controller=diffrax.PIDController(rtol=rtol, atol=atol, jump_ts=wheel.tau.jump_times()),
        event=diffrax.Event(cond_fn=flat),
        max_steps=max_steps,
        throw=False,
    )
    ys, t_end = sol.ys[0], sol.ts[1][0]
    obs = jax.vmap(lambda t, s: _mechanics(wheel, t, s))(ts, jnp.where(jnp.isfinite(ys), ys, y0))
    done = (ts <= t_end) & jnp.all(jnp.isfinite(ys), axis=-1)
    obs = {
        k: jnp.where(done.reshape((-1,) + (1,) * (v.ndim - 1)), v, jnp.nan)
        for k, v in obs.items()
        if k not in ("deriv", "flatness")
    }
    # the flatness event is the rolling solve's only event; the constraint never lets go
    status = solve_status(sol.result, lying_flat=True, contact_lost=False, valid=True)
    return RollingTrajectory(ts=ts, status=status, t_end=t_end, num_steps=sol.stats["num_steps"], **obs)


def simulate_rolling(
    wheel: RollingWheel,
    state0: WheelState,
    ts: Float[ArrayLike, " times"],
    *,
    rtol: float = 1e-6,
    atol: float = 1e-8,
    max_steps: int = 65536,
) -> RollingTrajectory:
    """Simulate the no-slip wheel from `state0` (its v_0 and y are replaced by the
    rolling constraint's values; build it with `initial_state` of a SlippingWheel
    of the same radius)."""
    require_x64()
    ts = check_solve_args(ts, rtol, atol, max_steps)
    q = jnp.asarray(state0.q)
    if float(jnp.abs(quat_to_matrix(q)[1, 2])) >= 0.99:
        raise ValueError("simulate_rolling: the wheel lies nearly flat (|e_n . e_axis| >= 0.99)")
    r_0 = jnp.asarray(state0.r_0)
    y0 = jnp.concatenate([r_0[::2], q, jnp.asarray(state0.w_0)])
    return _solve(wheel, y0, jnp.asarray(ts), jnp.asarray(rtol), jnp.asarray(atol), max_steps=max_steps)

"""Controllers: drive, brake and steering inputs as differentiable functions of the vehicle's state.

A `Vehicle`'s time inputs (`Corner.drive`, `Corner.brake`, `Vehicle.steering`: jaxwheel
time functions) give the driver's commands. A controller (`Vehicle.controller`) maps
those commands and a small *sensor view* of the state to the inputs the car receives,
inside the vector field, so it is part of the ODE: vmappable and differentiable in its
parameters like every other field.

Two hooks, because the inputs enter the equations differently:

- `torques(sensors, drive, brake)` -> (drive, brake): drive and brake torques are
  generalized forces, so they may depend on the whole state (`Sensors`: spin rates,
  slip ratios, speeds, yaw rate, lateral acceleration, pose).
- `steer(pose, delta)` -> delta: the steering angle is a prescribed motion whose rate
  delta' enters the wheels' velocities (and so the mass matrix's velocity terms). It
  may depend on the pose (`Pose`: position, heading) and time only: an angle that
  depended on speeds would make delta' depend on u', an algebraic loop. delta' is
  the exact derivative along the motion (forward mode over (q, t) along (q', 1)).

Lateral acceleration is the kinematic estimate `v_forward * yaw_rate` (the
centripetal part of a = v' + omega x v, in the road plane): the full value needs u',
which is what the controller's output helps determine (another algebraic loop). In
steady cornering the two agree; the estimate leaves out dv_lat/dt (side-slip rate).

Controllers compose: `Chain(a, b, ...)` applies them in order (a driver model's
steering, then a yaw controller that adds brake, then the ABS that modulates what
reaches each wheel). A car with no controller (`controller = None`) compiles exactly
the program it always did.

Every numeric field is a float64 array; out-of-range values raise `ValueError` at
construction (naming the parameter and the bound) and, when traced, mark the
trajectory `invalid_parameters`.
"""

from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._types import Array, ArrayLike, Float
from .._validation import Bound, as_real as _real, check_concrete, is_concrete, nonnegative, positive, traced_valid


class Pose(NamedTuple):
    """What a steering controller sees: time and the chassis pose on the road plane."""

    t: Float[Array, ""]
    """Time [s]."""
    x: Float[Array, ""]
    """Chassis mass-centre x (world) [m]."""
    z: Float[Array, ""]
    """Chassis mass-centre z (world; the car's right at zero heading) [m]."""
    heading: Float[Array, ""]
    """Angle of the chassis x axis about world +y from world x, positive turning left [rad]
    (the trajectory's `angles[..., 0]`, here in (-pi, pi])."""


class Sensors(NamedTuple):
    """What a drive/brake controller sees (wheels FL, FR, RL, RR; arrays of shape (4,))."""

    pose: Pose
    """Time and pose (as a steering controller sees them)."""
    spin_rate: Float[Array, "4"]
    """Wheel spin relative to its carrier about e_axis_0 [rad/s] (negative rolling forward)."""
    wheel_speed: Float[Array, "4"]
    """Circumferential speed of each wheel, radius * |w_roll| [m/s] (what a wheel-speed sensor reads)."""
    v_long: Float[Array, "4"]
    """Wheel-centre velocity along the tire's e_long_0 [m/s]."""
    slip_ratio: Float[Array, "4"]
    """v_slip_long / (v_0 . e_long_0), the trajectory's `slip_ratio` (denominator floored at
    v_small): 0 rolling freely, > 0 braking, 1 locked."""
    speed: Float[Array, ""]
    """Chassis mass-centre speed [m/s]."""
    v_forward: Float[Array, ""]
    """Chassis mass-centre velocity along the chassis x axis [m/s]."""
    yaw_rate: Float[Array, ""]
    """Chassis angular velocity about world +y [rad/s] (positive turning left)."""
    lat_accel: Float[Array, ""]
    """Kinematic lateral acceleration v_forward * yaw_rate [m/s^2] (positive to the left);
    see the module docstring for why not the full d(v)/dt."""
    steer: Float[Array, ""]
    """Steering input delta after the steering controllers [rad] (before the steer ratios)."""


class AbstractController(eqx.Module):
    """Maps the driver's commands and the sensors to the inputs the car receives.

    Subclasses override `torques` and/or `steer` (the defaults pass the commands
    through) and set the class attribute `steers = True` if they override `steer`.
    """

    steers = False
    """Whether `steer` is overridden (a car compiles the steering-controller path only then)."""

    def torques(self, sensors: Sensors, drive: Float[Array, "4"], brake: Float[Array, "4"]):
        """(drive, brake) torques [N*m] per wheel from the commanded ones."""
        return drive, brake

    def steer(self, pose: Pose, delta: Float[Array, ""]) -> Float[Array, ""]:
        """Steering input [rad] from the commanded one."""
        return delta

    def valid(self):
        """Traceable: every parameter bound holds."""
        return traced_valid(self, getattr(self, "bounds", ()))

    def check(self) -> None:
        """ValueError for any concrete parameter out of range (every batch element)."""
        check_concrete(type(self).__name__, self, getattr(self, "bounds", ()), scalar_only=False)


def _check(module):
    check_concrete(type(module).__name__, module, module.bounds, scalar_only=False)


def _unit_interval(name):
    return Bound((name,), lambda xp, v: (v >= 0) & (v <= 1), f"0 <= {name} <= 1")


def smooth_positive(x, eps):
    """A smooth max(x, 0): 0.5 (x + sqrt(x^2 + eps^2) - eps); exactly 0 at x = 0, within eps/2 of max(x, 0)."""
    return 0.5 * (x + jnp.sqrt(x * x + eps * eps) - eps)


class Chain(AbstractController):
    """Controllers applied in order (each sees the previous one's output)."""

    controllers: tuple[AbstractController, ...]
    """The controllers, first applied first."""

    def __check_init__(self):
        if not (
            isinstance(self.controllers, tuple) and all(isinstance(c, AbstractController) for c in self.controllers)
        ):
            raise ValueError("Chain.controllers must be a tuple of controllers (ABS, YawControl, PathDriver, ...)")

    @property
    def steers(self):
        return any(c.steers for c in self.controllers)

    def torques(self, sensors, drive, brake):
        for c in self.controllers:
            drive, brake = c.torques(sensors, drive, brake)
        return drive, brake

    def steer(self, pose, delta):
        for c in self.controllers:
            delta = c.steer(pose, delta)
        return delta

    def valid(self):
        ok = jnp.array(True)
        for c in self.controllers:
            ok = ok & c.valid()
        return ok

    def check(self):
        for c in self.controllers:
            c.check()


class ABS(AbstractController):
    """A smooth anti-lock brake: each wheel's brake torque is released as its slip ratio passes a target.

        brake_i = command_i * (1 - authority * sigmoid(sharpness * (slip_ratio_i - slip_target)))

    A memoryless (static) modulation: the wheel's spin equation I w' = r f_long - brake
    settles where the released brake torque meets the tire's, at a slip ratio within a
    few 1/sharpness of the target, and that equilibrium is stable whenever the brake
    falls faster with slip than the tire force does past its peak (a sharpness of tens).
    Smooth everywhere, so the stopping distance is differentiable in all three
    parameters. `authority = 0` passes the command through exactly.
    """

    slip_target: Float[ArrayLike, "*b"] = eqx.field(default=0.1, converter=_real)
    """Slip ratio at which the brake is half released (times `authority`) [1], in (0, 1)."""
    sharpness: Float[ArrayLike, "*b"] = eqx.field(default=50.0, converter=_real)
    """Slope of the release per unit slip ratio [1]; the regulation band is ~ 4 / sharpness wide."""
    authority: Float[ArrayLike, "*b"] = eqx.field(default=1.0, converter=_real)
    """Largest fraction of the command the ABS may release [1], in [0, 1] (0: no ABS)."""

    bounds = (
        Bound(("slip_target",), lambda xp, v: (v > 0) & (v < 1), "0 < slip_target < 1"),
        positive("sharpness"),
        _unit_interval("authority"),
    )

    def __check_init__(self):
        _check(self)

    def release(self, slip_ratio):
        """Fraction of the brake command released at `slip_ratio` [1]."""
        return self.authority * jax.nn.sigmoid(self.sharpness * (slip_ratio - self.slip_target))

    def torques(self, sensors, drive, brake):
        return drive, brake * (1.0 - self.release(sensors.slip_ratio))


class YawControl(AbstractController):
    """A yaw-rate stability controller: brakes one front wheel (and releases the other side) to
    bring the yaw rate toward a linear bicycle model's.

        r_ref = v_forward delta / (wheelbase + understeer_gradient v_forward^2)
        e = yaw_rate - r_ref                          (> 0: turning left more than asked)
        front-right brake += smooth_max(gain e, 0),   front-left brake += smooth_max(-gain e, 0)
        left brakes *= 1 - tanh(release smooth_max(e, 0)),  right brakes likewise with -e

    Braking the right front wheel yaws the car right (and the left front, left); releasing
    the brakes on the side that pulls is what works on split mu, where the wheel that
    should brake harder is on ice. `gain = release = 0` passes the commands through
    exactly. With `steer_ratio` zero (nobody steers) the reference is zero yaw rate.
    """

    gain: Float[ArrayLike, "*b"] = eqx.field(default=2000.0, converter=_real)
    """Brake torque added to the outer front wheel per unit yaw-rate error [N*m*s/rad], >= 0."""
    release: Float[ArrayLike, "*b"] = eqx.field(default=5.0, converter=_real)
    """Rate of release of the pulling side's brakes per unit yaw-rate error [s/rad], >= 0."""
    wheelbase: Float[ArrayLike, "*b"] = eqx.field(default=2.6, converter=_real)
    """Wheelbase of the reference bicycle model [m], > 0."""
    understeer_gradient: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Understeer term of the reference, K in r_ref = v delta / (L + K v^2) [s^2/m], >= 0 (0: neutral steer)."""
    steer_ratio: Float[ArrayLike, "*b"] = eqx.field(default=1.0, converter=_real)
    """Road-wheel angle per unit steering input in the reference [1] (the car's front ratio)."""

    bounds = (
        nonnegative("gain"),
        nonnegative("release"),
        positive("wheelbase"),
        nonnegative("understeer_gradient"),
        Bound(("steer_ratio",), lambda xp, v: v == v, "steer_ratio finite"),
    )

    def __check_init__(self):
        _check(self)

    def reference(self, sensors):
        """The bicycle model's steady yaw rate [rad/s]."""
        v = sensors.v_forward
        return v * self.steer_ratio * sensors.steer / (self.wheelbase + self.understeer_gradient * v * v)

    def torques(self, sensors, drive, brake):
        e = sensors.yaw_rate - self.reference(sensors)
        m = self.gain * e
        add = jnp.stack([smooth_positive(-m, 1.0), smooth_positive(m, 1.0), 0.0 * m, 0.0 * m])
        keep_left = 1.0 - jnp.tanh(self.release * smooth_positive(e, 1e-3))
        keep_right = 1.0 - jnp.tanh(self.release * smooth_positive(-e, 1e-3))
        keep = jnp.stack([keep_left, keep_right, keep_left, keep_right])
        return drive, brake * keep + add


class PathDriver(AbstractController):
    """A driver model that follows a path by preview steering.

    The path is the lateral position z_path(x) as a piecewise-linear table (a straight
    line: two points; constant beyond the ends). The driver looks `preview` metres ahead
    along the chassis x axis and steers toward the path in proportion to the lateral
    error there, saturating at `max_steer`:

        x_p = x + preview cos(heading),  z_p = z - preview sin(heading)
        delta = command + max_steer tanh(gain (z_p - z_path(x_p)) / max_steer)

    (positive delta turns left, toward -z). `gain = 0` passes the command through exactly.
    """

    path_x: Float[ArrayLike, "*b n"] = eqx.field(converter=_real)
    """Strictly increasing x of the path's points (world) [m]."""
    path_z: Float[ArrayLike, "*b n"] = eqx.field(converter=_real)
    """Lateral position z of the path at path_x (world; +z is the car's right at zero heading) [m]."""
    preview: Float[ArrayLike, "*b"] = eqx.field(default=10.0, converter=_real)
    """Preview distance ahead of the mass centre [m], >= 0."""
    gain: Float[ArrayLike, "*b"] = eqx.field(default=0.02, converter=_real)
    """Steering angle per metre of lateral error at the preview point [rad/m], >= 0."""
    max_steer: Float[ArrayLike, "*b"] = eqx.field(default=0.3, converter=_real)
    """Largest correction the driver applies [rad], > 0."""

    bounds = (nonnegative("preview"), nonnegative("gain"), positive("max_steer"))
    steers = True

    def __check_init__(self):
        if is_concrete(self.path_x) and is_concrete(self.path_z):
            px, pz = np.asarray(self.path_x), np.asarray(self.path_z)
            if px.ndim < 1 or px.shape[-1] < 2 or px.shape != pz.shape:
                raise ValueError(
                    f"PathDriver: path_x {px.shape} and path_z {pz.shape} must have the same shape with at least 2 points"
                )
            if not (np.all(np.isfinite(px)) and np.all(np.isfinite(pz))):
                raise ValueError("PathDriver: path_x and path_z must be finite")
            if not np.all(np.diff(px, axis=-1) > 0):
                raise ValueError(f"PathDriver.path_x = {px.tolist()}: must be strictly increasing")
        _check(self)

    def lateral_error(self, pose: Pose):
        """z_p - z_path(x_p) at the preview point [m] (> 0: the path is to the left)."""
        x_p = pose.x + self.preview * jnp.cos(pose.heading)
        z_p = pose.z - self.preview * jnp.sin(pose.heading)
        return z_p - jnp.interp(x_p, self.path_x, self.path_z)

    def steer(self, pose, delta):
        return delta + self.max_steer * jnp.tanh(self.gain * self.lateral_error(pose) / self.max_steer)

    def valid(self):
        ok = traced_valid(self, self.bounds) & jnp.all(jnp.isfinite(self.path_x)) & jnp.all(jnp.isfinite(self.path_z))
        return ok & jnp.all(jnp.diff(self.path_x, axis=-1) > 0)


# ---------------------------------------------------------------------------- sensors
def pose(q, t) -> Pose:
    """The `Pose` of a `Vehicle` from its generalized coordinates q (see `car`)."""
    from .._vec import quat_columns

    R = quat_columns(q[3:7])
    return Pose(t=t, x=q[0], z=q[2], heading=jnp.arctan2(-R[0].z, R[0].x))


def sensors(model, q, u, t, steer, wheels=None) -> Sensors:
    """The `Sensors` of a `Vehicle` at (q, u, t) with steering input `steer` (after steering control).

    `wheels`: (v_w, w_w, e_axis, cp), the wheels' centre velocities, angular velocities, axes and
    contact points, when the caller has them (the vector field); else computed here."""
    from .._vec import V3, quat_columns
    from .axle import contact_point

    R = quat_columns(q[3:7])
    v = V3(u[0], u[1], u[2])
    omega = R[0] * u[3] + R[1] * u[4] + R[2] * u[5]
    if wheels is None:
        _, (v_w, w_w) = model.velocities(q, u, t)
        r_0, e_axis = model.wheel_frames(q, t)
        cp = contact_point(model.road, r_0, e_axis, t)
    else:
        v_w, w_w, e_axis, cp = wheels
    joint = model.wheel_joints()
    w_roll = w_w.dot(e_axis)
    v_contact = v_w + w_w.cross(cp.delta_0)
    v_long = v_w.dot(cp.e_long_0)
    denom = jnp.where(jnp.abs(v_long) < joint.v_small, joint.v_small, v_long)
    v_forward = v.dot(R[0])
    return Sensors(
        pose=pose(q, t),
        spin_rate=u[10:14],
        wheel_speed=joint.radius * jnp.abs(w_roll),
        v_long=v_long,
        slip_ratio=v_contact.dot(cp.e_long_0) / denom,
        speed=jnp.sqrt(v.dot(v)),
        v_forward=v_forward,
        yaw_rate=omega.y,
        lat_accel=v_forward * omega.y,
        steer=steer,
    )

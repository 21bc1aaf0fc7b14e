"""A quarter car: a sprung mass on a vertical guide, a suspension, and one wheel on its axle.

The classic suspension test model, and the smallest vehicle in the package (the
same Kane's-method dynamics and axle tire as the four-wheel `Vehicle`).
Coordinates and speeds (n_q = n_u = 3):

    q = [y, travel, spin_angle],    u = [vy, travel_rate, spin_rate]

The guide moves along world x at the constant `speed` (x = speed * t, z = 0), so
the quarter car can stand on a shaker road (speed 0) or drive over bumps. The
suspension axis is world -y: the wheel centre is at (x, y - travel, 0) and its
axis (frame_a z) is world +z; spin_rate is the wheel's spin about it.
"""

from typing import ClassVar

import equinox as eqx
import jax.numpy as jnp

from .._types import ArrayLike, Float
from .._validation import as_real as _real, check_concrete, nonnegative, positive, traced_valid
from .._vec import V3
from ..road import AbstractRoad, FlatRoad
from ..torque import AbstractTorque, ConstantTorque
from ..wheel import BODY_BOUNDS, JOINT_BOUNDS, SlipWheelJoint, WheelBody
from .kane import Body
from .model import AbstractVehicle
from .parts import (
    SUSPENSION_BOUNDS,
    Suspension,
    check,
    check_vehicle_joint,
    stack_modules,
    suspension_energy,
    suspension_force,
    vehicle_joint,
)

QUARTER_BOUNDS = (positive("sprung_mass"), nonnegative("g"), nonnegative("speed"))


class QuarterCarState(eqx.Module):
    """Mechanical state of a `QuarterCar`."""

    y: Float[ArrayLike, "*b"] = eqx.field(converter=_real)
    """Height of the suspension mount (the wheel centre's height at zero travel) [m]."""
    travel: Float[ArrayLike, "*b"] = eqx.field(converter=_real)
    """Suspension travel, wheel centre below the mount [m] (positive: extension)."""
    spin_angle: Float[ArrayLike, "*b"] = eqx.field(converter=_real)
    """Wheel rotation about its axle [rad]."""
    vy: Float[ArrayLike, "*b"] = eqx.field(converter=_real)
    """Vertical velocity of the sprung mass [m/s]."""
    travel_rate: Float[ArrayLike, "*b"] = eqx.field(converter=_real)
    """d(travel)/dt [m/s]."""
    spin_rate: Float[ArrayLike, "*b"] = eqx.field(converter=_real)
    """Wheel spin about world +z [rad/s] (negative when rolling toward +x)."""


def _quarter_suspension():
    return Suspension(stiffness=25000.0, damping=1800.0, preload=400.0 * 9.80665)


def _quarter_wheel():
    return WheelBody(m=40.0, I_axis=1.0, I_long=0.6)


class QuarterCar(AbstractVehicle):
    """Sprung mass on a vertical guide, suspension, wheel with a SlipWheelJoint tire, on a road."""

    sprung_mass: Float[ArrayLike, "*b"] = eqx.field(default=400.0, converter=_real)
    """Sprung mass [kg]."""
    suspension: Suspension = eqx.field(default_factory=_quarter_suspension)
    """Spring-damper between the sprung mass and the wheel (default preload: the sprung weight)."""
    joint: SlipWheelJoint = eqx.field(default_factory=vehicle_joint)
    """The tire: elastic_contact = true, angular_state = false."""
    wheel: WheelBody = eqx.field(default_factory=_quarter_wheel)
    """Unsprung mass m [kg] and the wheel's inertia I_axis, I_long [kg*m^2]."""
    drive: AbstractTorque = eqx.field(default_factory=ConstantTorque)
    """Drive torque [N*m], positive drives toward +x (the torque about the axle's +z is -drive)."""
    speed: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Speed of the guide along +x [m/s] (0: a shaker rig)."""
    road: AbstractRoad = eqx.field(default_factory=FlatRoad)
    """The road (e.g. `OscillatingRoad` for a shaker)."""
    g: Float[ArrayLike, "*b"] = eqx.field(default=9.80665, converter=_real)
    """Gravity acceleration along -y [m/s^2]."""

    state_type: ClassVar[type] = QuarterCarState
    n_q: ClassVar[int] = 3
    n_u: ClassVar[int] = 3
    n_wheels: ClassVar[int] = 1
    wheel_names: ClassVar[tuple[str, ...]] = ("wheel",)

    def __check_init__(self):
        check_vehicle_joint("QuarterCar", self.joint)
        if not isinstance(self.suspension, Suspension):
            raise ValueError(f"QuarterCar.suspension must be a Suspension, got {type(self.suspension).__name__}")
        if not isinstance(self.wheel, WheelBody):
            raise ValueError(f"QuarterCar.wheel must be a WheelBody, got {type(self.wheel).__name__}")
        if not isinstance(self.drive, AbstractTorque):
            raise ValueError(
                "QuarterCar.drive must be a jaxwheel torque (ConstantTorque, PiecewiseLinearTorque, FunctionTorque)"
            )
        if not isinstance(self.road, AbstractRoad):
            raise ValueError(f"QuarterCar.road must be a road (jaxwheel.road), got {type(self.road).__name__}")
        check("WheelBody", self.wheel, BODY_BOUNDS)
        check("QuarterCar", self, QUARTER_BOUNDS)

    def wheel_joints(self):
        return stack_modules([self.joint])

    def _axis(self):
        one = jnp.ones((1,))
        return V3(0.0 * one, 0.0 * one, one)

    def q_dot(self, q, u):
        return u

    def velocities(self, q, u, t):
        one = jnp.ones((1,), dtype=u.dtype)
        zero = jnp.zeros((), dtype=u.dtype)
        v_s = V3(self.speed + zero, u[0], zero)
        v_w = V3(self.speed * one, (u[0] - u[1]) * one, zero * one)
        return (v_s, V3(zero, zero, zero)), (v_w, self._axis() * u[2])

    def bodies(self, q, t):
        w = self.wheel
        e = self._axis()
        return (
            Body(self.sprung_mass, lambda vec: vec * 0.0),  # the guide holds it upright: no rotation
            Body(w.m * jnp.ones((1,)), lambda vec: vec * w.I_long + e * ((w.I_axis - w.I_long) * e.dot(vec))),
        )

    def body_positions(self, q, t):
        x = self.speed * t
        one = jnp.ones((1,))
        return V3(x, q[0], jnp.zeros_like(x)), V3(x * one, (q[0] - q[1]) * one, 0.0 * one)

    def wheel_frames(self, q, t):
        return self.body_positions(q, t)[1], self._axis()

    def _spring(self, q, u):
        return suspension_force(self.suspension, q[1], u[1])

    def generalized_forces(self, q, u, t, sensors=None):
        zero = jnp.zeros((), dtype=u.dtype)
        return jnp.stack([zero, self._spring(q, u) + zero, -jnp.asarray(self.drive(t), dtype=u.dtype)])

    def axle_torque(self, q, u, t, sensors=None):
        return -jnp.asarray(self.drive(t), dtype=u.dtype) * jnp.ones((1,), dtype=u.dtype)

    def spin_inertia(self):
        return self.wheel.I_axis * jnp.ones((1,))

    def spring_energy(self, q):
        return suspension_energy(self.suspension, q[1])

    def observe(self, q, u, t, sensors=None):
        x = self.speed * t + jnp.zeros_like(q[0])
        zero = jnp.zeros_like(x)
        drive = jnp.asarray(self.drive(t), dtype=u.dtype) + zero
        return dict(
            r=jnp.stack([x, q[0], zero]),
            quat=jnp.stack([zero + 1.0, zero, zero, zero]),
            v=jnp.stack([self.speed + zero, u[0], zero]),
            omega=jnp.zeros(3, dtype=u.dtype),
            omega_body=jnp.zeros(3, dtype=u.dtype),
            R=jnp.eye(3, dtype=u.dtype),
            travel=q[1:2],
            travel_rate=u[1:2],
            spin_angle=q[2:3],
            spin_rate=u[2:3],
            steer=jnp.zeros(1, dtype=u.dtype),
            drive=drive[None],
            brake=jnp.zeros(1, dtype=u.dtype),
            axle_torque=-drive[None],
            spring_force=(self._spring(q, u) + zero)[None],
        )

    def chassis_acceleration(self, u_dot):
        zero = jnp.zeros_like(u_dot[0])
        return jnp.stack([zero, u_dot[0], zero])

    def pack(self, state: QuarterCarState):
        parts = (state.y, state.travel, state.spin_angle, state.vy, state.travel_rate, state.spin_rate)
        return jnp.stack([jnp.asarray(p, dtype=float) for p in parts])

    def unpack(self, y) -> QuarterCarState:
        return QuarterCarState(y=y[0], travel=y[1], spin_angle=y[2], vy=y[3], travel_rate=y[4], spin_rate=y[5])

    def jump_times(self):
        return self.drive.jump_times()

    def valid(self):
        return (
            traced_valid(self, QUARTER_BOUNDS)
            & traced_valid(self.suspension, SUSPENSION_BOUNDS)
            & traced_valid(self.joint, JOINT_BOUNDS)
            & traced_valid(self.wheel, BODY_BOUNDS)
            & self.road.valid()
            & (self.joint.relaxation is None or self.joint.relaxation.valid())
        )

    def check(self) -> None:
        check_concrete("QuarterCar", self, QUARTER_BOUNDS, scalar_only=False)
        check_concrete("Suspension", self.suspension, SUSPENSION_BOUNDS, scalar_only=False)
        check_concrete("SlipWheelJoint", self.joint, JOINT_BOUNDS, scalar_only=False)
        check_concrete("WheelBody", self.wheel, BODY_BOUNDS, scalar_only=False)
        if self.joint.relaxation is not None:
            check_concrete("SlipRelaxation", self.joint.relaxation, self.joint.relaxation.BOUNDS, scalar_only=False)

    # ------------------------------------------------------------------ static equilibrium
    equilibrium_residual: ClassVar[tuple[int, ...]] = (0, 1)

    def equilibrium_coordinates(self, p, x, z, heading):
        return jnp.stack([p[0], p[1], jnp.zeros_like(p[0])])

    def equilibrium_guess(self, x, z, t):
        s = self.suspension
        travel = (s.preload - self.sprung_mass * self.g) / s.stiffness
        pen = (self.sprung_mass + self.wheel.m) * self.g / self.joint.c_z
        y_w = self.road.height(self.speed * t, jnp.zeros_like(t), t) + self.joint.radius - pen
        return jnp.stack([y_w + travel, travel])

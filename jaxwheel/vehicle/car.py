"""A four-wheel vehicle: a free rigid chassis, four suspended, spinning wheels, steering.

Generalized coordinates (n_q = 15) and speeds (n_u = 14):

    q = [r (3), quat (4), travel (4), spin_angle (4)]
    u = [v (3), omega_body (3), travel_rate (4), spin_rate (4)]

r, v: position and velocity of the chassis mass centre (world frame); quat: the
chassis orientation (unit quaternion w, x, y, z, chassis to world); omega_body: the
chassis angular velocity in chassis axes; travel: each wheel centre's
displacement along its suspension axis; spin_angle, spin_rate: each wheel's
rotation about its axle relative to the carrier (what brakes and drive shafts act
on). Wheels are ordered front-left, front-right, rear-left, rear-right.

Kinematics of wheel i, mounted at p_i with suspension axis a_i (chassis frame),
steered by delta_i(t) = steer_ratio_i * steering(t) about the chassis y axis
through its centre:

    r_i = r + R (p_i + travel_i a_i)
    v_i = v + w x R (p_i + travel_i a_i) + R a_i travel_rate_i
    e_axis_i = R Rot_y(delta_i) [0, 0, 1]           (frame_a z)
    w_i = w + delta_i' R [0, 1, 0] + spin_rate_i e_axis_i

with w = R omega_body. The spin angle does not enter the dynamics (the wheel is
axisymmetric); it is integrated for animations.

Steering geometry: with `ackermann` = A, a front wheel at lateral position z_i steers by
delta_i = atan2(L sin d, L cos d + A z_i sin d), d = steer_ratio_i * steering(t), L the
wheelbase: A = 0 is parallel steering (delta_i = d), A = 1 full Ackermann (every front
wheel perpendicular to the line to one turn centre on the rear axle line, cot delta_i =
cot d + z_i / L). The rear wheels steer by d.

Anti-roll bars: the front and rear bars store 0.5 anti_roll (travel_L - travel_R)^2 each
and push the two travels of their axle toward each other.
"""

import dataclasses
from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._types import ArrayLike, Float
from .._validation import Bound, as_real as _real, check_concrete, nonnegative, positive, traced_valid
from .._vec import V3, quat_columns, quat_rate
from ..road import AbstractRoad, FlatRoad
from ..torque import AbstractTorque, ConstantTorque
from ..wheel import SlipWheelJoint, WheelBody
from .kane import Body
from .model import AbstractVehicle
from .control import AbstractController, pose as _pose, sensors as _sensors
from .parts import (
    CHASSIS_BOUNDS,
    Chassis,
    Corner,
    Suspension,
    check,
    corner_valid,
    stack_modules,
    suspension_energy,
    suspension_force,
    vehicle_joint,
)

VEHICLE_BOUNDS = (
    nonnegative("g"),
    positive("brake_w_eps"),
    Bound(("anti_roll",), lambda xp, k: xp.all(k >= 0, axis=-1), "anti_roll >= 0 (front and rear bar rates)"),
    Bound(("ackermann",), lambda xp, a: (a >= 0) & (a <= 1), "0 <= ackermann <= 1"),
)


def _rot(R, p: V3) -> V3:
    return R[0] * p.x + R[1] * p.y + R[2] * p.z


def _unit(a) -> V3:
    a = V3.of(jnp.asarray(a))
    return a / jnp.sqrt(a.dot(a))


def _rate(fn, t):
    """(fn(t), d fn/dt) by forward-mode autodiff."""
    return jax.jvp(fn, (t,), (jnp.ones_like(t),))


class VehicleState(eqx.Module):
    """Mechanical state of a four-wheel `Vehicle` (wheels FL, FR, RL, RR)."""

    r: Float[ArrayLike, "*b 3"] = eqx.field(converter=_real)
    """Chassis mass centre, world frame [m]."""
    quat: Float[ArrayLike, "*b 4"] = eqx.field(converter=_real)
    """Chassis orientation, unit quaternion (w, x, y, z) rotating chassis vectors into the world frame."""
    travel: Float[ArrayLike, "*b 4"] = eqx.field(converter=_real)
    """Suspension travel of each wheel along its axis [m] (positive: extension)."""
    spin_angle: Float[ArrayLike, "*b 4"] = eqx.field(converter=_real)
    """Wheel rotation about its axle relative to the carrier [rad]."""
    v: Float[ArrayLike, "*b 3"] = eqx.field(converter=_real)
    """Chassis mass-centre velocity, world frame [m/s]."""
    omega_body: Float[ArrayLike, "*b 3"] = eqx.field(converter=_real)
    """Chassis angular velocity in chassis axes (roll x, yaw y, pitch z) [rad/s]."""
    travel_rate: Float[ArrayLike, "*b 4"] = eqx.field(converter=_real)
    """d(travel)/dt [m/s]."""
    spin_rate: Float[ArrayLike, "*b 4"] = eqx.field(converter=_real)
    """Wheel spin rate relative to the carrier, about e_axis_0 [rad/s] (negative when rolling forward)."""


class CornerArrays(eqx.Module):
    """The four corners' parameters stacked: numeric fields of shape (4,) (FL, FR, RL, RR)."""

    suspension: Suspension
    """The suspensions, fields of shape (4,)."""
    wheel: WheelBody
    """The unsprung bodies, fields of shape (4,)."""
    joint: SlipWheelJoint
    """The tires, fields of shape (4,)."""
    position: V3
    """Wheel centres at zero travel, chassis frame [m], components of shape (4,)."""
    axis: V3
    """Unit suspension directions, chassis frame [1], components of shape (4,)."""
    steer_ratio: Float[ArrayLike, "4"]
    """Steering ratios [1]."""
    torques: object
    """(drive, brake) torques stacked into one module each when the four share a structure, else None."""

    def inputs(self, corners, t):
        """(drive, brake) commands at time t, shape (4,) each [N*m]: one vmapped evaluation when stacked."""
        if self.torques is not None:
            return jax.vmap(lambda f: f(t))(self.torques[0]), jax.vmap(lambda f: f(t))(self.torques[1])
        drive = jnp.stack([jnp.asarray(c.drive(t), dtype=float) for c in corners])
        brake = jnp.stack([jnp.asarray(c.brake(t), dtype=float) for c in corners])
        return drive, brake


def _stack_torques(torques):
    try:
        return stack_modules(torques)
    except (ValueError, TypeError):  # different kinds of torque (a constant and a table): evaluated one by one
        return None


def stack_corners(corners) -> CornerArrays:
    """`CornerArrays` of four `Corner`s."""
    sus, wheel, joint = stack_modules((c.suspension, c.wheel, c.joint) for c in corners)
    position = jnp.stack([jnp.asarray(x.position, dtype=float) for x in corners])
    axis = jnp.stack([jnp.asarray(x.axis, dtype=float) for x in corners])
    ratio = jnp.stack([jnp.asarray(x.steer_ratio, dtype=float) for x in corners])
    drive, brake = _stack_torques([c.drive for c in corners]), _stack_torques([c.brake for c in corners])
    torques = None if drive is None or brake is None else (drive, brake)
    return CornerArrays(sus, wheel, joint, V3.of(position), _unit(axis), ratio, torques)


class Vehicle(AbstractVehicle):
    """A four-wheel car: free-floating chassis, four suspended wheels on axles, steerable.

    Gravity is g along world -y (Multibody.jl's World). Build one from the usual
    geometry with `Vehicle.from_geometry`.
    """

    chassis: Chassis = eqx.field(default_factory=Chassis)
    """The sprung mass."""
    corners: tuple[Corner, Corner, Corner, Corner] = eqx.field(default=None)
    """The four wheels: front-left, front-right, rear-left, rear-right (left is chassis -z)."""
    steering: AbstractTorque = eqx.field(default_factory=ConstantTorque)
    """Steering input delta(t) [rad] (any jaxwheel time function); wheel i steers by
    steer_ratio_i * delta about the chassis y axis; positive turns left."""
    controller: AbstractController | None = None
    """Maps the time inputs (drive, brake, steering) and the state to what the car receives
    (`jaxwheel.vehicle.control`: ABS, YawControl, PathDriver, Chain); None: the time inputs as they are."""
    road: AbstractRoad = eqx.field(default_factory=FlatRoad)
    """The road surface every wheel rolls on (the joints' `surface` switch is not consulted)."""
    g: Float[ArrayLike, "*b"] = eqx.field(default=9.80665, converter=_real)
    """Gravity acceleration along -y [m/s^2]."""
    brake_w_eps: Float[ArrayLike, "*b"] = eqx.field(default=1.0, converter=_real)
    """Brake regularisation [rad/s]: brake torque = -brake * tanh(spin_rate / brake_w_eps), so a
    locked wheel creeps at a small fraction of brake_w_eps instead of chattering around zero spin
    (a Coulomb sign(.) would make the ODE non-Lipschitz)."""
    anti_roll: Float[ArrayLike, "*b 2"] = eqx.field(default=(0.0, 0.0), converter=_real)
    """Anti-roll bar rates at the wheel, (front, rear) [N/m]: the force on each wheel of the axle
    per metre of left-right travel difference (roll stiffness anti_roll * track^2 [N*m/rad])."""
    ackermann: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Fraction of full Ackermann steering of the front wheels [1]: 0 parallel, 1 full Ackermann."""

    state_type: ClassVar[type] = VehicleState
    n_q: ClassVar[int] = 15
    n_u: ClassVar[int] = 14
    n_wheels: ClassVar[int] = 4
    wheel_names: ClassVar[tuple[str, ...]] = ("front-left", "front-right", "rear-left", "rear-right")

    def __check_init__(self):
        if not isinstance(self.chassis, Chassis):
            raise ValueError(f"Vehicle.chassis must be a Chassis, got {type(self.chassis).__name__}")
        if not (
            isinstance(self.corners, tuple)
            and len(self.corners) == 4
            and all(isinstance(c, Corner) for c in self.corners)
        ):
            raise ValueError(
                "Vehicle.corners must be a tuple of 4 Corners (front-left, front-right, rear-left, rear-right)"
            )
        if not isinstance(self.steering, AbstractTorque):
            raise ValueError(
                f"Vehicle.steering must be a jaxwheel time function (ConstantTorque, ...), got {type(self.steering).__name__}"
            )
        if not (self.controller is None or isinstance(self.controller, AbstractController)):
            raise ValueError(
                f"Vehicle.controller must be a controller (jaxwheel.vehicle.control) or None, got {type(self.controller).__name__}"
            )
        if not isinstance(self.road, AbstractRoad):
            raise ValueError(f"Vehicle.road must be a road (jaxwheel.road), got {type(self.road).__name__}")
        if np.shape(self.anti_roll)[-1:] != (2,):
            raise ValueError(
                f"Vehicle.anti_roll: must have 2 components (front, rear), got shape {np.shape(self.anti_roll)}"
            )
        check("Vehicle", self, VEHICLE_BOUNDS)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_geometry(
        cls,
        *,
        m: float = 1400.0,
        inertia=(500.0, 2600.0, 2300.0),
        wheelbase: float = 2.6,
        cg_to_front: float = 1.1,
        track_front: float = 1.56,
        track_rear: float = 1.56,
        cg_height: float = 0.55,
        joint: SlipWheelJoint | tuple[SlipWheelJoint, SlipWheelJoint] | None = None,
        wheel: WheelBody | None = None,
        stiffness=(32000.0, 28000.0),
        damping=(3200.0, 3000.0),
        steer_ratio=(1.0, 0.0),
        drive=None,
        brake=None,
        steering: AbstractTorque | None = None,
        controller: AbstractController | None = None,
        road: AbstractRoad | None = None,
        g: float = 9.80665,
        brake_w_eps: float = 1.0,
        roll_stiffness=(0.0, 0.0),
        ackermann: float = 0.0,
        bump_clearance: float = 0.08,
        rebound_clearance: float = 0.1,
        stop_stiffness: float = 0.0,
        stop_onset: float = 0.005,
    ) -> "Vehicle":
        """A car from its geometry, standing level at `cg_height` on flat ground when at rest.

        **Arguments:**

        - `m`, `inertia`: sprung mass [kg] and its principal moments (roll, yaw, pitch) [kg*m^2].
        - `wheelbase` L [m], `cg_to_front` a [m] (the mass centre is b = L - a ahead of the rear axle).
        - `track_front`, `track_rear` [m]; `cg_height`: mass-centre height above the ground at rest [m].
        - `joint`: the tire (default `vehicle_joint()`: the spec's defaults, elastic contact, on an axle),
          or a (front, rear) pair: a slip law per axle (`SlipWheelJoint.law`, one kind on both axles).
        - `wheel`: unsprung mass and wheel inertia (default m 40 kg, I_axis 1.0, I_long 0.6 kg*m^2).
        - `stiffness`, `damping`: (front, rear) suspension rates at the wheel [N/m], [N*s/m].
        - `steer_ratio`: (front, rear) steering ratio; `steering`: the steering input delta(t) [rad].
        - `drive`, `brake`: 4 torques (FL, FR, RL, RR) or None (none applied).
        - `controller`, `road`, `g`, `brake_w_eps`, `ackermann`: as the fields.
        - `roll_stiffness`: (front, rear) roll stiffness of the anti-roll bars [N*m/rad]; the
          bar rate at the wheel is roll_stiffness / track^2 (the springs add stiffness * track^2 / 2).
        - `bump_clearance`, `rebound_clearance`, `stop_stiffness`, `stop_onset`: the stops of
          every suspension (`Suspension`).

        The suspensions are vertical (chassis -y). Each spring's preload is its share of the
        sprung weight (front m g b/(2L), rear m g a/(2L)) and each wheel mount sits at
        radius - static tire deflection - cg_height below the mass centre, so the design pose
        (level, zero travel) is the static equilibrium on flat ground.
        """
        joint = vehicle_joint() if joint is None else joint
        # one tire for all four wheels, or (front, rear): a slip law per axle (of one kind: the corners stack)
        joints = tuple(joint) if isinstance(joint, (tuple, list)) else (joint, joint)
        if len(joints) != 2:
            raise ValueError("Vehicle.from_geometry: joint takes one SlipWheelJoint or a (front, rear) pair")
        if type(joints[0].law) is not type(joints[1].law):
            raise ValueError(
                f"Vehicle.from_geometry: the front tires' law ({type(joints[0].law).__name__}) and the rear's "
                f"({type(joints[1].law).__name__}) differ; the four corners are one batch, so the axles take "
                "one kind of law (with coefficients of their own)"
            )
        switches = [getattr(j.law, "FITTYP", None) for j in joints]
        if switches[0] != switches[1]:
            raise ValueError(
                f"Vehicle.from_geometry: the front tires' law has FITTYP = {switches[0]} and the rear's "
                f"FITTYP = {switches[1]}; the four corners are one batch, so the axles take one Magic Formula "
                "version (FITTYP is a static field; the coefficients may differ)"
            )
        if (joints[0].relaxation is None) != (joints[1].relaxation is None):
            raise ValueError(
                "Vehicle.from_geometry: one axle's tires have a relaxation (transient slip) and the other's "
                "none; the four corners are one batch, so give both axles one (lengths of their own) or neither"
            )
        wheel = WheelBody(m=40.0, I_axis=1.0, I_long=0.6) if wheel is None else wheel
        L, a = float(wheelbase), float(cg_to_front)
        if not (L > 0 and 0 < a < L):
            raise ValueError(
                f"Vehicle.from_geometry: wheelbase = {wheelbase}, cg_to_front = {cg_to_front} violates 0 < cg_to_front < wheelbase"
            )
        for name, v in (("track_front", track_front), ("track_rear", track_rear), ("cg_height", cg_height), ("m", m)):
            if not float(v) > 0:
                raise ValueError(f"Vehicle.from_geometry: {name} = {v} violates {name} > 0")
        roll_stiffness = np.asarray(roll_stiffness, dtype=float)
        if roll_stiffness.shape != (2,) or not np.all(roll_stiffness >= 0):
            raise ValueError(
                f"Vehicle.from_geometry: roll_stiffness = {roll_stiffness.tolist()} must be (front, rear) "
                "with roll_stiffness >= 0 [N*m/rad]"
            )
        stops = dict(
            bump_clearance=bump_clearance,
            rebound_clearance=rebound_clearance,
            stop_stiffness=stop_stiffness,
            stop_onset=stop_onset,
        )
        b = L - a
        drive = (ConstantTorque(),) * 4 if drive is None else tuple(drive)
        brake = (ConstantTorque(),) * 4 if brake is None else tuple(brake)
        if len(drive) != 4 or len(brake) != 4:
            raise ValueError("Vehicle.from_geometry: drive and brake take 4 torques each (FL, FR, RL, RR)")
        corners = []
        for i in range(4):
            front, left = i < 2, i % 2 == 0
            preload = m * g * (b if front else a) / (2 * L)
            axle = 0 if front else 1
            joint = joints[axle]
            pen = (preload + float(wheel.m) * g) / float(joint.c_z)
            x = a if front else -b
            zc = (-0.5 if left else 0.5) * (track_front if front else track_rear)
            corners.append(
                Corner(
                    joint=joint,
                    wheel=wheel,
                    suspension=Suspension(stiffness=stiffness[axle], damping=damping[axle], preload=preload, **stops),
                    position=(x, float(joint.radius) - pen - cg_height, zc),
                    axis=(0.0, -1.0, 0.0),
                    steer_ratio=steer_ratio[axle],
                    drive=drive[i],
                    brake=brake[i],
                )
            )
        return cls(
            chassis=Chassis(m=m, inertia=inertia),
            corners=tuple(corners),
            steering=ConstantTorque() if steering is None else steering,
            controller=controller,
            road=FlatRoad() if road is None else road,
            g=g,
            brake_w_eps=brake_w_eps,
            anti_roll=roll_stiffness / np.array([float(track_front), float(track_rear)]) ** 2,
            ackermann=ackermann,
        )

    # ------------------------------------------------------------------ interface
    def prepare(self) -> "Vehicle":
        """This car with its four corners' parameters stacked once (`CornerArrays`).

        Every method below reads the corners as arrays of shape (4,). Stacked on each
        call, the four corners' parameters were traced again in every method and inside
        every derivative of the velocity maps (Kane's jacfwd and jvp): measured, 2 900 of
        the 7 545 operations of the car's vector field. `jaxwheel.vehicle.dynamics` prepares
        the model once per evaluation; the result is the same car, numerically identical.
        """
        if isinstance(self, PreparedVehicle):
            return self
        fields = {f.name: getattr(self, f.name) for f in dataclasses.fields(Vehicle)}
        return PreparedVehicle(**fields, arrays=stack_corners(self.corners))

    def _arrays(self) -> "CornerArrays":
        return stack_corners(self.corners)

    def wheel_joints(self) -> SlipWheelJoint:
        """The four joints stacked into one SlipWheelJoint whose numeric fields have shape (4,)."""
        return self._arrays().joint

    def _corners(self):
        """Per-corner parameters as arrays of shape (4,) (vectors as V3 of (4,))."""
        a = self._arrays()
        return a.suspension, a.wheel, a.position, a.axis, a.steer_ratio

    def _steers(self):
        return self.controller is not None and self.controller.steers

    def steering_input(self, q, t):
        """The steering input delta [rad] after the steering controllers (a function of the pose and t)."""
        delta = self.steering(t)
        return self.controller.steer(_pose(q, t), delta) if self._steers() else delta

    def _steer(self, t, q=None, q_dot=None):
        """(delta, delta') of each wheel, shape (4,); delta' along (q_dot, 1) (q, q_dot: needed with a steering controller)."""
        if self._steers():
            delta, rate = jax.jvp(
                self.steering_input, (q, t), (q_dot if q_dot is not None else jnp.zeros_like(q), jnp.ones_like(t))
            )
        else:
            delta, rate = _rate(self.steering, t)
        ratio = self._corners()[4]
        return self._steer_geometry(ratio * delta, ratio * rate)

    def _steer_geometry(self, d, d_rate):
        """Each wheel's (angle, rate) from its share d of the steering input (the Ackermann correction)."""
        position = self._corners()[2]
        L = 0.5 * (position.x[0] + position.x[1] - position.x[2] - position.x[3])
        front = jnp.array([True, True, False, False])

        def angle(d):
            s, c = jnp.sin(d), jnp.cos(d)
            ackermann = jnp.arctan2(L * s, L * c + self.ackermann * position.z * s)
            # exactly parallel steering at ackermann = 0 (atan2(sin d, cos d) is d only to roundoff)
            return jnp.where(front & (self.ackermann != 0), ackermann, d)

        return jax.jvp(angle, (d,), (d_rate,))

    def q_dot(self, q, u):
        R = quat_columns(q[3:7])
        w = _rot(R, V3(u[3], u[4], u[5]))
        return jnp.concatenate([u[0:3], jnp.stack(quat_rate(q[3:7], w)), u[6:10], u[10:14]])

    def _axis(self, R, t, q=None):
        delta, _ = self._steer(t, q)
        return _rot(R, V3(jnp.sin(delta), jnp.zeros_like(delta), jnp.cos(delta)))

    def _arm(self, R, q):
        _, _, position, axis, _ = self._corners()
        return _rot(R, position + axis * q[7:11])

    def velocities(self, q, u, t):
        R = quat_columns(q[3:7])
        v = V3(u[0], u[1], u[2])
        w = _rot(R, V3(u[3], u[4], u[5]))
        _, delta_dot = self._steer(t, q, self.q_dot(q, u) if self._steers() else None)
        axis = self._corners()[3]
        v_w = v + w.cross(self._arm(R, q)) + _rot(R, axis) * u[6:10]
        w_w = w + R[1] * delta_dot + self._axis(R, t, q) * u[10:14]
        return (v, w), (v_w, w_w)

    def bodies(self, q, t):
        R = quat_columns(q[3:7])
        inertia = jnp.asarray(self.chassis.inertia)
        _, wheel, _, _, _ = self._corners()
        e = self._axis(R, t, q)

        def chassis_inertia(vec):
            return (
                R[0] * (inertia[0] * R[0].dot(vec))
                + R[1] * (inertia[1] * R[1].dot(vec))
                + R[2] * (inertia[2] * R[2].dot(vec))
            )

        def wheel_inertia(vec):
            # axisymmetric: I = I_long 1 + (I_axis - I_long) e e^T, whatever the spin angle
            return vec * wheel.I_long + e * ((wheel.I_axis - wheel.I_long) * e.dot(vec))

        return Body(self.chassis.m, chassis_inertia), Body(wheel.m, wheel_inertia)

    def body_positions(self, q, t):
        R = quat_columns(q[3:7])
        r = V3(q[0], q[1], q[2])
        return r, r + self._arm(R, q)

    def wheel_frames(self, q, t):
        R = quat_columns(q[3:7])
        return V3(q[0], q[1], q[2]) + self._arm(R, q), self._axis(R, t, q)

    def _spring(self, q, u):
        travel = q[7:11]
        diff = travel[jnp.array([0, 2])] - travel[jnp.array([1, 3])]  # left - right, front and rear
        bars = jnp.repeat(self.anti_roll * diff, 2) * jnp.array([-1.0, 1.0, -1.0, 1.0])
        return suspension_force(self._corners()[0], travel, u[6:10]) + bars

    def _axle_torques(self, q, u, t, sensors=None):
        """(drive, brake, torque on the wheel about e_axis_0), each shape (4,) [N*m], after the controller.

        `sensors`: the controller's `Sensors` if the caller has them (the vector field builds
        them from its own tire quantities), else computed here."""
        drive, brake = self._arrays().inputs(self.corners, t)
        if self.controller is not None:
            if sensors is None:
                sensors = _sensors(self, q, u, t, self.steering_input(q, t))
            drive, brake = self.controller.torques(sensors, drive, brake)
        return drive, brake, -drive - brake * jnp.tanh(u[10:14] / self.brake_w_eps)

    def generalized_forces(self, q, u, t, sensors=None):
        zero = jnp.zeros((6,), dtype=u.dtype)
        return jnp.concatenate([zero, self._spring(q, u), self._axle_torques(q, u, t, sensors)[2]])

    def axle_torque(self, q, u, t, sensors=None):
        return self._axle_torques(q, u, t, sensors)[2]

    def spin_inertia(self):
        return self._corners()[1].I_axis

    def controller_sensors(self, q, u, t, v_w, w_w, e_axis, cp):
        if self.controller is None:
            return None
        return _sensors(self, q, u, t, self.steering_input(q, t), (v_w, w_w, e_axis, cp))

    def spring_energy(self, q):
        travel = q[7:11]
        diff = travel[jnp.array([0, 2])] - travel[jnp.array([1, 3])]
        return jnp.sum(suspension_energy(self._corners()[0], travel)) + jnp.sum(0.5 * self.anti_roll * diff**2)

    def observe(self, q, u, t, sensors=None):
        R = quat_columns(q[3:7])
        w = _rot(R, V3(u[3], u[4], u[5]))
        drive, brake, torque = self._axle_torques(q, u, t, sensors)
        return dict(
            r=q[0:3],
            quat=q[3:7] / jnp.sqrt(jnp.sum(q[3:7] ** 2)),
            v=u[0:3],
            omega=w.array(),
            omega_body=u[3:6],
            R=jnp.stack([R[0].array(), R[1].array(), R[2].array()], axis=-1),
            travel=q[7:11],
            travel_rate=u[6:10],
            spin_angle=q[11:15],
            spin_rate=u[10:14],
            steer=self._steer(t, q)[0],
            drive=drive,
            brake=brake,
            axle_torque=torque,
            spring_force=self._spring(q, u),
        )

    def chassis_acceleration(self, u_dot):
        return u_dot[0:3]

    def pack(self, state: VehicleState):
        parts = (
            state.r,
            state.quat,
            state.travel,
            state.spin_angle,
            state.v,
            state.omega_body,
            state.travel_rate,
            state.spin_rate,
        )
        return jnp.concatenate([jnp.asarray(p, dtype=float).reshape(-1) for p in parts])

    def unpack(self, y) -> VehicleState:
        return VehicleState(
            r=y[0:3],
            quat=y[3:7],
            travel=y[7:11],
            spin_angle=y[11:15],
            v=y[15:18],
            omega_body=y[18:21],
            travel_rate=y[21:25],
            spin_rate=y[25:29],
        )

    def jump_times(self):
        times = [f.jump_times() for f in (self.steering,) + tuple(x for c in self.corners for x in (c.drive, c.brake))]
        times = [jnp.asarray(t, dtype=float) for t in times if t is not None]
        return jnp.concatenate(times, axis=-1) if times else None

    def valid(self):
        ok = traced_valid(self.chassis, CHASSIS_BOUNDS) & traced_valid(self, VEHICLE_BOUNDS) & self.road.valid()
        if self.controller is not None:
            ok = ok & self.controller.valid()
        for c in self.corners:
            ok = ok & corner_valid(c)
        return ok

    def check(self) -> None:
        from ..wheel import BODY_BOUNDS, JOINT_BOUNDS
        from .parts import CORNER_BOUNDS, SUSPENSION_BOUNDS

        check_concrete("Chassis", self.chassis, CHASSIS_BOUNDS, scalar_only=False)
        check_concrete("Vehicle", self, VEHICLE_BOUNDS, scalar_only=False)
        if self.controller is not None:
            self.controller.check()
        for c in self.corners:
            check_concrete("SlipWheelJoint", c.joint, JOINT_BOUNDS, scalar_only=False)
            if c.joint.law is not None:
                check_concrete(type(c.joint.law).__name__, c.joint.law, c.joint.law.BOUNDS, scalar_only=False)
            if c.joint.relaxation is not None:
                check_concrete("SlipRelaxation", c.joint.relaxation, c.joint.relaxation.BOUNDS, scalar_only=False)
            check_concrete("WheelBody", c.wheel, BODY_BOUNDS, scalar_only=False)
            check_concrete("Suspension", c.suspension, SUSPENSION_BOUNDS, scalar_only=False)
            check_concrete("Corner", c, CORNER_BOUNDS, scalar_only=False)

    # ------------------------------------------------------------------ static equilibrium
    def equilibrium_coordinates(self, p, x, z, heading):
        """q of the pose with unknowns p = [height, roll, pitch, travel (4)] at (x, z, heading), spin angles 0."""
        from ..rotations import angles_to_quat

        quat = angles_to_quat((2, 3, 1), jnp.stack([heading, p[2], p[1]]))
        return jnp.concatenate([jnp.stack([x, p[0], z]), quat, p[3:7], jnp.zeros(4, dtype=p.dtype)])

    equilibrium_residual: ClassVar[tuple[int, ...]] = (1, 3, 5, 6, 7, 8, 9)
    """Generalized speeds whose forces vanish at rest: v_y, roll and pitch rates, the travel rates."""

    def equilibrium_guess(self, x, z, t):
        """[height, roll, pitch, travel] with the springs at zero travel and each tire carrying its preload."""
        susp, wheel, position, _, _ = self._corners()
        joint = self.wheel_joints()
        pen = (susp.preload + wheel.m * self.g) / joint.c_z
        y = self.road.height(x, z, t) + jnp.mean(joint.radius - pen - position.y)
        return jnp.concatenate([jnp.stack([y, jnp.zeros_like(y), jnp.zeros_like(y)]), jnp.zeros(4, dtype=y.dtype)])


class PreparedVehicle(Vehicle):
    """A `Vehicle` with its corners stacked once (`Vehicle.prepare`): what the vector field evaluates."""

    arrays: CornerArrays | None = None
    """`stack_corners(corners)`, computed once."""

    def _arrays(self) -> CornerArrays:
        return stack_corners(self.corners) if self.arrays is None else self.arrays

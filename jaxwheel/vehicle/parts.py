"""Parameter modules of a vehicle's parts: chassis, suspension and one wheel corner.

Chassis axes (the chassis frame, origin at the sprung mass centre): x forward,
y up, z to the right (x cross y). With these axes an upright wheel's frame_a z
axis, its spin axis e_axis_0, points to the right, and the spec's e_long_0 =
normalize(e_n_0 x e_axis_0) points forward, for every wheel.

Numeric fields are float64 arrays: sweepable, vmappable, differentiable.
Values out of range raise `ValueError` at construction, naming the parameter
and the bound; traced values are checked inside the solve (status
`invalid_parameters`).
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._types import ArrayLike, Float
from .._validation import Bound, as_real as _real, check_concrete, is_concrete, nonnegative, positive, traced_valid
from ..torque import AbstractTorque, ConstantTorque
from ..wheel import JOINT_BOUNDS, BODY_BOUNDS, SlipWheelJoint, WheelBody

CHASSIS_BOUNDS = (
    positive("m"),
    Bound(("inertia",), lambda xp, i: xp.all(i > 0, axis=-1), "inertia > 0 (each principal moment)"),
    Bound(
        ("inertia",),
        lambda xp, i: (
            (i[..., 0] + i[..., 1] >= i[..., 2])
            & (i[..., 1] + i[..., 2] >= i[..., 0])
            & (i[..., 0] + i[..., 2] >= i[..., 1])
        ),
        "the triangle inequalities of a rigid body's principal moments (I1 + I2 >= I3, ...)",
    ),
)
SUSPENSION_BOUNDS = (
    positive("stiffness"),
    nonnegative("damping"),
    Bound(("preload",), lambda xp, p: p == p, "preload finite"),
    nonnegative("bump_clearance"),
    nonnegative("rebound_clearance"),
    nonnegative("stop_stiffness"),
    positive("stop_onset"),
)
CORNER_BOUNDS = (
    Bound(("position",), lambda xp, p: p == p, "position finite"),
    Bound(("axis",), lambda xp, a: xp.sum(a * a, axis=-1) > 0, "axis != 0 (suspension direction)"),
    Bound(("steer_ratio",), lambda xp, r: r == r, "steer_ratio finite"),
)


def stack_modules(modules):
    """Modules of one structure stacked leafwise: numeric fields gain a leading axis (one entry per module)."""
    modules = list(modules)
    try:
        return jax.tree_util.tree_map(lambda *xs: jnp.stack([jnp.asarray(x, dtype=float) for x in xs]), *modules)
    except ValueError as e:
        raise ValueError(
            "the four corners' parts must have the same structure (same static switches, same kinds of torque "
            f"and table lengths): {e}"
        ) from None


def check(owner: str, module, bounds) -> None:
    """Every concrete element (batched or not) of `module` within `bounds`, else ValueError."""
    check_concrete(owner, module, bounds, scalar_only=False)


def vehicle_joint(**kwargs) -> SlipWheelJoint:
    """A SlipWheelJoint as vehicles use it: elastic contact, wheel on an axle (spec defaults otherwise)."""
    return SlipWheelJoint(elastic_contact=True, angular_state=False, **kwargs)


def check_vehicle_joint(owner: str, joint) -> None:
    if not isinstance(joint, SlipWheelJoint):
        raise ValueError(f"{owner}.joint must be a SlipWheelJoint, got {type(joint).__name__}")
    if not joint.elastic_contact:
        raise ValueError(
            f"{owner}.joint: elastic_contact = false (rigid contact) is not supported on a vehicle: "
            "the wheels' normal forces would form one algebraic block with the suspension; "
            "use SlipWheelJoint(elastic_contact=True, ...) (the spec's choice for multi-wheel cars)"
        )
    if joint.angular_state:
        raise ValueError(
            f"{owner}.joint: angular_state = true: a wheel on a vehicle spins on its axle and takes its "
            "orientation from it; use SlipWheelJoint(angular_state=False, ...)"
        )
    check("SlipWheelJoint", joint, JOINT_BOUNDS)


class Chassis(eqx.Module):
    """The sprung mass: a free rigid body whose frame origin is its mass centre."""

    m: Float[ArrayLike, "*b"] = eqx.field(default=1400.0, converter=_real)
    """Sprung mass [kg]."""
    inertia: Float[ArrayLike, "*b 3"] = eqx.field(default=(500.0, 2600.0, 2300.0), converter=_real)
    """Principal moments about the mass centre along chassis x (roll), y (yaw), z (pitch) [kg*m^2]."""

    def __check_init__(self):
        if np.shape(self.inertia)[-1:] != (3,):
            raise ValueError(
                f"Chassis.inertia: must have 3 components (roll, yaw, pitch), got shape {np.shape(self.inertia)}"
            )
        check("Chassis", self, CHASSIS_BOUNDS)


class Suspension(eqx.Module):
    """A linear spring-damper along the corner's suspension axis, with bump and rebound stops.

    The force F = preload - stiffness * travel - damping * der(travel) + F_bump - F_rebound
    pushes the wheel away from the chassis along the axis (compression
    positive); `travel` is the wheel centre's displacement along the axis from
    its design position (positive: extension, away from the chassis).

    The stops engage beyond the clearances: with e = max(0, -travel - bump_clearance)
    (compression past the bump stop) or e = max(0, travel - rebound_clearance), each
    pushes back with `stop_force(e)`, which rises as stop_stiffness e^2 / (2 stop_onset)
    over the first stop_onset of engagement and continues linearly at rate
    stop_stiffness (continuous with a continuous slope, so the solver sees no kink). The
    stops are elastic: their energy `stop_energy(e)` is part of the spring energy.
    stop_stiffness = 0 (the default) means no stops.
    """

    stiffness: Float[ArrayLike, "*b"] = eqx.field(default=30000.0, converter=_real)
    """Spring rate at the wheel [N/m]."""
    damping: Float[ArrayLike, "*b"] = eqx.field(default=3000.0, converter=_real)
    """Damper rate at the wheel [N*s/m]."""
    preload: Float[ArrayLike, "*b"] = eqx.field(default=3400.0, converter=_real)
    """Spring force at zero travel [N] (the static load it carries at design ride height)."""
    bump_clearance: Float[ArrayLike, "*b"] = eqx.field(default=0.08, converter=_real)
    """Compression from zero travel before the bump stop engages [m]."""
    rebound_clearance: Float[ArrayLike, "*b"] = eqx.field(default=0.1, converter=_real)
    """Extension from zero travel before the rebound stop engages [m]."""
    stop_stiffness: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Rate of both stops once fully engaged [N/m] (0: no stops)."""
    stop_onset: Float[ArrayLike, "*b"] = eqx.field(default=0.005, converter=_real)
    """Engagement over which a stop's rate rises from 0 to stop_stiffness [m]."""

    def __check_init__(self):
        check("Suspension", self, SUSPENSION_BOUNDS)


def stop_force(e, k, h):
    """A stop's force at engagement e >= 0 [m] (rate k [N/m], onset h [m]): k e^2/(2h), then k (e - h/2)."""
    return k * jnp.where(e < h, e * e / (2 * h), e - h / 2)


def stop_energy(e, k, h):
    """The potential of `stop_force` (its integral from 0 to e) [J]."""
    return k * jnp.where(e < h, e**3 / (6 * h), e * e / 2 - h * e / 2 + h * h / 6)


def _engagement(s: Suspension, travel):
    return jnp.maximum(0.0, -travel - s.bump_clearance), jnp.maximum(0.0, travel - s.rebound_clearance)


def suspension_force(s: Suspension, travel, travel_rate):
    """The force of `s` at (travel, der(travel)), compression positive [N] (any shape)."""
    bump, rebound = _engagement(s, travel)
    linear = s.preload - s.stiffness * travel - s.damping * travel_rate
    return linear + (
        stop_force(bump, s.stop_stiffness, s.stop_onset) - stop_force(rebound, s.stop_stiffness, s.stop_onset)
    )


def suspension_energy(s: Suspension, travel):
    """Potential energy of the spring (about zero travel, preload included) and the stops [J] (any shape)."""
    bump, rebound = _engagement(s, travel)
    stops = stop_energy(bump, s.stop_stiffness, s.stop_onset) + stop_energy(rebound, s.stop_stiffness, s.stop_onset)
    return 0.5 * s.stiffness * travel**2 - s.preload * travel + stops


def _default_wheel():
    return WheelBody(m=40.0, I_axis=1.0, I_long=0.6)


class Corner(eqx.Module):
    """One wheel of a vehicle: its tire (SlipWheelJoint), unsprung body, suspension and inputs.

    The unsprung mass (wheel, hub, carrier) is lumped into one axisymmetric body
    centred on the wheel centre (`wheel`): it translates with the carrier along
    the suspension axis, steers with the knuckle and spins about frame_a z.
    """

    joint: SlipWheelJoint = eqx.field(default_factory=vehicle_joint)
    """The tire: elastic_contact = true, angular_state = false."""
    wheel: WheelBody = eqx.field(default_factory=_default_wheel)
    """Unsprung mass m [kg] and the wheel's inertia I_axis (spin), I_long (diameters) [kg*m^2]."""
    suspension: Suspension = eqx.field(default_factory=Suspension)
    """Spring-damper between chassis and wheel carrier."""
    position: Float[ArrayLike, "*b 3"] = eqx.field(default=(1.2, -0.25, -0.78), converter=_real)
    """Wheel centre at zero travel, chassis frame (from the sprung mass centre) [m]."""
    axis: Float[ArrayLike, "*b 3"] = eqx.field(default=(0.0, -1.0, 0.0), converter=_real)
    """Suspension direction in the chassis frame, chassis to wheel (normalised before use) [1]."""
    steer_ratio: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """This wheel's steering angle per unit of the vehicle's steering input [1] (0: not steered)."""
    drive: AbstractTorque = eqx.field(default_factory=ConstantTorque)
    """Drive torque [N*m], positive drives the car forward (the torque on the wheel about e_axis_0 is -drive)."""
    brake: AbstractTorque = eqx.field(default_factory=ConstantTorque)
    """Brake torque magnitude [N*m], >= 0; it opposes the wheel's spin relative to its carrier."""

    def __check_init__(self):
        check_vehicle_joint("Corner", self.joint)
        if not isinstance(self.wheel, WheelBody):
            raise ValueError(f"Corner.wheel must be a WheelBody, got {type(self.wheel).__name__}")
        check("WheelBody", self.wheel, BODY_BOUNDS)
        if not isinstance(self.suspension, Suspension):
            raise ValueError(f"Corner.suspension must be a Suspension, got {type(self.suspension).__name__}")
        for name in ("drive", "brake"):
            if not isinstance(getattr(self, name), AbstractTorque):
                raise ValueError(
                    f"Corner.{name} must be a jaxwheel torque (ConstantTorque, PiecewiseLinearTorque, FunctionTorque)"
                )
        for name in ("position", "axis"):
            if np.shape(getattr(self, name))[-1:] != (3,):
                raise ValueError(f"Corner.{name}: must have 3 components, got shape {np.shape(getattr(self, name))}")
        check("Corner", self, CORNER_BOUNDS)
        for leaf_name in ("value", "values"):
            v = getattr(self.brake, leaf_name, None)
            if v is not None and is_concrete(v) and np.any(np.asarray(v) < 0):
                raise ValueError(
                    f"Corner.brake.{leaf_name} = {np.asarray(v).tolist()}: violates brake >= 0 (a magnitude)"
                )


def corner_valid(c: Corner):
    """Traceable: every bound of the corner's parts holds."""
    ok = traced_valid(c.joint, JOINT_BOUNDS) & traced_valid(c.wheel, BODY_BOUNDS)
    if c.joint.law is not None:
        ok = ok & c.joint.law.valid()
    if c.joint.relaxation is not None:
        ok = ok & c.joint.relaxation.valid()
    ok = ok & traced_valid(c.suspension, SUSPENSION_BOUNDS) & traced_valid(c, CORNER_BOUNDS)
    for leaf in (getattr(c.brake, "value", None), getattr(c.brake, "values", None)):
        if leaf is not None:
            ok = ok & jnp.all(jnp.asarray(leaf) >= 0)
    return ok

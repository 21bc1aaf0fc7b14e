"""Parameter modules: the SlipWheelJoint, the wheel's rigid body, and both together.

Numeric fields are arrays (NumPy float64 when given as Python numbers), so a
module can be vmapped over and differentiated without recompiling. Structural
switches are static fields: changing one compiles a new solver, as in the
spec, where they are `structural parameter`s.
"""

import jax
import equinox as eqx

from ._types import ArrayLike, Float
from ._validation import as_real as _real, check_concrete, traced_valid
from .bounds import BODY_BOUNDS as BODY_BOUNDS
from .bounds import JOINT_BOUNDS as JOINT_BOUNDS
from .bounds import WORLD_BOUNDS as WORLD_BOUNDS
from .road import AbstractRoad
from .torque import AbstractTorque, ConstantTorque
from .rotations import check_sequence
from .tire.base import AbstractSlipLaw
from .tire.transient import SlipRelaxation
from .tire.triple_s import TripleS


class SlipWheelJoint(eqx.Module):
    """The spec's SlipWheelJoint: contact geometry, normal contact and friction law.

    Defaults, names and units are the spec's. Scalar values out of range raise a
    `ValueError` here; batched values are checked per element by the solver.
    """

    radius: Float[ArrayLike, "*b"] = eqx.field(default=0.3, converter=_real)
    """Radius of the wheel [m]."""
    width: Float[ArrayLike, "*b"] = eqx.field(default=0.035, converter=_real)
    """Width of the wheel in animations [m]."""
    c_z: Float[ArrayLike, "*b"] = eqx.field(default=250000.0, converter=_real)
    """Vertical contact stiffness, used only when elastic_contact = true [N/m]."""
    d_z: Float[ArrayLike, "*b"] = eqx.field(default=500.0, converter=_real)
    """Vertical contact damping, used only when elastic_contact = true [N*s/m]."""
    vAdhesion_min: Float[ArrayLike, "*b"] = eqx.field(default=0.05, converter=_real)
    """Minimum velocity for the peak of the adhesion curve (regularization) [m/s]."""
    vSlide_min: Float[ArrayLike, "*b"] = eqx.field(default=0.15, converter=_real)
    """Minimum velocity for the start of the flat region of the slip curve [m/s]."""
    sAdhesion: Float[ArrayLike, "*b"] = eqx.field(default=0.04, converter=_real)
    """Adhesion slippage: the adhesion peak is at slip velocity sAdhesion*|radius*w_roll| [1]."""
    sSlide: Float[ArrayLike, "*b"] = eqx.field(default=0.12, converter=_real)
    """Sliding slippage: the flat region starts at slip velocity sSlide*|radius*w_roll| [1]."""
    mu_A: Float[ArrayLike, "*b"] = eqx.field(default=0.8, converter=_real)
    """Friction coefficient at the adhesion peak [1]."""
    mu_S: Float[ArrayLike, "*b"] = eqx.field(default=0.6, converter=_real)
    """Friction coefficient at full sliding [1]."""
    v_small: Float[ArrayLike, "*b"] = eqx.field(default=1e-5, converter=_real)
    """Small value added to v_slip to avoid division by zero in the slip model [m/s]."""
    color: Float[ArrayLike, "*b 4"] = eqx.field(default=(1.0, 0.0, 0.0, 1.0), converter=_real)
    """Tire colour in animations, RGBA in [0, 1]."""
    specular_coefficient: Float[ArrayLike, "*b"] = eqx.field(default=1.5, converter=_real)
    """Specular reflection coefficient of the tire in animations [1]."""
    render: bool = eqx.field(default=True, static=True)
    """Draw the wheel in animations."""
    surface: bool = eqx.field(default=False, static=True)
    """Use an external road surface, the SlippingWheel's `road` (else flat ground y = 0)."""
    elastic_contact: bool = eqx.field(default=False, static=True)
    """Compliant normal contact f_n = max(0, c_z*pen + d_z*der(pen)) instead of the
    rigid no-penetration constraint; the wheel height becomes a state."""
    angular_state: bool = eqx.field(default=True, static=True)
    """The wheel carries its own orientation state (a free `SlippingWheel`); false: a wheel on an
    axle, whose orientation and angular velocity come from frame_a's body (`Vehicle`, `QuarterCar`),
    with w_roll the spin about frame_a z."""
    sequence: tuple[int, int, int] = eqx.field(default=(2, 3, 1), static=True, converter=check_sequence)
    """Rotation axis sequence of the Cardan angles that orient frame_a (1-based)."""
    iscut: bool = eqx.field(default=False, static=True)
    """CutJoint switch: impose the orientation as a 3-residue cut. Always false for
    a free wheel: there is no kinematic loop to cut."""
    law: AbstractSlipLaw | None = None
    """The tangential force law (`jaxwheel.tire`, e.g. `MagicFormula`); None: the spec's triple-S
    law on this joint's own fields (mu_A, mu_S, vAdhesion_min, ...)."""
    relaxation: SlipRelaxation | None = None
    """Transient slip (`jaxwheel.tire.transient`): the relaxation lengths of a first-order slip lag, two
    deflection states per wheel; None (the default): the law sees the kinematic slip, and there are no
    such states."""

    def __check_init__(self):
        if not isinstance(self.render, bool):
            raise ValueError(f"SlipWheelJoint.render = {self.render!r}: must be true or false")
        for name in ("surface", "elastic_contact", "angular_state", "iscut"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"SlipWheelJoint.{name} = {getattr(self, name)!r}: must be true or false")
        if self.iscut:
            raise ValueError(
                "SlipWheelJoint.iscut = true: a free wheel has no kinematic loop to cut; iscut must be false"
            )
        if self.law is not None:
            if not isinstance(self.law, AbstractSlipLaw):
                raise ValueError(
                    f"SlipWheelJoint.law must be a jaxwheel.tire slip law or None, got {type(self.law).__name__}"
                )
            if isinstance(self.law, TripleS):
                raise ValueError(
                    "SlipWheelJoint.law = TripleS(...): the triple-S law is the joint's own fields "
                    "(mu_A, mu_S, ...); leave law = None and set those"
                )
            if not type(self.law).load_linear and not self.elastic_contact:
                raise ValueError(
                    f"SlipWheelJoint.law = {type(self.law).__name__}(...) is load-sensitive and needs "
                    "elastic_contact = true: rigid contact's closed-form f_n needs a force linear in f_n"
                )
        if self.relaxation is not None and not isinstance(self.relaxation, SlipRelaxation):
            raise ValueError(
                "SlipWheelJoint.relaxation must be a jaxwheel.tire.transient.SlipRelaxation or None, "
                f"got {type(self.relaxation).__name__}"
            )
        check_concrete("SlipWheelJoint", self, JOINT_BOUNDS, scalar_only=True)


class WheelBody(eqx.Module):
    """The wheel's rigid body, centred on frame_a, axisymmetric about frame_a's z axis.

    Defaults are Dyad MultibodyComponents' SlippingWheel.
    """

    m: Float[ArrayLike, "*b"] = eqx.field(default=1.0, converter=_real)
    """Mass [kg]."""
    I_axis: Float[ArrayLike, "*b"] = eqx.field(default=0.06, converter=_real)
    """Moment of inertia about the spin axis (frame_a z) [kg*m^2]."""
    I_long: Float[ArrayLike, "*b"] = eqx.field(default=0.12, converter=_real)
    """Moment of inertia about any diameter (frame_a x and y) [kg*m^2]."""

    def __check_init__(self):
        check_concrete("WheelBody", self, BODY_BOUNDS, scalar_only=True)


class SlippingWheel(eqx.Module):
    """A SlipWheelJoint with its WheelBody in a uniform gravity field.

    Like Multibody.jl's World, gravity is `g * n` with n normalised.
    """

    joint: SlipWheelJoint = eqx.field(default_factory=SlipWheelJoint)
    """The contact and friction model."""
    body: WheelBody = eqx.field(default_factory=WheelBody)
    """The wheel's rigid body."""
    g: Float[ArrayLike, "*b"] = eqx.field(default=9.80665, converter=_real)
    """Gravity acceleration magnitude [m/s^2]."""
    n: Float[ArrayLike, "*b 3"] = eqx.field(default=(0.0, -1.0, 0.0), converter=_real)
    """Direction of gravity, world frame [1] (normalised before use)."""
    tau: AbstractTorque = eqx.field(default_factory=ConstantTorque)
    """Applied axle torque tau(t) about e_axis_0 [N*m] (`jaxwheel.torque`); default none."""
    road: AbstractRoad | None = None
    """The road surface y = h(x, z, t) (`jaxwheel.road`), used when joint.surface = true (then
    required); None: the flat plane y = 0 of surface = false, with its closed-form contact."""

    def __check_init__(self):
        if self.road is not None and not isinstance(self.road, AbstractRoad):
            raise ValueError(
                f"SlippingWheel.road must be a jaxwheel road (FlatRoad, BumpRoad, ...), got {type(self.road).__name__}"
            )
        if isinstance(self.joint, SlipWheelJoint) and self.joint.surface and self.road is None:
            raise ValueError(
                "SlippingWheel: joint.surface = true needs a road (SlippingWheel(..., road=jaxwheel.BumpRoad(...))); "
                "without one use surface = false (the flat plane y = 0)"
            )
        if isinstance(self.joint, SlipWheelJoint) and not self.joint.surface and self.road is not None:
            raise ValueError(
                f"SlippingWheel: road = {type(self.road).__name__}(...) is given but joint.surface = false "
                "(the flat plane y = 0); set SlipWheelJoint(surface=True) to roll on the road, or drop the road"
            )
        if not isinstance(self.tau, AbstractTorque):
            raise ValueError(
                f"SlippingWheel.tau must be a jaxwheel torque (ConstantTorque, ...), got {type(self.tau).__name__}"
            )
        if not isinstance(self.joint, SlipWheelJoint):
            raise ValueError(f"SlippingWheel.joint must be a SlipWheelJoint, got {type(self.joint).__name__}")
        if not isinstance(self.body, WheelBody):
            raise ValueError(f"SlippingWheel.body must be a WheelBody, got {type(self.body).__name__}")
        if not self.joint.angular_state:
            raise ValueError(
                "SlippingWheel: joint.angular_state = false: a free wheel needs its own orientation "
                "state (angular_state = true); a wheel on an axle (angular_state = false) takes its "
                "orientation from the body it is mounted on: use it in a jaxwheel.Vehicle or QuarterCar"
            )
        check_concrete("SlippingWheel", self, WORLD_BOUNDS, scalar_only=True)


def check_wheel(wheel: SlippingWheel) -> None:
    """Raise ValueError if any concrete value of `wheel` (batched or not) is out of range."""
    check_concrete("SlipWheelJoint", wheel.joint, JOINT_BOUNDS, scalar_only=False)
    if wheel.joint.law is not None:
        check_concrete(type(wheel.joint.law).__name__, wheel.joint.law, wheel.joint.law.BOUNDS, scalar_only=False)
    if wheel.joint.relaxation is not None:
        check_concrete("SlipRelaxation", wheel.joint.relaxation, SlipRelaxation.BOUNDS, scalar_only=False)
    check_concrete("WheelBody", wheel.body, BODY_BOUNDS, scalar_only=False)
    check_concrete("SlippingWheel", wheel, WORLD_BOUNDS, scalar_only=False)


def default_joint_leaves(joint: SlipWheelJoint) -> list:
    """The leaves of a default joint with `joint`'s structure (its law's defaults too): a harmless stand-in."""
    leaves = jax.tree_util.tree_leaves(SlipWheelJoint())
    if joint.law is not None:
        leaves = leaves + jax.tree_util.tree_leaves(type(joint.law)())
    if joint.relaxation is not None:
        leaves = leaves + jax.tree_util.tree_leaves(SlipRelaxation())
    return leaves


def wheel_valid(wheel: SlippingWheel) -> jax.Array:
    """Scalar bool: every bound holds (for one unbatched wheel, traceable)."""
    ok = (
        (wheel.joint.law is None or wheel.joint.law.valid())
        & (wheel.joint.relaxation is None or wheel.joint.relaxation.valid())
        & traced_valid(wheel.joint, JOINT_BOUNDS)
        & traced_valid(wheel.body, BODY_BOUNDS)
        & traced_valid(wheel, WORLD_BOUNDS)
    )
    return ok if wheel.road is None else ok & wheel.road.valid()

"""The slip-law interface: contact kinematics in, tangential force per unit normal load out.

Every tire model of jaxwheel is an `AbstractSlipLaw`. `contact.tire_force` (shared by the free
wheel and the vehicles' axles) measures the kinematics at the contact point, a `ContactSlip`,
and asks the law for its `SlipResponse`: the friction coefficient `mu` = |f_t| / f_n and the
direction of the tangential force. The force on the wheel is then

    f_wheel_0 = f_n * (e_n_0 - mu * (long * e_long_0 + lat * e_lat_0) / norm),

so the tangential force opposes the vector (long, lat) of the contact frame. A law whose force
is f_n times a function of the kinematics (`load_linear = True`, the spec's triple-S law) works
with rigid contact, where f_n is the multiplier of the no-penetration constraint and the spec's
closed form needs u = f_wheel_0 / f_n before f_n is known. A load-sensitive law
(`load_linear = False`, the Magic Formula) reads `ContactSlip.f_n` and needs elastic contact.

The factored form (a direction scaled by mu / norm) lets an isotropic law give the slip velocity
itself as the direction, which is how the spec writes the triple-S law; a law that computes its
force components directly returns them with norm = mu.
"""

import abc
from typing import ClassVar, NamedTuple

import equinox as eqx

from .._validation import all_finite, traced_valid


class ContactSlip(NamedTuple):
    """The contact's kinematics at one instant (scalars, any batch shape)."""

    v_slip_long: object
    """Velocity of the wheel's material point at the contact along e_long_0 [m/s] (> 0: the tread slides
    forward over the road, as when braking)."""
    v_slip_lat: object
    """Its component along e_lat_0 [m/s]."""
    v_roll: object
    """Rolling speed |radius * w_roll| [m/s]."""
    v_long: object
    """Speed of the wheel centre along e_long_0, v_0 . e_long_0 [m/s] (signed)."""
    f_n: object
    """Normal contact force [N]; None under rigid contact (then only load-linear laws apply)."""
    camber: object
    """Inclination angle asin(-e_axis_0 . e_n_0) [rad] (ISO: > 0 when the wheel top leans to -e_lat_0, the
    right of the heading; e_axis_0 is on that side, as e_long_0 = e_n_0 x e_axis_0)."""
    mu_factor: object
    """The road's friction factor at the contact point [1] (scales the law's friction coefficients)."""


class SlipResponse(NamedTuple):
    """A law's answer: the tangential force per unit normal load is -mu (long, lat) / norm."""

    long: object
    """e_long_0 component of the direction the force opposes."""
    lat: object
    """e_lat_0 component of that direction."""
    norm: object
    """The length the direction is divided by (> 0)."""
    mu: object
    """|f_t| / f_n [1]."""
    v_slip: object
    """The slip speed the law uses [m/s] (the spec's v_slip output)."""
    vAdhesion: object
    """The law's adhesion-peak slip speed [m/s] (the spec's output; a law without one gives NaN)."""
    vSlide: object
    """The law's sliding-plateau slip speed [m/s] (the spec's output; a law without one gives NaN)."""


class AbstractSlipLaw(eqx.Module):
    """A tire's tangential force law. Subclasses declare their numeric fields (each docstring with a
    [unit], and a default: a default instance is the harmless stand-in for an invalid batch element)
    and implement `response`; registering one in `jaxwheel.tire.LAWS` gives it a config name,
    parameter paths (`tire.<field>`) and fits."""

    load_linear: ClassVar[bool] = False
    """True when the force is f_n times a function of the kinematics alone (rigid contact allowed)."""
    BOUNDS: ClassVar[tuple] = ()
    """The law's parameter bounds (`jaxwheel.bounds.Bound`s); every field must also be finite."""
    CONSTRAINTS: ClassVar[tuple] = ()
    """Constraints between the law's fields that a fit keeps in every iterate (`jaxwheel.bounds.Order`,
    `jaxwheel.bounds.Ratio`); a fitted field's first partner comes first."""
    FIT_BOUNDS: ClassVar[dict] = {}
    """{field: (lo, hi)}: the feasible box a fit takes for a field when `[fit.bounds]` gives none (a field not
    named: a factor 2 around its value, `jaxwheel.identify.params.default_box`)."""

    def valid(self):
        """Traceable scalar bool: every field finite and within `BOUNDS`."""
        return all_finite(self) & traced_valid(self, self.BOUNDS)

    @abc.abstractmethod
    def response(self, slip: ContactSlip) -> SlipResponse:
        """The friction coefficient and force direction at `slip`."""

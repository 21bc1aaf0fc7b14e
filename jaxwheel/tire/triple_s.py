"""The spec's slip law: `limit_S_triple` of the slip speed, with thresholds that grow with the rolling speed.

    v_slip    = sqrt(v_slip_long^2 + v_slip_lat^2) + v_small
    vAdhesion = max(vAdhesion_min, sAdhesion * v_roll)
    vSlide    = max(vSlide_min,    sSlide    * v_roll)
    mu        = limit_S_triple(vAdhesion, vSlide, mu_A * mu_factor, mu_S * mu_factor, v_slip)

and the force opposes the slip velocity: direction (v_slip_long, v_slip_lat) / v_slip. The force is
f_n times a function of the kinematics, so rigid contact's closed-form f_n applies
(`load_linear`). Its parameters are the `SlipWheelJoint`'s own fields (paths `joint.mu_A`, ...): a
joint with `law = None` evaluates `TripleS.of_joint(joint)`.
"""

from typing import ClassVar

import equinox as eqx
import jax.numpy as jnp

from .._types import ArrayLike, Float
from .._validation import as_real as _real
from ..bounds import Order, Ratio
from ..friction import limit_S_triple
from .base import AbstractSlipLaw, ContactSlip, SlipResponse


def safe_norm2(a, b):
    """sqrt(a^2 + b^2) with a zero (not NaN) gradient at the origin."""
    sq = a * a + b * b
    nz = sq > 0
    return jnp.where(nz, jnp.sqrt(jnp.where(nz, sq, 1.0)), 0.0)


FIELDS = ("vAdhesion_min", "vSlide_min", "sAdhesion", "sSlide", "mu_A", "mu_S", "v_small")
"""The law's fields, all of them `SlipWheelJoint` fields too."""


class TripleS(AbstractSlipLaw):
    """The SlipWheelJoint's friction law (Multibody.jl); defaults are the spec's."""

    load_linear: ClassVar[bool] = True
    CONSTRAINTS: ClassVar[tuple] = (
        Ratio("mu_A", "mu_S", "mu_S_ratio", (0.2, 1.0)),
        Order("sAdhesion", "sSlide"),
        Order("vAdhesion_min", "vSlide_min"),
    )
    FIT_BOUNDS: ClassVar[dict] = {
        "mu_A": (0.1, 2.0),
        "mu_S": (0.05, 2.0),
        "sAdhesion": (0.005, 0.5),
        "sSlide": (0.01, 1.0),
        "vAdhesion_min": (0.005, 0.5),
        "vSlide_min": (0.01, 1.0),
    }
    """Friction coefficients of tires on roads (0.1 .. 2), slip thresholds as fractions of the rolling speed
    and minimum threshold speeds in m/s."""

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

    @classmethod
    def of_joint(cls, joint) -> "TripleS":
        """The law a SlipWheelJoint's own fields define (the joint's arrays, traced or not)."""
        return cls(**{name: getattr(joint, name) for name in FIELDS})

    def response(self, slip: ContactSlip) -> SlipResponse:
        v_slip = safe_norm2(slip.v_slip_long, slip.v_slip_lat) + self.v_small
        vAdhesion = jnp.maximum(self.vAdhesion_min, self.sAdhesion * slip.v_roll)
        vSlide = jnp.maximum(self.vSlide_min, self.sSlide * slip.v_roll)
        f = slip.mu_factor
        mu = limit_S_triple(vAdhesion, vSlide, self.mu_A * f, self.mu_S * f, v_slip)
        return SlipResponse(slip.v_slip_long, slip.v_slip_lat, v_slip, mu, v_slip, vAdhesion, vSlide)

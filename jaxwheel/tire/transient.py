"""Transient slip: a first-order lag of the slip per wheel (relaxation lengths).

The tread does not take up a new slip at once: its contact patch deflects by u (longitudinal) and
v (lateral) before it slides, and the force follows the deflection. Pacejka's single-contact-point
model (Tire and Vehicle Dynamics, 3rd ed., the relaxation-length chapter) writes, with V the
wheel centre's longitudinal speed and (v_slip_long, v_slip_lat) the kinematic slip velocities,

    der(u) = -v_slip_long - V u / sigma_kappa,
    der(v) = -v_slip_lat  - V v / sigma_alpha,

and hands the law the lagged slip velocities -V u / sigma_kappa and -V v / sigma_alpha in place of
the kinematic ones (so the law's slip ratio is u / sigma_kappa and the tangent of its slip angle
-v / sigma_alpha where V is above the law's own low-speed blend). At constant kinematics this is a
first-order lag of time constant sigma / V, and its steady state is the steady-state law exactly.
V is floored at `v_low` so that the lag does not freeze at standstill.

`SlipRelaxation` holds the two lengths as numbers; `SlipRelaxation.from_tir` evaluates the
PTX*/PTY* relaxation-length formulas of a Magic Formula property file at one load. A joint without
one (`SlipWheelJoint.relaxation = None`, the default) has no deflection states at all.
"""

from typing import ClassVar

import equinox as eqx
import jax.numpy as jnp
from .._types import ArrayLike, Float
from .._validation import all_finite, as_real as _real, check_concrete, traced_valid
from ..bounds import RELAXATION_BOUNDS


class SlipRelaxation(eqx.Module):
    """Relaxation lengths of the transient slip (the contact deflections' first-order lag)."""

    BOUNDS: ClassVar[tuple] = RELAXATION_BOUNDS

    sigma_kappa: Float[ArrayLike, "*b"] = eqx.field(default=0.3, converter=_real)
    """Longitudinal relaxation length sigma_kappa: the lag's time constant is sigma_kappa / V [m]."""
    sigma_alpha: Float[ArrayLike, "*b"] = eqx.field(default=0.5, converter=_real)
    """Lateral relaxation length sigma_alpha [m]."""
    v_low: Float[ArrayLike, "*b"] = eqx.field(default=1.0, converter=_real)
    """The speed the lag's rate V = max(|v_long|, v_low) is floored at (standstill still relaxes) [m/s]."""

    def __check_init__(self):
        check_concrete("SlipRelaxation", self, RELAXATION_BOUNDS, scalar_only=True)

    def valid(self):
        """Traceable scalar bool: every field finite and within `BOUNDS`."""
        return all_finite(self) & traced_valid(self, RELAXATION_BOUNDS)

    def rates(self, v_slip_long, v_slip_lat, v_long, u_long, u_lat):
        """((der(u_long), der(u_lat)), (lagged v_slip_long, lagged v_slip_lat)) at deflections (u_long, u_lat) [m]."""
        V = jnp.maximum(jnp.abs(v_long), self.v_low)
        lag_long = -V * u_long / self.sigma_kappa
        lag_lat = -V * u_lat / self.sigma_alpha
        return (lag_long - v_slip_long, lag_lat - v_slip_lat), (lag_long, lag_lat)

    @classmethod
    def from_tir(cls, path, f_n=None, camber: float = 0.0, v_low: float = 1.0) -> "SlipRelaxation":
        """The lengths of a `.tir` file's PTX*/PTY* at load `f_n` [N] (default FNOMIN) and `camber` [rad]
        (`jaxwheel.tire.tir.relaxation_lengths`): constants of the ODE."""
        from . import tir

        sk, sa = tir.relaxation_lengths(tir.read_tir(path), f_n, camber)
        return cls(sigma_kappa=sk, sigma_alpha=sa, v_low=v_low)

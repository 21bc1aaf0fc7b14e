"""The Magic Formula (Pacejka MF 5.2 with the MF 6.1 load sensitivity of the slip stiffness): pure and combined slip.

The equations, in the notation of the TYDEX `.tir` property files (and of MFeval), are written out
in docs/model.md ("The Magic Formula"). Inputs from the contact (`ContactSlip`):

    V     = |v_long|                           where |v_long| >= VXLOW,
            (v_long^2 + VXLOW^2) / (2 VXLOW)   below (C1, at least VXLOW/2 at standstill)
    kappa = -v_slip_long / V                   slip ratio (> 0 when driving)
    alpha = atan(v_slip_lat / V)               slip angle, TYDEX/ISO sign: alpha > 0 when the contact slides
                                               towards +e_lat_0, and Fy < 0 there for PKY1 < 0
    Fz    = max(f_n, 1e-9 FNOMIN)

and the force (Fx along e_long_0, Fy along e_lat_0) is returned as its ratio to Fz, so f_wheel_0 =
f_n u is the formula's force whenever the wheel touches the road. Not implemented: the aligning
moment Mz (no model of jaxwheel has a steering compliance it could act on), turn slip, inflation
pressure (MF 6.1's PPX*, PPY*), the MF 6.1 camber stiffness (PKY4..PKY7; PKY4 = 2 is built in) and
the relaxation-length transients; `jaxwheel.tire.tir` warns when a file sets any of them away from
its neutral value.
"""

from typing import ClassVar

import equinox as eqx
import jax.numpy as jnp

from .._types import Array, ArrayLike, Float
from .._validation import as_real as _real, check_concrete
from ..bounds import MF_BOUNDS as BOUNDS
from .base import AbstractSlipLaw, ContactSlip, SlipResponse
from .triple_s import safe_norm2

EPS = 1e-6
"""Added to C*D in the stiffness-to-slope ratios B = K / (C D + EPS) [N], as MFeval does, so an unloaded
tire (D = 0) has a finite B."""


class MagicFormula(AbstractSlipLaw):
    """Pacejka's Magic Formula for Fx and Fy with load sensitivity and combined slip (TYDEX names).

    Defaults: a passenger-car tire of nominal load 4 kN with friction 1.0 (x) and 0.9 (y); every
    scaling factor L* is 1. Load sensitivity needs the normal force, so the law needs elastic contact.
    """

    load_linear: ClassVar[bool] = False
    BOUNDS: ClassVar[tuple] = BOUNDS

    @classmethod
    def from_tir(cls, path, **overrides) -> "MagicFormula":
        """The law of a TYDEX `.tir` file (a path), coefficients overridden by keyword:
        `jw.MagicFormula.from_tir("configs/tires/passenger_mf52.tir", LMUX=0.8)`."""
        return from_tir(path, **overrides)

    VXLOW: Float[ArrayLike, "*b"] = eqx.field(default=1.0, converter=_real)
    """Speed below which the slip denominator blends from |v_long| to a C1 floor of VXLOW/2 at standstill [m/s]."""
    FNOMIN: Float[ArrayLike, "*b"] = eqx.field(default=4000.0, converter=_real)
    """Nominal wheel load Fz0 [N]."""
    LFZO: Float[ArrayLike, "*b"] = eqx.field(default=1.0, converter=_real)
    """Scale factor of the nominal load [1]."""
    LCX: Float[ArrayLike, "*b"] = eqx.field(default=1.0, converter=_real)
    """Scale factor of the Fx shape factor [1]."""
    LMUX: Float[ArrayLike, "*b"] = eqx.field(default=1.0, converter=_real)
    """Scale factor of the Fx peak friction coefficient [1]."""
    LEX: Float[ArrayLike, "*b"] = eqx.field(default=1.0, converter=_real)
    """Scale factor of the Fx curvature factor [1]."""
    LKX: Float[ArrayLike, "*b"] = eqx.field(default=1.0, converter=_real)
    """Scale factor of the slip stiffness Fx/kappa [1]."""
    LHX: Float[ArrayLike, "*b"] = eqx.field(default=1.0, converter=_real)
    """Scale factor of the Fx horizontal shift [1]."""
    LVX: Float[ArrayLike, "*b"] = eqx.field(default=1.0, converter=_real)
    """Scale factor of the Fx vertical shift [1]."""
    LCY: Float[ArrayLike, "*b"] = eqx.field(default=1.0, converter=_real)
    """Scale factor of the Fy shape factor [1]."""
    LMUY: Float[ArrayLike, "*b"] = eqx.field(default=1.0, converter=_real)
    """Scale factor of the Fy peak friction coefficient [1]."""
    LEY: Float[ArrayLike, "*b"] = eqx.field(default=1.0, converter=_real)
    """Scale factor of the Fy curvature factor [1]."""
    LKY: Float[ArrayLike, "*b"] = eqx.field(default=1.0, converter=_real)
    """Scale factor of the cornering stiffness Fy/alpha [1]."""
    LHY: Float[ArrayLike, "*b"] = eqx.field(default=1.0, converter=_real)
    """Scale factor of the Fy horizontal shift [1]."""
    LVY: Float[ArrayLike, "*b"] = eqx.field(default=1.0, converter=_real)
    """Scale factor of the Fy vertical shift [1]."""
    LXAL: Float[ArrayLike, "*b"] = eqx.field(default=1.0, converter=_real)
    """Scale factor of the alpha influence on Fx (combined slip) [1]."""
    LYKA: Float[ArrayLike, "*b"] = eqx.field(default=1.0, converter=_real)
    """Scale factor of the kappa influence on Fy (combined slip) [1]."""
    LVYKA: Float[ArrayLike, "*b"] = eqx.field(default=1.0, converter=_real)
    """Scale factor of the kappa-induced Fy (combined slip) [1]."""
    PCX1: Float[ArrayLike, "*b"] = eqx.field(default=1.65, converter=_real)
    """Shape factor Cfx [1]."""
    PDX1: Float[ArrayLike, "*b"] = eqx.field(default=1.0, converter=_real)
    """Longitudinal friction mu_x at Fz0 [1]."""
    PDX2: Float[ArrayLike, "*b"] = eqx.field(default=-0.1, converter=_real)
    """Variation of mu_x with load [1]."""
    PDX3: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Variation of mu_x with camber squared [rad^-2]."""
    PEX1: Float[ArrayLike, "*b"] = eqx.field(default=-0.5, converter=_real)
    """Curvature factor Efx at Fz0 [1]."""
    PEX2: Float[ArrayLike, "*b"] = eqx.field(default=0.3, converter=_real)
    """Variation of Efx with load [1]."""
    PEX3: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Variation of Efx with load squared [1]."""
    PEX4: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Asymmetry of Efx (drive vs brake) [1]."""
    PKX1: Float[ArrayLike, "*b"] = eqx.field(default=20.0, converter=_real)
    """Slip stiffness Kfx/Fz at Fz0 [1]."""
    PKX2: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Variation of the slip stiffness Kfx/Fz with load [1]."""
    PKX3: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Exponent of the slip stiffness Kfx/Fz with load [1]."""
    PHX1: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Horizontal shift Shx at Fz0 [1]."""
    PHX2: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Variation of Shx with load [1]."""
    PVX1: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Vertical shift Svx/Fz at Fz0 [1]."""
    PVX2: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Variation of Svx/Fz with load [1]."""
    RBX1: Float[ArrayLike, "*b"] = eqx.field(default=12.0, converter=_real)
    """Slope factor of the combined slip weight G_xa [1]."""
    RBX2: Float[ArrayLike, "*b"] = eqx.field(default=-10.0, converter=_real)
    """Variation of that slope factor with kappa [1]."""
    RCX1: Float[ArrayLike, "*b"] = eqx.field(default=1.0, converter=_real)
    """Shape factor of G_xa [1]."""
    REX1: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Curvature factor of G_xa [1]."""
    REX2: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Variation of the curvature factor of G_xa with load [1]."""
    RHX1: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Shift factor of G_xa [1]."""
    PCY1: Float[ArrayLike, "*b"] = eqx.field(default=1.3, converter=_real)
    """Shape factor Cfy [1]."""
    PDY1: Float[ArrayLike, "*b"] = eqx.field(default=0.9, converter=_real)
    """Lateral friction mu_y at Fz0 [1]."""
    PDY2: Float[ArrayLike, "*b"] = eqx.field(default=-0.1, converter=_real)
    """Variation of mu_y with load [1]."""
    PDY3: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Variation of mu_y with camber squared [rad^-2]."""
    PEY1: Float[ArrayLike, "*b"] = eqx.field(default=-0.8, converter=_real)
    """Curvature factor Efy at Fz0 [1]."""
    PEY2: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Variation of Efy with load [1]."""
    PEY3: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Asymmetry of Efy (sign of the slip angle) [1]."""
    PEY4: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Variation of that asymmetry with camber [rad^-1]."""
    PKY1: Float[ArrayLike, "*b"] = eqx.field(default=-15.0, converter=_real)
    """Maximum cornering stiffness Kfy/Fz0 (negative in the TYDEX slip-angle sign) [1]."""
    PKY2: Float[ArrayLike, "*b"] = eqx.field(default=1.7, converter=_real)
    """Load at which Kfy peaks, per Fz0 [1]."""
    PKY3: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Variation of Kfy/Fz0 with |camber| [rad^-1]."""
    PHY1: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Horizontal shift Shy at Fz0 [rad]."""
    PHY2: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Variation of Shy with load [rad]."""
    PHY3: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Variation of Shy with camber [1]."""
    PVY1: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Vertical shift Svy/Fz at Fz0 [1]."""
    PVY2: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Variation of Svy/Fz with load [1]."""
    PVY3: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Variation of Svy/Fz with camber [rad^-1]."""
    PVY4: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Variation of Svy/Fz with camber and load [rad^-1]."""
    RBY1: Float[ArrayLike, "*b"] = eqx.field(default=10.0, converter=_real)
    """Slope factor of the combined slip weight G_yk [1]."""
    RBY2: Float[ArrayLike, "*b"] = eqx.field(default=8.0, converter=_real)
    """Variation of that slope factor with alpha [1]."""
    RBY3: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Shift term for alpha in that slope factor [rad]."""
    RCY1: Float[ArrayLike, "*b"] = eqx.field(default=1.0, converter=_real)
    """Shape factor of G_yk [1]."""
    REY1: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Curvature factor of G_yk [1]."""
    REY2: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Variation of the curvature factor of G_yk with load [1]."""
    RHY1: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Shift factor of G_yk [1]."""
    RHY2: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Variation of the shift factor of G_yk with load [1]."""
    RVY1: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Kappa-induced side force Svyk/(mu_y Fz) at Fz0 [1]."""
    RVY2: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Variation of Svyk/(mu_y Fz) with load [1]."""
    RVY3: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Variation of Svyk/(mu_y Fz) with camber [rad^-1]."""
    RVY4: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Variation of Svyk/(mu_y Fz) with alpha [1]."""
    RVY5: Float[ArrayLike, "*b"] = eqx.field(default=1.9, converter=_real)
    """Variation of Svyk/(mu_y Fz) with kappa [1]."""
    RVY6: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Variation of Svyk/(mu_y Fz) with atan(kappa) [1]."""

    def __check_init__(self):
        check_concrete("MagicFormula", self, BOUNDS, scalar_only=True)

    def slip(self, slip: ContactSlip):
        """(kappa, alpha) from the contact kinematics, with the low-speed denominator."""
        v = jnp.abs(slip.v_long)
        low = self.VXLOW
        V = jnp.where(v >= low, v, (slip.v_long * slip.v_long + low * low) / (2.0 * low))
        return -slip.v_slip_long / V, jnp.arctan(slip.v_slip_lat / V)

    def forces(
        self,
        kappa: Float[ArrayLike, "*b"],
        alpha: Float[ArrayLike, "*b"],
        Fz: Float[ArrayLike, "*b"],
        gamma: Float[ArrayLike, "*b"] = 0.0,
        mu_factor: Float[ArrayLike, "*b"] = 1.0,
    ) -> tuple[Float[Array, "*b"], Float[Array, "*b"]]:
        """(Fx, Fy) [N] at slip ratio `kappa` [1], slip angle `alpha` [rad], load `Fz` [N] > 0 and
        inclination `gamma` [rad]; `mu_factor` scales LMUX and LMUY (a road's friction)."""
        kappa, alpha, Fz, gamma = (jnp.asarray(v, dtype=float) for v in (kappa, alpha, Fz, gamma))
        Fz0 = self.FNOMIN * self.LFZO
        dfz = (Fz - Fz0) / Fz0
        lmux, lmuy = self.LMUX * mu_factor, self.LMUY * mu_factor

        # longitudinal, pure slip
        SHx = (self.PHX1 + self.PHX2 * dfz) * self.LHX
        kx = kappa + SHx
        Cx = self.PCX1 * self.LCX
        mux = (self.PDX1 + self.PDX2 * dfz) * (1.0 - self.PDX3 * gamma**2) * lmux
        Dx = mux * Fz
        Ex = (self.PEX1 + self.PEX2 * dfz + self.PEX3 * dfz**2) * (1.0 - self.PEX4 * jnp.sign(kx)) * self.LEX
        Ex = jnp.minimum(Ex, 1.0)
        Kxk = Fz * (self.PKX1 + self.PKX2 * dfz) * jnp.exp(self.PKX3 * dfz) * self.LKX
        Bx = Kxk / (Cx * Dx + EPS)
        SVx = Fz * (self.PVX1 + self.PVX2 * dfz) * self.LVX * lmux
        Fx0 = _magic(Bx, Cx, Dx, Ex, kx) + SVx

        # lateral, pure slip
        SHy = (self.PHY1 + self.PHY2 * dfz) * self.LHY + self.PHY3 * gamma
        ay = alpha + SHy
        Cy = self.PCY1 * self.LCY
        muy = (self.PDY1 + self.PDY2 * dfz) * (1.0 - self.PDY3 * gamma**2) * lmuy
        Dy = muy * Fz
        Ey = (self.PEY1 + self.PEY2 * dfz) * (1.0 - (self.PEY3 + self.PEY4 * gamma) * jnp.sign(ay)) * self.LEY
        Ey = jnp.minimum(Ey, 1.0)
        Kya = (
            self.PKY1
            * Fz0
            * jnp.sin(2.0 * jnp.arctan(Fz / (self.PKY2 * Fz0)))
            * (1.0 - self.PKY3 * jnp.abs(gamma))
            * self.LKY
        )
        By = Kya / (Cy * Dy + EPS)
        SVy = Fz * ((self.PVY1 + self.PVY2 * dfz) * self.LVY + (self.PVY3 + self.PVY4 * dfz) * gamma) * lmuy
        Fy0 = _magic(By, Cy, Dy, Ey, ay) + SVy

        # combined slip: the weighting functions G_xa (alpha's effect on Fx) and G_yk (kappa's on Fy)
        SHxa = self.RHX1
        Bxa = self.RBX1 * jnp.cos(jnp.arctan(self.RBX2 * kappa)) * self.LXAL
        Cxa, Exa = self.RCX1, jnp.minimum(self.REX1 + self.REX2 * dfz, 1.0)
        Gxa = _weight(Bxa, Cxa, Exa, alpha + SHxa) / _weight(Bxa, Cxa, Exa, SHxa)
        SHyk = self.RHY1 + self.RHY2 * dfz
        Byk = self.RBY1 * jnp.cos(jnp.arctan(self.RBY2 * (alpha - self.RBY3))) * self.LYKA
        Cyk, Eyk = self.RCY1, jnp.minimum(self.REY1 + self.REY2 * dfz, 1.0)
        Gyk = _weight(Byk, Cyk, Eyk, kappa + SHyk) / _weight(Byk, Cyk, Eyk, SHyk)
        DVyk = muy * Fz * (self.RVY1 + self.RVY2 * dfz + self.RVY3 * gamma) * jnp.cos(jnp.arctan(self.RVY4 * alpha))
        SVyk = DVyk * jnp.sin(self.RVY5 * jnp.arctan(self.RVY6 * kappa)) * self.LVYKA
        return Gxa * Fx0, Gyk * Fy0 + SVyk

    def response(self, slip: ContactSlip) -> SlipResponse:
        if slip.f_n is None:
            raise ValueError("MagicFormula: the load-sensitive law needs the normal force (elastic contact)")
        kappa, alpha = self.slip(slip)
        Fz = jnp.maximum(slip.f_n, 1e-9 * self.FNOMIN)
        Fx, Fy = self.forces(kappa, alpha, Fz, slip.camber, slip.mu_factor)
        long, lat = -Fx / Fz, -Fy / Fz
        mu = safe_norm2(long, lat)
        # norm = mu: the direction is the force's own; where the force vanishes so does (long, lat)
        norm = jnp.where(mu > 0, mu, 1.0)
        nan = jnp.full_like(mu, jnp.nan)
        return SlipResponse(long, lat, norm, mu, safe_norm2(slip.v_slip_long, slip.v_slip_lat), nan, nan)


def from_tir(path, **overrides) -> MagicFormula:
    """The law of a `.tir` file (`jaxwheel.tire.tir`), with coefficients overridden by keyword."""
    from . import tir

    return MagicFormula(**{**tir.coefficients(tir.read_tir(path)), **overrides})


def to_tir(law: MagicFormula, path, template=None) -> None:
    """Write `law` as a `.tir` file; with a template (`tir.read_tir`), its other lines are kept as they are."""
    import numpy as np

    from . import tir
    from ..parameters import field_docs

    values = {k: float(np.asarray(getattr(law, k))) for k in tir.SECTIONS}
    docs = {k: v.rsplit(" [", 1)[0] for k, v in field_docs(MagicFormula).items()}
    tir.write_tir(path, values, template, docs)


def _magic(B, C, D, E, x):
    """The Magic Formula's sine: D sin(C atan(B x - E (B x - atan(B x))))."""
    Bx = B * x
    return D * jnp.sin(C * jnp.arctan(Bx - E * (Bx - jnp.arctan(Bx))))


def _weight(B, C, E, x):
    """The combined-slip cosine: cos(C atan(B x - E (B x - atan(B x))))."""
    Bx = B * x
    return jnp.cos(C * jnp.arctan(Bx - E * (Bx - jnp.arctan(Bx))))

"""The Magic Formula (Pacejka MF 5.2 and MF 6.1/6.2): pure and combined slip, pressure, camber, the moments.

The equations, in the notation of the TYDEX `.tir` property files (and of MFeval), are written out
in docs/model.md ("The Magic Formula"). `FITTYP` (static) selects the MF 5.2 or MF 6.1 semantics where
they differ: the camber shift of Fy (PHY3 or the camber stiffness Kyg0), the side force the pneumatic
trail acts on, and the form of the rolling resistance. Inputs from the contact (`ContactSlip`):

    V     = |v_long|                           where |v_long| >= VXLOW,
            (v_long^2 + VXLOW^2) / (2 VXLOW)   below (C1, at least VXLOW/2 at standstill)
    kappa = -v_slip_long / V                   slip ratio (> 0 when driving)
    alpha = atan(v_slip_lat / V)               slip angle, TYDEX/ISO sign: alpha > 0 when the contact slides
                                               towards +e_lat_0, and Fy < 0 there for PKY1 < 0
    Fz    = max(f_n, 1e-9 FNOMIN)

and the force (Fx along e_long_0, Fy along e_lat_0) is returned as its ratio to Fz, so f_wheel_0 =
f_n u is the formula's force whenever the wheel touches the road. `evaluate` also gives the moments Mx,
My, Mz (`MFOutput`); the contact applies My against the wheel's spin and, on a free wheel, Mz about the
normal (`jaxwheel.contact.tire_force`, docs/model.md). Transient slip is the joint's option
(`jaxwheel.tire.transient`). Not implemented: turn slip and the PAC2002 camber scaling factors (LGAX, LGAY, LGAZ);
`jaxwheel.tire.tir` warns when a file sets any of them away from its neutral value.
"""

from typing import ClassVar, NamedTuple

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from .._types import Array, ArrayLike, Float
from .._validation import as_real as _real, check_concrete, is_concrete
from ..bounds import MF_BOUNDS as BOUNDS
from .tir import FITTYP as VERSIONS
from .base import AbstractSlipLaw, ContactSlip, SlipResponse
from .triple_s import safe_norm2

ONLY61 = {
    **dict.fromkeys(("PPX1", "PPX2", "PPX3", "PPX4", "PPY1", "PPY2", "PPY3", "PPY4", "PPY5", "PPZ1", "PPZ2"), 0.0),
    **dict.fromkeys(("PPMX1", "PKY5", "PKY6", "PKY7", "PEY5", "RBX3", "RBY4", "LMUV", "QSY5", "QSY6", "QSY8"), 0.0),
    "QSY7": 1.0,
}
"""The coefficients only MF 6.1/6.2 has, and their neutral value (an MF 5.2 law, FITTYP 6 or 21, requires it)."""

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
    LONGVL: Float[ArrayLike, "*b"] = eqx.field(default=16.7, converter=_real)
    """Reference speed V0 of the rolling resistance and of LMUV [m/s]."""
    UNLOADED_RADIUS: Float[ArrayLike, "*b"] = eqx.field(default=0.3, converter=_real)
    """Free tyre radius R0, the lever of the moments [m]."""
    INFLPRES: Float[ArrayLike, "*b"] = eqx.field(default=220000.0, converter=_real)
    """Inflation pressure p [Pa]."""
    NOMPRES: Float[ArrayLike, "*b"] = eqx.field(default=220000.0, converter=_real)
    """Nominal inflation pressure pi0 (dpi = (p - pi0) / pi0) [Pa]."""
    LMUV: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Decay of the friction coefficients with the slip speed (lambda_muV) [1]."""
    LKYC: Float[ArrayLike, "*b"] = eqx.field(default=1.0, converter=_real)
    """Scale factor of the camber force stiffness [1]."""
    LKZC: Float[ArrayLike, "*b"] = eqx.field(default=1.0, converter=_real)
    """Scale factor of the camber torque stiffness [1]."""
    LTR: Float[ArrayLike, "*b"] = eqx.field(default=1.0, converter=_real)
    """Scale factor of the pneumatic trail [1]."""
    LRES: Float[ArrayLike, "*b"] = eqx.field(default=1.0, converter=_real)
    """Scale factor of the residual torque offset [1]."""
    LS: Float[ArrayLike, "*b"] = eqx.field(default=1.0, converter=_real)
    """Scale factor of the moment arm of Fx [1]."""
    LMX: Float[ArrayLike, "*b"] = eqx.field(default=1.0, converter=_real)
    """Scale factor of the overturning couple [1]."""
    LVMX: Float[ArrayLike, "*b"] = eqx.field(default=1.0, converter=_real)
    """Scale factor of the Mx vertical shift [1]."""
    LMY: Float[ArrayLike, "*b"] = eqx.field(default=1.0, converter=_real)
    """Scale factor of the rolling resistance moment [1]."""
    PPX1: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Linear influence of the pressure on the slip stiffness Kxk [1]."""
    PPX2: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Quadratic influence of the pressure on the slip stiffness Kxk [1]."""
    PPX3: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Linear influence of the pressure on mu_x [1]."""
    PPX4: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Quadratic influence of the pressure on mu_x [1]."""
    RBX3: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Influence of camber squared on the slope factor of G_xa [rad^-2]."""
    PKY4: Float[ArrayLike, "*b"] = eqx.field(default=2.0, converter=_real)
    """Curvature of the cornering stiffness Kya against load [1]."""
    PKY5: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Variation of the load of peak Kya with camber squared [rad^-2]."""
    PKY6: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Camber stiffness Kyg0/Fz at Fz0 (MF 6.1) [rad^-1]."""
    PKY7: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Variation of the camber stiffness Kyg0/Fz with load (MF 6.1) [rad^-1]."""
    PEY5: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Variation of Efy with camber squared [rad^-2]."""
    PPY1: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Influence of the pressure on the cornering stiffness Kya [1]."""
    PPY2: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Influence of the pressure on the load of peak Kya [1]."""
    PPY3: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Linear influence of the pressure on mu_y [1]."""
    PPY4: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Quadratic influence of the pressure on mu_y [1]."""
    PPY5: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Influence of the pressure on the camber stiffness Kyg0 [1]."""
    RBY4: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Influence of camber squared on the slope factor of G_yk [rad^-2]."""
    QBZ1: Float[ArrayLike, "*b"] = eqx.field(default=10.0, converter=_real)
    """Trail slope factor Bt at Fz0 [1]."""
    QBZ2: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Variation of Bt with load [1]."""
    QBZ3: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Variation of Bt with load squared [1]."""
    QBZ4: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Variation of Bt with camber [rad^-1]."""
    QBZ5: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Variation of Bt with |camber| [rad^-1]."""
    QBZ9: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Slope factor Br of the residual torque [1]."""
    QBZ10: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Slope factor Br of the residual torque per By Cy [1]."""
    QCZ1: Float[ArrayLike, "*b"] = eqx.field(default=1.2, converter=_real)
    """Shape factor Ct of the pneumatic trail [1]."""
    QDZ1: Float[ArrayLike, "*b"] = eqx.field(default=0.1, converter=_real)
    """Peak trail Dt/R0 at Fz0 [1]."""
    QDZ2: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Variation of the peak trail with load [1]."""
    QDZ3: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Variation of the peak trail with camber [rad^-1]."""
    QDZ4: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Variation of the peak trail with camber squared [rad^-2]."""
    QDZ6: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Residual torque Dr/(Fz R0) at Fz0 [1]."""
    QDZ7: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Variation of Dr/(Fz R0) with load [1]."""
    QDZ8: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Variation of Dr/(Fz R0) with camber [rad^-1]."""
    QDZ9: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Variation of Dr/(Fz R0) with camber and load [rad^-1]."""
    QDZ10: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Variation of Dr/(Fz R0) with camber squared [rad^-2]."""
    QDZ11: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Variation of Dr/(Fz R0) with camber squared and load [rad^-2]."""
    QEZ1: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Trail curvature Et at Fz0 [1]."""
    QEZ2: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Variation of Et with load [1]."""
    QEZ3: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Variation of Et with load squared [1]."""
    QEZ4: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Variation of Et with the sign of the trail slip angle [1]."""
    QEZ5: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Variation of Et with camber and the sign of the trail slip angle [rad^-1]."""
    QHZ1: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Trail slip-angle shift SHt at Fz0 [rad]."""
    QHZ2: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Variation of SHt with load [rad]."""
    QHZ3: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Variation of SHt with camber [1]."""
    QHZ4: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Variation of SHt with camber and load [1]."""
    SSZ1: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Moment arm of Fx, s/R0, at zero Fy and camber [1]."""
    SSZ2: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Variation of s/R0 with Fy/Fz0 [1]."""
    SSZ3: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Variation of s/R0 with camber [rad^-1]."""
    SSZ4: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Variation of s/R0 with camber and load [rad^-1]."""
    PPZ1: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Influence of the pressure on the pneumatic trail [1]."""
    PPZ2: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Influence of the pressure on the camber residual torque [1]."""
    QSX1: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Overturning moment offset Mx/(Fz R0) [1]."""
    QSX2: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Camber-induced overturning couple [rad^-1]."""
    QSX3: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Fy-induced overturning couple [1]."""
    QSX4: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Mixed load, lateral force and camber term of Mx [1]."""
    QSX5: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Load effect on Mx with lateral force and camber [1]."""
    QSX6: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """B-factor of the load in that term [1]."""
    QSX7: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Camber in that term [rad^-1]."""
    QSX8: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Lateral force in that term [1]."""
    QSX9: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """B-factor of the lateral force in that term [1]."""
    QSX10: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Vertical force with camber in Mx [rad^-1]."""
    QSX11: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """B-factor of the vertical force with camber [1]."""
    QSX12: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Camber squared induced overturning moment [rad^-2]."""
    QSX13: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Lateral-force induced overturning moment [1]."""
    QSX14: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Lateral-force induced overturning moment with |camber| [rad^-1]."""
    PPMX1: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Influence of the pressure on the camber overturning couple [1]."""
    QSY1: Float[ArrayLike, "*b"] = eqx.field(default=0.01, converter=_real)
    """Rolling resistance moment My/(Fz R0) [1]."""
    QSY2: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Variation of My with Fx/Fz0 [1]."""
    QSY3: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Variation of My with |V/V0| [1]."""
    QSY4: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Variation of My with (V/V0)^4 [1]."""
    QSY5: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Variation of My with camber squared (MF 6.1) [rad^-2]."""
    QSY6: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Variation of My with camber squared and load (MF 6.1) [rad^-2]."""
    QSY7: Float[ArrayLike, "*b"] = eqx.field(default=1.0, converter=_real)
    """Exponent of the load, (Fz/Fz0)^QSY7, in My (MF 6.1) [1]."""
    QSY8: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Exponent of the pressure, (p/pi0)^QSY8, in My (MF 6.1) [1]."""
    FITTYP: int = eqx.field(default=6, static=True, converter=int)
    """The Magic Formula version of the coefficients ([MODEL] FITTYP: 6 or 21 for MF 5.2, 61 or 62 for MF 6.1/6.2):
    it selects the camber shift of Fy, the aligning moment's lateral force and the rolling resistance's form [1]."""

    def __check_init__(self):
        if self.FITTYP not in VERSIONS:
            raise ValueError(
                f"MagicFormula.FITTYP = {self.FITTYP}: must be one of "
                + ", ".join(f"{k} ({v})" for k, v in VERSIONS.items())
            )
        check_concrete("MagicFormula", self, BOUNDS, scalar_only=True)
        if not self.mf61:
            for name, neutral in ONLY61.items():
                v = getattr(self, name)
                if is_concrete(v) and np.any(np.asarray(v) != neutral):
                    raise ValueError(
                        f"MagicFormula.{name} = {_shown(v)}: an MF 6.1 coefficient, which FITTYP = {self.FITTYP} "
                        f"(MF 5.2) does not evaluate; set FITTYP = 61 (or {name} = {neutral})"
                    )

    @property
    def mf61(self) -> bool:
        """True for MF 6.1/6.2 semantics (FITTYP 61, 62), False for MF 5.2 (6, 21)."""
        return self.FITTYP >= 61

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
        v_x: Float[ArrayLike, "*b"] | None = None,
    ) -> tuple[Float[Array, "*b"], Float[Array, "*b"]]:
        """(Fx, Fy) [N] at slip ratio `kappa` [1], slip angle `alpha` [rad], load `Fz` [N] > 0 and
        inclination `gamma` [rad]; `mu_factor` scales LMUX and LMUY (a road's friction); `v_x` [m/s] is the
        wheel's longitudinal speed (only LMUV's slip-speed decay and the moments read it; default LONGVL)."""
        out = self.evaluate(kappa, alpha, Fz, gamma, mu_factor, v_x)
        return out.Fx, out.Fy

    def evaluate(
        self,
        kappa: Float[ArrayLike, "*b"],
        alpha: Float[ArrayLike, "*b"],
        Fz: Float[ArrayLike, "*b"],
        gamma: Float[ArrayLike, "*b"] = 0.0,
        mu_factor: Float[ArrayLike, "*b"] = 1.0,
        v_x: Float[ArrayLike, "*b"] | None = None,
    ) -> "MFOutput":
        """The forces and moments (`MFOutput`) at the operating point of `forces`; under jit the moments cost
        nothing where only the forces are used."""
        kappa, alpha, Fz, gamma = (jnp.asarray(v, dtype=float) for v in (kappa, alpha, Fz, gamma))
        v_x = jnp.asarray(self.LONGVL if v_x is None else v_x, dtype=float)
        Fz0 = self.FNOMIN * self.LFZO
        dfz = (Fz - Fz0) / Fz0
        dpi = (self.INFLPRES - self.NOMPRES) / self.NOMPRES
        # the friction scales with the road's factor and the slip-speed decay (A_mu = 1: lambda' = lambda*)
        # (MF 5.2 has neither: its terms are left out, not multiplied by 1)
        if self.mf61:
            decay = 1.0 + self.LMUV * jnp.abs(v_x) * safe_norm2(kappa, jnp.tan(alpha)) / self.LONGVL
            lmux, lmuy = self.LMUX * mu_factor / decay, self.LMUY * mu_factor / decay
        else:
            lmux, lmuy = self.LMUX * mu_factor, self.LMUY * mu_factor
        on = self._mf61_term

        # longitudinal, pure slip
        SHx = (self.PHX1 + self.PHX2 * dfz) * self.LHX
        kx = kappa + SHx
        Cx = self.PCX1 * self.LCX
        mux = (
            (self.PDX1 + self.PDX2 * dfz)
            * (1.0 + on(lambda: self.PPX3 * dpi + self.PPX4 * dpi**2))
            * (1.0 - self.PDX3 * gamma**2)
            * lmux
        )
        Dx = mux * Fz
        Ex = (self.PEX1 + self.PEX2 * dfz + self.PEX3 * dfz**2) * (1.0 - self.PEX4 * jnp.sign(kx)) * self.LEX
        Ex = jnp.minimum(Ex, 1.0)
        Kxk = (
            Fz
            * (self.PKX1 + self.PKX2 * dfz)
            * jnp.exp(self.PKX3 * dfz)
            * (1.0 + on(lambda: self.PPX1 * dpi + self.PPX2 * dpi**2))
            * self.LKX
        )
        Bx = Kxk / (Cx * Dx + EPS)
        SVx = Fz * (self.PVX1 + self.PVX2 * dfz) * self.LVX * lmux
        Fx0 = _magic(Bx, Cx, Dx, Ex, kx) + SVx

        # lateral, pure slip
        lat = self._lateral(alpha, Fz, gamma, dfz, dpi, lmuy)

        # combined slip: the weighting functions G_xa (alpha's effect on Fx) and G_yk (kappa's on Fy)
        SHxa = self.RHX1
        Bxa = (self.RBX1 + on(lambda: self.RBX3 * gamma**2)) * jnp.cos(jnp.arctan(self.RBX2 * kappa)) * self.LXAL
        Cxa, Exa = self.RCX1, jnp.minimum(self.REX1 + self.REX2 * dfz, 1.0)
        Gxa = _weight(Bxa, Cxa, Exa, alpha + SHxa) / _weight(Bxa, Cxa, Exa, SHxa)
        SHyk = self.RHY1 + self.RHY2 * dfz
        Byk = (
            (self.RBY1 + on(lambda: self.RBY4 * gamma**2))
            * jnp.cos(jnp.arctan(self.RBY2 * (alpha - self.RBY3)))
            * self.LYKA
        )
        Cyk, Eyk = self.RCY1, jnp.minimum(self.REY1 + self.REY2 * dfz, 1.0)
        Gyk = _weight(Byk, Cyk, Eyk, kappa + SHyk) / _weight(Byk, Cyk, Eyk, SHyk)
        DVyk = lat.muy * Fz * (self.RVY1 + self.RVY2 * dfz + self.RVY3 * gamma) * jnp.cos(jnp.arctan(self.RVY4 * alpha))
        SVyk = DVyk * jnp.sin(self.RVY5 * jnp.arctan(self.RVY6 * kappa)) * self.LVYKA
        Fx, Fy = Gxa * Fx0, Gyk * lat.Fy0 + SVyk

        # aligning moment: pneumatic trail t times a lateral force, the residual torque Mzr, and Fx's arm s
        R0, FN = self.UNLOADED_RADIUS, self.FNOMIN
        Kya_p = lat.Kya + EPS * jnp.where(lat.Kya >= 0, 1.0, -1.0)
        alpha_r = alpha + lat.SHy + lat.SVy / Kya_p
        alpha_t = alpha + self.QHZ1 + self.QHZ2 * dfz + (self.QHZ3 + self.QHZ4 * dfz) * gamma
        Bt = (
            (self.QBZ1 + self.QBZ2 * dfz + self.QBZ3 * dfz**2)
            * (1.0 + self.QBZ4 * gamma + self.QBZ5 * jnp.abs(gamma))
            * self.LKY
            / lmuy
        )
        Ct = self.QCZ1
        Dt = (
            (self.QDZ1 + self.QDZ2 * dfz)
            * (1.0 - on(lambda: self.PPZ1 * dpi))
            * (1.0 + self.QDZ3 * gamma + self.QDZ4 * gamma**2)
            * Fz
            * (R0 / Fz0)
            * self.LTR
        )
        Et = (self.QEZ1 + self.QEZ2 * dfz + self.QEZ3 * dfz**2) * (
            1.0 + (self.QEZ4 + self.QEZ5 * gamma) * (2.0 / jnp.pi) * jnp.arctan(Bt * Ct * alpha_t)
        )
        Et = jnp.minimum(Et, 1.0)
        Br = self.QBZ9 * self.LKY / lmuy + self.QBZ10 * lat.By * lat.Cy
        camber_r = (self.QDZ8 + self.QDZ9 * dfz) * (1.0 + on(lambda: self.PPZ2 * dpi)) + (
            self.QDZ10 + self.QDZ11 * dfz
        ) * jnp.abs(gamma)
        Dr = (
            Fz
            * R0
            * ((self.QDZ6 + self.QDZ7 * dfz) * self.LRES + camber_r * gamma * self.LKZC)
            * lmuy
            * jnp.sign(v_x)
            * jnp.cos(alpha)
        )
        # combined slip: the slip angles grow by the longitudinal slip, in cornering-stiffness units
        k_eq = Kxk / Kya_p * kappa
        alpha_t_eq = safe_norm2(alpha_t, k_eq) * jnp.sign(alpha_t)
        alpha_r_eq = safe_norm2(alpha_r, k_eq) * jnp.sign(alpha_r)
        trail = _magic(Bt, Ct, Dt, Et, alpha_t_eq, jnp.cos) * jnp.cos(alpha)
        Mzr = Dr * jnp.cos(jnp.arctan(Br * alpha_r_eq))
        s = R0 * (self.SSZ1 + self.SSZ2 * Fy / Fz0 + (self.SSZ3 + self.SSZ4 * dfz) * gamma) * self.LS
        if self.mf61:  # the trail acts on the side force without camber (MF 6.1's camber torque is Mzr's)
            Fy_t = Gyk * self._lateral(alpha, Fz, jnp.zeros_like(gamma), dfz, dpi, lmuy).Fy0
        else:
            Fy_t = Fy - SVyk
        Mz = -trail * Fy_t + Mzr + s * Fx

        # overturning moment
        fy, fz = Fy / FN, Fz / FN
        Mx = R0 * Fz * self.LMX * (
            self.QSX1 * self.LVMX
            - self.QSX2 * gamma * (1.0 + on(lambda: self.PPMX1 * dpi))
            + self.QSX3 * fy
            + self.QSX4
            * jnp.cos(self.QSX5 * jnp.arctan((self.QSX6 * fz) ** 2))
            * jnp.sin(self.QSX7 * gamma + self.QSX8 * jnp.arctan(self.QSX9 * fy))
            + self.QSX10 * jnp.arctan(self.QSX11 * fz) * gamma
        ) + R0 * self.LMX * (Fy * (self.QSX13 + self.QSX14 * jnp.abs(gamma)) - Fz * self.QSX12 * gamma * jnp.abs(gamma))

        # rolling resistance moment (ISO sign: < 0 rolling forward, against the spin)
        vr = v_x / self.LONGVL
        rr = self.QSY1 + self.QSY2 * Fx / FN + self.QSY3 * jnp.abs(vr) + self.QSY4 * vr**4
        if self.mf61:
            rr = (rr + (self.QSY5 + self.QSY6 * fz) * gamma**2) * (
                fz**self.QSY7 * (self.INFLPRES / self.NOMPRES) ** self.QSY8
            )
            My = -R0 * FN * rr * self.LMY * jnp.sign(v_x)
        else:
            My = -R0 * Fz * rr * self.LMY * jnp.sign(v_x)
        return MFOutput(Fx, Fy, Mx, My, Mz, trail, Mzr, s)

    def _mf61_term(self, term):
        """`term()`, an MF 6.1-only term, under MF 6.1; 0 (not traced) under MF 5.2."""
        return term() if self.mf61 else 0.0

    def _lateral(self, alpha, Fz, gamma, dfz, dpi, lmuy) -> "_Lateral":
        """Fy0 and its factors at slip angle alpha and camber gamma (pure side slip)."""
        Fz0 = self.FNOMIN * self.LFZO
        on = self._mf61_term
        Kya = (
            self.PKY1
            * Fz0
            * (1.0 + on(lambda: self.PPY1 * dpi))
            * jnp.sin(
                self.PKY4
                * jnp.arctan(
                    Fz / ((self.PKY2 + on(lambda: self.PKY5 * gamma**2)) * (1.0 + on(lambda: self.PPY2 * dpi)) * Fz0)
                )
            )
            * (1.0 - self.PKY3 * jnp.abs(gamma))
            * self.LKY
        )
        if self.mf61:
            # camber: a side force of stiffness Kyg0, part of it as the vertical shift SVyg, the rest as a
            # horizontal shift of the curve in slip-angle units
            SVyg = Fz * (self.PVY3 + self.PVY4 * dfz) * gamma * self.LKYC * lmuy
            Kyg0 = Fz * (self.PKY6 + self.PKY7 * dfz) * (1.0 + self.PPY5 * dpi) * self.LKYC
            Kya_p = Kya + EPS * jnp.where(Kya >= 0, 1.0, -1.0)
            SHy = (self.PHY1 + self.PHY2 * dfz) * self.LHY + (Kyg0 * gamma - SVyg) / Kya_p
            SVy = Fz * (self.PVY1 + self.PVY2 * dfz) * self.LVY * lmuy + SVyg
        else:
            SHy = (self.PHY1 + self.PHY2 * dfz) * self.LHY + self.PHY3 * gamma * self.LKYC
            SVy = (
                Fz
                * ((self.PVY1 + self.PVY2 * dfz) * self.LVY + (self.PVY3 + self.PVY4 * dfz) * gamma * self.LKYC)
                * lmuy
            )
        ay = alpha + SHy
        Cy = self.PCY1 * self.LCY
        muy = (
            (self.PDY1 + self.PDY2 * dfz)
            * (1.0 + on(lambda: self.PPY3 * dpi + self.PPY4 * dpi**2))
            * (1.0 - self.PDY3 * gamma**2)
            * lmuy
        )
        Dy = muy * Fz
        Ey = (
            (self.PEY1 + self.PEY2 * dfz)
            * (1.0 + on(lambda: self.PEY5 * gamma**2) - (self.PEY3 + self.PEY4 * gamma) * jnp.sign(ay))
            * self.LEY
        )
        Ey = jnp.minimum(Ey, 1.0)
        By = Kya / (Cy * Dy + EPS)
        return _Lateral(_magic(By, Cy, Dy, Ey, ay) + SVy, muy, Kya, SHy, SVy, By, Cy)

    def response(self, slip: ContactSlip) -> SlipResponse:
        return self.response_and_moments(slip)[0]

    def response_and_moments(self, slip: ContactSlip) -> tuple[SlipResponse, "MFOutput"]:
        """`response` and the forces and moments (`MFOutput`) from one evaluation of the formula (the contact
        applies the moments; under jit whatever is unused costs nothing)."""
        if slip.f_n is None:
            raise ValueError("MagicFormula: the load-sensitive law needs the normal force (elastic contact)")
        out = self._at(slip)
        Fz = jnp.maximum(slip.f_n, 1e-9 * self.FNOMIN)
        long, lat = -out.Fx / Fz, -out.Fy / Fz
        mu = safe_norm2(long, lat)
        # norm = mu: the direction is the force's own; where the force vanishes so does (long, lat)
        norm = jnp.where(mu > 0, mu, 1.0)
        nan = jnp.full_like(mu, jnp.nan)
        r = SlipResponse(long, lat, norm, mu, safe_norm2(slip.v_slip_long, slip.v_slip_lat), nan, nan)
        return r, out

    def moments(self, slip: ContactSlip) -> "MFOutput":
        """The forces and moments at the contact kinematics `slip` (elastic contact), as `response` sees them."""
        return self._at(slip)

    def _at(self, slip: ContactSlip) -> "MFOutput":
        kappa, alpha = self.slip(slip)
        Fz = jnp.maximum(slip.f_n, 1e-9 * self.FNOMIN)
        return self.evaluate(kappa, alpha, Fz, slip.camber, slip.mu_factor, slip.v_long)


class MFOutput(NamedTuple):
    """What the Magic Formula gives at one operating point (TYDEX/ISO-W axes at the contact point)."""

    Fx: Float[Array, "*b"]
    """Longitudinal force [N]."""
    Fy: Float[Array, "*b"]
    """Lateral force [N]."""
    Mx: Float[Array, "*b"]
    """Overturning moment [N m]."""
    My: Float[Array, "*b"]
    """Rolling resistance moment [N m] (sign of -v_x: < 0 rolling forward, against the rolling)."""
    Mz: Float[Array, "*b"]
    """Aligning moment [N m]."""
    trail: Float[Array, "*b"]
    """Pneumatic trail t [m] (Mz = -t Fy' + Mzr + s Fx)."""
    Mzr: Float[Array, "*b"]
    """Residual torque [N m]."""
    s: Float[Array, "*b"]
    """Moment arm of Fx [m]."""


class _Lateral(NamedTuple):
    Fy0: object
    muy: object
    Kya: object
    SHy: object
    SVy: object
    By: object
    Cy: object


def from_tir(path, **overrides) -> MagicFormula:
    """The law of a `.tir` file (`jaxwheel.tire.tir`), with coefficients overridden by keyword."""
    from . import tir

    return MagicFormula(**{**tir.law_coefficients(tir.read_tir(path)), **overrides})


def to_tir(law: MagicFormula, path, template=None) -> None:
    """Write `law` as a `.tir` file; with a template (`tir.read_tir`), its other lines are kept as they are."""
    import numpy as np

    from . import tir
    from ..parameters import field_docs

    values = {k: float(np.asarray(getattr(law, k))) for k in tir.SECTIONS}
    docs = {k: v.rsplit(" [", 1)[0] for k, v in field_docs(MagicFormula).items()}
    tir.write_tir(path, values, template, docs, law.FITTYP)


def _shown(v) -> str:
    a = np.asarray(v)
    return repr(a.item()) if a.ndim == 0 else f"array of shape {a.shape}"


def _magic(B, C, D, E, x, f=jnp.sin):
    """The Magic Formula: D sin(C atan(B x - E (B x - atan(B x)))) (the trail's with f = cos)."""
    Bx = B * x
    return D * f(C * jnp.arctan(Bx - E * (Bx - jnp.arctan(Bx))))


def _weight(B, C, E, x):
    """The combined-slip cosine: cos(C atan(B x - E (B x - atan(B x))))."""
    Bx = B * x
    return jnp.cos(C * jnp.arctan(Bx - E * (Bx - jnp.arctan(Bx))))

"""MF 6.1/6.2: the forces and moments against an independent evaluation of the published equations, their limits,
the .tir round trip of a 6.2 file and the gradients with respect to the coefficients.

`reference` below is written from the equations (Pacejka, Tire and Vehicle Dynamics, 3rd ed., 4.3.2 (4.E1-4.E78)
and Appendix 3; the MF-Tyre 6.1 equation manual), scalar by scalar with Python's math module, separately from
jaxwheel/tire/magic_formula.py, with alpha* = alpha and gamma* = gamma (MFeval's default), the turn-slip factors
zeta = 1, A_mu = 1 and cos(alpha') = cos(alpha).
"""

import math
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxwheel.parameters import numeric_fields
from jaxwheel.tire import tir
from jaxwheel.tire.magic_formula import MagicFormula, from_tir, to_tir

from test_tire_magic_formula import PUBLISHED

EXAMPLE = tir.read_tir(Path(__file__).parents[2] / "configs" / "tires" / "passenger_mf61.tir")
BASE61 = tir.coefficients(EXAMPLE)
EPS = 1e-6

# the coefficients that MF 6.1 adds to MF 5.2 (pressure, the camber stiffness, RBX3/RBY4), with their neutral value
ONLY61 = {
    **{k: 0.0 for k in ("PPX1", "PPX2", "PPX3", "PPX4", "PPY1", "PPY2", "PPY3", "PPY4", "PPY5", "PPZ1", "PPZ2")},
    **{k: 0.0 for k in ("PKY5", "PKY6", "PKY7", "PEY5", "RBX3", "RBY4", "PPMX1", "QSY5", "QSY6", "QSY8")},
    "PKY4": 2.0,
    "QSY7": 1.0,
}


def sgn(x):
    return (x > 0) - (x < 0)


def reference(p, kappa, alpha, Fz, gamma, v_x, mf61=True):
    """(Fx, Fy, Mx, My, Mz) of MF 6.1 (mf61) or MF 5.2, term by term."""
    Fz0n = p["FNOMIN"]
    Fz0 = Fz0n * p["LFZO"]
    dfz = (Fz - Fz0) / Fz0
    dpi = (p["INFLPRES"] - p["NOMPRES"]) / p["NOMPRES"]
    Vs = abs(v_x) * math.hypot(kappa, math.tan(alpha))
    lmux = p["LMUX"] / (1 + p["LMUV"] * Vs / p["LONGVL"])
    lmuy = p["LMUY"] / (1 + p["LMUV"] * Vs / p["LONGVL"])
    g2 = gamma * gamma

    def mf(B, C, D, E, x, f=math.sin):
        return D * f(C * math.atan(B * x - E * (B * x - math.atan(B * x))))

    # Fx0 (4.E9-4.E18)
    kx = kappa + (p["PHX1"] + p["PHX2"] * dfz) * p["LHX"]
    Cx = p["PCX1"] * p["LCX"]
    mux = (p["PDX1"] + p["PDX2"] * dfz) * (1 + p["PPX3"] * dpi + p["PPX4"] * dpi**2) * (1 - p["PDX3"] * g2) * lmux
    Ex = (p["PEX1"] + p["PEX2"] * dfz + p["PEX3"] * dfz**2) * (1 - p["PEX4"] * sgn(kx)) * p["LEX"]
    Kx = Fz * (p["PKX1"] + p["PKX2"] * dfz) * math.exp(p["PKX3"] * dfz) * (1 + p["PPX1"] * dpi + p["PPX2"] * dpi**2)
    Kx *= p["LKX"]
    Bx = Kx / (Cx * mux * Fz + EPS)
    Fx0 = mf(Bx, Cx, mux * Fz, min(Ex, 1.0), kx) + Fz * (p["PVX1"] + p["PVX2"] * dfz) * p["LVX"] * lmux

    def fy0(g):
        """(Fy0, mu_y, K_ya, S_Hy, S_Vy, B_y, C_y) at camber g (4.E19-4.E30)."""
        Ky = p["PKY1"] * Fz0 * (1 + p["PPY1"] * dpi) * (1 - p["PKY3"] * abs(g)) * p["LKY"]
        Ky *= math.sin(p["PKY4"] * math.atan(Fz / Fz0 / ((p["PKY2"] + p["PKY5"] * g * g) * (1 + p["PPY2"] * dpi))))
        if mf61:
            SVyg = Fz * (p["PVY3"] + p["PVY4"] * dfz) * g * p["LKYC"] * lmuy
            Kyg = Fz * (p["PKY6"] + p["PKY7"] * dfz) * (1 + p["PPY5"] * dpi) * p["LKYC"]
            SHy = (p["PHY1"] + p["PHY2"] * dfz) * p["LHY"] + (Kyg * g - SVyg) / (Ky + EPS * (1 if Ky >= 0 else -1))
            SVy = Fz * (p["PVY1"] + p["PVY2"] * dfz) * p["LVY"] * lmuy + SVyg
        else:
            SHy = (p["PHY1"] + p["PHY2"] * dfz) * p["LHY"] + p["PHY3"] * g * p["LKYC"]
            SVy = (
                Fz * (p["PVY1"] + p["PVY2"] * dfz) * p["LVY"] * lmuy
                + Fz * (p["PVY3"] + p["PVY4"] * dfz) * g * p["LKYC"] * lmuy
            )
        ay = alpha + SHy
        Cy = p["PCY1"] * p["LCY"]
        muy = (p["PDY1"] + p["PDY2"] * dfz) * (1 + p["PPY3"] * dpi + p["PPY4"] * dpi**2) * (1 - p["PDY3"] * g * g)
        muy *= lmuy
        Ey = (p["PEY1"] + p["PEY2"] * dfz) * (1 + p["PEY5"] * g * g - (p["PEY3"] + p["PEY4"] * g) * sgn(ay)) * p["LEY"]
        By = Ky / (Cy * muy * Fz + EPS)
        return mf(By, Cy, muy * Fz, min(Ey, 1.0), ay) + SVy, muy, Ky, SHy, SVy, By, Cy

    Fy0, muy, Ky, SHy, SVy, By, Cy = fy0(gamma)

    # combined slip (4.E50-4.E67)
    def w(B, C, E, x):
        return math.cos(C * math.atan(B * x - E * (B * x - math.atan(B * x))))

    Bxa = (p["RBX1"] + p["RBX3"] * g2) * math.cos(math.atan(p["RBX2"] * kappa)) * p["LXAL"]
    Exa = min(p["REX1"] + p["REX2"] * dfz, 1.0)
    Fx = w(Bxa, p["RCX1"], Exa, alpha + p["RHX1"]) / w(Bxa, p["RCX1"], Exa, p["RHX1"]) * Fx0
    Byk = (p["RBY1"] + p["RBY4"] * g2) * math.cos(math.atan(p["RBY2"] * (alpha - p["RBY3"]))) * p["LYKA"]
    Eyk, SHyk = min(p["REY1"] + p["REY2"] * dfz, 1.0), p["RHY1"] + p["RHY2"] * dfz
    Gyk = w(Byk, p["RCY1"], Eyk, kappa + SHyk) / w(Byk, p["RCY1"], Eyk, SHyk)
    DVyk = muy * Fz * (p["RVY1"] + p["RVY2"] * dfz + p["RVY3"] * gamma) * math.cos(math.atan(p["RVY4"] * alpha))
    SVyk = DVyk * math.sin(p["RVY5"] * math.atan(p["RVY6"] * kappa)) * p["LVYKA"]
    Fy = Gyk * Fy0 + SVyk

    # aligning moment (4.E31-4.E49, 4.E71-4.E78)
    R0 = p["UNLOADED_RADIUS"]
    Kyp = Ky + EPS * (1 if Ky >= 0 else -1)
    ar = alpha + SHy + SVy / Kyp
    at = alpha + p["QHZ1"] + p["QHZ2"] * dfz + (p["QHZ3"] + p["QHZ4"] * dfz) * gamma
    Bt = (p["QBZ1"] + p["QBZ2"] * dfz + p["QBZ3"] * dfz**2) * (1 + p["QBZ4"] * gamma + p["QBZ5"] * abs(gamma))
    Bt *= p["LKY"] / lmuy
    Ct = p["QCZ1"]
    Dt = Fz * (R0 / Fz0) * (p["QDZ1"] + p["QDZ2"] * dfz) * (1 - p["PPZ1"] * dpi) * p["LTR"]
    Dt *= 1 + p["QDZ3"] * gamma + p["QDZ4"] * g2
    Et = (p["QEZ1"] + p["QEZ2"] * dfz + p["QEZ3"] * dfz**2) * (
        1 + (p["QEZ4"] + p["QEZ5"] * gamma) * (2 / math.pi) * math.atan(Bt * Ct * at)
    )
    Br = p["QBZ9"] * p["LKY"] / lmuy + p["QBZ10"] * By * Cy
    Dr = (p["QDZ6"] + p["QDZ7"] * dfz) * p["LRES"]
    Dr += ((p["QDZ8"] + p["QDZ9"] * dfz) * (1 + p["PPZ2"] * dpi) + (p["QDZ10"] + p["QDZ11"] * dfz) * abs(gamma)) * (
        gamma * p["LKZC"]
    )
    Dr *= Fz * R0 * lmuy * sgn(v_x) * math.cos(alpha)
    kq = Kx / Kyp * kappa
    at_eq = math.hypot(at, kq) * sgn(at)
    ar_eq = math.hypot(ar, kq) * sgn(ar)
    t = mf(Bt, Ct, Dt, min(Et, 1.0), at_eq, math.cos) * math.cos(alpha)
    Mzr = Dr * math.cos(math.atan(Br * ar_eq))
    s = R0 * (p["SSZ1"] + p["SSZ2"] * Fy / Fz0 + (p["SSZ3"] + p["SSZ4"] * dfz) * gamma) * p["LS"]
    Fy_t = Gyk * fy0(0.0)[0] if mf61 else Fy - SVyk
    Mz = -t * Fy_t + Mzr + s * Fx

    # overturning moment (A47, the MF-Tyre manual's form) and rolling resistance (A48; MF 5.2: Fz instead)
    fy, fz = Fy / Fz0n, Fz / Fz0n
    Mx = p["QSX1"] * p["LVMX"] - p["QSX2"] * gamma * (1 + p["PPMX1"] * dpi) + p["QSX3"] * fy
    Mx += (
        p["QSX4"]
        * math.cos(p["QSX5"] * math.atan((p["QSX6"] * fz) ** 2))
        * math.sin(p["QSX7"] * gamma + p["QSX8"] * math.atan(p["QSX9"] * fy))
    )
    Mx += p["QSX10"] * math.atan(p["QSX11"] * fz) * gamma
    Mx = R0 * Fz * p["LMX"] * Mx + R0 * p["LMX"] * (
        Fy * (p["QSX13"] + p["QSX14"] * abs(gamma)) - Fz * p["QSX12"] * gamma * abs(gamma)
    )
    vr = v_x / p["LONGVL"]
    rr = p["QSY1"] + p["QSY2"] * Fx / Fz0n + p["QSY3"] * abs(vr) + p["QSY4"] * vr**4
    if mf61:
        rr += (p["QSY5"] + p["QSY6"] * fz) * g2
        My = -sgn(v_x) * R0 * Fz0n * p["LMY"] * rr * fz ** p["QSY7"] * (p["INFLPRES"] / p["NOMPRES"]) ** p["QSY8"]
    else:
        My = -sgn(v_x) * R0 * Fz * p["LMY"] * rr
    return Fx, Fy, Mx, My, Mz


_fx = jax.jit(lambda law, k, fz, g=0.0: law.forces(k, 0.0, fz, g)[0])
_fy = jax.jit(lambda law, a, fz, g=0.0: law.forces(0.0, a, fz, g)[1])
_dfx = jax.jit(jax.grad(_fx, argnums=1))
_dfy = jax.jit(jax.grad(_fy, argnums=1))
_dfy_dg = jax.jit(jax.grad(lambda law, g, fz: law.forces(0.0, 0.0, fz, g)[1], argnums=1))


@pytest.fixture(scope="module")
def evaluate():
    return jax.jit(lambda law, k, a, fz, g, v: law.evaluate(k, a, fz, g, 1.0, v))


def random_coefficients(rng, base):
    """`base` with every coefficient scaled by a random factor in [0.7, 1.3] (and the zero ones set to small
    random values of either sign), so no term is at a special value."""
    out = {}
    for k, v in base.items():
        if k in ("FNOMIN", "NOMPRES", "LONGVL", "UNLOADED_RADIUS", "VXLOW"):
            out[k] = v
        elif v == 0.0:
            out[k] = rng.uniform(-0.05, 0.05)
        else:
            out[k] = v * rng.uniform(0.7, 1.3)
    out["LMUV"] = rng.uniform(0.0, 0.2)
    out["INFLPRES"] = base["NOMPRES"] * rng.uniform(0.8, 1.2)
    return out


def operating_points(rng, n):
    return (
        rng.uniform(-0.3, 0.3, n),
        rng.uniform(-0.25, 0.25, n),
        rng.uniform(1500.0, 8000.0, n),
        rng.uniform(-0.08, 0.08, n),
        rng.uniform(-30.0, 30.0, n),
    )


def _check(out, want):
    for i, name in enumerate(("Fx", "Fy", "Mx", "My", "Mz")):
        got = np.asarray(getattr(out, name))
        scale = np.max(np.abs(want[:, i]))
        assert scale > 0, name
        # relative 1e-12 (an absolute floor of 1e-12 of the sample's range where a value crosses zero)
        np.testing.assert_allclose(got, want[:, i], rtol=1e-12, atol=1e-12 * scale, err_msg=name)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_mf61_matches_the_published_equations_at_random_coefficients(evaluate, seed):
    rng = np.random.default_rng(seed)
    p = random_coefficients(rng, BASE61)
    law = MagicFormula(**p, FITTYP=61 if seed != 2 else 62)
    pts = operating_points(rng, 48)
    out = evaluate(law, *pts)
    want = np.array([reference(p, *map(float, a)) for a in zip(*pts)])
    _check(out, want)
    assert np.ptp(want[:, 0]) > 5e3 and np.ptp(want[:, 1]) > 5e3 and np.ptp(want[:, 4]) > 50  # spans the curves


def test_mf52_moments_match_the_published_equations(evaluate):
    rng = np.random.default_rng(7)
    p = {**random_coefficients(rng, {**BASE61, "PHY3": 0.01}), **ONLY61, "LMUV": 0.0}  # MF 5.2 has none of them
    law = MagicFormula(**p, FITTYP=6)
    pts = operating_points(rng, 32)
    want = np.array([reference(p, *map(float, a), mf61=False) for a in zip(*pts)])
    _check(evaluate(law, *pts), want)


def test_mf61_reduces_to_mf52_with_its_own_terms_neutral(evaluate):
    """With the 6.1-only coefficients neutral, FITTYP 61 and 6 agree: everywhere at zero camber (every 5.2 term
    on, PHY3 included), and with camber once the camber shifts that MF 6.1 rewrote (PHY3, PVY3, PVY4) are off."""
    base = {**{k: PUBLISHED[k] for k in PUBLISHED}, **{k: BASE61[k] for k in BASE61 if k not in PUBLISHED}}
    rng = np.random.default_rng(3)
    p = {**random_coefficients(rng, base), **ONLY61, "LMUV": 0.0}
    k, a, fz, g, v = operating_points(rng, 40)
    for gamma, extra in ((0 * g, {}), (g, {"PHY3": 0.0, "PVY3": 0.0, "PVY4": 0.0})):
        o61 = evaluate(MagicFormula(**{**p, **extra}, FITTYP=61), k, a, fz, gamma, v)
        o52 = evaluate(MagicFormula(**{**p, **extra}, FITTYP=6), k, a, fz, gamma, v)
        names = ("Fx", "Fy", "Mx", "My", "Mz") if not extra else ("Fx", "Fy", "Mx", "My")
        for name in names:
            np.testing.assert_allclose(getattr(o61, name), getattr(o52, name), rtol=1e-12, atol=1e-9, err_msg=name)
    # and the 6.1 camber terms do change Fy: the 5.2 law is not the 6.1 one
    o61 = evaluate(MagicFormula(**{**p, "PKY6": -0.9}, FITTYP=61), k, a, fz, g, v)
    assert np.max(np.abs(np.asarray(o61.Fy) - np.asarray(o52.Fy))) > 50.0


def test_pressure_at_nominal_is_neutral_and_scales_peak_and_stiffness():
    p = {**BASE61, "INFLPRES": BASE61["NOMPRES"]}
    a = jnp.linspace(-0.3, 0.3, 61)
    run = jax.jit(lambda law: law.evaluate(0.02, a, 5000.0, 0.02, 1.0, 20.0))
    on = run(MagicFormula(**p, FITTYP=61))
    off = run(MagicFormula(**{**p, **{k: 0.0 for k in p if k.startswith("PP")}}, FITTYP=61))
    for name in on._fields:  # dpi = 0 makes every pressure factor exactly 1
        np.testing.assert_array_equal(getattr(on, name), getattr(off, name), err_msg=name)
    # off nominal, on a curve without shifts: the peak of Fy0 is mu_y Fz and its slope at zero is K_ya
    pure = {
        k: (0.0 if k[:3] in ("PHY", "PVY", "PEY", "PKY") and k not in ("PKY1", "PKY2", "PKY4") else v)
        for k, v in p.items()
    }
    pure.update(PDY3=0.0, PKY3=0.0)
    Fz, Fz0 = 5000.0, 4000.0
    dfz = (Fz - Fz0) / Fz0
    for dpi in (-0.15, 0.2):
        law = MagicFormula(**{**pure, "INFLPRES": p["NOMPRES"] * (1 + dpi)}, FITTYP=61)
        aa = jnp.linspace(-0.6, 0.0, 300001)
        peak = float(jnp.max(_fy(law, aa, Fz)))
        muy = (p["PDY1"] + p["PDY2"] * dfz) * (1 + p["PPY3"] * dpi + p["PPY4"] * dpi**2)
        assert peak == pytest.approx(muy * Fz, rel=1e-9)
        slope = float(_dfy(law, 0.0, Fz))
        Ky = (
            p["PKY1"]
            * Fz0
            * (1 + p["PPY1"] * dpi)
            * math.sin(2 * math.atan(Fz / Fz0 / (p["PKY2"] * (1 + p["PPY2"] * dpi))))
        )
        assert slope == pytest.approx(Ky, rel=1e-9)
        Kx = float(_dfx(law, -law.PHX1 - law.PHX2 * dfz, Fz))
        Kx_want = (
            Fz * (p["PKX1"] + p["PKX2"] * dfz) * math.exp(p["PKX3"] * dfz) * (1 + p["PPX1"] * dpi + p["PPX2"] * dpi**2)
        )
        assert Kx == pytest.approx(Kx_want, rel=1e-6)


def test_camber_stiffness_is_kyg0():
    """MF 6.1: at zero slip the side force grows with camber at the camber stiffness Kyg0 = Fz (PKY6 + PKY7 dfz)."""
    p = {**BASE61, "PHY1": 0.0, "PHY2": 0.0, "PVY1": 0.0, "PVY2": 0.0, "RHY1": 0.0, "RHY2": 0.0}
    law = MagicFormula(**p, FITTYP=61)
    for Fz in (2500.0, 4000.0, 6500.0):
        dfz = (Fz - 4000.0) / 4000.0
        dpi = (p["INFLPRES"] - p["NOMPRES"]) / p["NOMPRES"]
        slope = float(_dfy_dg(law, 0.0, Fz))
        Kyg0 = Fz * (p["PKY6"] + p["PKY7"] * dfz) * (1 + p["PPY5"] * dpi)
        assert slope == pytest.approx(Kyg0, rel=1e-6)


def test_aligning_moment_is_trail_times_side_force_plus_residual_torque():
    law = from_tir(EXAMPLE.path)
    a = jnp.linspace(-0.2, 0.2, 41)
    o = law.evaluate(0.0, a, 4800.0, 0.0, 1.0, 20.0)
    # pure side slip, no camber: Fy' = Fy and Fx = 0 up to its shifts (s Fx is the rest)
    np.testing.assert_allclose(o.Mz, -o.trail * o.Fy + o.Mzr + o.s * o.Fx, rtol=1e-12, atol=1e-9)
    # at zero trail slip angle the trail is its peak Dt = QDZ1 R0 at the nominal load (no shift, no pressure term)
    q = dict(BASE61, QHZ1=0.0, QHZ2=0.0, INFLPRES=BASE61["NOMPRES"], QDZ6=0.0, QDZ7=0.0)
    o = MagicFormula(**q, FITTYP=61).evaluate(0.0, 0.0, 4000.0, 0.0, 1.0, 20.0)
    assert float(o.trail) == pytest.approx(q["QDZ1"] * q["UNLOADED_RADIUS"], rel=1e-14)
    # the trail shrinks with slip angle and the aligning moment turns the wheel back into the velocity
    o = MagicFormula(**q, FITTYP=61).evaluate(0.0, jnp.array([0.02, 0.1, 0.3]), 4000.0, 0.0, 1.0, 20.0)
    assert np.all(np.diff(np.asarray(o.trail)) < 0) and float(o.Mz[0]) > 0 and float(o.Fy[0]) < 0


def test_rolling_resistance_opposes_the_spin():
    law = from_tir(EXAMPLE.path)
    fwd = law.evaluate(0.0, 0.0, 4000.0, 0.0, 1.0, 15.0)
    back = law.evaluate(0.0, 0.0, 4000.0, 0.0, 1.0, -15.0)
    assert float(fwd.My) < 0 < float(back.My) and float(fwd.My) == -float(back.My)
    # QSY1 of the wheel load times R0, with the load, speed and pressure factors of MF 6.1
    p = BASE61
    vr = 15.0 / p["LONGVL"]
    want = p["UNLOADED_RADIUS"] * p["FNOMIN"] * (p["QSY1"] + p["QSY3"] * vr + p["QSY4"] * vr**4)
    want *= (p["INFLPRES"] / p["NOMPRES"]) ** p["QSY8"]
    assert float(fwd.My) == pytest.approx(-want, rel=1e-12)


def test_a_62_file_with_every_section_round_trips(tmp_path):
    src = tmp_path / "mf62.tir"
    src.write_text(
        Path(EXAMPLE.path)
        .read_text()
        .replace("= 61                 $Magic Formula 6.1", "= 62                 $MF 6.2")
    )
    law = from_tir(src)
    assert law.FITTYP == 62 and float(law.INFLPRES) == 230000.0 and float(law.QSX14) == 0.02
    changed = MagicFormula(**{**tir.coefficients(tir.read_tir(src)), "PPY3": -0.07, "QDZ8": -0.2}, FITTYP=62)
    out = tmp_path / "out.tir"
    to_tir(changed, out, template=tir.read_tir(src))
    back = tir.read_tir(out)
    assert tir.fittyp(back) == 62
    assert tir.coefficients(back) == {k: float(getattr(changed, k)) for k in tir.SECTIONS}
    # every section of the file is there in order, and every line that holds no coefficient is kept
    assert list(back.sections) == list(tir.read_tir(src).sections)
    kept = [
        ln for ln in src.read_text().splitlines() if not (m := tir._LINE.match(ln)) or m.group(1) not in tir.SECTIONS
    ]
    lines = out.read_text().splitlines()
    assert [ln for ln in lines if ln in set(kept)] == kept
    # no template: a minimal file of the law's version that reads back the same
    bare = tmp_path / "bare.tir"
    to_tir(changed, bare)
    assert tir.fittyp(tir.read_tir(bare)) == 62 and tir.coefficients(tir.read_tir(bare)) == tir.coefficients(back)
    # every coefficient of the law has a section, and the file sets every one that MF 6.1 reads (PHY3 is 5.2's)
    assert tuple(tir.SECTIONS) == numeric_fields(MagicFormula)
    assert set(tir.SECTIONS) - {k for entries in EXAMPLE.sections.values() for k in entries} == {"PHY3"}


def test_the_example_file_reads_silently_and_a_bad_version_is_named(tmp_path):
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        law = from_tir(EXAMPLE.path)
    assert law.FITTYP == 61 and law.mf61
    with pytest.raises(ValueError, match=r"MagicFormula.FITTYP = 52: must be one of 6 \(MF 5.2\)"):
        MagicFormula(FITTYP=52)
    # an MF 5.2 law leaves the MF 6.1 terms out: one set away from neutral is an error, not ignored
    with pytest.raises(ValueError, match=r"MagicFormula.PPY3 = -0.08: an MF 6.1 coefficient, which FITTYP = 6"):
        MagicFormula(PPY3=-0.08)
    with pytest.raises(ValueError, match=r"MagicFormula.PPX1 = -0.35: .* set FITTYP = 61 \(or PPX1 = 0.0\)"):
        MagicFormula(**tir.coefficients(EXAMPLE), FITTYP=6)


def test_gradients_wrt_the_new_coefficients_match_finite_differences():
    names = (
        "PPX1",
        "PPX3",
        "PPY1",
        "PPY3",
        "PPY5",
        "PKY4",
        "PKY5",
        "PKY6",
        "PKY7",
        "PEY5",
        "RBX3",
        "RBY4",
        "INFLPRES",
        "LMUV",
        "QBZ1",
        "QCZ1",
        "QDZ1",
        "QDZ8",
        "QEZ1",
        "QHZ3",
        "SSZ2",
        "PPZ1",
        "QSX2",
        "QSX4",
        "QSY1",
        "QSY7",
        "QSY8",
    )
    p = dict(BASE61, LMUV=0.1)

    def total(x):
        law = MagicFormula(**dict(p, **dict(zip(names, x))), FITTYP=61)
        o = law.evaluate(0.06, -0.07, 5200.0, 0.04, 1.0, 18.0)
        return o.Fx + 0.7 * o.Fy + 30.0 * o.Mz + 10.0 * o.Mx + 40.0 * o.My

    x0 = jnp.asarray([p[n] for n in names])
    g = jax.jit(jax.grad(total))(x0)
    total = jax.jit(total)
    for i, n in enumerate(names):
        h = 1e-6 * max(1.0, abs(float(x0[i])))
        e = jnp.zeros_like(x0).at[i].set(h)
        fd = (total(x0 + e) - total(x0 - e)) / (2 * h)
        assert float(g[i]) == pytest.approx(float(fd), rel=2e-6, abs=1e-6), n
        assert abs(float(g[i])) > 1e-6, n  # every one of them enters

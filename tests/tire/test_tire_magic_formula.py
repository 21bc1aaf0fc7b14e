"""The Magic Formula against an independent evaluation of the published MF 5.2 equations, its limits and gradients.

`reference` below is written from the equations (Pacejka, Tire and Vehicle Dynamics, 3rd ed., 4.3.2,
and the MF 5.2 TYDEX property-file definition as MFeval evaluates it), scalar by scalar with Python's
math module, separately from jaxwheel/tire/magic_formula.py. Not implemented, so not evaluated here: the
aligning moment Mz, turn slip, inflation pressure (PPX*, PPY*), the MF 6.1 camber stiffness (PKY4..7)
and relaxation lengths.
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxwheel.tire.magic_formula import MagicFormula

# A published-style MF 5.2 passenger-car set (the magnitudes of Pacejka's 205/60R15 example in TYDEX
# signs), with every shift, camber and combined-slip term switched on so each one is exercised.
PUBLISHED = dict(
    FNOMIN=4000.0,
    LFZO=1.0,
    PCX1=1.65,
    PDX1=1.0,
    PDX2=-0.1,
    PDX3=2.0,
    PEX1=-0.5,
    PEX2=0.3,
    PEX3=0.1,
    PEX4=0.05,
    PKX1=21.69,
    PKX2=13.774,
    PKX3=-0.4119,
    PHX1=2.1e-4,
    PHX2=-1.1e-3,
    PVX1=1.5e-5,
    PVX2=1.0e-4,
    RBX1=13.046,
    RBX2=-9.718,
    RCX1=0.9995,
    REX1=-0.4403,
    REX2=-0.4663,
    RHX1=-9.968e-5,
    PCY1=1.338,
    PDY1=0.8785,
    PDY2=-0.06452,
    PDY3=1.5,
    PEY1=-0.8057,
    PEY2=-0.6046,
    PEY3=0.09854,
    PEY4=-6.697,
    PKY1=-15.324,
    PKY2=1.715,
    PKY3=0.3695,
    PHY1=-1.8e-3,
    PHY2=3.5e-3,
    PHY3=0.01,
    PVY1=-6.5e-3,
    PVY2=-0.0252,
    PVY3=-0.1,
    PVY4=-0.2,
    RBY1=10.622,
    RBY2=7.82,
    RBY3=2.0e-3,
    RCY1=1.0587,
    REY1=0.3148,
    REY2=4.0e-3,
    RHY1=9.0e-3,
    RHY2=-2.0e-3,
    RVY1=0.05,
    RVY2=0.02,
    RVY3=-0.3,
    RVY4=19.8,
    RVY5=1.9,
    RVY6=-10.0,
    LMUX=0.95,
    LMUY=1.05,
    LKX=1.1,
    LKY=0.9,
    LCX=1.02,
    LCY=0.98,
    LEX=1.0,
    LEY=1.03,
    LHX=1.0,
    LHY=1.0,
    LVX=1.0,
    LVY=1.0,
    LXAL=1.1,
    LYKA=0.9,
    LVYKA=1.0,
)
EPS = 1e-6


def reference(p, kappa, alpha, Fz, gamma=0.0):
    """Fx, Fy of MF 5.2 (pure slip, then the combined-slip weights), written out term by term."""
    sgn = lambda x: (x > 0) - (x < 0)
    Fz0 = p["FNOMIN"] * p["LFZO"]
    dfz = (Fz - Fz0) / Fz0
    # Fx0
    SHx = (p["PHX1"] + p["PHX2"] * dfz) * p["LHX"]
    kx = kappa + SHx
    Cx = p["PCX1"] * p["LCX"]
    mux = (p["PDX1"] + p["PDX2"] * dfz) * (1 - p["PDX3"] * gamma * gamma) * p["LMUX"]
    Dx = mux * Fz
    Ex = min(1.0, (p["PEX1"] + p["PEX2"] * dfz + p["PEX3"] * dfz * dfz) * (1 - p["PEX4"] * sgn(kx)) * p["LEX"])
    Kx = Fz * (p["PKX1"] + p["PKX2"] * dfz) * math.exp(p["PKX3"] * dfz) * p["LKX"]
    Bx = Kx / (Cx * Dx + EPS)
    SVx = Fz * (p["PVX1"] + p["PVX2"] * dfz) * p["LVX"] * p["LMUX"]
    Fx0 = Dx * math.sin(Cx * math.atan(Bx * kx - Ex * (Bx * kx - math.atan(Bx * kx)))) + SVx
    # Fy0
    SHy = (p["PHY1"] + p["PHY2"] * dfz) * p["LHY"] + p["PHY3"] * gamma
    ay = alpha + SHy
    Cy = p["PCY1"] * p["LCY"]
    muy = (p["PDY1"] + p["PDY2"] * dfz) * (1 - p["PDY3"] * gamma * gamma) * p["LMUY"]
    Dy = muy * Fz
    Ey = min(1.0, (p["PEY1"] + p["PEY2"] * dfz) * (1 - (p["PEY3"] + p["PEY4"] * gamma) * sgn(ay)) * p["LEY"])
    Ky = p["PKY1"] * Fz0 * math.sin(2 * math.atan(Fz / (p["PKY2"] * Fz0))) * (1 - p["PKY3"] * abs(gamma)) * p["LKY"]
    By = Ky / (Cy * Dy + EPS)
    SVy = Fz * ((p["PVY1"] + p["PVY2"] * dfz) * p["LVY"] + (p["PVY3"] + p["PVY4"] * dfz) * gamma) * p["LMUY"]
    Fy0 = Dy * math.sin(Cy * math.atan(By * ay - Ey * (By * ay - math.atan(By * ay)))) + SVy
    # combined: Fx = G_xa Fx0, Fy = G_yk Fy0 + SVyk
    Bxa = p["RBX1"] * math.cos(math.atan(p["RBX2"] * kappa)) * p["LXAL"]
    Cxa, Exa, SHxa = p["RCX1"], min(1.0, p["REX1"] + p["REX2"] * dfz), p["RHX1"]
    g = lambda B, C, E, x: math.cos(C * math.atan(B * x - E * (B * x - math.atan(B * x))))
    Gxa = g(Bxa, Cxa, Exa, alpha + SHxa) / g(Bxa, Cxa, Exa, SHxa)
    Byk = p["RBY1"] * math.cos(math.atan(p["RBY2"] * (alpha - p["RBY3"]))) * p["LYKA"]
    Cyk, Eyk, SHyk = p["RCY1"], min(1.0, p["REY1"] + p["REY2"] * dfz), p["RHY1"] + p["RHY2"] * dfz
    Gyk = g(Byk, Cyk, Eyk, kappa + SHyk) / g(Byk, Cyk, Eyk, SHyk)
    DVyk = muy * Fz * (p["RVY1"] + p["RVY2"] * dfz + p["RVY3"] * gamma) * math.cos(math.atan(p["RVY4"] * alpha))
    SVyk = DVyk * math.sin(p["RVY5"] * math.atan(p["RVY6"] * kappa)) * p["LVYKA"]
    return Gxa * Fx0, Gyk * Fy0 + SVyk


@pytest.fixture(scope="module")
def forces():
    return jax.jit(lambda law, k, a, fz, g: law.forces(k, a, fz, g))


def test_matches_the_published_equations(forces):
    law = MagicFormula(**PUBLISHED)
    rng = np.random.default_rng(0)
    k = rng.uniform(-0.4, 0.4, 64)
    a = rng.uniform(-0.25, 0.25, 64)
    fz = rng.uniform(1500.0, 8000.0, 64)
    g = rng.uniform(-0.06, 0.06, 64)
    fx, fy = forces(law, k, a, fz, g)
    want = np.array([reference(PUBLISHED, *map(float, args)) for args in zip(k, a, fz, g)])
    np.testing.assert_allclose(fx, want[:, 0], rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(fy, want[:, 1], rtol=1e-12, atol=1e-9)
    assert np.ptp(want[:, 0]) > 5e3 and np.ptp(want[:, 1]) > 5e3  # the sample spans the curves


def pure(**kw):
    """The published set without shifts, asymmetries and camber terms: odd pure-slip curves."""
    zero = (
        "PHX1",
        "PHX2",
        "PVX1",
        "PVX2",
        "PEX4",
        "PHY1",
        "PHY2",
        "PHY3",
        "PVY1",
        "PVY2",
        "PVY3",
        "PVY4",
        "PEY3",
        "RHX1",
        "RHY1",
        "RHY2",
        "RVY1",
        "RVY2",
        "RVY3",
        "RBY3",
    )
    return MagicFormula(**dict(PUBLISHED, **{k: 0.0 for k in zero}, **kw))


@pytest.mark.parametrize("Fz", [2000.0, 4000.0, 7000.0])
def test_pure_slip_peak_is_D_and_slope_is_BCD(Fz):
    law = pure()
    fz0, dfz = 4000.0, (Fz - 4000.0) / 4000.0
    k = jnp.linspace(0.0, 0.5, 200001)
    fx, _ = law.forces(k, 0.0, Fz)
    Dx = (PUBLISHED["PDX1"] + PUBLISHED["PDX2"] * dfz) * PUBLISHED["LMUX"] * Fz
    assert float(jnp.max(fx)) == pytest.approx(Dx, rel=1e-9)
    a = jnp.linspace(-0.5, 0.0, 200001)
    _, fy = law.forces(0.0, a, Fz)
    Dy = (PUBLISHED["PDY1"] + PUBLISHED["PDY2"] * dfz) * PUBLISHED["LMUY"] * Fz
    assert float(jnp.max(fy)) == pytest.approx(Dy, rel=1e-9)
    # slopes at zero slip: B C D = K (C D / (C D + EPS))
    Kx = Fz * (PUBLISHED["PKX1"] + PUBLISHED["PKX2"] * dfz) * math.exp(PUBLISHED["PKX3"] * dfz) * PUBLISHED["LKX"]
    Ky = PUBLISHED["PKY1"] * fz0 * math.sin(2 * math.atan(Fz / (PUBLISHED["PKY2"] * fz0))) * PUBLISHED["LKY"]
    sx = jax.grad(lambda k: law.forces(k, 0.0, Fz)[0])(0.0)
    sy = jax.grad(lambda a: law.forces(0.0, a, Fz)[1])(0.0)
    assert float(sx) == pytest.approx(Kx, rel=1e-9)
    assert float(sy) == pytest.approx(Ky, rel=1e-9)


def test_combined_reduces_to_pure_and_symmetries(forces):
    law = pure()
    k = np.linspace(-0.3, 0.3, 13)
    fx_pure, fy_k = forces(law, k, 0.0 * k, 5000.0 + 0 * k, 0 * k)
    a = np.linspace(-0.2, 0.2, 13)
    fx_a, fy_pure = forces(law, 0 * a, a, 5000.0 + 0 * a, 0 * a)
    # with the other slip zero the weights are 1 and the kappa-induced side force is 0 (RVY1..3 = 0)
    ref = np.array(
        [
            reference(dict(PUBLISHED, PHX1=0, PHX2=0, PVX1=0, PVX2=0, PEX4=0, RHX1=0), float(kk), 0.0, 5000.0)[0]
            for kk in k
        ]
    )
    np.testing.assert_allclose(fx_pure, ref, rtol=1e-12)
    np.testing.assert_allclose(fy_k, 0.0, atol=1e-9)
    np.testing.assert_allclose(fx_a, 0.0, atol=1e-9)
    # odd in each slip, and combined: Fx(k, -a) = Fx(k, a), Fy(-k, a) = Fy(k, a)
    np.testing.assert_allclose(fx_pure, -fx_pure[::-1], rtol=1e-12)
    np.testing.assert_allclose(fy_pure, -fy_pure[::-1], rtol=1e-12)
    kk, aa = np.meshgrid(k, a)
    fz = 5000.0 + 0 * kk
    fx1, fy1 = forces(law, kk, aa, fz, 0 * kk)
    fx2, fy2 = forces(law, kk, -aa, fz, 0 * kk)
    fx3, fy3 = forces(law, -kk, aa, fz, 0 * kk)
    np.testing.assert_allclose(fx1, fx2, rtol=1e-12)
    np.testing.assert_allclose(fy1, -fy2, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(fy1, fy3, rtol=1e-12)
    np.testing.assert_allclose(fx1, -fx3, rtol=1e-12, atol=1e-9)
    # combined slip shrinks both forces (inside the friction ellipse of the pure curves)
    assert np.all(np.abs(fx1) <= np.abs(forces(law, kk, 0 * aa, fz, 0 * kk)[0]) + 1e-9)


def test_no_load_sensitivity_gives_a_load_independent_normalised_curve(forces):
    law = pure(PDX2=0.0, PEX2=0.0, PEX3=0.0, PKX2=0.0, PKX3=0.0, PDY2=0.0, PEY2=0.0, REX2=0.0, REY2=0.0)
    k = np.linspace(-0.4, 0.4, 21)
    fx_a, _ = forces(law, k, 0.0 * k, 2000.0 + 0 * k, 0 * k)
    fx_b, _ = forces(law, k, 0.0 * k, 7000.0 + 0 * k, 0 * k)
    np.testing.assert_allclose(fx_a / 2000.0, fx_b / 7000.0, rtol=1e-8)
    # the full set is load sensitive: the normalised peak falls with load (PDX2 < 0)
    fx_c, _ = forces(pure(), k, 0 * k, 2000.0 + 0 * k, 0 * k)
    fx_d, _ = forces(pure(), k, 0 * k, 7000.0 + 0 * k, 0 * k)
    assert np.max(fx_c) / 2000.0 > np.max(fx_d) / 7000.0 * 1.05


def test_force_gradients_match_finite_differences():
    names = ("PDX1", "PKX1", "PEX1", "PCX1", "PDY1", "PKY1", "PEY1", "PCY1", "PDX2", "RBX1", "RBY1", "PKY2")
    k, a, fz = 0.07, -0.05, 5200.0

    def total(x):
        law = MagicFormula(**dict(PUBLISHED, **dict(zip(names, x))))
        fx, fy = law.forces(k, a, fz, 0.02)
        return fx + 0.7 * fy

    x0 = jnp.asarray([PUBLISHED[n] for n in names])
    g = jax.grad(total)(x0)
    for i in range(len(names)):
        h = 1e-6 * max(1.0, abs(float(x0[i])))
        e = jnp.zeros_like(x0).at[i].set(h)
        fd = (total(x0 + e) - total(x0 - e)) / (2 * h)
        assert float(g[i]) == pytest.approx(float(fd), rel=1e-6, abs=1e-6), names[i]
    assert np.all(np.abs(np.asarray(g)) > 0)


def test_standstill_is_well_posed():
    from jaxwheel.tire.base import ContactSlip

    law = MagicFormula()
    # at rest, no slip: no force, finite gradients
    slip = lambda vs, vl: ContactSlip(vs, 0.0, 0.0, vl, 3000.0, 0.0, 1.0)
    r = law.response(slip(0.0, 0.0))
    assert float(r.mu) == 0.0
    g = jax.grad(lambda vs: law.response(slip(vs, 0.0)).long)(0.0)
    # kappa = -v_slip_long / (VXLOW / 2) at standstill: a finite slip damping
    assert np.isfinite(float(g)) and float(g) > 0
    # above VXLOW the denominator is |v_long| exactly
    kappa, _ = law.slip(slip(-0.5, 10.0))
    assert float(kappa) == 0.05


def test_bounds_are_checked_at_construction():
    with pytest.raises(ValueError, match="FNOMIN"):
        MagicFormula(FNOMIN=-1.0)
    import jaxwheel as jw

    with pytest.raises(ValueError, match="elastic_contact = true"):
        jw.SlipWheelJoint(law=MagicFormula())


def test_the_triple_s_slip_curve_figure_refuses_another_law():
    import jaxwheel as jw
    from jaxwheel.viz.plots import slip_parameters

    with pytest.raises(ValueError, match="this tire's law is MagicFormula"):
        slip_parameters({"tire.type": "MagicFormula", "joint.mu_A": 1.0})  # a stored run's parameters
    with pytest.raises(ValueError, match="this tire's law is MagicFormula"):
        slip_parameters(jw.SlipWheelJoint(elastic_contact=True, law=MagicFormula()))
    assert slip_parameters({"joint.mu_A": 0.9})["mu_A"] == 0.9

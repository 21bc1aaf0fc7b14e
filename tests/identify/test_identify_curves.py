"""Steady-state slip-curve tables: the law against the simulator, reading, fits, and mixed fits."""

import numpy as np
import pytest

import jaxwheel as jw
from jaxwheel import identify as idf
from jaxwheel.identify import synthetic as syn
from jaxwheel.identify.curves import read_slip_curve, steady_f_long, write_slip_curve
from jaxwheel.identify.fit import fit_global

SIX = ("mu_A", "mu_S", "sAdhesion", "sSlide", "vAdhesion_min", "vSlide_min")
TRUTH = {k: syn.TRUTH[k] for k in SIX}
BASE = syn.reference_wheel(mu_A=0.8, mu_S=0.5, sAdhesion=0.04, sSlide=0.12, vAdhesion_min=0.04, vSlide_min=0.1)


def test_steady_law_matches_the_simulators_friction_output():
    """steady_f_long is the simulator's f_long at the same slip and rolling speed: a wheel launched
    at 3 m/s without spin slides (v_slip_long = v_0 . e_long - radius w ...), and the simulated f_long
    equals the steady-state law evaluated at the simulated v_slip_long, w_roll and f_n."""
    wheel = syn.reference_wheel()
    tr = jw.simulate(
        wheel,
        jw.initial_state(wheel, vx=3.0, der_angles=(0.0, -4.0, 0.0)),
        np.linspace(0, 0.3, 31),
        outputs=("v_slip_long", "w_roll", "f_n", "f_long", "v_slip_lat"),
    )
    assert np.max(np.abs(np.asarray(tr.v_slip_lat))) < 1e-9
    j = wheel.joint
    joint = {k: float(getattr(j, k)) for k in SIX + ("radius", "v_small")}
    f = np.asarray(steady_f_long(joint, np.asarray(tr.v_slip_long), np.asarray(tr.w_roll), np.asarray(tr.f_n)))
    np.testing.assert_allclose(f, np.asarray(tr.f_long), rtol=1e-10, atol=1e-12)
    assert np.ptp(np.asarray(tr.f_long)) > 1.0  # the run crosses from sliding toward adhesion


def _fit(curves, names=SIX, base=BASE, noise_known=True):
    param = idf.Parametrisation(names, idf.base_values(base))
    pb = idf.Problem.build(base, [], param, curves=curves)
    guess = param.unconstrained({k: v for k, v in idf.base_values(base).items() if k in names}, margin=1e-3)
    return fit_global(pb, guess[None], samples=256, best=3, seed=0, steps=60, known_noise=noise_known)


def test_several_speeds_identify_the_slip_fractions_apart_from_the_minima():
    """vAdhesion = max(vAdhesion_min, sAdhesion radius |w_roll|): at 0.5 m/s rolling speed the
    minima set the thresholds, at 3 and 6 m/s the fractions. A table at one high speed leaves the
    minima unidentified, one at a low speed the fractions; tables at four speeds identify all six,
    every one within 3 standard errors of the truth (1 % noise)."""
    several = _fit([syn.slip_curve_table((0.5, 1.5, 3.0, 6.0), noise=0.01, seed=1)])
    u = several.uncertainty
    assert all(u.identifiable), u.reasons
    for k, n in enumerate(SIX):
        assert abs(several.fitted[n] - TRUTH[n]) < 3 * u.se[k], (n, several.fitted[n], u.se[k])
        assert u.se[k] < 0.05 * TRUTH[n]
    high = _fit([syn.slip_curve_table((3.0,), noise=0.01, seed=1)]).uncertainty
    low = _fit([syn.slip_curve_table((0.5,), noise=0.01, seed=1)]).uncertainty
    flags = lambda u: dict(zip(SIX, u.identifiable))
    assert flags(high) == {**dict.fromkeys(SIX, True), "vAdhesion_min": False, "vSlide_min": False}, high.reasons
    assert flags(low) == {**dict.fromkeys(SIX, True), "sAdhesion": False, "sSlide": False}, low.reasons
    assert "no sensitivity" in high.reasons[SIX.index("vSlide_min")]


def test_slip_curve_fit_of_mu_from_slip_ratio_file(tmp_path):
    """A table given as slip ratio, centre speed and mu (= f_long / f_n) fits like one in
    v_slip_long and f_long: noise-free, the four slip-law parameters come back to 1e-6."""
    t = syn.slip_curve_table((1.0, 2.0, 4.0), signal="mu")
    v0 = np.abs(t.w_roll) * 0.3 + 0.5  # any centre speed: slip_ratio = v_slip_long / v_0_x
    path = tmp_path / "rig.csv"
    cols = ["slip_ratio", "v_0_x", "w_roll", "f_n", "mu"]
    rows = np.column_stack([t.v_slip_long / v0, v0, t.w_roll, t.f_n, t.values["mu"]])
    path.write_text(",".join(cols) + "\n" + "\n".join(",".join(repr(float(x)) for x in r) for r in rows) + "\n")
    c = read_slip_curve(path, name="rig")
    np.testing.assert_allclose(c.v_slip_long, t.v_slip_long, rtol=1e-12)
    four = ("mu_A", "mu_S", "sAdhesion", "sSlide")
    res = _fit([c], names=four, noise_known=False)
    for n in four:
        assert res.fitted[n] == pytest.approx(TRUTH[n], rel=1e-6), n


@pytest.mark.parametrize(
    "text, match",
    [
        ("v_slip_long,w_roll,f_n\n0.1,10,20\n0.2,10,20\n", r"row 1: no measured column"),
        ("slip_ratio,w_roll,f_n,f_long\n0.1,10,20,1\n0.2,10,20,1\n", r"row 1: missing column\(s\) v_0_x"),
        ("v_slip_long,w_roll,f_n,f_lng\n0.1,10,20,1\n", r"row 1, column 'f_lng': unknown slip-curve column"),
        ("v_slip_long,w_roll,f_n,f_long\n0.1,10,20,1\n0.2,,20,1\n", r"row 3, column 'w_roll': missing value"),
        ("v_slip_long,w_roll,f_n,f_long\n0.1,10,20,1\n0.2,10,x,1\n", r"row 3, column 'f_n': 'x' is not a number"),
        ("v_slip_long,w_roll,f_n,f_long\n0.1,10,20,1\n0.2,10,-1,1\n", r"row 3, column 'f_n': -1.0 must be > 0"),
    ],
)
def test_bad_slip_curve_files_name_the_row_and_column(tmp_path, text, match):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(ValueError, match=match) as e:
        read_slip_curve(path)
    assert str(path) in str(e.value)


def test_slip_curve_round_trip(tmp_path):
    t = syn.slip_curve_table((2.0,), noise=0.01)
    path = write_slip_curve(tmp_path / "c.csv", t.v_slip_long, t.w_roll, t.f_n, t.values)
    c = read_slip_curve(path)
    np.testing.assert_allclose(c.values["f_long"], t.values["f_long"], rtol=1e-9)
    assert c.signals == ("f_long",) and c.name == "c"


def test_mixed_fit_of_a_manoeuvre_and_a_slip_curve_table():
    """One parameter set fitted to a time-series manoeuvre (the burnout) and a rig table together
    (1 % noise on each, known, so each part is weighted by its own 1/sigma^2): all four slip-law
    parameters come back within 3 standard errors, the residual vector is the run's residuals
    followed by the table's, and both parts fit to their noise level."""
    four = ("mu_A", "mu_S", "sAdhesion", "sSlide")
    runs = syn.generate(["burnout"], noise=0.01, duration=1.0, n_samples=26, seed=4)
    table = syn.slip_curve_table((1.0, 3.0), noise=0.01, seed=5)
    base = syn.reference_wheel(mu_A=0.8, mu_S=0.5, sAdhesion=0.04, sSlide=0.12)
    param = idf.Parametrisation(
        four,
        idf.base_values(base),
        bounds={"mu_A": (0.5, 1.5), "mu_S": (0.3, 1.2), "sAdhesion": (0.02, 0.1), "sSlide": (0.06, 0.3)},
    )
    pb = idf.Problem.build(base, runs, param, curves=[table])
    assert pb.n_residuals == int(np.count_nonzero(np.asarray(pb.sqrtw))) + table.v_slip_long.size
    # the default path: a global phase (64 points here), then LM from the guess and the 2 best points
    guess = param.unconstrained({"mu_A": 1.08, "mu_S": 0.48, "sAdhesion": 0.06, "sSlide": 0.12}, margin=1e-3)
    res = fit_global(pb, guess[None], samples=64, best=2, seed=0, steps=40, known_noise=True)
    u = res.uncertainty
    for k, n in enumerate(four):
        assert abs(res.fitted[n] - TRUTH[n]) < 3 * u.se[k], (n, res.fitted[n], u.se[k])
    # the residuals: the table's part is its own closed-form misfit
    r = np.asarray(res.residuals)
    K = table.v_slip_long.size
    own = np.asarray(pb.curve_sqrtw) * (np.asarray(pb.predict_curves(res.theta)) - np.asarray(pb.curve_meas))
    np.testing.assert_allclose(r[-K:], own, rtol=1e-9, atol=1e-12)
    # both parts carry weight: with known 1 % noise each part's mean square residual is about 1
    assert 0.5 < np.mean(r[-K:] ** 2) < 2.0
    n_run = int(np.count_nonzero(np.asarray(pb.sqrtw)))
    assert 0.5 < np.sum(r[:-K] ** 2) / n_run < 2.0

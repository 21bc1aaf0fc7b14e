"""Magic Formula rig fits on the one engine (`jaxwheel.identify`: rig tables are steady-state entries of its
`Problem`): the shipped example's data, recovery without and with noise, the command, and the engine's rig
entries against the law's own closed form."""

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from jaxwheel.config import schema
from jaxwheel.config.fit import load_fit_config as load_config
from jaxwheel.identify import Problem, fit
from jaxwheel.identify.params import START_MARGIN
from jaxwheel.identify.rig import read_rig_table
from jaxwheel.tire import tir

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / "configs" / "fit_mf_rig.toml"
sys.path.insert(0, str(ROOT / "experiments"))
sys.path.insert(0, str(ROOT / "tests"))

from cli_run import cli_env, jaxwheel  # noqa: E402
from fit_mf_rig_data import rig  # noqa: E402


@pytest.fixture(scope="module")
def cfg():
    return load_config(CONFIG)


def fit_rig(cfg, tables, **kwargs):
    """(problem, result): LM from the config's start on `tables`, as `jaxwheel fit` runs it without the
    global phase."""
    pb = Problem.build(cfg.wheel, [], cfg.param, curves=tables)
    th0 = cfg.param.unconstrained(cfg.start, margin=START_MARGIN)
    return pb, fit(pb, th0[None], optimizer="lm", steps=cfg.steps, known_noise=cfg.known_noise, **kwargs)


def values(cfg, res):
    return np.array([res.fitted[n] for n in cfg.param.names])


def test_rig_entries_are_the_laws_closed_form(cfg):
    """The engine's rig prediction (the law's `response` at the rows' contact kinematics) is the Magic
    Formula's own `forces` at the rows' slip ratio, slip angle and load: two routes, one answer."""
    import jax.numpy as jnp

    table = rig(noise=0.0)
    pb = Problem.build(cfg.wheel, [], cfg.param, curves=[table])
    theta = cfg.param.unconstrained({n: cfg.truth[n] for n in cfg.param.names})
    model = np.asarray(pb.predict_curves(jnp.asarray(theta)))
    law = cfg.wheel.joint.law
    fx, fy = (np.asarray(f) for f in law.forces(table.slip_ratio, table.slip_angle, table.f_n))
    want = np.concatenate(
        [np.where(np.isfinite(table.values[s]), f, np.nan) for s, f in (("f_long", fx), ("f_lat", fy))]
    )
    ok = np.isfinite(want)
    np.testing.assert_allclose(model[ok], want[ok], rtol=1e-9, atol=1e-9 * float(law.FNOMIN))
    assert np.ptp(want[ok]) > 5000.0  # forces of several kN, both signs


def test_the_shipped_data_is_the_known_tire_with_its_noise(cfg):
    shipped = read_rig_table(ROOT / "configs" / "fit_mf_rig_data" / "rig.csv")
    made = rig()
    for s in ("f_long", "f_lat"):
        np.testing.assert_array_equal(np.isnan(shipped.values[s]), np.isnan(made.values[s]))
        np.testing.assert_allclose(shipped.values[s], made.values[s], rtol=1e-15)
    assert cfg.truth == {n: float(np.asarray(getattr(cfg.wheel.joint.law, n))) for n in cfg.param.names}
    assert len(cfg.param.names) == 12 and sorted(set(shipped.f_n)) == [2000.0, 4000.0, 6000.0]


def test_noise_free_data_recover_the_coefficients(cfg):
    _, res = fit_rig(cfg, [rig(noise=0.0)], rtol=1e-12, atol=1e-12)
    truth = np.array([cfg.truth[n] for n in cfg.param.names])
    assert res.iterations[res.best] < cfg.steps  # converged
    start = np.array([cfg.start[n] for n in cfg.param.names])
    assert np.all(np.abs(start / truth - 1) > 0.1)
    np.testing.assert_allclose(values(cfg, res), truth, rtol=1e-9)  # the target is 1e-3


def test_noisy_data_recover_the_coefficients_within_three_standard_errors(cfg):
    pb, res = fit_rig(cfg, cfg.curves)
    truth = np.array([cfg.truth[n] for n in cfg.param.names])
    assert res.iterations[res.best] < cfg.steps  # converged
    se = res.uncertainty.se
    z = (values(cfg, res) - truth) / se
    assert np.all(np.abs(z) < 3.0), dict(zip(cfg.param.names, z))
    # the standard errors are real: chi^2 per degree of freedom near 1 for the known 40 N noise
    assert 2 * res.loss / (pb.n_residuals - len(cfg.param.names)) == pytest.approx(1.0, abs=0.25)
    assert np.all(se / np.abs(truth) < 0.25)


def test_the_command_writes_the_tir_file_and_the_json(tmp_path):
    r = jaxwheel(cli_env(tmp_path / "cache"), "fit", CONFIG, "--output-dir", tmp_path / "out", "--no-progress")
    assert r.returncode == 0, r.stderr
    assert "PKY1" in r.stdout and "converged" in r.stdout
    # the same summary as every fit: the best loss, the error against the truth, the figures
    assert "best loss" in r.stdout and "error %" in r.stdout and "global phase" in r.stdout
    doc = json.loads((tmp_path / "out" / "fit_mf_rig.json").read_text())
    written = tir.coefficients(tir.read_tir(tmp_path / "out" / "fit_mf_rig.tir"))
    assert set(doc["parameters"]) == set(load_config(CONFIG).param.names)
    for n, v in doc["parameters"].items():
        assert written[n] == v["fitted"]
        assert 0 < v["std_err"] < 0.25 * abs(v["true"])
    # the template's other lines are kept: its unknown sections and keys
    text = (tmp_path / "out" / "fit_mf_rig.tir").read_text()
    assert "QBZ1" in text and "{radial width}" in text


@pytest.mark.parametrize(
    "edit, match",
    [
        (('"PKY2"]', '"PKY9"]'), r"\[fit\] parameters: 'PKY9' is not a coefficient of the 'magic_formula' law"),
        (('name = "rig"', 'name = "rig"\nkind = "bogus"'), r"kind = 'bogus': a 'magic_formula' fit reads rig tables"),
        (
            ('name = "rig"', 'name = "rig"\nkind = "time_series"'),
            r"time-series runs of a 'magic_formula' fit need \[joint\] elastic_contact = true",
        ),
        (('name = "rig"', 'name = "rig"\nwindow = [0.0, 1.0]'), r"unknown key\(s\) window; a rig table takes"),
        (("steps = 200", "steps = 200\noptimizer = 'adam'"), r"\[fit\] optimizer: not used by a rig fit"),
        (('law = "magic_formula"', 'law = "pacejka"'), r"\[fit\] law = 'pacejka': a rig fit takes"),
        (("[tire]", "[joint]\nmu_A = 0.9\n[tire]"), r"\[joint\] does not apply to a rig fit"),
    ],
)
def test_bad_rig_fit_configs_fail_before_jax(tmp_path, edit, match):
    text = CONFIG.read_text().replace(*edit)
    p = tmp_path / "fit.toml"
    p.write_text(text.replace('tir = "tires/', f'tir = "{ROOT}/configs/tires/'))
    with pytest.raises(ValueError, match=match):
        schema.check(p, "fit")


def test_rig_tables_with_mz_and_pressure_columns_fit_the_moment_and_pressure_coefficients(tmp_path):
    """Mz and pressure columns (issue 34): noise-free Mz sweeps at two loads and Fy sweeps at two pressures from
    the MF 6.1 example tire recover QBZ1, QDZ1 (the trail's slope and peak) and PPY3 (mu_y's pressure
    sensitivity) from 20 % off, through the config, the CSV reader and the one engine."""
    import equinox as eqx
    import jax.numpy as jnp

    from jaxwheel.identify.rig import RIG_SPEED, RigTable, write_rig_csv
    from jaxwheel.tire.magic_formula import from_tir

    tirfile = ROOT / "configs" / "tires" / "passenger_mf61.tir"
    law = from_tir(tirfile)
    alpha = np.linspace(-0.15, 0.15, 13)
    rows = [(fz, p, kind) for fz in (3000.0, 5500.0) for p, kind in ((None, "Mz"),)] + [
        (4000.0, p, "f_lat") for p in (180000.0, 260000.0)
    ]
    cols = {k: [] for k in ("slip_ratio", "slip_angle", "f_n", "pressure", "f_long", "f_lat", "Mz")}
    for fz, p, kind in rows:
        m = law if p is None else eqx.tree_at(lambda m: m.INFLPRES, law, p)
        out = m.evaluate(np.zeros_like(alpha), alpha, np.full_like(alpha, fz), 0.0, 1.0, RIG_SPEED)
        nan = np.full_like(alpha, np.nan)
        for k, v in (("slip_ratio", 0 * alpha), ("slip_angle", alpha), ("f_n", np.full_like(alpha, fz))):
            cols[k].append(v)
        cols["pressure"].append(nan if p is None else np.full_like(alpha, p))
        cols["f_long"].append(nan)
        cols["f_lat"].append(np.asarray(out.Fy) if kind == "f_lat" else nan)
        cols["Mz"].append(np.asarray(out.Mz) if kind == "Mz" else nan)
    c = {k: np.concatenate(v) for k, v in cols.items()}
    table = RigTable(
        "mz",
        c["slip_ratio"],
        c["slip_angle"],
        c["f_n"],
        0 * c["f_n"],
        {s: c[s] for s in ("f_long", "f_lat", "Mz")},
        pressure=c["pressure"],
    )
    write_rig_csv(table, tmp_path / "rig.csv")
    truth = {n: float(getattr(law, n)) for n in ("QBZ1", "QDZ1", "PPY3")}
    start = "\n".join(f"{n} = {1.2 * v!r}" for n, v in truth.items())
    (tmp_path / "fit.toml").write_text(
        f'[fit]\nlaw = "magic_formula"\nparameters = ["QBZ1", "QDZ1", "PPY3"]\nsteps = 60\n[fit.start]\n{start}\n'
        f'[tire]\ntir = "{tirfile}"\n[[runs]]\nname = "rig"\nfile = "rig.csv"\nsignals = ["f_lat", "Mz"]\n'
        "sigma = { f_lat = 10.0, Mz = 0.5 }\n"
    )
    cfg = load_config(tmp_path / "fit.toml")
    assert cfg.curves[0].pressure is not None and cfg.curves[0].signals == ("f_lat", "Mz")
    pb, res = fit_rig(cfg, cfg.curves, rtol=1e-12, atol=1e-12)
    assert res.iterations[res.best] < cfg.steps
    np.testing.assert_allclose(values(cfg, res), [truth[n] for n in cfg.param.names], rtol=1e-7)
    # the engine's Mz entries are the law's own moment at each row (two routes, one answer)
    model = np.asarray(pb.predict_curves(jnp.asarray(cfg.param.unconstrained(truth))))
    want = np.concatenate([c["f_lat"], c["Mz"]])
    ok = np.isfinite(want)
    np.testing.assert_allclose(model[ok], want[ok], rtol=1e-10, atol=1e-9)
    from jaxwheel.viz.fit import plot_rig_fit  # the fit figure draws the Mz panel and the pressures apart

    assert plot_rig_fit(cfg.curves[0], model, tmp_path / "rig.png").stat().st_size > 0
    with pytest.raises(ValueError, match=r"a rig table has a pressure column, and the slip law has no pressure"):
        Problem.build(
            eqx.tree_at(lambda w: w.joint.law, cfg.wheel, from_tir(ROOT / "configs" / "tires" / "passenger_mf52.tir")),
            [],
            cfg.param,
            curves=cfg.curves,
        )

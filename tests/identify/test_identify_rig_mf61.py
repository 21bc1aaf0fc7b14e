"""The shipped MF 6.1 rig fit (configs/fit_mf61_rig.toml, issue 34): rig tables with pressure and Mz columns fit
the pressure coefficients PPX1, PPY1 and the aligning moment's QBZ1, QCZ1, QDZ1 with the forces' PDX1, PKX1,
PDY1, PKY1 through `jaxwheel fit`, and recover the truth within the standard errors."""

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from jaxwheel.config.fit import load_fit_config
from jaxwheel.identify import Problem, fit
from jaxwheel.identify.params import START_MARGIN
from jaxwheel.identify.rig import read_rig_table
from jaxwheel.tire import tir

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / "configs" / "fit_mf61_rig.toml"
sys.path.insert(0, str(ROOT / "experiments"))
sys.path.insert(0, str(ROOT / "tests"))

from cli_run import cli_env, jaxwheel  # noqa: E402
from fit_mf61_rig_data import PRESSURES, rig  # noqa: E402


@pytest.fixture(scope="module")
def cfg():
    return load_fit_config(CONFIG)


def test_the_shipped_data_is_the_known_tire_at_two_pressures_with_its_noise(cfg):
    shipped = read_rig_table(ROOT / "configs" / "fit_mf61_rig_data" / "rig.csv")
    made = rig()
    for s in ("f_long", "f_lat", "Mz"):
        np.testing.assert_array_equal(np.isnan(shipped.values[s]), np.isnan(made.values[s]))
        np.testing.assert_allclose(shipped.values[s], made.values[s], rtol=1e-15)
    np.testing.assert_array_equal(shipped.pressure, made.pressure)
    assert sorted(set(shipped.pressure)) == list(PRESSURES)
    law = cfg.wheel.joint.law
    assert cfg.truth == {n: float(np.asarray(getattr(law, n))) for n in cfg.param.names}
    # the pressures sit either side of NOMPRES, so dpi = (p - NOMPRES) / NOMPRES = -0.18 and +0.18 separate
    # PPX1 (Kxk ~ PKX1 (1 + PPX1 dpi + PPX2 dpi^2)) from PKX1
    dpi = (np.array(PRESSURES) - float(law.NOMPRES)) / float(law.NOMPRES)
    np.testing.assert_allclose(dpi, [-2 / 11, 2 / 11], rtol=1e-12)
    # the cornering rows measure Fy and Mz at once, the braking/driving rows Fx
    assert np.all(np.isfinite(shipped.values["f_lat"]) == np.isfinite(shipped.values["Mz"]))
    assert np.all(np.isfinite(shipped.values["f_lat"]) != np.isfinite(shipped.values["f_long"]))


def test_noise_free_tables_recover_the_pressure_and_moment_coefficients(cfg):
    pb = Problem.build(cfg.wheel, [], cfg.param, curves=[rig(noise=False)])
    th0 = cfg.param.unconstrained(cfg.start, margin=START_MARGIN)
    res = fit(pb, th0[None], optimizer="lm", steps=cfg.steps, rtol=1e-12, atol=1e-12)
    truth = np.array([cfg.truth[n] for n in cfg.param.names])
    start = np.array([cfg.start[n] for n in cfg.param.names])
    assert np.all(np.abs(start / truth - 1) > 0.1)  # 15 % off
    assert res.iterations[res.best] < cfg.steps
    np.testing.assert_allclose([res.fitted[n] for n in cfg.param.names], truth, rtol=1e-8)


def test_the_command_fits_ppx1_ppy1_and_the_trail_within_their_standard_errors(tmp_path, cfg):
    r = jaxwheel(cli_env(tmp_path / "cache"), "fit", CONFIG, "--output-dir", tmp_path / "out", "--no-progress")
    assert r.returncode == 0, r.stderr
    assert "converged" in r.stdout and "PPY1" in r.stdout and "QDZ1" in r.stdout
    doc = json.loads((tmp_path / "out" / "fit_mf61_rig.json").read_text())
    assert set(doc["parameters"]) == set(cfg.param.names)
    z = {}
    for n, v in doc["parameters"].items():
        assert v["true"] == cfg.truth[n]
        assert 0 < v["std_err"] < 0.1 * abs(v["true"]), (n, v)
        z[n] = (v["fitted"] - v["true"]) / v["std_err"]
    assert all(abs(x) < 3.0 for x in z.values()), z
    # the 9 standard errors are real: chi^2 per degree of freedom near 1 for the known noise (252 samples)
    assert 2 * doc["loss"] / (252 - 9) == pytest.approx(1.0, abs=0.2)
    # the written .tir file carries the fitted values, the template's other coefficients unchanged
    written = tir.coefficients(tir.read_tir(tmp_path / "out" / "fit_mf61_rig.tir"))
    template = tir.coefficients(tir.read_tir(ROOT / "configs" / "tires" / "passenger_mf61.tir"))
    for n, v in doc["parameters"].items():
        assert written[n] == v["fitted"]
    assert written["QEZ1"] == template["QEZ1"] and written["PPX2"] == template["PPX2"]
    assert tir.fittyp(tir.read_tir(tmp_path / "out" / "fit_mf61_rig.tir")) == 61

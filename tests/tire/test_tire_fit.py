"""Magic Formula rig fits: the shipped example's data, recovery without and with noise, the command."""

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from jaxwheel.config import schema
from jaxwheel.tire import tir
from jaxwheel.tire.fit import fit_rig, load_config, read_rig_table

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / "configs" / "fit_mf_rig.toml"
sys.path.insert(0, str(ROOT / "experiments"))
sys.path.insert(0, str(ROOT / "tests"))

from cli_run import cli_env, jaxwheel  # noqa: E402
from fit_mf_rig_data import rig  # noqa: E402


@pytest.fixture(scope="module")
def cfg():
    return load_config(CONFIG)


def test_the_shipped_data_is_the_known_tire_with_its_noise(cfg):
    shipped = read_rig_table(ROOT / "configs" / "fit_mf_rig_data" / "rig.csv")
    made = rig()
    for s in ("f_long", "f_lat"):
        np.testing.assert_array_equal(np.isnan(shipped.values[s]), np.isnan(made.values[s]))
        np.testing.assert_allclose(shipped.values[s], made.values[s], rtol=1e-15)
    assert cfg.truth == {n: float(np.asarray(getattr(cfg.base, n))) for n in cfg.names}
    assert len(cfg.names) == 12 and sorted(set(shipped.f_n)) == [2000.0, 4000.0, 6000.0]


def test_noise_free_data_recover_the_coefficients(cfg):
    res = fit_rig(cfg.base, cfg.names, [rig(noise=0.0)], cfg.start, max_steps=cfg.steps)
    truth = np.array([cfg.truth[n] for n in cfg.names])
    assert res.converged
    start = np.array([cfg.start[n] for n in cfg.names])
    assert np.all(np.abs(start / truth - 1) > 0.1)
    np.testing.assert_allclose(res.values, truth, rtol=1e-9)  # the target is 1e-3; it reaches ~1e-14


def test_noisy_data_recover_the_coefficients_within_three_standard_errors(cfg):
    res = fit_rig(cfg.base, cfg.names, cfg.tables, cfg.start, max_steps=cfg.steps, known_noise=cfg.known_noise)
    truth = np.array([cfg.truth[n] for n in cfg.names])
    assert res.converged
    z = (res.values - truth) / res.se
    assert np.all(np.abs(z) < 3.0), dict(zip(cfg.names, z))
    # the standard errors are real: chi^2 per degree of freedom near 1 for the known 40 N noise
    assert 2 * res.cost / (res.n_data - len(cfg.names)) == pytest.approx(1.0, abs=0.25)
    assert np.all(res.se / np.abs(truth) < 0.25)


def test_the_command_writes_the_tir_file_and_the_json(tmp_path):
    r = jaxwheel(cli_env(tmp_path / "cache"), "fit", CONFIG, "--output-dir", tmp_path / "out", "--no-progress")
    assert r.returncode == 0, r.stderr
    assert "PKY1" in r.stdout and "converged" in r.stdout
    doc = json.loads((tmp_path / "out" / "fit_mf_rig.json").read_text())
    written = tir.coefficients(tir.read_tir(tmp_path / "out" / "fit_mf_rig.tir"))
    assert set(doc["parameters"]) == set(load_config(CONFIG).names)
    for n, v in doc["parameters"].items():
        assert written[n] == v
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

"""Magic Formula fits to a wheel's measured time series, alone and weighted with a rig table (the command).

The data come from a known tire: a rig table of Fx against slip ratio at three loads, and two runs of a
1 kg elastic wheel rolling at 5.7 m/s with a small and a large slip angle, simulated at rtol = atol = 1e-11
(so the fit's own solver tolerance, 1e-9, is what limits the recovery).
"""

import json
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))

from cli_run import cli_env, jaxwheel  # noqa: E402

TRUTH = {"PDX1": 1.0, "PKX1": 20.0, "PDY1": 0.9, "PKY1": -15.0}
START = {k: 1.1 * v for k, v in TRUTH.items()}
FNOMIN = 10.0
RUNS = {  # initial states: rolling along -z at 5.7 m/s, sliding sideways along x at 0.12 and 0.6 m/s
    "drift": {"der_angles": [0.0, 19.0, 0.0], "vx": 0.12, "vz": -5.7, "y": "static"},
    "sideslip": {"der_angles": [0.0, 19.0, 0.0], "vx": 0.6, "vz": -6.0, "y": "static"},
}
SIGNALS = ("w_axis", "v_0_x", "v_0_z")


def _toml(v):
    return (
        json.dumps(v) if not isinstance(v, dict) else "{" + ", ".join(f"{k} = {_toml(x)}" for k, x in v.items()) + "}"
    )


@pytest.fixture(scope="module")
def config(tmp_path_factory):
    """A fit config (rig table + two runs, data written beside it) of the known tire."""
    import jax.numpy as jnp

    import jaxwheel as jw
    from jaxwheel.identify.data import write_csv
    from jaxwheel.identify.rig import synthetic_rig, write_rig_csv
    from jaxwheel.tire.magic_formula import MagicFormula

    d = tmp_path_factory.mktemp("mf_series")
    law = MagicFormula(FNOMIN=jnp.float64(FNOMIN), **{k: jnp.float64(v) for k, v in TRUTH.items()})
    rig = synthetic_rig(law, [5.0, 10.0, 15.0], np.linspace(-0.3, 0.3, 13), np.zeros(0))
    write_rig_csv(rig, d / "rig.csv")
    wheel = jw.SlippingWheel(joint=jw.SlipWheelJoint(elastic_contact=True, law=law))
    ts = np.linspace(0.0, 0.3, 31)
    for name, init in RUNS.items():
        tr = jw.simulate(wheel, jw.initial_state(wheel, **init), ts, rtol=1e-11, atol=1e-11)
        assert int(tr.status) == 0
        write_csv(d / f"{name}.csv", ts, {"w_axis": tr.w_axis, "v_0_x": tr.v_0[:, 0], "v_0_z": tr.v_0[:, 2]}, digits=17)
    runs = ['[[runs]]\nname = "rig"\nfile = "rig.csv"\nsignals = ["f_long"]\nsigma = { f_long = 0.1 }\nweight = 2.0\n']
    for name, init in RUNS.items():
        runs.append(
            f'[[runs]]\nname = "{name}"\nkind = "time_series"\nfile = "{name}.csv"\nsignals = {_toml(list(SIGNALS))}\n'
            f"initial = {_toml(init)}\n"
        )
    text = (
        '[fit]\nlaw = "magic_formula"\n'
        f"parameters = {_toml(list(TRUTH))}\nsteps = 60\n"
        # noise-free data: LM's termination test far below the residuals (~1e-4), and the guess alone (the
        # global phase would cost 256 pairs of solves)
        "tolerance = 1e-11\nglobal_samples = 0\nglobal_best = 0\n"
        "[fit.start]\n"
        + "".join(f"{k} = {v}\n" for k, v in START.items())
        + f"[tire]\nFNOMIN = {FNOMIN}\n[joint]\nelastic_contact = true\n[solver]\nrtol = 1e-9\natol = 1e-9\n"
        '[output]\nname = "mf_series"\n' + "\n".join(runs)
    )
    path = d / "fit.toml"
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def fitted(config, tmp_path_factory):
    out = tmp_path_factory.mktemp("out")
    r = jaxwheel(cli_env(tmp_path_factory.mktemp("cache")), "fit", config, "--output-dir", out, "--no-progress")
    return r, out


def test_the_command_fits_rig_table_and_time_series_together(fitted):
    r, out = fitted
    assert r.returncode == 0, r.stderr
    assert "2 run(s) and 1 steady-state table(s), 225 samples" in r.stdout  # 39 forces, 2 x 31 x 3 signals
    doc = json.loads((out / "mf_series.json").read_text())
    for k, v in TRUTH.items():
        assert doc["parameters"][k]["fitted"] == pytest.approx(v, rel=1e-3), k
    from jaxwheel.tire import tir

    written = tir.coefficients(tir.read_tir(out / "mf_series.tir"))
    assert written["FNOMIN"] == FNOMIN and all(written[k] == doc["parameters"][k]["fitted"] for k in TRUTH)


def test_the_lateral_coefficients_come_from_the_time_series(fitted):
    """The rig table measures Fx only: PDY1 and PKY1 are identified by the runs alone, and their standard
    errors are finite and small against their values."""
    doc = json.loads((fitted[1] / "mf_series.json").read_text())
    for k in ("PDY1", "PKY1"):
        assert 0 < doc["parameters"][k]["std_err"] < 1e-2 * abs(TRUTH[k])


@pytest.mark.parametrize(
    "edit, match",
    [
        (("elastic_contact = true", "elastic_contact = false"), r"need \[joint\] elastic_contact = true"),
        (('kind = "time_series"', 'kind = "time_series"\nwindow = [0.2, 0.1]'), r"window = \[0.2, 0.1\]"),
        (('signals = ["w_axis"', 'signals = ["f_lat"'), r"signals \['f_lat'\] are not in the data"),
        (('kind = "time_series"', 'kind = "time_series"\nweight = -1'), r"weight = -1: must be a number > 0"),
    ],
)
def test_bad_time_series_runs_fail_before_the_fit(config, tmp_path, edit, match):
    from jaxwheel.config.fit import load_fit_config as load_config

    p = tmp_path / "fit.toml"
    text = config.read_text().replace(*edit, 1)
    p.write_text(text)
    for f in config.parent.glob("*.csv"):
        (tmp_path / f.name).write_text(f.read_text())
    with pytest.raises(ValueError, match=match):
        load_config(p)

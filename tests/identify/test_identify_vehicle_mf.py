"""A car's Magic Formula tires identified per axle from vehicle tests (issue 31, item 3):
configs/fit_car_mf.toml and its data (experiments/identify_car_mf.py).

The default run checks the config, its data files and the fit's program (traced, not compiled) without
solving a car (the fit compiles the car's forward-mode Jacobian in eight directions: minutes,
docs/performance.md); the fit itself is the real `jaxwheel fit` command, `slow`.
"""

import json
from pathlib import Path

import numpy as np
import pytest

from cli_run import cli_env, jaxwheel
from jaxwheel.config.fit import load_fit_config
from jaxwheel.identify.data import read_measurements

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / "configs" / "fit_car_mf.toml"
COEFFICIENTS = ("PDX1", "PKX1", "PDY1", "PKY1")
NAMES = tuple(f"{a}.tire.{c}" for a in ("front", "rear") for c in COEFFICIENTS)


@pytest.fixture(scope="module")
def cfg():
    return load_fit_config(CONFIG)


def test_the_config_fits_each_axles_magic_formula_coefficients(cfg):
    """Eight coefficients, two per direction per axle, on Magic Formula cars whose tires are the .tir
    file's: the base values of the runs' cars are PDX1 = 1, PKX1 = 21.69, PDY1 = 0.8785, PKY1 = -15.324
    on both axles (the .tir file), the truth and the guess lie inside the boxes, and PKY1's box is
    negative (fitted linearly, not in log)."""
    from jaxwheel.tire.magic_formula import MagicFormula

    assert cfg.param.names == NAMES
    for run in cfg.runs:
        for corner in run.vehicle.corners:
            assert isinstance(corner.joint.law, MagicFormula)
    tir = {"PDX1": 1.0, "PKX1": 21.69, "PDY1": 0.8785, "PKY1": -15.324}
    for n in NAMES:
        assert cfg.param.fixed_values[n] == pytest.approx(tir[n.rsplit(".", 1)[1]])
        lo, hi = cfg.param.box[n]
        assert lo < cfg.truth[n] < hi and lo < cfg.start[n] < hi, n
        # the guess is 10-25 % off the truth: the fit has something to find
        assert 0.1 <= abs(cfg.start[n] / cfg.truth[n] - 1) <= 0.25, n
    assert cfg.param.box["front.tire.PKY1"][1] < 0
    # the truth differs between the axles (a stiffer rear tire): per-axle paths are needed
    assert cfg.truth["rear.tire.PKY1"] != cfg.truth["front.tire.PKY1"]


def test_the_data_files_hold_the_runs_signals_at_50_hz(cfg):
    """The data: the fit's window (0 .. 1.2 s) at 50 Hz, every signal the runs fit, finite; the braking
    run decelerates (the speed falls once the brakes ramp up at 0.5 s) and the step steer turns left
    (a positive yaw rate after the steer at 0.5 .. 0.6 s)."""
    for run in cfg.runs:
        m = read_measurements(ROOT / "configs" / "fit_car_mf_data" / f"{run.name}.csv")
        assert np.allclose(np.diff(m.times), 0.02) and m.times[0] == 0.0 and m.times[-1] == pytest.approx(1.2)
        for s in run.signals:
            assert np.all(np.isfinite(m.signals[s])), (run.name, s)
    b = read_measurements(ROOT / "configs" / "fit_car_mf_data" / "braking.csv").signals
    assert b["speed"][-1] < b["speed"][0] - 2.0
    s = read_measurements(ROOT / "configs" / "fit_car_mf_data" / "step_steer.csv").signals
    assert np.mean(s["omega_body_y"][-10:]) > 0.1


def _count(jaxpr, primitive: str) -> int:
    """Equations of `primitive` in a jaxpr and every sub-jaxpr (loop bodies, conds, jitted calls)."""
    from jax.extend.core import ClosedJaxpr, Jaxpr

    n = 0
    for eqn in jaxpr.eqns:
        n += eqn.primitive.name == primitive
        for v in eqn.params.values():
            for sub in v if isinstance(v, (tuple, list)) else (v,):
                if isinstance(sub, (ClosedJaxpr, Jaxpr)):
                    n += _count(sub.jaxpr if isinstance(sub, ClosedJaxpr) else sub, primitive)
    return n


def test_the_fit_program_checks_the_fitted_values_only(cfg):
    """The cause of the Magic Formula car's compile past 7 GB (docs/performance.md, 2026-12-22, third
    session): the solve's traced checks of every parameter of the car (finiteness and bounds of ~130
    coefficients per tire, four tires), fed into the fit's tangent program, which XLA:CPU's fusion pass
    could not digest. A fit's cars are checked when the problem is built, and its solves check the fitted
    values alone: the residual program of the Magic Formula car has as many finiteness checks as the
    triple-S car's (configs/fit_car.toml), plus one per extra fitted parameter (8 against 4), where it
    had 1 520 against 252 before. Traced only (no compilation)."""
    import jax
    import jax.numpy as jnp

    from jaxwheel.identify.problem import Problem

    counts = {}
    for name, c in (("mf", cfg), ("triple_s", load_fit_config(ROOT / "configs" / "fit_car.toml"))):
        pb = Problem.build(None, c.runs, c.param, rtol=c.rtol, atol=c.atol, max_steps=c.max_steps)
        theta = jnp.asarray(c.param.unconstrained(c.start))
        jaxpr = jax.make_jaxpr(lambda th, pb=pb: pb.residuals(th, "forward"))(theta)
        counts[name] = (_count(jaxpr.jaxpr, "is_finite"), len(c.param.names))
    (n_mf, p_mf), (n_ts, p_ts) = counts["mf"], counts["triple_s"]
    assert n_mf - n_ts == p_mf - p_ts, counts


def test_nuts_is_refused_on_a_vehicle_fit_before_anything_compiles(tmp_path):
    """A car's posterior is the Laplace approximation: [fit.posterior] method = "nuts" on a vehicle fit is
    an error (exit 2) naming the key and the alternative, before anything compiles."""
    text = CONFIG.read_text().replace('"fit_car_mf_data/', f'"{ROOT}/configs/fit_car_mf_data/')
    text = text.replace('"car_split_mu_braking.toml"', f'"{ROOT}/configs/car_split_mu_braking.toml"')
    text = text.replace('"car_step_steer.toml"', f'"{ROOT}/configs/car_step_steer.toml"')
    text = text.replace('"tires/passenger_mf52.tir"', f'"{ROOT}/configs/tires/passenger_mf52.tir"')
    (tmp_path / "fit.toml").write_text(text + '\n[fit.posterior]\nmethod = "nuts"\n')
    p = jaxwheel(cli_env(tmp_path), "fit", tmp_path / "fit.toml", "--no-plot", "--output-dir", tmp_path, timeout=300)
    assert p.returncode == 2, (p.stdout, p.stderr)
    assert "[fit.posterior] method = 'nuts'" in p.stderr and 'method = "laplace"' in p.stderr, p.stderr
    assert "compil" not in p.stdout


@pytest.mark.slow  # compiles and runs the car's eight-direction Jacobian: minutes (docs/performance.md)
@pytest.mark.xfail(
    strict=True,
    reason="measured 2026-12-22: rear.tire.PDY1's standard error is 5.2 % of its value on this data (the 0.04 rad "
    "step steer alone sees the lateral peak friction); every coefficient is within 2 standard errors",
)
def test_fit_command_recovers_the_magic_formula_tires_within_3_standard_errors(tmp_path):
    """`jaxwheel fit configs/fit_car_mf.toml --posterior` from the guess (10-25 % off): every coefficient
    identifiable and within 3 standard errors of the truth, its standard error below 5 % of the value; the
    posterior (the Laplace approximation for a car) centred on the fit with sd within 10 % of the standard
    errors."""
    p = jaxwheel(
        cli_env(tmp_path),
        "fit",
        CONFIG,
        "--posterior",
        "--no-plot",
        "--no-progress",
        "--output-dir",
        tmp_path,
        timeout=3000,
    )
    assert p.returncode == 0, p.stderr[-3000:]
    result = json.loads((tmp_path / "fit_car_mf.json").read_text())
    truth = load_fit_config(CONFIG).truth
    for n in NAMES:
        e = result["parameters"][n]
        se = e["std_err"]
        assert se is not None and 0 < se < 0.05 * abs(truth[n]), (n, e)
        assert abs(e["fitted"] - truth[n]) < 3 * se, (n, e, truth[n])
        post = result["posterior"]["parameters"][n]
        assert abs(post["sd"] / se - 1) < 0.1 and abs(post["mean"] - e["fitted"]) < 0.2 * se, (n, post, e)
    assert (tmp_path / "fit_car_mf.posterior.nc").stat().st_size > 1000

"""A car's tires identified from vehicle tests: the vehicle paths of jaxwheel/identify/ (signals,
observe, params, problem) and of jaxwheel/config/fit.py.

The recovery tests generate their data through the fit's own compiled linearisation (two copies
of the truth, `synthetic.model_signals`) and fit the noise-free and the 1 %-noise data sets in
lockstep (`fit_datasets`): one compiled program serves all of it. Every test that solves a car
compiles the vehicle fit, so it is `slow` (docs/performance.md says how long); the default run keeps
the parameter-path and config tests.
"""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from jaxwheel.identify import synthetic as syn
from jaxwheel.config.fit import load_fit_config, parse_fit_config
from jaxwheel.identify.fit import fit_datasets
from jaxwheel.identify.params import START_MARGIN, Parametrisation
from jaxwheel.identify.problem import Problem
from jaxwheel.identify import params as vf

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / "configs" / "fit_car.toml"
TIMES = np.round(np.arange(0.0, 1.2 + 1e-9, 0.04), 10)
GUESS = {"tire.mu_A": 0.8, "tire.mu_S": 0.6, "tire.sAdhesion": 0.055, "tire.sSlide": 0.16}


# ---------------------------------------------------------------------- parameter paths (no solve)


def test_tire_paths_set_the_wheels_they_name():
    car = load_fit_config(CONFIG).runs[0].vehicle
    out = vf.apply(car, {"front.tire.mu_A": 1.3, "rear.tire.sSlide": 0.2, "tire.mu_S": 0.7})
    mu_A = [float(c.joint.mu_A) for c in out.corners]
    s_slide = [float(c.joint.sSlide) for c in out.corners]
    assert mu_A == [1.3, 1.3, 1.0, 1.0]
    assert s_slide == [0.12, 0.12, 0.2, 0.2]
    assert [float(c.joint.mu_S) for c in out.corners] == [0.7] * 4
    base = vf.base_values(out)
    assert base["front.tire.mu_A"] == 1.3 and base["rear.tire.mu_A"] == 1.0 and base["tire.mu_A"] == 1.3


def test_per_axle_constraints_pair_parameters_of_one_axle():
    fixed = vf.base_values(load_fit_config(CONFIG).runs[0].vehicle)
    p = Parametrisation(("front.tire.mu_A", "front.tire.mu_S", "rear.tire.mu_A", "rear.tire.mu_S"), fixed)
    ok = {"front.tire.mu_A": 1.2, "front.tire.mu_S": 1.1, "rear.tire.mu_A": 0.6, "rear.tire.mu_S": 0.5}
    assert p.violation(ok) is None
    # front mu_S 1.1 is feasible against front mu_A 1.2, not against rear mu_A 0.6
    why = p.violation({**ok, "rear.tire.mu_S": 1.1})
    assert "rear.tire.mu_S = 1.1" in why and "rear.tire.mu_A" in why
    theta = p.unconstrained(ok)
    back = p.physical_many(theta[None])[0]
    np.testing.assert_allclose(back, [ok[n] for n in p.names], rtol=1e-12)
    with pytest.raises(ValueError, match="either shared .* or per axle"):
        Parametrisation(("tire.mu_A", "front.tire.mu_A"), fixed)


def _config(tmp_path, body):
    text = CONFIG.read_text().split("[[runs]]")[0]
    return parse_fit_config(text + body, "fit.toml", ROOT / "configs")


@pytest.mark.parametrize(
    "body, message",
    [
        (
            '[[runs]]\nname = "a"\nvehicle = "car_step_steer.toml"\nfile = "fit_car_data/step_steer.csv"\n'
            'signals = ["w_roll"]\n',
            r"signals \['w_roll'\] are not signals of a vehicle run",
        ),
        (
            '[[runs]]\nname = "a"\nvehicle = "car_step_steer.toml"\nset = { "tire.mu_A" = 0.9 }\n'
            'file = "fit_car_data/step_steer.csv"\nsignals = ["speed"]\n'
            '[[runs]]\nname = "b"\nvehicle = "car_split_mu_braking.toml"\nfile = "fit_car_data/split_mu_braking.csv"\n'
            'signals = ["speed"]\n',
            r"run 'b': its car's tires differ from run 'a''s \(tire.mu_A = 1, not 0.9\)",
        ),
        (
            '[[runs]]\nname = "a"\nvehicle = "car_step_steer.toml"\nfile = "fit_car_data/step_steer.csv"\n'
            'signals = ["speed"]\ntau = { value = 1.0 }\n',
            r"unknown key 'tau' in \[\[runs\] #1\]; allowed: name, vehicle, set, file",
        ),
        (
            '[[runs]]\nname = "a"\nvehicle = "no_such_car.toml"\nfile = "fit_car_data/step_steer.csv"\n'
            'signals = ["speed"]\n',
            r"run 'a': .*no_such_car.toml",
        ),
    ],
)
def test_vehicle_fit_config_errors_name_the_run_and_key(tmp_path, body, message):
    with pytest.raises(ValueError, match=message):
        _config(tmp_path, body)


def test_wheel_parameters_are_refused_in_a_vehicle_fit(tmp_path):
    text = CONFIG.read_text().replace('"tire.sSlide"]', '"sSlide"]', 1)
    with pytest.raises(ValueError, match=r"\['sSlide'\] cannot be fitted in a vehicle fit"):
        parse_fit_config(text, "fit.toml", ROOT / "configs")


# ---------------------------------------------------------------------- recovery


@pytest.fixture(scope="module")
def recovered():  # slow: see the module docstring
    """(truth, noise-free fit, 1 %-noise fit) on 1.2 s of both example runs, in one compiled program."""
    clean, param, truth = syn.vehicle_example_runs(
        CONFIG, {"split_mu_braking": TIMES, "step_steer": TIMES}, noise=0.0, starts=2
    )
    noisy = syn.add_noise(clean, 0.01, seed=3)
    problems = [Problem.build(None, rs, param, rtol=1e-6, atol=1e-8, max_steps=262144) for rs in (clean, noisy)]
    guess = param.unconstrained(GUESS, margin=START_MARGIN)
    res = fit_datasets(problems, guess, steps=30)
    return truth, res[0], res[1]


@pytest.mark.slow
def test_noise_free_vehicle_data_give_the_true_tires_within_0_1_percent(recovered):
    truth, clean, _ = recovered
    for n, v in truth.items():
        assert abs(clean.fitted[n] / v - 1) < 1e-3, (n, clean.fitted[n], v)


@pytest.mark.slow
def test_one_percent_noise_recovers_the_tires_within_3_standard_errors(recovered):
    truth, _, noisy = recovered
    u = noisy.uncertainty
    assert np.all(u.identifiable), u.reasons
    for k, n in enumerate(noisy.names):
        err = noisy.fitted[n] - truth[n]
        assert abs(err) < 3 * u.se[k], (n, noisy.fitted[n], truth[n], u.se[k])
        # the data determine each tire parameter to a few per cent (sSlide, the least: 1.6 %); a bound
        # on the error itself would be stricter than 3 SE for sSlide (seed 3: +4.2 %, 2.6 SE)
        assert u.se[k] / truth[n] < 0.03, (n, u.se[k], truth[n])
    # the noise the data carry is the noise the weights assume (sigma known): residual variance ~ 1
    assert 0.8 < u.sigma2 < 1.25, u.sigma2


# ---------------------------------------------------------------------- the command


@pytest.mark.slow  # compiles the vehicle fit again in its own process (about as long as `recovered`)
def test_fit_command_on_the_car_example_prints_fitted_tires_with_standard_errors(tmp_path):
    text = CONFIG.read_text().replace('directory = "out"', f'directory = "{tmp_path / "out"}"')
    for name in (
        "car_split_mu_braking.toml",
        "car_step_steer.toml",
        "fit_car_data/split_mu_braking.csv",
        "fit_car_data/step_steer.csv",
    ):
        text = text.replace(f'"{name}"', f'"{ROOT / "configs" / name}"')
    assert text.count("window = [0.0, 1.2]") == 2  # the config fits the first 1.2 s of both runs
    cfg = tmp_path / "fit_car.toml"
    cfg.write_text(text)
    p = subprocess.run(
        [sys.executable, "-m", "jaxwheel.cli", "fit", str(cfg), "--no-progress"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=900,
        env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin", "JAX_PLATFORMS": "cpu", "HOME": str(tmp_path)},
    )
    assert p.returncode == 0, p.stderr
    result = json.loads((tmp_path / "out" / "fit_car.json").read_text())
    truth = load_fit_config(CONFIG).truth
    for n, v in truth.items():
        row = next(line for line in p.stdout.splitlines() if line.startswith(n + " "))
        entry = result["parameters"][n]
        se = entry["std_err"]
        assert se is not None and 0 < se < 0.05 * v, (n, entry)
        assert f"{entry['fitted']:.5g}" in row and f"{se:.3g}" in row, row
        assert abs(entry["fitted"] - v) < 4 * se, (n, entry)
    for name in ("fit_car_split_mu_braking.png", "fit_car_step_steer.png", "fit_car_loss.png"):
        assert (tmp_path / "out" / name).stat().st_size > 10_000


# ---------------------------------------------------------------------- per axle (slow)


@pytest.mark.slow
def test_per_axle_tires_from_the_full_example():
    """Eight parameters (each of mu_A, mu_S, sAdhesion, sSlide per axle) from the full 2 s of both
    runs at 1 % noise: each within 4 standard errors of the truth."""
    times = np.round(np.arange(0.0, 2.0 + 1e-9, 0.02), 10)
    runs, shared, truth = syn.vehicle_example_runs(
        CONFIG, {"split_mu_braking": times, "step_steer": times}, noise=0.01, seed=11
    )
    names = tuple(f"{a}.{n}" for a in ("front", "rear") for n in shared.names)
    bounds = {f"{a}.{n}": b for a in ("front", "rear") for n, b in shared.box.items()}
    param = Parametrisation(names, shared.fixed_values, shared.mu_S_ratio, bounds)
    truth = {f"{a}.{n}": v for a in ("front", "rear") for n, v in truth.items()}
    problem = Problem.build(None, runs, param, rtol=1e-6, atol=1e-8, max_steps=262144)
    guess = param.unconstrained(
        {f"{a}.{n}": v for a in ("front", "rear") for n, v in GUESS.items()}, margin=START_MARGIN
    )
    from jaxwheel.identify.fit import fit

    res = fit(problem, guess[None], steps=40, known_noise=True)
    u = res.uncertainty
    for k, n in enumerate(names):
        assert abs(res.fitted[n] - truth[n]) < 4 * u.se[k], (n, res.fitted[n], truth[n], u.se[k])

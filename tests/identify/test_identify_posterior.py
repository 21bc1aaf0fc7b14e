"""The posterior by NUTS (jaxwheel/identify/posterior.py): calibration, agreement with the LM standard
errors, the ArviZ file, convergence on the example, and bad configs.

The cheap model is the steady-state slip-curve table (no ODE: a gradient costs microseconds), so
the calibration study can afford 50 noise seeds; the example config's time series (4 solves per
gradient) are the slow test."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from jaxwheel import identify as idf
from jaxwheel.identify import synthetic as syn
from jaxwheel.identify.posterior import PosteriorSettings, sample_posterior

ROOT = Path(__file__).resolve().parents[2]
NAMES = ("mu_A", "mu_S", "sAdhesion", "sSlide")
TRUE = np.array([syn.TRUTH[k] for k in NAMES])
BASE = syn.reference_wheel(mu_A=0.8, mu_S=0.5, sAdhesion=0.04, sSlide=0.12)
PARAM = idf.Parametrisation(NAMES, idf.base_values(BASE))
SPEEDS = (1.5, 3.0, 6.0)


def _fit(seed):
    curve = syn.slip_curve_table(SPEEDS, noise=0.01, seed=seed)
    pb = idf.Problem.build(BASE, [], PARAM, curves=[curve])
    res = idf.fit(pb, PARAM.unconstrained({k: syn.TRUTH[k] * 1.1 for k in NAMES})[None], steps=60, known_noise=True)
    return pb, res


def _sample(pb, res, **kw):
    settings = PosteriorSettings(**{"draws": 500, "warmup": 300, "chains": 2, **kw})
    return sample_posterior(pb, res.theta, res.residuals, settings, known_noise=True, jacobian=res.jacobian)


@pytest.fixture(scope="module")
def one():
    pb, res = _fit(7)
    return pb, res, _sample(pb, res)


def test_posterior_sd_agrees_with_the_lm_standard_errors(one):
    """Known noise, 1 %: the posterior is close to Gaussian, so its sd is the Gauss-Newton standard
    error within 20 %; the chains agree (R-hat), the draws are valid wheels and centred on the fit."""
    pb, res, post = one
    s = post.summary()
    assert s["divergences"] == 0 and s["chains"] == 2 and s["draws"] == 500
    for k, n in enumerate(NAMES):
        v = s["parameters"][n]
        assert abs(v["sd"] / res.uncertainty.se[k] - 1) < 0.2, (n, v["sd"], res.uncertainty.se[k])
        assert abs(v["mean"] - res.fitted[n]) < 0.3 * res.uncertainty.se[k], (n, v["mean"], res.fitted[n])
        assert v["r_hat"] < 1.02 and v["ess_bulk"] > 200, v
        assert v["q5"] < res.fitted[n] < v["q95"]
    x = post.draws.reshape(-1, len(NAMES))
    assert PARAM.constraint_violation({n: x[:, k] for k, n in enumerate(NAMES)}) == 0.0


def test_the_laplace_approximation_and_the_chains_progress(one):
    """`method = "laplace"`: independent draws of the Gaussian at the optimum, mapped onto the feasible set.
    At 1 % noise it agrees with NUTS (sd within 15 %, means within 0.3 sd) and with the Gauss-Newton
    standard errors, costs no chain, and keeps every draw a valid wheel. NUTS reports each chain's progress
    (after warmup, then every quarter of its draws) from inside the compiled chain."""
    pb, res, post = one
    lap = _sample(pb, res, method="laplace")
    s, t = lap.summary(), post.summary()
    assert s["sampler"].startswith("Laplace") and s["divergences"] == 0 and lap.draws.shape == (2, 500, 4)
    for k, n in enumerate(NAMES):
        a, b = s["parameters"][n], t["parameters"][n]
        assert abs(a["sd"] / b["sd"] - 1) < 0.15, (n, a["sd"], b["sd"])
        assert abs(a["mean"] - b["mean"]) < 0.3 * b["sd"], (n, a["mean"], b["mean"])
        assert abs(a["sd"] / res.uncertainty.se[k] - 1) < 0.1, (n, a["sd"], res.uncertainty.se[k])
    x = lap.draws.reshape(-1, len(NAMES))
    assert PARAM.constraint_violation({n: x[:, k] for k, n in enumerate(NAMES)}) == 0.0
    with pytest.raises(ValueError, match="method = 'mcmc': choose one of nuts, laplace"):
        PosteriorSettings(method="mcmc")
    seen = []
    settings = PosteriorSettings(draws=500, warmup=300, chains=2)
    again = sample_posterior(
        pb,
        res.theta,
        res.residuals,
        settings,
        known_noise=True,
        jacobian=res.jacobian,
        on_draws=lambda *a: seen.append(a),
    )
    for c in range(2):
        mine = sorted(a[1] for a in seen if a[0] == c)
        assert mine == [0, 125, 250, 375, 500], seen
    last = [a for a in seen if a[1] == 500]
    assert sorted(a[3] for a in last) == sorted(int(again.diverging[c].sum()) for c in range(2))
    np.testing.assert_array_equal(again.draws, post.draws)  # the reports change nothing


def test_posterior_file_reads_back_with_arviz(one, tmp_path):
    import arviz as az

    from jaxwheel.identify.report import parameter_units

    _, _, post = one
    path = tmp_path / "p.nc"
    post.inference_data(parameter_units(NAMES)).to_netcdf(str(path))
    idata = az.from_netcdf(str(path))
    assert {"posterior", "sample_stats"} <= set(idata.groups())
    for k, n in enumerate(NAMES):
        assert idata.posterior[n].dims == ("chain", "draw") and idata.posterior[n].shape == (2, 500)
        np.testing.assert_array_equal(idata.posterior[n].values, post.draws[:, :, k])
    assert idata.sample_stats["diverging"].dtype == bool and idata.sample_stats["diverging"].shape == (2, 500)


def test_a_prior_moves_the_posterior(one):
    """A normal prior on mu_A at 5 standard errors from the fit, as narrow as the likelihood, pulls the
    posterior mean half-way (the product of two equal Gaussians) and shrinks its sd by sqrt(2)."""
    pb, res, _ = one
    se = res.uncertainty.se[0]
    prior = idf.Prior("normal", res.fitted["mu_A"] + 5 * se, se)
    post = _sample(pb, res, priors={"mu_A": prior})
    v = post.summary()["parameters"]["mu_A"]
    assert abs((v["mean"] - res.fitted["mu_A"]) / se - 2.5) < 0.5, v
    assert abs(v["sd"] / se - 2**-0.5) < 0.15, v


@pytest.mark.slow
def test_credible_intervals_cover_the_truth_90_percent_of_the_time():
    """50 noise seeds (300-349, fixed before the first run) of the table at 1.5, 3 and 6 m/s with 1 %
    known noise: the 90 % credible intervals (5 % to 95 % quantiles) of the 4 parameters cover the
    truth in 85-95 % of the 200 cases (binomial sd 2.1 %)."""
    hits = []
    for seed in range(300, 350):
        pb, res = _fit(seed)
        post = _sample(pb, res, chains=2, draws=1000)
        s = post.summary()["parameters"]
        hits += [s[n]["q5"] <= syn.TRUTH[n] <= s[n]["q95"] for n in NAMES]
    rate = float(np.mean(hits))
    print(f"coverage of the 90 % intervals: {rate:.3f} ({sum(hits)} of {len(hits)})")
    assert 0.85 <= rate <= 0.95, rate


@pytest.mark.slow
def test_example_posterior_converges(tmp_path):
    """configs/fit_example.toml with --posterior (2 chains x 1000 draws after 1000 warmup): R-hat <= 1.01,
    bulk ESS >= 400, no divergences, sd within 20 % of the LM standard error, and the file ArviZ reads."""
    import json

    import arviz as az

    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "jaxwheel.cli",
            "fit",
            "configs/fit_example.toml",
            "--posterior",
            "--no-progress",
            "--no-plot",
            "--output-dir",
            str(tmp_path),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=3000,
    )
    assert p.returncode == 0, p.stderr[-3000:]
    r = json.loads((tmp_path / "fit_example.json").read_text())
    s = r["posterior"]
    assert s["divergences"] == 0
    for n, v in s["parameters"].items():
        assert v["r_hat"] <= 1.01 and v["ess_bulk"] >= 400, (n, v)
        assert abs(v["sd"] / r["parameters"][n]["std_err"] - 1) < 0.2, (n, v, r["parameters"][n])
    idata = az.from_netcdf(str(tmp_path / "fit_example.posterior.nc"))
    assert set(NAMES) <= set(idata.posterior.data_vars)


CONFIG = (
    (ROOT / "configs/fit_example.toml")
    .read_text()
    .replace('file = "fit_example_data/', f'file = "{ROOT}/configs/fit_example_data/')
)


@pytest.mark.parametrize(
    "extra, message",
    [
        ("[fit.posterior]\ndraws = 0\n", r"\[fit.posterior\] draws = 0: must be an integer >= 1"),
        ("[fit.posterior]\nchains = 0\n", r"\[fit.posterior\] chains = 0: must be an integer >= 1"),
        ("[fit.posterior]\nsteps = 10\n", r"unknown key 'steps'"),
        (
            "[fit.prior]\nmu_A = {cauchy = [0.9, 0.1]}\n",
            r"\[fit.prior\] mu_A: unknown prior 'cauchy'; choose one of uniform",
        ),
        (
            "[fit.prior]\nmu_A = {normal = [0.9, -0.1]}\n",
            r"\[fit.prior\] mu_A = normal\(0.9, -0.1\): needs a finite mean "
            r"and sd > 0",
        ),
    ],
)
def test_bad_posterior_config_is_an_error_before_anything_compiles(tmp_path, extra, message):
    import re

    cfg = tmp_path / "bad.toml"
    cfg.write_text(CONFIG.replace("[fit.start]", extra + "\n[fit.start]", 1))
    from jaxwheel.config.fit import load_fit_config

    with pytest.raises(ValueError, match=message):
        load_fit_config(cfg)
    if "draws" in extra:  # and the command says so, before JAX compiles anything
        p = subprocess.run(
            [sys.executable, "-m", "jaxwheel.cli", "fit", str(cfg), "--no-progress"],
            cwd=tmp_path,
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert p.returncode != 0 and re.search(message, p.stderr), p.stderr
        assert "global phase" not in p.stdout and not (tmp_path / "out").exists()

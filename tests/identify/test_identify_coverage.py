"""The posterior on data the fits' own solver did not make (issue 31, item 4).

The data of the four manoeuvres of `jaxwheel.identify.synthetic` (1 s, 51 samples, the example's
signals) are solved by another method at another tolerance: diffrax's Dopri8 (8th order, its own
7th-order interpolant at the sample times) at rtol = atol = 1e-12, against the fits' Tsit5 at
rtol = atol = 1e-8. Gaussian noise of 1 % of each signal's standard deviation is added per seed
(known noise). Each seed is fitted by Levenberg-Marquardt from the truth, then sampled by NUTS
(2 chains x 500 draws after 300 warmup, the LM covariance as the whitening); the 90 % intervals
(5 % to 95 % quantiles of the draws) of the four slip-law parameters should cover the truth in
85-95 % of the seeds. The study also reports the point estimates' z-scores against the
Gauss-Newton standard errors, the Laplace intervals, and the largest model error at the truth
(the fits' solve against the Dopri8 data, in units of the noise), which says whether the fits'
solver tolerance is small against the noise.

Slow (NUTS about a minute a seed on two free cores, 6-7 min at load 8: docs/performance.md);
`python -m pytest -s -m slow tests/identify/test_identify_coverage.py` prints the table that
docs/identification.md quotes.
"""

import dataclasses

import diffrax
import numpy as np
import pytest

from jaxwheel import identify as idf
from jaxwheel.identify import synthetic as syn
from jaxwheel.identify.posterior import PosteriorSettings, sample_posterior

NAMES = ("mu_A", "mu_S", "sAdhesion", "sSlide")
TRUTH = {k: syn.TRUTH[k] for k in NAMES}
BASE = syn.reference_wheel(mu_A=0.8, mu_S=0.6, sAdhesion=0.04, sSlide=0.12)
PARAM = idf.Parametrisation(NAMES, idf.base_values(BASE))
SEEDS = range(500, 550)
"""50 noise seeds, fixed before the study was first run."""
N_SAMPLES = 51
Z90 = 1.6448536269514722
"""The 95 % quantile of the unit normal: the Gaussian 90 % interval is the estimate +- Z90 se."""


def independent_runs():
    """The four manoeuvres solved by Dopri8 at 1e-12 (no noise)."""
    return syn.generate(n_samples=N_SAMPLES, rtol=1e-12, atol=1e-12, solver=diffrax.Dopri8())


def coverage_study(seeds, settings=None, on_seed=None):
    """{'nuts', 'laplace', 'gauss'}: (seeds, P) bool, the truth inside that 90 % interval; 'z': (seeds, P)
    (fitted - truth) / se; 'model_error': the largest |residual| at the truth on noise-free data, in noise
    standard deviations. Every seed is fitted first (the z-scores and the Gaussian intervals), then
    sampled seed by seed; `on_seed(i, row)` reports each seed's row of 'nuts' as it is done."""
    settings = settings or PosteriorSettings(draws=500, warmup=300, chains=2)
    clean = independent_runs()
    truth = np.array([TRUTH[n] for n in NAMES])
    theta_true = PARAM.unconstrained(TRUTH)
    problems = [idf.Problem.build(BASE, syn.add_noise(clean, 0.01, s), PARAM) for s in seeds]
    # the noise-free data weighted by the noise's sigmas: the residual at the truth is the model error
    exact = [dataclasses.replace(r, data=c.data) for r, c in zip(syn.add_noise(clean, 0.01, 0), clean)]
    r0, _ = idf.batch_linearise(idf.Problem.build(BASE, exact, PARAM), np.stack([theta_true] * 2))
    out: dict = {"nuts": [], "laplace": [], "gauss": [], "z": [], "model_error": float(np.max(np.abs(r0[0])))}
    fits = []
    for i in range(0, len(problems), 2):
        fits += idf.fit_datasets(problems[i : i + 2], theta_true, optimizer="lm", steps=40, known_noise=True)
    for res in fits:
        se = np.asarray(res.uncertainty.se)
        est = np.array([res.fitted[n] for n in NAMES])
        out["z"].append((est - truth) / se)
        out["gauss"].append(np.abs(est - truth) <= Z90 * se)
    for i, (pb, res) in enumerate(zip(problems, fits)):
        for method in ("laplace", "nuts"):
            s = dataclasses.replace(settings, method=method)
            post = sample_posterior(pb, res.theta, res.residuals, s, known_noise=True, jacobian=res.jacobian)
            q = post.summary()["parameters"]
            out[method].append(np.array([q[n]["q5"] <= TRUTH[n] <= q[n]["q95"] for n in NAMES]))
        if on_seed is not None:
            on_seed(i, out["nuts"][-1])
    return {k: (np.array(v) if isinstance(v, list) else v) for k, v in out.items()}


def table(study) -> str:
    z = study["z"]
    lines = [f"{'':<28}" + "".join(f"{n:>11}" for n in NAMES)]
    lines.append(f"{'NUTS seeds':<28}{len(study['nuts']):>11}")
    for label, key in (
        ("NUTS 90 % coverage", "nuts"),
        ("Laplace 90 % coverage", "laplace"),
        ("+-1.645 se coverage", "gauss"),
    ):
        lines.append(f"{label:<28}" + "".join(f"{v:>11.2f}" for v in study[key].mean(axis=0)))
    lines.append(f"{'mean z':<28}" + "".join(f"{v:>11.2f}" for v in z.mean(axis=0)))
    lines.append(f"{'sd z':<28}" + "".join(f"{v:>11.2f}" for v in z.std(axis=0, ddof=1)))
    lines.append(f"{'max |z|':<28}" + "".join(f"{v:>11.2f}" for v in np.abs(z).max(axis=0)))
    lines.append(f"seeds {len(z)}; model error at the truth {study['model_error']:.3g} noise sd")
    return "\n".join(lines)


@pytest.mark.slow
def test_posterior_covers_the_truth_on_independent_data():
    """Over the 50 seeds (200 intervals, binomial sd 2.1 %) the NUTS intervals cover the truth in 85-95 %
    of the cases; every parameter's own coverage (50 intervals, sd 4.2 %) is at least 76 % (3.3 sd below
    90 %); the z-scores have mean within 3 / sqrt(50) of 0 and sd within 30 % of 1; and the fits' model
    error at the truth is below a tenth of the noise (else the study would measure the solver, not the
    intervals)."""
    study = coverage_study(SEEDS)
    print("\n" + table(study))
    assert study["model_error"] < 0.1
    rate = study["nuts"].mean()
    assert 0.85 <= rate <= 0.95, rate
    assert np.all(study["nuts"].mean(axis=0) >= 0.76), study["nuts"].mean(axis=0)
    z = study["z"]
    assert np.all(np.abs(z.mean(axis=0)) < 3 / np.sqrt(len(z))), z.mean(axis=0)
    assert np.all(np.abs(z.std(axis=0, ddof=1) - 1) < 0.3), z.std(axis=0, ddof=1)

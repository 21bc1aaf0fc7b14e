"""Tire identification fits (jaxwheel/identify/fit.py, problem.py, uncertainty.py): recovery, coverage,
identifiability, constraints at every iterate, derivatives through the solve.

Cost: every fit here has one shape (4 runs x 51 samples x 5 signals, the four slip-law
parameters, S = 2 starts or data sets in lockstep), so the model evaluation the optimisers
call (`batch_linearise`: residuals and forward-mode Jacobian) is compiled once per session
and serves the multi-start fits, the coverage study (`fit_datasets`: one data set per
lockstep slot), the finite-difference checks and every optimiser. The fits stop early
(`fit`'s termination test) instead of running a fixed number of steps.
"""

import dataclasses

import jax.numpy as jnp
import numpy as np
import pytest

from jaxwheel import identify as idf
from jaxwheel.identify import synthetic as syn
from jaxwheel.identify.problem import jacobian, loss_and_grad, residuals

NAMES = ("mu_A", "mu_S", "sAdhesion", "sSlide")
TRUTH = {k: syn.TRUTH[k] for k in NAMES}
STEPS = 40
N_SAMPLES = 51
DURATION = 1.0
BASE = syn.reference_wheel(mu_A=0.8, mu_S=0.6, sAdhesion=0.04, sSlide=0.12)
PARAM = idf.Parametrisation(NAMES, idf.base_values(BASE))
THETA_TRUE = PARAM.unconstrained(TRUTH)
# two starts, every parameter 30 % off the truth, in both directions
FACTORS = np.array([[1.3, 1.3, 1.3, 1.3], [0.7, 0.7, 0.7, 0.7]])
STARTS = np.stack([PARAM.unconstrained({k: TRUTH[k] * f for k, f in zip(NAMES, fs)}) for fs in FACTORS])
S = len(STARTS)
COVERAGE_SEEDS = range(100, 116)
"""Noise realisations of the coverage study: 16 consecutive seeds, fixed before the study was
first run and not chosen by its outcome (8 lockstep batches of S data sets)."""


def _starts(off):
    """S starts `off` (relative) from the truth, in the directions of STARTS."""
    return np.stack(
        [PARAM.unconstrained({k: TRUTH[k] * (1 + (f - 1) * off / 0.3) for k, f in zip(NAMES, fs)}) for fs in FACTORS]
    )


def _problem(runs):
    return idf.Problem.build(BASE, runs, PARAM)


def _fd_residuals(problem, thetas):
    """Residuals at many points, S at a time, through the session's one compiled evaluation."""
    thetas = np.asarray(thetas)
    pad = (-len(thetas)) % S
    padded = np.concatenate([thetas, np.repeat(thetas[-1:], pad, axis=0)])
    rs = [np.asarray(idf.batch_linearise(problem, padded[i : i + S])[0]) for i in range(0, len(padded), S)]
    return np.concatenate(rs)[: len(thetas)]


@pytest.fixture(scope="module")
def clean_runs():
    return syn.generate(noise=0.0, duration=DURATION, n_samples=N_SAMPLES)


@pytest.fixture(scope="module")
def rich_problem(clean_runs):
    return _problem(clean_runs)


@pytest.fixture(scope="module")
def rich_fit(rich_problem):
    return idf.fit(rich_problem, STARTS, optimizer="lm", steps=STEPS)


def _coverage_fits(clean_runs, seeds):
    """One 1 %-noise fit per seed, warm-started at the truth: the coverage of the standard errors
    is a property of the optimum the estimator finds, and recovery from far starts is tested
    separately (test_noise_free_recovery_from_starts_30_percent_off, tests/identify/test_identify_global.py)."""
    problems = [_problem(syn.add_noise(clean_runs, 0.01, seed)) for seed in seeds]
    fits = []
    for i in range(0, len(problems), S):
        fits += idf.fit_datasets(problems[i : i + S], THETA_TRUE, optimizer="lm", steps=STEPS)
    return fits


def standardised_errors(fits):
    """z = (fitted - truth) / SE, (fits, parameters)."""
    return np.array([[(f.fitted[n] - TRUTH[n]) / f.uncertainty.se[k] for k, n in enumerate(NAMES)] for f in fits])


@pytest.fixture(scope="module")
def coverage_fits(clean_runs):
    return _coverage_fits(clean_runs, COVERAGE_SEEDS)


def test_noise_free_recovery_from_starts_30_percent_off(rich_fit):
    res = rich_fit
    rel = res.fitted_all / np.array([TRUTH[n] for n in NAMES]) - 1.0
    assert np.all(np.abs(res.starts_all / np.array([TRUTH[n] for n in NAMES]) - 1.0) >= 0.3 - 1e-9)
    for n in NAMES:  # the multi-start result: far better than the required 1 %
        assert abs(res.fitted[n] / TRUTH[n] - 1.0) < 1e-4, (n, res.fitted[n])
    # Every start that agrees with the best is within 1 % of the truth, and at least half do; the
    # others sit in real local minima (burnout: the slip-to-rolling transition time is strongly
    # non-convex in mu_S and sSlide) whose loss is at least 1e6 times the best.
    agreeing = np.all(np.abs(res.fitted_all / res.fitted_all[res.best] - 1) <= 0.01, axis=1)
    assert res.agree == agreeing.sum() >= S // 2, (res.agree, res.losses)
    assert np.all(np.abs(rel[agreeing]) < 1e-2)
    assert np.all(res.losses[~agreeing] > 1e6 * res.loss)
    assert res.history[-1] < 1e-6 * res.history[0]
    assert all(res.uncertainty.identifiable)
    # the best start stopped by the termination test, not the step limit (a start in a local minimum
    # may crawl along its valley until the cap: the bounded coordinates never saturate there)
    assert res.iterations[res.best] < STEPS


def test_observe_matches_simulate(rich_problem):
    """The identification residuals (simulate's solve with ForwardMode, fit tolerances rtol =
    atol = 1e-8) reproduce the data simulate made at 1e-10: at the truth every residual
    (model - data) / std(data) is below 1e-4."""
    r = _fd_residuals(rich_problem, [THETA_TRUE])[0]
    assert r.size == 4 * 5 * N_SAMPLES and np.count_nonzero(r) > 0.5 * rich_problem.n_residuals
    assert np.max(np.abs(r)) < 1e-4


def test_noise_coverage_within_two_standard_errors(coverage_fits):
    """With 1 % noise the truth lies within two reported standard errors about 95 % of the time.

    16 realisations x 4 parameters = 64 standardised errors z = (fitted - truth) / SE. If the
    SEs are right, z ~ N(0, 1): P(|z| < 2) = 0.954 and P(|z| < 1) = 0.683, and with 64 draws
    the observed fractions lie within 3 binomial standard deviations of those (0.026, 0.058):
    >= 0.87 within 2 SE and 0.51 .. 0.86 within 1 SE (SEs neither too small nor inflated).
    The mean of z per parameter (16 draws) is within 3 / sqrt(16) of 0: no bias.
    """
    z = standardised_errors(coverage_fits)
    assert z.shape == (16, 4) and np.all(np.isfinite(z))
    for f in coverage_fits:
        u = f.uncertainty
        assert all(u.identifiable)
        rel_se = u.se / np.abs(u.values)
        assert np.all(rel_se < 0.05) and np.all(rel_se > 1e-5)  # informative, not absurdly confident
        # sigma^2 from the residuals matches the 1 % noise the weights assume (1/sigma^2 of it)
        assert 0.8 < u.sigma2 < 1.25
        assert np.all(np.abs(np.diag(u.corr) - 1) < 1e-12) and np.all(np.abs(u.corr) <= 1 + 1e-12)
        assert f.iterations[0] < STEPS
    within2, within1 = np.mean(np.abs(z) < 2), np.mean(np.abs(z) < 1)
    assert within2 >= 0.87, (within2, z)
    assert 0.51 <= within1 <= 0.86, (within1, z)
    assert np.all(np.abs(z.mean(axis=0)) < 0.75), z.mean(axis=0)


@pytest.mark.slow
def test_noise_coverage_over_50_seeds(clean_runs):
    """The issue's calibration check: over 50 noise seeds (150-199, fixed before the first run),
    about 95 % of |fitted - truth| / SE are below 2. 200 standardised errors: if the SEs are
    right, the fraction within 2 SE lies within 3 binomial standard deviations (0.044) of 0.954
    and the fraction within 1 SE within 0.099 of 0.683."""
    z = standardised_errors(_coverage_fits(clean_runs, range(150, 200)))
    assert z.shape == (50, 4) and np.all(np.isfinite(z))
    within2, within1 = np.mean(np.abs(z) < 2), np.mean(np.abs(z) < 1)
    print(
        f"coverage over 50 seeds: {within2:.3f} within 2 SE, {within1:.3f} within 1 SE; "
        f"per parameter within 2 SE: {np.mean(np.abs(z) < 2, axis=0)}; std of z: {z.std(axis=0)}"
    )
    assert within2 >= 0.954 - 0.044, (within2, z)
    assert 0.683 - 0.099 <= within1 <= 0.683 + 0.099, (within1, z)
    assert np.all(np.abs(z.mean(axis=0)) < 3 / np.sqrt(50)), z.mean(axis=0)  # no bias


def _check_constraints(thetas):
    lo, hi = PARAM.mu_S_ratio
    phys = PARAM.physical_many(thetas)
    p = dict(zip(NAMES, phys.T))
    assert np.all(np.isfinite(phys))
    assert np.all(phys > 0)
    assert np.all(p["sSlide"] > p["sAdhesion"])
    assert np.all(p["mu_S"] >= lo * p["mu_A"]) and np.all(p["mu_S"] <= hi * p["mu_A"])
    assert PARAM.constraint_violation(p) == 0.0


def test_constraints_hold_at_every_iterate(rich_fit, coverage_fits):
    """Every accepted iterate and every point the model was evaluated at is a valid wheel."""
    for res in [rich_fit] + coverage_fits[:S]:
        thetas = np.concatenate([res.theta_history.reshape(-1, len(NAMES)), res.trial_history.reshape(-1, len(NAMES))])
        assert thetas.shape[0] >= res.iterations.max()
        _check_constraints(thetas)


@pytest.mark.parametrize("optimizer, steps, factor", [("gauss-newton", 4, 0.1), ("adam", 4, 0.3), ("lbfgs", 1, 0.3)])
def test_other_optimisers_keep_constraints_and_descend(rich_problem, optimizer, steps, factor):
    """Gauss-Newton, Adam and L-BFGS (forward-mode gradients: the same compiled evaluation) on the
    same problem: a few iterations lower the loss of the best start, and every trial point
    (line-search trials included) satisfies the constraints. The starts are `factor` off the
    truth in the directions of STARTS: 30 % for the gradient methods; 10 % for Gauss-Newton, which
    without damping diverges from 30 % off (benchmarks/identify.py)."""
    res = idf.fit(rich_problem, _starts(factor), optimizer=optimizer, steps=steps, learning_rate=0.05)
    assert res.theta_history.shape == (S, steps + 1, len(NAMES))
    assert res.trial_history.shape[1] == res.evaluations >= steps
    assert res.loss < res.history[0]
    _check_constraints(res.trial_history.reshape(-1, len(NAMES)))
    _check_constraints(res.theta_history.reshape(-1, len(NAMES)))


def test_unidentifiable_parameters_are_flagged():
    """Slow launches keep the thresholds at vAdhesion_min, vSlide_min: sAdhesion, sSlide never act.
    (Starts 10 % off: this is about the flags at the optimum, not about finding it.)"""
    runs = syn.generate(noise=0.01, duration=DURATION, n_samples=N_SAMPLES, table=syn.slow_launches(DURATION), seed=5)
    res = idf.fit(_problem(runs), _starts(0.1), optimizer="lm", steps=STEPS)
    u = res.uncertainty
    flags = dict(zip(NAMES, u.identifiable))
    assert flags == {"mu_A": True, "mu_S": True, "sAdhesion": False, "sSlide": False}, u.reasons
    for n in ("sAdhesion", "sSlide"):
        k = NAMES.index(n)
        assert "no sensitivity" in u.reasons[k]
        assert np.isnan(u.se[k])  # no confident wrong value
    for n in ("mu_A", "mu_S"):
        assert abs(res.fitted[n] / TRUTH[n] - 1) < 0.02
    from jaxwheel.identify.report import table

    assert "NOT IDENTIFIABLE: no sensitivity" in table(res, TRUTH)


def test_jacobian_matches_finite_differences(rich_problem, rich_fit):
    """The forward-mode Jacobian of the residuals through the solve (what LM uses; here the one
    LM returned at its optimum) against central differences, and so the gradient J^T r."""
    theta, J = rich_fit.theta, rich_fit.jacobian
    P = len(NAMES)
    # steps of 1e-4 in log p_k (relative changes of 1e-4 of each parameter, whatever the coordinates'
    # scale: d log p_k / d theta_k = (log U - log L) cos(theta_k) / 2 is 1-3 here)
    dlogp = np.diag(PARAM.physical_jacobian(theta)) / PARAM.physical_many(theta[None])[0]
    h = 1e-4 / np.abs(dlogp)
    E = np.diag(h)
    points = np.concatenate([theta + E, theta - E, theta + 2 * E, theta - 2 * E])
    r = _fd_residuals(rich_problem, points).reshape(4, P, -1)
    measured = np.asarray(rich_problem.sqrtw).reshape(-1) > 0
    for k in range(P):
        fd = (r[0, k] - r[1, k]) / (2 * h[k])
        fd2 = (r[2, k] - r[3, k]) / (4 * h[k])
        scale = np.max(np.abs(fd))
        assert scale > 0
        # central differences are unreliable at a few samples: near the slip-to-rolling transitions
        # (the friction law's second derivative jumps there) and in the stiff rolling phase (solver
        # noise / h). Where the steps h and 2h agree, the difference quotient is trustworthy and the
        # Jacobian must match it closely (the unreliable samples are left out).
        good = measured & (np.abs(fd - fd2) < 1e-3 * scale)
        assert good.sum() > 0.75 * measured.sum(), good.sum() / measured.sum()
        err = np.abs(J[good, k] - fd[good])
        assert np.mean(err < 2e-3 * scale) > 0.97 and np.all(err < 1e-2 * scale), np.max(err) / scale


@pytest.mark.slow
def test_reverse_mode_gradient_matches_forward_mode(clean_runs, rich_problem):
    # Both modes differentiate an adaptive solve. On a frozen step sequence they agree to
    # round-off (test_gradients.py::test_reverse_and_forward_mode_agree_on_a_fixed_step_grid).
    # With the PID controller they are two approximations of the converged gradient whose
    # difference is of the order of the gradient's own discretisation error (measured here:
    # 8.0e-4 against 7.4e-3). So the test asks each mode to be as accurate as the other:
    # both within twice forward mode's error of the gradient at rtol 1e-11. Different compiled
    # programs round differently, and an adaptive controller turns round-off into slightly
    # different steps: the loss values of the two programs differ too (below).
    theta = jnp.asarray(PARAM.unconstrained({k: v * 1.1 for k, v in TRUTH.items()}))
    _, g_rev = loss_and_grad(rich_problem, theta)
    g_fwd = np.asarray(jacobian(rich_problem, theta)).T @ np.asarray(residuals(rich_problem, theta))
    tight = idf.Problem.build(BASE, clean_runs, PARAM, rtol=1e-11, atol=1e-11)
    g_tight = np.asarray(jacobian(tight, theta)).T @ np.asarray(residuals(tight, theta))
    disc = np.linalg.norm(g_fwd - g_tight)
    assert 0 < disc < 1e-3 * np.linalg.norm(g_tight)  # the gradient converges with the tolerance
    assert np.linalg.norm(np.asarray(g_rev) - g_tight) < 2 * disc
    assert np.linalg.norm(np.asarray(g_rev) - g_fwd) < disc
    thetas = jnp.stack([theta] * S)
    v_f, g_f = idf.batch_value_and_grad(rich_problem, thetas, "forward")
    v_r, g_r = idf.batch_value_and_grad(rich_problem, thetas, "reverse")
    # the vmapped lockstep program rounds differently from the unbatched one, so its steps can
    # differ: measured 4e-6 relative in one component, again within the discretisation error
    assert np.linalg.norm(np.asarray(g_f) - g_fwd, axis=1).max() < disc
    assert np.linalg.norm(np.asarray(g_r) - g_tight, axis=1).max() < 2 * disc
    # the loss itself differs between the two programs (measured 2.4e-7 relative at rtol 1e-8):
    # they integrate with slightly different steps, which is the spread's cause
    np.testing.assert_allclose(np.asarray(v_r), np.asarray(v_f), rtol=1e-6)


def test_fit_datasets_rejects_problems_that_differ_beyond_their_data(clean_runs):
    a = _problem(clean_runs)
    b = idf.Problem.build(BASE, clean_runs, PARAM, rtol=1e-6)
    c = _problem(clean_runs[:3] + [dataclasses.replace(clean_runs[3], initial={**clean_runs[3].initial, "vx": 2.0})])
    for other in (b, c):
        with pytest.raises(ValueError, match="problem 1 differs from problem 0 in more than its data"):
            idf.stack_data([a, other])
    with pytest.raises(ValueError, match="holds 2 data sets, but 4 starts"):
        idf.problem.per_start(idf.stack_data([a, a]), 4)
    with pytest.raises(ValueError, match="optimizer = 'sgd'"):
        idf.fit(a, STARTS, optimizer="sgd")
    with pytest.raises(ValueError, match="gradient = 'central'"):
        idf.fit(a, STARTS, optimizer="adam", gradient="central")
    with pytest.raises(ValueError, match="theta0s has 3 columns"):
        idf.fit(a, STARTS[:, :3])

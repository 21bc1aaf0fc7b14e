"""The default fit from one poor guess: global phase, bounded parametrisation, one compiled program.

One fit serves the default-run tests here (a module fixture): noise-free data of the four
synthetic manoeuvres (51 samples each), the example config's feasible box, and as guesses
the 12 feasible corners of the box 35 % around the truth plus a guess 50 % off. `fit_global`
runs the global phase (the loss at 256 points of a shifted Halton sample, one vmapped
solve) and then LM from every guess and from the sample's 3 best points, all in one lockstep
batch: each guess's result is what `jaxwheel fit` would report with that guess alone (the best
of its own LM run and the 3 from the sample). The runs interact only through LM's abandoning of
stuck starts (more than twice a terminated start's loss), which cannot change which is best.
"""

import itertools

import equinox as eqx
import numpy as np
import pytest

from jaxwheel import identify as idf
from jaxwheel.identify import synthetic as syn
from jaxwheel.identify.fit import CONTINUATION, fit_global
from jaxwheel.identify.problem import linearise_group

NAMES = ("mu_A", "mu_S", "sAdhesion", "sSlide")
TRUTH = {k: syn.TRUTH[k] for k in NAMES}
TRUE = np.array([TRUTH[k] for k in NAMES])
BOX = {"mu_A": (0.5, 1.5), "mu_S": (0.3, 1.2), "sAdhesion": (0.02, 0.1), "sSlide": (0.06, 0.3)}
"""The feasible box of configs/fit_example.toml."""
BASE = syn.reference_wheel(mu_A=0.8, mu_S=0.6, sAdhesion=0.04, sSlide=0.12)
PARAM = idf.Parametrisation(NAMES, idf.base_values(BASE), bounds=BOX)
SAMPLES, BEST = 256, 3


def corners(off=0.35):
    """The feasible corners of the box `off` around the truth (12 of 16 at 35 %: mu_S > mu_A breaks
    the mu_S_ratio constraint in the other 4)."""
    out = []
    for signs in itertools.product((-1, 1), repeat=len(NAMES)):
        v = {k: TRUTH[k] * (1 + off * s) for k, s in zip(NAMES, signs)}
        if PARAM.feasible(v):
            out.append(v)
    return out


FAR = {"mu_A": 0.9 * 1.5, "mu_S": 0.6 * 0.5, "sAdhesion": 0.05 * 0.5, "sSlide": 0.15 * 1.5}
"""A guess 50 % off in every parameter: mu_A high (the brake torque, 7 N m at most, then never
reaches the adhesion limit mu_A f_n radius = 7.9 N m, and the drive ramp only in its last
samples, so lock-up and spin-up give LM little to go on), mu_S low, sAdhesion low, sSlide high."""


@pytest.fixture(scope="module")
def problem():
    return idf.Problem.build(BASE, syn.generate(noise=0.0, duration=1.0, n_samples=51), PARAM)


@pytest.fixture(scope="module")
def guesses():
    return corners() + [FAR]


@pytest.fixture(scope="module")
def traced_fit(problem, guesses):
    """The fit, with the number of traces of its compiled program during it."""
    th = np.stack([PARAM.unconstrained(g, margin=idf.params.START_MARGIN) for g in guesses])
    n0 = eqx.debug.get_num_traces(linearise_group)
    # `jaxwheel fit`'s default continuation ([fit] continuation = [0.25])
    res = fit_global(
        problem,
        th,
        origins=[f"guess {i}" for i in range(len(guesses))],
        samples=SAMPLES,
        best=BEST,
        seed=0,
        steps=40,
        continuation=CONTINUATION,
    )
    return res, eqx.debug.get_num_traces(linearise_group) - n0


def _default_fit_of(res, g):
    """The result `jaxwheel fit` reports with guess g alone: the best of its run and the sample's."""
    own = [g] + list(range(len(res.losses) - BEST, len(res.losses)))
    k = own[int(np.argmin(res.losses[own]))]
    return k, res.fitted_all[k]


def test_recovery_from_every_box_corner(traced_fit, guesses):
    res, _ = traced_fit
    assert len(guesses) == 13 and len(res.losses) == 13 + BEST
    assert res.origins[-BEST:] == tuple(f"sample {i}" for i in res.global_phase.chosen)
    for g in range(12):
        k, fitted = _default_fit_of(res, g)
        err = np.abs(fitted / TRUE - 1)
        assert np.all(err < 1e-3), (g, guesses[g], fitted, res.losses[k])
    # and the sample's best points do the work: at least 2 of the 3 reach the truth on their own
    ends = np.abs(res.fitted_all[-BEST:] / TRUE - 1).max(axis=1)
    assert np.sum(ends < 1e-3) >= 2, ends


def test_the_guess_alone_converges_from_most_corners(traced_fit, guesses):
    """Continuation (LM on the first quarter of every run, then on all of it): the guess's own LM run
    reaches the truth from at least 10 of the 12 corners (without it: 3 of 12, measured), so the fit
    does not depend on the global sample for them."""
    res, _ = traced_fit
    own = np.abs(res.fitted_all[:12] / TRUE - 1).max(axis=1)
    assert np.sum(own < 1e-3) >= 10, own


def test_global_phase_finds_the_basin_from_a_guess_50_percent_off(traced_fit, guesses):
    res, _ = traced_fit
    g = len(guesses) - 1
    assert guesses[g] == FAR
    np.testing.assert_allclose(res.starts_all[g] / TRUE, [1.5, 0.5, 0.5, 1.5], rtol=1e-2)
    k, fitted = _default_fit_of(res, g)
    assert k != g  # LM from the guess itself is not what found the truth ...
    assert np.all(np.abs(fitted / TRUE - 1) < 1e-3), fitted
    gp = res.global_phase
    assert gp.thetas.shape == (SAMPLES, 4) and np.all(np.isfinite(gp.losses))
    # ... the global phase did: the fit came from one of its best points, which stand out of the sample
    assert res.origins[k].startswith("sample ")
    assert gp.losses[gp.chosen[0]] < 0.1 * np.median(gp.losses)
    assert res.history[-1] < 1e-6 * res.history[0]  # the overall best start's loss history


def test_one_compiled_program_per_fit(traced_fit, problem):
    """Every run, start, sample point and iteration of the fit goes through one trace of the
    per-element residual-and-Jacobian program (global phase and local fits alike); a second fit of
    the same shape (other data: noise) does not trace it again."""
    res, traces = traced_fit
    assert traces == 1, traces
    assert res.evaluations >= 10 and res.compile_time > 0
    noisy = idf.Problem.build(BASE, syn.generate(noise=0.01, duration=1.0, n_samples=51, seed=3), PARAM)
    n0 = eqx.debug.get_num_traces(linearise_group)
    # the same shapes: 13 guesses + 3 sample points; 2 iterations are enough to exercise the program
    th = res.theta_history[: len(res.losses) - BEST, 0]
    again = fit_global(
        noisy, th, samples=SAMPLES, best=BEST, seed=1, steps=2, with_uncertainty=False, continuation=CONTINUATION
    )
    assert eqx.debug.get_num_traces(linearise_group) == n0
    assert again.compile_time < 0.5 * res.compile_time


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4])
def test_recovery_from_corners_and_random_guesses_whatever_the_seed(problem, seed):
    """The issue's target: from every feasible corner of the 35 % box and from 20 random single
    guesses anywhere in the feasible box, the default fit recovers the truth within 0.1 %, for
    several seeds of the global sample."""
    rng = np.random.default_rng(100 + seed)
    rand = [dict(zip(NAMES, v)) for v in PARAM.physical_many(np.arcsin(2 * rng.random((20, 4)) - 1))]
    gs = corners() + rand
    th = np.stack([PARAM.unconstrained(g, margin=idf.params.START_MARGIN) for g in gs])
    res = fit_global(
        problem, th, samples=SAMPLES, best=BEST, seed=seed, steps=40, with_uncertainty=False, continuation=CONTINUATION
    )
    for g in range(len(gs)):
        _, fitted = _default_fit_of(res, g)
        assert np.all(np.abs(fitted / TRUE - 1) < 1e-3), (seed, g, gs[g], fitted)

"""Multi-start fits: optimisers from many starts in lockstep, the best kept, its uncertainty."""

import dataclasses
import threading
import time

import jax
import jax.numpy as jnp
import numpy as np

from . import optimisers as opt
from .optimisers import OPTIMIZERS
from .problem import (
    GRADIENTS,
    Problem,
    batch_value_and_grad,
    group_size,
    linearise_active,
    linearise_starts,
    n_data_sets,
    per_start,
    sample_losses,
    stack_data,
    windowed,
)
from .uncertainty import Uncertainty, uncertainty


@dataclasses.dataclass
class FitResult:
    """Outcome of a multi-start fit."""

    names: tuple
    start: dict
    """The start of the best run (physical units)."""
    fitted: dict
    """Best fitted parameters (physical units)."""
    loss: float
    losses: np.ndarray
    """Final loss of every start."""
    agree: int
    """Starts whose final loss and parameters match the best (loss within 1e-3 relative plus 1e-8 per
    residual, parameters within 1 %)."""
    best: int
    history: np.ndarray
    """Loss history (steps+1,) of the best start."""
    theta_history: np.ndarray
    """Accepted theta of every start and iteration (starts, steps+1, P)."""
    trial_history: np.ndarray
    """Every theta the model was evaluated at (starts, evaluations, P)."""
    fitted_all: np.ndarray
    """Final physical parameters of every start (starts, P)."""
    starts_all: np.ndarray
    """Physical start values (starts, P)."""
    optimizer: str
    wall_time: float
    """Seconds for the multi-start optimisation (compilation included on the first call of a shape;
    the uncertainty analysis not included)."""
    uncertainty: Uncertainty | None
    theta: np.ndarray
    """Best unconstrained parameters."""
    jacobian: np.ndarray | None = None
    """d residuals / d theta at `theta` (forward mode), when the optimiser or the uncertainty computed it."""
    residuals: np.ndarray | None = None
    """The residual vector at `theta` (the problem's order: runs, then slip-curve entries)."""
    iterations: np.ndarray | None = None
    """Iterations every start took before it met the termination test (or the step limit)."""
    evaluations: int = 0
    """Batched model evaluations (each one evaluates all starts; line-search trials included)."""
    gradient: str = "forward"
    """How derivatives were taken (forward or reverse mode)."""
    origins: tuple = ()
    """Where each start came from ('guess', 'start 1', ..., 'sample 17'), when `fit_global` made them."""
    global_phase: "GlobalPhase | None" = None
    """The global phase's sample and losses (`fit_global`)."""
    abandoned: np.ndarray | None = None
    """Starts LM ended early, stuck far above a terminated start (bool per start; None: not LM)."""
    agreeing: np.ndarray | None = None
    """Which starts `agree` counts (bool per start)."""
    compile_time: float = 0.0
    """Seconds of `wall_time` spent tracing and compiling (0 when the compiled code was reused)."""


class CompileClock:
    """Seconds JAX spends tracing, lowering and compiling while the clock runs (from
    jax.monitoring's compile events; a persistent-cache hit counts its tracing and loading).

    Use as a context manager; `seconds` holds the total afterwards."""

    _active: list = []
    _lock = threading.Lock()
    _registered = False

    def __init__(self):
        self.seconds = 0.0

    @classmethod
    def _event(cls, name, duration, **kwargs):
        # tracing, lowering and backend compilation are reported separately and do not nest
        if name in (
            "/jax/core/compile/tracing_duration",
            "/jax/core/compile/jaxpr_to_mlir_module_duration",
            "/jax/core/compile/backend_compile_duration",
        ):
            for c in cls._active:
                c.seconds += duration

    def __enter__(self):
        with self._lock:
            if not CompileClock._registered:
                jax.monitoring.register_event_duration_secs_listener(CompileClock._event)
                CompileClock._registered = True
            self._active.append(self)
        return self

    def __exit__(self, *exc):
        with self._lock:
            self._active.remove(self)


CONTINUATION = (0.25,)
"""The windows of `jaxwheel fit`'s continuation (`[fit] continuation`; `fit` and `fit_global` take
`continuation=CONTINUATION`, their default is none): LM first on the first quarter of every run, then on
all of it. Measured from the 12 feasible corners of the box 35 % around the truth (noise-free data of
the four synthetic manoeuvres, LM from each corner alone, no global phase): 3 of 12 starts reach the
truth without continuation, 11 with windows (0.25,), 10 with (0.2,) or (0.3,), 4 with (0.4,), 9 with
(0.2, 0.5), 8 with (0.3, 0.6) (docs/identification.md). Not the library's default: in the wide
default box (mu_A 0.1-2, ...) both starts 30 % off of tests/identify/test_identify_fit.py reach the
truth without it and end at mu_A = 1.61 with it."""
CONTINUATION_STEPS = 15
"""LM iterations on each window before the next (at most; a window ends early when every start has
converged on it)."""


def _continued(problem, theta0s, optimizer, steps, rtol, atol, progress, abandon, continuation, continuation_steps):
    """LM on each window of `continuation` in turn (`windowed`), each from where the last ended, then on
    the whole runs: a start far from the data first matches the runs' beginnings (the sliding phase of
    a burnout, the first part of a ramp), whose loss has fewer local minima, and then the rest."""
    lin = lambda pb: lambda th, active=None: linearise_active(pb, th, active)
    trials, evaluations, iterations = [], 0, 0
    th = np.asarray(theta0s)
    for f in continuation if problem.n_runs else ():  # slip-curve tables alone have no time span
        part = opt.least_squares(
            lin(windowed(problem, f)),
            th,
            method=optimizer,
            steps=continuation_steps,
            rtol=rtol,
            atol=atol,
            abandon=abandon,
            partial=True,
        )
        th = part.thetas[:, -1]
        trials.append(part.trials)
        evaluations += part.evaluations
        iterations = iterations + part.iterations
    if len(trials):
        # a window's optimum can lie farther from the data than the start (a wide box, a parameter the
        # window barely sees): each start goes on from whichever of the two fits all of the runs better
        loss = lambda t: 0.5 * np.sum(np.asarray(linearise_starts(problem, t)[0]) ** 2, axis=1)
        th0 = np.asarray(theta0s)
        loss0 = loss(th0)
        worse = ~(loss(th) <= loss0)
        th = np.where(worse[:, None], th0, th)
    path = opt.least_squares(
        lin(problem),
        th,
        method=optimizer,
        steps=steps,
        rtol=rtol,
        atol=atol,
        progress=progress,
        abandon=abandon,
        partial=True,
    )
    if len(trials):  # the history starts at the starts and their loss on the whole runs
        path.thetas[:, 0], path.losses[:, 0] = th0, loss0
    path.trials = np.concatenate(trials + [path.trials], axis=1)
    path.evaluations += evaluations
    path.iterations = path.iterations + iterations
    return path


def _optimise(
    problem,
    theta0s,
    optimizer,
    steps,
    learning_rate,
    gradient,
    rtol,
    atol,
    progress,
    abandon=True,
    continuation=(),
    continuation_steps=CONTINUATION_STEPS,
):
    if optimizer not in OPTIMIZERS:
        raise ValueError(f"optimizer = {optimizer!r}: choose one of {', '.join(OPTIMIZERS)}")
    if gradient not in GRADIENTS:
        raise ValueError(f"gradient = {gradient!r}: choose one of {', '.join(GRADIENTS)}")
    if not (isinstance(steps, int) and steps >= 1):
        raise ValueError(f"steps = {steps!r}: must be an integer >= 1")
    bad = [f for f in continuation if not (isinstance(f, (int, float)) and 0 < f < 1)]
    if bad or list(continuation) != sorted(continuation):
        raise ValueError(
            f"continuation = {list(continuation)!r}: increasing fractions of the runs' time span, each in (0, 1)"
        )
    if not (isinstance(continuation_steps, int) and continuation_steps >= 1):
        raise ValueError(f"continuation_steps = {continuation_steps!r}: must be an integer >= 1")
    if theta0s.shape[1] != problem.param.size:
        raise ValueError(
            f"theta0s has {theta0s.shape[1]} columns, the problem fits {problem.param.size} "
            f"parameters {list(problem.param.names)}"
        )
    problem = per_start(problem, theta0s.shape[0])
    t0 = time.perf_counter()
    clock = CompileClock().__enter__()
    if optimizer in ("lm", "gauss-newton"):
        path = _continued(
            problem,
            theta0s,
            optimizer,
            steps,
            rtol,
            atol,
            progress,
            abandon,
            continuation if problem.vehicle is None else (),
            continuation_steps,
        )
    else:
        vg = lambda th: batch_value_and_grad(problem, th, gradient)
        if optimizer == "adam":
            path = opt.adam(vg, theta0s, steps=steps, learning_rate=learning_rate, progress=progress)
        else:
            path = opt.lbfgs(vg, theta0s, steps=steps, rtol=rtol, atol=atol, progress=progress)
    wall = time.perf_counter() - t0
    clock.__exit__()
    path.compile_time = clock.seconds
    if path.jacobian is None:  # gradient optimisers: one linearisation at every end point (same compiled shape)
        r, J = linearise_starts(problem, jnp.asarray(path.thetas[:, -1]))
        path.residuals, path.jacobian = np.asarray(r), np.asarray(J)
    return path, wall


def _result(problem, path, keep, wall, theta0s, optimizer, gradient, known_noise, rel_se_max, with_uncertainty):
    """The FitResult of the starts `keep` (indices into the path), the best of them by final loss."""
    ths, losses = path.thetas[keep], path.losses[keep]
    final = losses[:, -1]
    final = np.where(np.isfinite(final), final, np.inf)
    best = int(np.argmin(final))
    fitted_all = problem.param.physical_many(ths[:, -1])
    starts_all = problem.param.physical_many(np.asarray(theta0s)[keep])
    # within 1e-3 of the best loss, plus 1e-8 per residual for noise-free data (whose losses sit
    # at the solver-noise floor, 1e-10 .. 1e-9 here, where relative differences mean nothing)
    tol_loss = final[best] * 1e-3 + 1e-8 * problem.n_residuals
    with np.errstate(invalid="ignore"):
        agreeing = (final <= final[best] + tol_loss) & np.all(
            np.abs(fitted_all - fitted_all[best]) <= 0.01 * np.abs(fitted_all[best]), axis=1
        )
    agree = int(np.sum(agreeing))
    theta = np.asarray(ths[best, -1])
    J, r = path.jacobian[keep][best], path.residuals[keep][best]
    # a start that diverged (Gauss-Newton can) has no covariance to report
    finite = np.isfinite(final[best]) and np.all(np.isfinite(theta)) and np.all(np.isfinite(J))
    unc = (
        uncertainty(problem, theta, known_noise=known_noise, rel_se_max=rel_se_max, jac=J, res=r)
        if with_uncertainty and finite
        else None
    )
    names = problem.param.names
    return FitResult(
        names=names,
        start=dict(zip(names, starts_all[best].tolist())),
        fitted=dict(zip(names, fitted_all[best].tolist())),
        loss=float(final[best]),
        losses=final,
        agree=agree,
        agreeing=agreeing,
        best=best,
        history=losses[best],
        theta_history=ths,
        trial_history=path.trials[keep],
        fitted_all=fitted_all,
        starts_all=starts_all,
        optimizer=optimizer,
        wall_time=wall,
        uncertainty=unc,
        theta=theta,
        jacobian=np.asarray(J),
        residuals=np.asarray(r),
        iterations=path.iterations[keep],
        evaluations=path.evaluations,
        gradient=gradient if optimizer in ("adam", "lbfgs") else "forward",
        compile_time=getattr(path, "compile_time", 0.0),
        abandoned=None if path.abandoned is None else path.abandoned[keep],
    )


def fit(
    problem: Problem,
    theta0s,
    *,
    optimizer: str = "lm",
    steps: int = 40,
    learning_rate: float = 0.05,
    gradient: str = "forward",
    rtol: float = 1e-5,
    atol: float = 1e-5,
    known_noise: bool = False,
    rel_se_max: float = 0.5,
    with_uncertainty: bool = True,
    progress=None,
    continuation=(),
    continuation_steps: int = CONTINUATION_STEPS,
) -> FitResult:
    """Fit from many starts at once (vmapped, in lockstep), keep the best by final loss.

    **Arguments:**

    - `problem`: the `Problem`.
    - `theta0s`: unconstrained starts, shape (starts, P) (see `Parametrisation.sample_starts`).
    - `optimizer`: one of `OPTIMIZERS`; `steps`: at most this many iterations (adam runs all
      of them; the others stop once every start meets the termination test of
      `jaxwheel.identify.optimisers` with `rtol`, `atol`: theta (log-parameters, so about
      relative changes) and every residual (in units of its weight) moved by less than
      atol + rtol |value|; the default 1e-5 is far below any standard error: tightening it
      to 1e-6 moved the 1 %-noise estimates by less than 1e-3 standard errors).
    - `learning_rate`: for adam; `gradient`: for adam and lbfgs, one of `GRADIENTS`.
    - `known_noise`: the weights are 1/sigma^2 of known noise (covariance not rescaled).
    - `progress`: None, or a callable(iteration, best loss) called after every iteration.
    - `continuation`: LM and Gauss-Newton first fit these fractions of every run's time span
      (`CONTINUATION`, what `jaxwheel fit` does: the first quarter), up to `continuation_steps`
      iterations each, then the whole, each start from whichever of its start and its window's end fits
      the whole runs better; () (the default) fits the whole runs at once. Wheel runs only.

    **Returns:**

    A `FitResult`.
    """
    theta0s = jnp.atleast_2d(jnp.asarray(theta0s, dtype=float))
    if n_data_sets(problem) is not None:
        raise ValueError("fit: the problem holds several data sets (stack_data); use fit_datasets")
    path, wall = _optimise(
        problem,
        theta0s,
        optimizer,
        steps,
        learning_rate,
        gradient,
        rtol,
        atol,
        progress,
        continuation=tuple(continuation),
        continuation_steps=continuation_steps,
    )
    return _result(
        problem,
        path,
        np.arange(theta0s.shape[0]),
        wall,
        theta0s,
        optimizer,
        gradient,
        known_noise,
        rel_se_max,
        with_uncertainty,
    )


def fit_datasets(
    problems: list[Problem],
    theta0s,
    *,
    optimizer: str = "lm",
    steps: int = 40,
    learning_rate: float = 0.05,
    gradient: str = "forward",
    rtol: float = 1e-5,
    atol: float = 1e-5,
    known_noise: bool = False,
    rel_se_max: float = 0.5,
    progress=None,
) -> list[FitResult]:
    """Fit each of many data sets of the same runs (noise realisations, bootstrap resamples)
    from one start each, all in lockstep: `fit`'s compiled code serves when len(problems)
    equals its number of starts.

    **Arguments:** `problems` that differ only in their data (see `stack_data`); `theta0s`
    (P,) or (len(problems), P); the rest as for `fit`.

    **Returns:** one single-start `FitResult` per problem, each with its own uncertainty.
    """
    K = len(problems)
    theta0s = jnp.broadcast_to(jnp.asarray(theta0s, dtype=float), (K, problems[0].param.size))
    # abandon=False: each lockstep slot is another data set, whose loss says nothing about the others'
    path, wall = _optimise(
        stack_data(problems), theta0s, optimizer, steps, learning_rate, gradient, rtol, atol, progress, abandon=False
    )
    return [
        _result(p, path, np.array([k]), wall, theta0s, optimizer, gradient, known_noise, rel_se_max, True)
        for k, p in enumerate(problems)
    ]


# ---------------------------------------------------------------------- global phase + local fits


@dataclasses.dataclass
class GlobalPhase:
    """The space-filling sample of the feasible set that `fit_global` evaluates before LM."""

    thetas: np.ndarray
    """Sample points (samples, P), unconstrained."""
    losses: np.ndarray
    """Loss at every point (inf where a solve failed)."""
    chosen: np.ndarray
    """Indices of the points the local fits started from, best first."""
    wall_time: float
    compile_time: float


def fit_global(
    problem: Problem,
    guesses=(),
    *,
    samples: int = 256,
    best: int = 3,
    seed: int = 0,
    origins=None,
    optimizer: str = "lm",
    steps: int = 40,
    progress=None,
    on_phase=None,
    **kwargs,
) -> FitResult:
    """A global phase, then local fits: the default way to fit from one poor guess.

    1. The loss at `samples` points of a space-filling sample (`Parametrisation.sample`: a shifted
       Halton sample of the feasible set, `seed` sets the shift), all in one vmapped solve
       (`sample_losses`).
    2. `fit` from every guess (unconstrained, (G, P)) and from the `best` points of the sample,
       in lockstep; the lowest final loss wins.

    **Arguments:** `problem`; `guesses` (G, P) unconstrained starts (the user's guess and explicit
    starts, may be empty); `samples` (0: no global phase) and `best`; `origins`: names of the
    guesses (default 'start 1', ...); `on_phase(name)`: called with 'global' and 'local' as each
    phase begins (progress lines); the rest as for `fit`.

    **Returns:** the `FitResult`, with `origins` and `global_phase` set.
    """
    guesses = np.asarray(guesses, dtype=float).reshape(-1, problem.param.size)
    names = list(origins) if origins is not None else [f"start {i + 1}" for i in range(len(guesses))]
    if len(names) != len(guesses):
        raise ValueError(f"{len(names)} origins for {len(guesses)} guesses")
    if not (isinstance(samples, int) and samples >= 0 and isinstance(best, int) and best >= 0):
        raise ValueError(f"samples = {samples!r}, best = {best!r}: must be integers >= 0")
    if samples and best > samples:
        raise ValueError(f"best = {best}: more than the {samples} samples")
    phase = None
    starts = [guesses]
    if samples and best:
        if on_phase is not None:
            on_phase("global")
        t0 = time.perf_counter()
        with CompileClock() as clock:
            thetas = problem.param.sample(samples, seed)
            # in groups of the local fits' size: one compiled program serves both phases
            size = group_size((len(guesses) + best) * problem.n_runs)
            losses = np.asarray(sample_losses(problem, thetas, size=size))
        losses = np.where(np.isfinite(losses), losses, np.inf)
        chosen = np.argsort(losses, kind="stable")[:best]
        phase = GlobalPhase(thetas, losses, chosen, time.perf_counter() - t0, clock.seconds)
        starts.append(thetas[chosen])
        names += [f"sample {int(i)}" for i in chosen]
    theta0s = np.concatenate(starts)
    if not len(theta0s):
        raise ValueError("no starts: give a guess or explicit starts, or samples >= 1 and best >= 1")
    if on_phase is not None:
        on_phase("local")
    res = fit(problem, theta0s, optimizer=optimizer, steps=steps, progress=progress, **kwargs)
    res.origins = tuple(names)
    res.global_phase = phase
    if phase is not None:
        res.wall_time += phase.wall_time
        res.compile_time += phase.compile_time
    return res

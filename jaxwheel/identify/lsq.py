"""Weighted least squares through the ODE solve: residuals, optimisers, multi-start, uncertainty.

All runs are solved together: their time grids are padded to one length (padded
samples sit a microsecond apart after the run's end and carry zero weight) and
their torques become piecewise-linear tables of one length, so one compiled,
vmapped solve serves every run, every start and every optimiser iteration.
"""

import dataclasses
import time

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..state import initial_state
from ..torque import ConstantTorque, PiecewiseLinearTorque
from ..wheel import SlippingWheel
from .data import Run
from . import optimisers as opt
from .optimisers import OPTIMIZERS
from .params import Parametrisation, apply
from .solve import observe

_FAILED = 1e6
"""Residual scale of a run whose solve failed (the step is then rejected)."""


def _torque_table(tau, t_end: float, n: int):
    """A torque as a piecewise-linear table of exactly n points; extra points after t_end hold the last value."""
    if isinstance(tau, ConstantTorque):
        times, values = np.array([t_end + 1.0, t_end + 2.0]), np.full(2, float(np.asarray(tau.value)))
    elif isinstance(tau, PiecewiseLinearTorque):
        times, values = np.asarray(tau.times, float), np.asarray(tau.values, float)
    else:
        raise ValueError(f"fits take constant or piecewise-linear torques, got {type(tau).__name__}")
    extra = n - times.size
    start = max(t_end, times[-1]) + 1.0
    times = np.concatenate([times, start + np.arange(extra)])
    values = np.concatenate([values, np.full(extra, values[-1])])
    return times, values


class Problem(eqx.Module):
    """The weighted least-squares problem of fitting `param` to `runs`.

    Build it with `Problem.build`. Its arrays (data, weights, initial states,
    torques, base wheel) are pytree leaves, its structure (signals, parameter
    names, solver settings) static fields, so problems of the same shapes share
    compiled code: refitting other data or other noise does not recompile.

    Residual vector: sqrt(w_s) * (model - data) for every run, signal and sample,
    zero where the data are missing (NaN) or padded. Loss: 0.5 * sum of squares.
    """

    wheel: SlippingWheel
    """Base wheel: fixed parameters (and the values of the unfitted ones)."""
    ts: jax.Array
    """(runs, samples) simulation times (initial time first, padding after the end)."""
    meas: jax.Array
    """(runs, signals, samples) measured values (0 where missing)."""
    sqrtw: jax.Array
    """(runs, signals, samples) square-root weights (0 where missing or padded)."""
    state0: object
    """Initial `WheelState` per run (leading run axis)."""
    tau: PiecewiseLinearTorque
    """Torque table per run (leading run axis)."""
    param: Parametrisation = eqx.field(static=True)
    signals: tuple = eqx.field(static=True)
    rtol: float = eqx.field(static=True)
    atol: float = eqx.field(static=True)
    max_steps: int = eqx.field(static=True)

    @classmethod
    def build(cls, wheel: SlippingWheel, runs: list[Run], param: Parametrisation, *,
              rtol: float = 1e-8, atol: float = 1e-8, max_steps: int = 65536) -> "Problem":
        """**Arguments:** the base `wheel`, the `runs` fitted jointly with one parameter set,
        the `Parametrisation` of the fitted parameters, and ODE solver settings."""
        if not runs:
            raise ValueError("no runs to fit")
        signals = tuple(dict.fromkeys(s for r in runs for s in r.signals))
        grids = []
        for r in runs:
            t = r.sample_times()
            grids.append(np.concatenate([[r.t_initial], t[t > r.t_initial]]))
        L = max(g.size for g in grids)
        nR, nS = len(runs), len(signals)
        ts = np.empty((nR, L))
        meas = np.zeros((nR, nS, L))
        sqrtw = np.zeros((nR, nS, L))
        count = 0
        for i, (r, g) in enumerate(zip(runs, grids)):
            ts[i, : g.size] = g
            ts[i, g.size:] = g[-1] + 1e-6 * np.arange(1, L - g.size + 1)
            idx = np.searchsorted(g, r.sample_times())
            for j, s in enumerate(signals):
                if s not in r.signals:
                    continue
                v = r.values(s)
                ok = np.isfinite(v)
                meas[i, j, idx[ok]] = v[ok]
                sqrtw[i, j, idx[ok]] = np.sqrt(r.weight(s))
                count += int(ok.sum())
        if count <= param.size:
            raise ValueError(f"{count} measured samples for {param.size} parameters: not enough data")
        M = max(np.size(getattr(r.tau, "times", np.zeros(2))) for r in runs)
        tabs = [_torque_table(r.tau, float(g[-1]), max(M, 2)) for r, g in zip(runs, grids)]
        tau = PiecewiseLinearTorque(np.stack([a for a, _ in tabs]), np.stack([b for _, b in tabs]))
        states = [initial_state(wheel, **r.initial) for r in runs]
        state0 = jax.tree_util.tree_map(lambda *a: np.stack([np.asarray(x) for x in a]), *states)
        return cls(wheel, jnp.asarray(ts), jnp.asarray(meas), jnp.asarray(sqrtw), state0, tau, param, signals,
                   float(rtol), float(atol), int(max_steps))

    @property
    def n_residuals(self) -> int:
        """Measured samples in the loss (nonzero weights) of one data set. Not a field: problems
        that differ only in their data, or in which samples are missing, share compiled code."""
        w = np.asarray(self.sqrtw)
        return int(np.count_nonzero(w[0] if w.ndim == 4 else w))

    def wheel_at(self, theta) -> SlippingWheel:
        return apply(self.wheel, self.param.physical(theta))

    def predict(self, theta, mode: str = "reverse"):
        """(model signals (runs, signals, samples), ok (runs,))."""
        wheel = self.wheel_at(theta)

        def one(state0, ts, times, values):
            w = eqx.tree_at(lambda w: w.tau, wheel, PiecewiseLinearTorque(times, values))
            return observe(w, state0, ts, self.signals, rtol=self.rtol, atol=self.atol,
                           max_steps=self.max_steps, mode=mode)

        return jax.vmap(one)(self.state0, self.ts, self.tau.times, self.tau.values)

    def residuals(self, theta, mode: str = "reverse"):
        pred, ok = self.predict(theta, mode)
        r = self.sqrtw * (pred - self.meas)
        r = jnp.where(ok[:, None, None], r, _FAILED * self.sqrtw)
        return r.reshape(-1)

    def loss(self, theta, mode: str = "reverse"):
        r = self.residuals(theta, mode)
        return 0.5 * jnp.sum(r * r)


@eqx.filter_jit
def residuals(problem: Problem, theta):
    """Jitted residual vector (reverse-mode differentiable solve)."""
    return problem.residuals(theta, "reverse")


@eqx.filter_jit
def predict(problem: Problem, theta):
    return problem.predict(theta, "reverse")


@eqx.filter_jit
def jacobian(problem: Problem, theta):
    """Jitted forward-mode Jacobian d residuals / d theta, (N, P)."""
    return jax.jacfwd(lambda th: problem.residuals(th, "forward"))(theta)


@eqx.filter_jit
def loss_and_grad(problem: Problem, theta):
    """Jitted loss and its reverse-mode gradient."""
    return jax.value_and_grad(lambda th: problem.loss(th, "reverse"))(theta)


# ---------------------------------------------------------------------- batched evaluations
# Every start in lockstep, vmapped: the optimisers call these from Python. The data enter
# with one copy per start (`per_start`), so one compiled function serves many starts on
# one data set (`fit`) and one start on each of many data sets (`fit_datasets`) alike:
# each is compiled once per problem shape and number of starts, whatever the optimiser.


def stack_data(problems: list[Problem]) -> Problem:
    """One problem whose data (measurements and weights) carry a leading axis, one entry per
    problem: the problems must differ in their data only (same runs, signals, grids, wheel)."""
    first = problems[0]
    # everything but the data: array leaves and structure (static fields: signals, parameters, solver)
    rest = lambda p: jax.tree_util.tree_flatten(eqx.tree_at(lambda q: (q.meas, q.sqrtw), p, (0.0, 0.0)))
    leaves0, tree0 = rest(first)
    for k, p in enumerate(problems[1:], 1):
        leaves, tree = rest(p)
        if tree != tree0 or p.meas.shape != first.meas.shape or not all(
                np.array_equal(np.asarray(a), np.asarray(b)) for a, b in zip(leaves, leaves0)):
            raise ValueError(f"stack_data: problem {k} differs from problem 0 in more than its data "
                             "(measurements and weights)")
    return eqx.tree_at(lambda q: (q.meas, q.sqrtw), first,
                       (jnp.stack([p.meas for p in problems]), jnp.stack([p.sqrtw for p in problems])))


def per_start(problem: Problem, starts: int) -> Problem:
    """The problem with one copy of its data per start (unchanged when it has them already)."""
    if problem.meas.ndim == 4:
        if problem.meas.shape[0] != starts:
            raise ValueError(f"the problem holds {problem.meas.shape[0]} data sets, but {starts} starts were given")
        return problem
    tile = lambda a: jnp.broadcast_to(a, (starts,) + a.shape)
    return eqx.tree_at(lambda q: (q.meas, q.sqrtw), problem, (tile(problem.meas), tile(problem.sqrtw)))


def _each(problem, fn, thetas):
    def one(th, meas, sqrtw):
        return fn(eqx.tree_at(lambda q: (q.meas, q.sqrtw), problem, (meas, sqrtw)), th)

    return jax.vmap(one)(thetas, problem.meas, problem.sqrtw)


@eqx.filter_jit
def _batch_linearise(problem, thetas):
    def fn(pb, th):
        both = lambda t: (lambda r: (r, r))(pb.residuals(t, "forward"))
        J, r = jax.jacfwd(both, has_aux=True)(th)
        return r, J

    return _each(problem, fn, thetas)


@eqx.filter_jit
def _batch_value_and_grad_reverse(problem, thetas):
    return _each(problem, lambda pb, th: jax.value_and_grad(lambda t: pb.loss(t, "reverse"))(th), thetas)


def batch_linearise(problem: Problem, thetas):
    """Residuals (S, N) and their forward-mode Jacobian (S, N, P) at thetas (S, P), in one pass
    (`problem` with one data set, or `stack_data` of S)."""
    thetas = np.asarray(thetas, dtype=float)  # NumPy: see optimisers._HostLoss
    return _batch_linearise(per_start(problem, thetas.shape[0]), thetas)


GRADIENTS = ("forward", "reverse")
"""How 'adam' and 'lbfgs' get the loss gradient: 'forward' as J^T r from the forward-mode
Jacobian (`batch_linearise`: cheap for a few parameters), 'reverse' by reverse mode through
the solve (`RecursiveCheckpointAdjoint`)."""


def batch_value_and_grad(problem: Problem, thetas, gradient: str = "forward"):
    """Loss (S,) and gradient (S, P) at thetas (S, P)."""
    thetas = np.asarray(thetas, dtype=float)
    if gradient == "forward":
        r, J = (np.asarray(a) for a in batch_linearise(problem, thetas))
        return 0.5 * np.sum(r * r, axis=1), np.einsum("snp,sn->sp", J, r)
    if gradient == "reverse":
        return _batch_value_and_grad_reverse(per_start(problem, thetas.shape[0]), thetas)
    raise ValueError(f"gradient = {gradient!r}: choose one of {', '.join(GRADIENTS)}")


# ---------------------------------------------------------------------- uncertainty


@dataclasses.dataclass
class Uncertainty:
    """Gauss-Newton covariance of the fitted physical parameters, and identifiability."""

    names: tuple
    values: np.ndarray
    se: np.ndarray
    """Standard errors (NaN for a parameter the data do not determine)."""
    corr: np.ndarray
    sigma2: float
    """Residual variance factor: sum(r^2) / (N - P), or 1 with known noise."""
    singular_values: np.ndarray
    """Singular values of the Jacobian in relative units d r / d log p."""
    identifiable: np.ndarray
    reasons: list


def uncertainty(problem: Problem, theta, *, known_noise: bool = False, rel_se_max: float = 0.5,
                rel_sv_min: float = 1e-7, corr_max: float = 0.9999, jac=None, res=None) -> Uncertainty:
    """Standard errors, correlation and identifiability at theta.

    cov(theta) = sigma2 (J^T J)^+ with J = d residuals / d theta (forward mode), mapped
    to physical units by the delta method, cov(p) = G cov(theta) G^T, G = dp/dtheta.
    A parameter is flagged 'not identifiable' when the Jacobian's relative singular
    values (columns scaled by |p|) have a direction below `rel_sv_min` that involves
    it (no sensitivity: the data cannot move the loss), when its relative standard
    error exceeds `rel_se_max`, or when it is correlated beyond `corr_max` with another.
    `jac`, `res`: the Jacobian and residuals at theta, when the caller has them already.
    """
    theta = jnp.asarray(theta)
    J = np.asarray(jacobian(problem, theta) if jac is None else jac)
    r = np.asarray(residuals(problem, theta) if res is None else res)
    G = problem.param.physical_jacobian(theta)
    p = problem.param.physical_many(theta[None])[0]
    names = problem.param.names
    P, N = len(names), problem.n_residuals
    sigma2 = 1.0 if known_noise else float(np.sum(r * r) / max(N - P, 1))
    # sensitivities per relative change of each physical parameter: J_p = J G^-1, scaled by p
    Jp = J @ np.linalg.inv(G)
    Js = Jp * p[None, :]
    u, s, vt = np.linalg.svd(Js, full_matrices=False)
    smax = s[0] if s.size and s[0] > 0 else 1.0
    weak = s < rel_sv_min * smax
    reasons = [[] for _ in names]
    if not np.any(s > 0):
        for k in range(P):
            reasons[k].append("the data do not depend on any fitted parameter")
    for i in np.flatnonzero(weak):
        for k in np.flatnonzero(np.abs(vt[i]) > 0.3):
            reasons[k].append(f"no sensitivity (relative singular value {s[i] / smax:.1e}"
                              + (", only a combination with " + ", ".join(names[j] for j in np.flatnonzero(np.abs(vt[i]) > 0.3) if j != k) if np.sum(np.abs(vt[i]) > 0.3) > 1 else "")
                              + ")")
    # covariance in the relative coordinates, pseudo-inverse over the determined directions
    keep = ~weak
    inv = (vt[keep].T / s[keep] ** 2) @ vt[keep]
    cov_rel = sigma2 * inv
    cov = cov_rel * np.outer(p, p)
    se = np.sqrt(np.clip(np.diag(cov), 0, None))
    d = np.sqrt(np.clip(np.diag(cov), 1e-300, None))
    corr = cov / np.outer(d, d)
    for k in range(P):
        if reasons[k]:
            continue
        rel = se[k] / abs(p[k])
        if rel > rel_se_max:
            reasons[k].append(f"relative standard error {rel:.2g} > {rel_se_max:g}")
        others = [j for j in range(P) if j != k and abs(corr[k, j]) > corr_max]
        if others:
            reasons[k].append("correlated with " + ", ".join(f"{names[j]} (r = {corr[k, j]:+.5f})" for j in others))
    identifiable = np.array([not rs for rs in reasons])
    se = np.where([any(x.startswith("no sensitivity") or x.startswith("the data do not") for x in rs) for rs in reasons],
                  np.nan, se)
    return Uncertainty(names, p, se, corr, sigma2, s / smax, identifiable, ["; ".join(rs) for rs in reasons])


# ---------------------------------------------------------------------- multi-start fit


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
    iterations: np.ndarray | None = None
    """Iterations every start took before it met the termination test (or the step limit)."""
    evaluations: int = 0
    """Batched model evaluations (each one evaluates all starts; line-search trials included)."""
    gradient: str = "forward"
    """How derivatives were taken (forward or reverse mode)."""


def _optimise(problem, theta0s, optimizer, steps, learning_rate, gradient, rtol, atol, progress):
    if optimizer not in OPTIMIZERS:
        raise ValueError(f"optimizer = {optimizer!r}: choose one of {', '.join(OPTIMIZERS)}")
    if gradient not in GRADIENTS:
        raise ValueError(f"gradient = {gradient!r}: choose one of {', '.join(GRADIENTS)}")
    if not (isinstance(steps, int) and steps >= 1):
        raise ValueError(f"steps = {steps!r}: must be an integer >= 1")
    if theta0s.shape[1] != problem.param.size:
        raise ValueError(f"theta0s has {theta0s.shape[1]} columns, the problem fits {problem.param.size} "
                         f"parameters {list(problem.param.names)}")
    problem = per_start(problem, theta0s.shape[0])
    t0 = time.perf_counter()
    if optimizer in ("lm", "gauss-newton"):
        path = opt.least_squares(lambda th: _batch_linearise(problem, th), theta0s, method=optimizer, steps=steps,
                                 rtol=rtol, atol=atol, progress=progress)
    else:
        vg = lambda th: batch_value_and_grad(problem, th, gradient)
        if optimizer == "adam":
            path = opt.adam(vg, theta0s, steps=steps, learning_rate=learning_rate, progress=progress)
        else:
            path = opt.lbfgs(vg, theta0s, steps=steps, rtol=rtol, atol=atol, progress=progress)
    wall = time.perf_counter() - t0
    if path.jacobian is None:  # gradient optimisers: one linearisation at every end point (same compiled shape)
        r, J = _batch_linearise(problem, jnp.asarray(path.thetas[:, -1]))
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
        agree = int(np.sum((final <= final[best] + tol_loss)
                           & np.all(np.abs(fitted_all - fitted_all[best]) <= 0.01 * np.abs(fitted_all[best]), axis=1)))
    theta = np.asarray(ths[best, -1])
    J, r = path.jacobian[keep][best], path.residuals[keep][best]
    # a start that diverged (Gauss-Newton can) has no covariance to report
    finite = np.isfinite(final[best]) and np.all(np.isfinite(theta)) and np.all(np.isfinite(J))
    unc = uncertainty(problem, theta, known_noise=known_noise, rel_se_max=rel_se_max, jac=J, res=r) \
        if with_uncertainty and finite else None
    names = problem.param.names
    return FitResult(
        names=names,
        start=dict(zip(names, starts_all[best].tolist())),
        fitted=dict(zip(names, fitted_all[best].tolist())),
        loss=float(final[best]),
        losses=final,
        agree=agree,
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
        iterations=path.iterations[keep],
        evaluations=path.evaluations,
        gradient=gradient if optimizer in ("adam", "lbfgs") else "forward",
    )


def fit(problem: Problem, theta0s, *, optimizer: str = "lm", steps: int = 40, learning_rate: float = 0.05,
        gradient: str = "forward", rtol: float = 1e-5, atol: float = 1e-5, known_noise: bool = False,
        rel_se_max: float = 0.5, with_uncertainty: bool = True, progress=None) -> FitResult:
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

    **Returns:**

    A `FitResult`.
    """
    theta0s = jnp.atleast_2d(jnp.asarray(theta0s, dtype=float))
    if problem.meas.ndim != 3:
        raise ValueError("fit: the problem holds several data sets (stack_data); use fit_datasets")
    path, wall = _optimise(problem, theta0s, optimizer, steps, learning_rate, gradient, rtol, atol, progress)
    return _result(problem, path, np.arange(theta0s.shape[0]), wall, theta0s, optimizer, gradient, known_noise,
                   rel_se_max, with_uncertainty)


def fit_datasets(problems: list[Problem], theta0s, *, optimizer: str = "lm", steps: int = 40,
                 learning_rate: float = 0.05, gradient: str = "forward", rtol: float = 1e-5, atol: float = 1e-5,
                 known_noise: bool = False, rel_se_max: float = 0.5, progress=None) -> list[FitResult]:
    """Fit each of many data sets of the same runs (noise realisations, bootstrap resamples)
    from one start each, all in lockstep: `fit`'s compiled code serves when len(problems)
    equals its number of starts.

    **Arguments:** `problems` that differ only in their data (see `stack_data`); `theta0s`
    (P,) or (len(problems), P); the rest as for `fit`.

    **Returns:** one single-start `FitResult` per problem, each with its own uncertainty.
    """
    K = len(problems)
    theta0s = jnp.broadcast_to(jnp.asarray(theta0s, dtype=float), (K, problems[0].param.size))
    path, wall = _optimise(stack_data(problems), theta0s, optimizer, steps, learning_rate, gradient, rtol, atol,
                           progress)
    return [_result(p, path, np.array([k]), wall, theta0s, optimizer, gradient, known_noise, rel_se_max, True)
            for k, p in enumerate(problems)]

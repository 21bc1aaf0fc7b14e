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
import optax
import optimistix as optx

from ..state import initial_state
from ..torque import ConstantTorque, PiecewiseLinearTorque
from ..wheel import SlippingWheel
from .data import Run
from .params import Parametrisation, apply
from .solve import observe

OPTIMIZERS = ("lm", "gauss-newton", "adam", "lbfgs")
"""'lm' (optimistix Levenberg-Marquardt) and 'gauss-newton' use forward-mode Jacobians of
the residuals; 'adam' and 'lbfgs' (optax) reverse-mode gradients of the loss."""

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
    run_names: tuple = eqx.field(static=True)
    n_residuals: int = eqx.field(static=True)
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
                   tuple(r.name for r in runs), count, float(rtol), float(atol), int(max_steps))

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


# ---------------------------------------------------------------------- optimisers


def _report(progress, k, loss):
    if progress is not None:
        jax.debug.callback(lambda k, l: progress(int(k), float(np.min(l))), k, loss)


def _least_squares_path(problem: Problem, solver, steps: int, progress=None):
    """theta0 -> (history of accepted theta (steps+1, P), losses (steps+1,), trial thetas (steps, P), n_steps)."""
    fn = lambda y, args: (problem.residuals(y, "forward"), None)  # (residuals, aux) as optimistix expects
    options, tags = {"jac": "fwd"}, frozenset()

    def run(theta0):
        f_struct, aux_struct = jax.eval_shape(lambda y: fn(y, None), theta0)
        state = solver.init(fn, theta0, None, options, f_struct, aux_struct, tags)
        loss0 = 0.5 * jnp.sum(fn(theta0, None)[0] ** 2)

        # the solver state holds a jaxpr (static): carry only its arrays through the loop
        dyn0, static = eqx.partition(state, eqx.is_array)

        def body(carry, _):
            y, dyn, done, n = carry
            state = eqx.combine(dyn, static)

            def go(operand):
                y, dyn = operand
                y_new, state_new, _ = solver.step(fn, y, None, options, eqx.combine(dyn, static), tags)
                return y_new, eqx.filter(state_new, eqx.is_array)

            trial = state.y_eval
            y_new, dyn_new = jax.lax.cond(done, lambda o: o, go, (y, dyn))
            state_new = eqx.combine(dyn_new, static)
            term, _ = solver.terminate(fn, y_new, None, options, state_new, tags)
            loss = jnp.where(state_new.first_step, loss0, 0.5 * jnp.sum(state_new.f_info.residual ** 2))
            _report(progress, n, loss)
            return (y_new, dyn_new, done | term, n + (~done).astype(int)), (y_new, loss, trial)

        (y, dyn, done, n), (ys, losses, trials) = jax.lax.scan(
            body, (theta0, dyn0, jnp.array(False), jnp.array(0)), None, length=steps)
        # step 1 only evaluates theta0; losses[k] is the loss at the accepted theta after k+1 steps
        losses = jnp.where(jnp.arange(steps) == 0, loss0, losses)
        # the Jacobian at the last accepted point, already linearised by the solver: reused for
        # the covariance, so no second forward-mode compilation
        J = eqx.combine(dyn, static).f_info.jac.as_matrix()
        return (jnp.concatenate([theta0[None], ys]), jnp.concatenate([loss0[None], losses]), trials, n, J)

    return run


def _optax_path(problem: Problem, name: str, steps: int, learning_rate: float, progress=None):
    loss = lambda th: problem.loss(th, "reverse")
    if name == "adam":
        opt = optax.adam(learning_rate)
        vg = jax.value_and_grad(loss)

        def run(theta0):
            def body(carry, k):
                th, st = carry
                value, g = vg(th)
                _report(progress, k, value)
                upd, st = opt.update(g, st, th)
                th_new = optax.apply_updates(th, upd)
                return (th_new, st), (th_new, value)

            (th, _), (ths, values) = jax.lax.scan(body, (theta0, opt.init(theta0)), jnp.arange(steps))
            final = loss(th)
            losses = jnp.concatenate([values, final[None]])
            return jnp.concatenate([theta0[None], ths]), losses, ths, jnp.array(steps), None

        return run
    opt = optax.lbfgs()
    vg = optax.value_and_grad_from_state(loss)

    def run(theta0):
        def body(carry, k):
            th, st = carry
            value, g = vg(th, state=st)
            _report(progress, k, value)
            g = jnp.where(jnp.isfinite(g), g, 0.0)
            upd, st = opt.update(g, st, th, value=value, grad=g, value_fn=loss)
            th_new = optax.apply_updates(th, upd)
            return (th_new, st), (th_new, value)

        (th, _), (ths, values) = jax.lax.scan(body, (theta0, opt.init(theta0)), jnp.arange(steps))
        final = loss(th)
        return jnp.concatenate([theta0[None], ths]), jnp.concatenate([values, final[None]]), ths, jnp.array(steps), None

    return run


def optimiser_path(problem: Problem, optimizer: str = "lm", *, steps: int = 40, learning_rate: float = 0.05,
                   rtol: float = 1e-10, atol: float = 1e-12, progress=None):
    """A function theta0 (P,) -> (thetas (steps+1, P), losses (steps+1,), trial thetas, steps taken, J).

    thetas[0] is the start, losses[k] the loss at thetas[k]. The trial points are
    every parameter vector the optimiser evaluated (for constraint checks). J is the
    residual Jacobian at the last accepted point for 'lm' and 'gauss-newton', else None.
    """
    if optimizer == "lm":
        return _least_squares_path(problem, optx.LevenbergMarquardt(rtol=rtol, atol=atol), steps, progress)
    if optimizer == "gauss-newton":
        return _least_squares_path(problem, optx.GaussNewton(rtol=rtol, atol=atol), steps, progress)
    if optimizer in ("adam", "lbfgs"):
        return _optax_path(problem, optimizer, steps, learning_rate, progress)
    raise ValueError(f"optimizer = {optimizer!r}: choose one of {', '.join(OPTIMIZERS)}")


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
                rel_sv_min: float = 1e-7, corr_max: float = 0.9999, jac=None) -> Uncertainty:
    """Standard errors, correlation and identifiability at theta.

    cov(theta) = sigma2 (J^T J)^+ with J = d residuals / d theta (forward mode), mapped
    to physical units by the delta method, cov(p) = G cov(theta) G^T, G = dp/dtheta.
    A parameter is flagged 'not identifiable' when the Jacobian's relative singular
    values (columns scaled by |p|) have a direction below `rel_sv_min` that involves
    it (no sensitivity: the data cannot move the loss), when its relative standard
    error exceeds `rel_se_max`, or when it is correlated beyond `corr_max` with another.
    """
    theta = jnp.asarray(theta)
    J = np.asarray(jacobian(problem, theta) if jac is None else jac)
    r = np.asarray(residuals(problem, theta))
    G = np.asarray(jax.jacfwd(problem.param.physical_vector)(theta))
    p = np.asarray(problem.param.physical_vector(theta))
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
    """Starts whose final loss and parameters match the best (within 1e-3 relative loss, 1 % parameters)."""
    best: int
    history: np.ndarray
    """Loss history (steps+1,) of the best start."""
    theta_history: np.ndarray
    """Accepted theta of every start and iteration (starts, steps+1, P)."""
    trial_history: np.ndarray
    """Every theta the optimiser evaluated (starts, steps, P)."""
    fitted_all: np.ndarray
    """Final physical parameters of every start (starts, P)."""
    starts_all: np.ndarray
    """Physical start values (starts, P)."""
    optimizer: str
    wall_time: float
    """Seconds for the multi-start optimisation (compilation included on the first call of a shape)."""
    uncertainty: Uncertainty | None
    theta: np.ndarray
    """Best unconstrained parameters."""
    jacobian: np.ndarray | None = None
    """d residuals / d theta at `theta` (forward mode), when the optimiser or the uncertainty computed it."""


@eqx.filter_jit
def _multistart(problem, theta0s, *, optimizer, steps, learning_rate, progress):
    path = optimiser_path(problem, optimizer, steps=steps, learning_rate=learning_rate, progress=progress)
    return jax.vmap(path)(theta0s)


def fit(problem: Problem, theta0s, *, optimizer: str = "lm", steps: int = 40, learning_rate: float = 0.05,
        known_noise: bool = False, rel_se_max: float = 0.5, with_uncertainty: bool = True,
        progress=None) -> FitResult:
    """Fit from many starts at once (vmapped), keep the best by final loss.

    **Arguments:**

    - `problem`: the `Problem`.
    - `theta0s`: unconstrained starts, shape (starts, P) (see `Parametrisation.sample_starts`).
    - `optimizer`: one of `OPTIMIZERS`; `steps`: its iterations; `learning_rate`: for adam.
    - `known_noise`: the weights are 1/sigma^2 of known noise (covariance not rescaled).
    - `progress`: None, or a callable(iteration, loss) called from inside the loop at every
      iteration of every start (a static argument: give the same object to reuse the compilation).

    **Returns:**

    A `FitResult`.
    """
    theta0s = jnp.atleast_2d(jnp.asarray(theta0s, dtype=float))
    t0 = time.perf_counter()
    ths, losses, trials, n, J = jax.block_until_ready(
        _multistart(problem, theta0s, optimizer=optimizer, steps=steps, learning_rate=float(learning_rate),
                    progress=progress))
    wall = time.perf_counter() - t0
    losses = np.asarray(losses)
    final = losses[:, -1]
    final = np.where(np.isfinite(final), final, np.inf)
    best = int(np.argmin(final))
    phys = jax.vmap(problem.param.physical_vector)
    fitted_all = np.asarray(phys(ths[:, -1]))
    starts_all = np.asarray(phys(theta0s))
    tol_loss = final[best] * 1e-3 + 1e-12 * problem.n_residuals
    agree = int(np.sum((final <= final[best] + tol_loss)
                       & np.all(np.abs(fitted_all - fitted_all[best]) <= 0.01 * np.abs(fitted_all[best]), axis=1)))
    theta = np.asarray(ths[best, -1])
    unc = None
    J = None if J is None else np.asarray(J[best])
    if with_uncertainty:
        if J is None:
            J = np.asarray(jacobian(problem, jnp.asarray(theta)))
        unc = uncertainty(problem, theta, known_noise=known_noise, rel_se_max=rel_se_max, jac=J)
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
        theta_history=np.asarray(ths),
        trial_history=np.asarray(trials),
        fitted_all=fitted_all,
        starts_all=starts_all,
        optimizer=optimizer,
        wall_time=wall,
        uncertainty=unc,
        theta=theta,
        jacobian=J,
    )

"""Multi-start optimisers driven from Python around one compiled model evaluation.

Each optimiser iteration calls a *batched* evaluation (all starts at once, in
lockstep) that is compiled once per problem shape, and then a small compiled
update. The loop itself runs in Python. Tracing the whole optimiser loop
instead (a `lax.scan` over steps with the ODE solve inside each step, and for
L-BFGS inside its line search's while loop as well) makes XLA compile the
solve and its derivatives several times over, which multiplies the compile time
(docs/performance.md, "Fits").

The drivers know nothing about wheels: they take callables on a (starts, P)
array of unconstrained parameters.

- `least_squares`: optimistix's Levenberg-Marquardt (`ClassicalTrustRegion`
  search, `DampedNewtonDescent`) or Gauss-Newton (`LearningRate(1)`,
  `NewtonDescent`) step logic, fed with residuals and Jacobians from
  `linearise(thetas) -> (r (S, N), J (S, N, P))`. Like optimistix's own loop it
  evaluates residuals and Jacobian at every trial point.
- `adam`: `optax.adam` on `value_and_grad(thetas) -> (loss (S,), grad (S, P))`.
- `lbfgs`: `optax.lbfgs` with its zoom line search; the line search's function
  evaluations go to the host (`jax.pure_callback`) and from there to the compiled
  `value_and_grad`, so no solve is compiled inside the line search.
"""

import dataclasses
import functools
from collections.abc import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import lineax as lx
import numpy as np
import optax
import optimistix as optx

from ..selfcheck import self_check

OPTIMIZERS = ("lm", "gauss-newton", "adam", "lbfgs")
"""'lm' (Levenberg-Marquardt) and 'gauss-newton' (optimistix step logic) use Jacobians of the
residuals; 'adam' and 'lbfgs' (optax) gradients of the loss."""


@dataclasses.dataclass
class Path:
    """What an optimiser did, for every start."""

    thetas: np.ndarray
    """Accepted iterates (starts, steps+1, P): the start first; after an early stop the last repeats."""
    losses: np.ndarray
    """Loss at `thetas` (starts, steps+1)."""
    trials: np.ndarray
    """Every parameter vector the model was evaluated at (starts, evaluations, P)."""
    iterations: np.ndarray
    """Iterations each start took until it met the termination test (or `steps`) (starts,)."""
    evaluations: int
    """Batched model evaluations (each evaluates every start once)."""
    residuals: np.ndarray | None = None
    """Residuals at the last accepted iterate (starts, N), when the optimiser had them."""
    jacobian: np.ndarray | None = None
    compile_time: float = 0.0
    """Seconds spent tracing and compiling during the run (set by the caller's clock)."""
    abandoned: np.ndarray | None = None
    """Starts ended early as stuck far above a terminated start (least_squares' `abandon`)."""
    """Jacobian at the last accepted iterate (starts, N, P), when the optimiser had it."""


def _host(tree):
    """The arrays of a pytree as NumPy arrays: the compiled updates then always see the same
    argument types (no weak types from an optimiser's init, no committed device arrays), so
    they are compiled once."""
    return jax.tree_util.tree_map(np.asarray, tree)


def _tree_where(c, new, old):
    return jax.tree_util.tree_map(lambda a, b: jnp.where(c.reshape(c.shape + (1,) * (a.ndim - c.ndim)), a, b), new, old)


def _converged(rtol, atol, y, y_diff, f, f_diff):
    # optimistix's Cauchy test (max norm): small change of both the parameters and the residuals
    y_ok = jnp.max(jnp.abs(y_diff) / (atol + rtol * jnp.abs(y))) < 1
    f_ok = jnp.max(jnp.abs(f_diff) / (atol + rtol * jnp.abs(f))) < 1
    return y_ok & f_ok


def _info(r, J):
    return optx.FunctionInfo.ResidualJac(r, lx.MatrixLinearOperator(J))


@eqx.filter_jit
def _lsq_init(solver, y0, r_struct, J_struct):
    def one(y):
        info = _info(jnp.zeros(r_struct.shape[1:]), jnp.zeros(J_struct.shape[1:]))
        return dict(
            y=y,
            y_eval=y,
            info=info,
            search=solver.search.init(y, info),
            descent=solver.descent.init(y, info),
            first=jnp.array(True),
            done=jnp.array(False),
            n=jnp.array(0),
        )

    return jax.vmap(one)(y0)


@eqx.filter_jit
def _lsq_update(solver, state, r_eval, J_eval):
    """optimistix's Gauss-Newton-family step (`AbstractGaussNewton.step`), given the residuals and
    Jacobian at the trial point state['y_eval']; every start at once."""

    def one(s, r_eval, J_eval):
        eval_info = _info(r_eval, J_eval)
        step_size, accept, _, search = solver.search.step(
            s["first"], s["y"], s["y_eval"], s["info"], eval_info, s["search"]
        )
        query = solver.descent.query(s["y_eval"], eval_info, s["descent"])
        converged = (
            _converged(solver.rtol, solver.atol, s["y_eval"], s["y_eval"] - s["y"], r_eval, r_eval - s["info"].residual)
            & ~s["first"]
        )
        y = jnp.where(accept, s["y_eval"], s["y"])
        info = _tree_where(accept, eval_info, s["info"])
        descent = _tree_where(accept, query, s["descent"])
        y_diff, _ = solver.descent.step(step_size, descent)
        # An undamped Gauss-Newton step on a (nearly) singular Jacobian can be infinite: the start
        # ends there instead of evaluating the model at a non-finite point.
        broken = ~jnp.all(jnp.isfinite(y_diff))
        y_diff = jnp.where(broken, 0.0, y_diff)
        # Also stop when the trust region has shrunk until the next step is below the parameter
        # tolerance: at the solver-noise floor of the loss every trial is rejected, so the Cauchy
        # test (which needs an accepted step) would never pass (MINPACK's "xtol" stop).
        stalled = jnp.max(jnp.abs(y_diff) / (solver.atol + solver.rtol * jnp.abs(y))) < 1
        new = dict(
            y=y,
            y_eval=y + y_diff,
            info=info,
            search=search,
            descent=descent,
            first=jnp.array(False),
            done=(accept & converged) | stalled | broken,
            n=s["n"] + 1,
        )
        new = _tree_where(s["done"], s, new)  # a start that has terminated stays where it is
        return new, 0.5 * jnp.sum(new["info"].residual ** 2)

    return jax.vmap(one)(state, r_eval, J_eval)


def _stack_path(thetas, losses, trials, iterations, evaluations, **extra):
    return Path(
        np.stack(thetas, axis=1),
        np.stack(losses, axis=1),
        np.stack(trials, axis=1),
        np.asarray(iterations),
        evaluations,
        **extra,
    )


@functools.lru_cache(maxsize=None)
def _solver(method: str, rtol: float, atol: float):
    # one instance per setting: the compiled update is keyed on it
    if method == "lm":
        return optx.LevenbergMarquardt(rtol=rtol, atol=atol)
    if method == "gauss-newton":
        return optx.GaussNewton(rtol=rtol, atol=atol)
    raise ValueError(f"method = {method!r}: 'lm' or 'gauss-newton'")


def least_squares(
    linearise: Callable,
    theta0s,
    *,
    method: str = "lm",
    steps: int = 40,
    rtol: float = 1e-8,
    atol: float = 1e-8,
    progress: Callable | None = None,
    abandon: bool = True,
    partial: bool = False,
) -> Path:
    """Levenberg-Marquardt ('lm') or Gauss-Newton ('gauss-newton') from every start at once.

    **Arguments:**

    - `linearise`: thetas (S, P) -> (residuals (S, N), Jacobian (S, N, P)).
    - `theta0s`: the starts (S, P).
    - `steps`: at most this many iterations (= evaluations); the loop ends early when every
      start has met optimistix's Cauchy test (the accepted step changed theta by less than
      atol + rtol |theta| and every residual by less than atol + rtol |r|) or its next step
      would change theta by less than atol + rtol |theta|.
    - `progress`: None or a callable(iteration, best loss) called after every iteration.
    - `abandon`: end a start stuck at more than twice a terminated start's loss (see the loop).
    - `partial`: `linearise(thetas, active)` takes a bool (S,) of the starts still running and may
      return anything finite for the others (whose state no longer changes): a terminated start
      then costs no solve.
    """
    self_check()  # its linear solves meet a wrong result of the legacy runtime (jaxwheel.runtime)
    solver = _solver(method, float(rtol), float(atol))
    y0 = jnp.asarray(theta0s, dtype=float)
    abandoned = np.zeros(y0.shape[0], bool)
    state = None
    thetas, losses, trials = [np.asarray(y0)], [], []
    for k in range(steps):
        y_eval = y0 if state is None else state["y_eval"]
        r, J = linearise(y_eval, ~np.asarray(state["done"])) if partial and state is not None else linearise(y_eval)
        trials.append(np.asarray(y_eval))
        if state is None:
            state = _lsq_init(
                solver, y0, jax.ShapeDtypeStruct(r.shape, r.dtype), jax.ShapeDtypeStruct(J.shape, J.dtype)
            )
        state, loss = _lsq_update(solver, state, r, J)
        loss = np.asarray(loss)
        thetas.append(np.asarray(state["y"]))
        losses.append(loss)
        if abandon:
            # Lockstep: the loop runs until the last start terminates, and a start in a local minimum
            # crawls until the step cap. Such a start is ended once a terminated start's loss is below
            # half its own and its loss fell by less than 1 % over the last 5 iterations: it would
            # need a miracle to become the best. (Measured on configs/fit_example.toml: one of four
            # starts crawled from iteration 16 to the cap of 30 at 43 times the best loss.)
            done = np.asarray(state["done"])
            if np.any(done) and len(losses) > 5:
                best_done = np.min(np.where(done, loss, np.inf))
                stuck = ~done & (loss > 2 * best_done) & (losses[-6] - loss < 0.01 * loss)
                if np.any(stuck):
                    state = dict(state, done=jnp.logical_or(state["done"], jnp.asarray(stuck)))
                    abandoned |= stuck
        if progress is not None:
            progress(k, float(np.min(loss)))
        if bool(np.all(state["done"])):
            break
    losses = [losses[0]] + losses  # the first step only evaluates the start: its loss is the start's
    while len(thetas) < steps + 1:
        thetas.append(thetas[-1])
        losses.append(losses[-1])
    info = state["info"]
    return _stack_path(
        thetas,
        losses,
        trials,
        np.asarray(state["n"]),
        len(trials),
        residuals=np.asarray(info.residual),
        jacobian=np.asarray(info.jac.as_matrix()),
        abandoned=abandoned,
    )


@functools.lru_cache(maxsize=None)
def _adam_update(learning_rate: float):
    opt = optax.adam(learning_rate)

    @jax.jit
    def update(grads, opt_state, thetas):
        def one(g, s, th):
            upd, s = opt.update(g, s, th)
            return optax.apply_updates(th, upd), s

        return jax.vmap(one)(grads, opt_state, thetas)

    return opt, update


def adam(
    value_and_grad: Callable,
    theta0s,
    *,
    steps: int = 200,
    learning_rate: float = 0.05,
    progress: Callable | None = None,
) -> Path:
    """`optax.adam` from every start at once, `steps` iterations (no early stop).

    `value_and_grad`: thetas (S, P) -> (loss (S,), gradient (S, P)).
    """
    opt, update = _adam_update(float(learning_rate))
    th = jnp.asarray(theta0s, dtype=float)
    st = _host(jax.vmap(opt.init)(th))
    thetas, losses = [np.asarray(th)], []
    for k in range(steps):
        v, g = value_and_grad(th)
        losses.append(np.asarray(v))
        if progress is not None:
            progress(k, float(np.min(losses[-1])))
        g = np.where(np.isfinite(g), g, 0.0)
        th, st = _host(update(g, st, th))
        thetas.append(th)
    losses.append(np.asarray(value_and_grad(th)[0]))
    return _stack_path(thetas, losses, thetas, np.full(th.shape[0], steps), steps + 1)


class _HostLoss:
    """The loss seen by optax's L-BFGS inside its compiled update: a host callback to the
    caller's `value_and_grad`, which `lbfgs` sets before each run (so one compiled update
    serves every run of the same shape; not re-entrant)."""

    def __init__(self):
        self.value_and_grad, self.log, self.shape = None, [], None

    def __call__(self, thetas):
        thetas = np.asarray(thetas, float).reshape(self.shape)
        # JAX runs callbacks with the default device set and makes the arrays created there
        # committed to it; either would miss the compiled value_and_grad's cache and compile it
        # again. So: no default device, and a NumPy array (uncommitted) as the argument.
        with jax.default_device(None):
            v, g = self.value_and_grad(thetas)
        v, g = np.asarray(v, float), np.asarray(g, float)
        self.log.append((thetas, v))
        return v, g


@functools.lru_cache(maxsize=None)
def _lbfgs_step(S: int, P: int, rtol: float, atol: float):
    host = _HostLoss()
    host.shape = (S, P)

    def evaluate(t):
        shapes = (jax.ShapeDtypeStruct((), jnp.float64), jax.ShapeDtypeStruct(t.shape, jnp.float64))
        # broadcast_all: the callback always sees the whole (S, P) batch, so the compiled
        # value_and_grad is called with one shape only
        return jax.pure_callback(host, shapes, t, vmap_method="broadcast_all")

    @jax.custom_vjp
    def loss(t):
        return evaluate(t)[0]

    def loss_fwd(t):
        v, g = evaluate(t)
        return v, g

    loss.defvjp(loss_fwd, lambda g, ct: (ct * g,))
    opt = optax.lbfgs()

    @jax.jit
    def step(thetas, opt_state, done):
        def one(t, s, done):
            v, g = optax.value_and_grad_from_state(loss)(t, state=s)
            upd, s_new = opt.update(g, s, t, value=v, grad=g, value_fn=loss)
            t_new = optax.apply_updates(t, upd)
            v_new = optax.tree_utils.tree_get(s_new, "value")
            small = (jnp.max(jnp.abs(t_new - t) / (atol + rtol * jnp.abs(t))) < 1) & (
                jnp.abs(v_new - v) < atol + rtol * jnp.abs(v)
            )
            return (jnp.where(done, t, t_new), _tree_where(done, s, s_new), jnp.where(done, v, v_new), done | small)

        return jax.vmap(one)(thetas, opt_state, done)

    return opt, step, host


def lbfgs(
    value_and_grad: Callable,
    theta0s,
    *,
    steps: int = 60,
    rtol: float = 1e-8,
    atol: float = 1e-8,
    progress: Callable | None = None,
) -> Path:
    """`optax.lbfgs` (memory 10, zoom line search) from every start at once.

    The optax update is compiled with the loss as a host callback: each line-search trial
    (all starts, in lockstep) calls `value_and_grad` (thetas (S, P) -> (loss (S,), gradient
    (S, P))) from Python, so the model is compiled once, outside the line search. A start
    stops when an iteration changes theta by less than atol + rtol |theta| and the loss by
    less than atol + rtol |loss|; `steps` bounds the iterations (line-search trials are
    counted in `Path.evaluations`).
    """
    th = jnp.asarray(theta0s, dtype=float)
    S, P = th.shape
    opt, step, host = _lbfgs_step(S, P, float(rtol), float(atol))
    host.value_and_grad, host.log = value_and_grad, []
    th, st, done = _host((th, jax.vmap(opt.init)(th), np.zeros(S, bool)))
    n = np.zeros(S, int)
    thetas, losses = [np.asarray(th)], []
    for k in range(steps):
        active = ~done
        th, st, v, done = _host(step(th, st, done))
        n += active
        thetas.append(np.asarray(th))
        losses.append(np.asarray(v))
        if progress is not None:
            progress(k, float(np.min(losses[-1])))
        if bool(np.all(done)):
            break
    log, host.value_and_grad, host.log = host.log, None, []
    losses = [log[0][1]] + losses  # the first evaluation is at the starts
    while len(thetas) < steps + 1:
        thetas.append(thetas[-1])
        losses.append(losses[-1])
    return _stack_path(thetas, losses, [t for t, _ in log], n, len(log))

"""The posterior of the fitted parameters by NUTS (blackjax), started at the fitted optimum.

The model is the fit's own: the weighted residuals r = sqrt(w) (model - data) of every run, signal
and sample (and slip-curve entry), with Gaussian noise. When the noise is known (`known_noise`: the
weights are 1 / sigma^2 of the data's noise) the log likelihood is -0.5 sum r^2; otherwise every
signal of every run (and every slip-curve table) gets its own noise scale, estimated at the optimum
as the mean of its r^2 corrected for the fitted degrees of freedom (an empirical-Bayes plug-in, the
per-signal version of the standard errors' sigma^2).

The sampler moves in unbounded coordinates z: the parameters' unit coordinates u = sigmoid(z) of the
feasible set (`Parametrisation`: log p_k = log L_k + (log U_k - log L_k) u_k, L_k and U_k narrowed
by the partner fitted before it), so every draw is a valid wheel. The prior is uniform on the feasible
set in physical units unless `[fit.prior]` names another (normal or lognormal, truncated to it); the
log density includes the log Jacobian of z -> p, which is triangular (L_k, U_k depend only on the
parameters before k).

The gradient NUTS needs comes from the forward-mode Jacobian of the residuals (P tangents through the
solve, `problem.linearise_group` and its per-element `lax.map` over the runs), not from reverse mode
through the solve, which costs many times more for a few parameters (docs/identification.md).
Every chain is one call of one compiled program (window adaptation of the step size and a diagonal
mass matrix, then the draws); the chains run on one thread per core.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import time
import warnings

import numpy as np

METHODS = ("nuts", "laplace")
"""`[fit.posterior] method`: NUTS, or the Laplace approximation at the optimum."""
PRIORS = ("uniform", "normal", "lognormal")
"""The priors `[fit.prior]` names: uniform on the feasible set (the default), normal (mean, sd) and
lognormal (median, sigma of log), both truncated to the feasible set."""


@dataclasses.dataclass(frozen=True)
class Prior:
    """The prior of one parameter (physical units)."""

    kind: str = "uniform"
    """One of `PRIORS`."""
    a: float = 0.0
    """normal: the mean; lognormal: the median (physical units)."""
    b: float = 1.0
    """normal: the standard deviation (physical units); lognormal: the standard deviation of log p."""


@dataclasses.dataclass(frozen=True)
class PosteriorSettings:
    """`[fit.posterior]` and `[fit.prior]`."""

    draws: int = 1000
    """Draws kept per chain."""
    warmup: int = 1000
    """Adaptation steps per chain (step size and diagonal mass matrix; discarded)."""
    chains: int | None = None
    """Chains; None: one per core."""
    seed: int = 0
    priors: dict = dataclasses.field(default_factory=dict)
    """{name: Prior} (every other parameter: uniform)."""
    method: str = "nuts"
    """'nuts' (the default), or 'laplace': independent draws of the Gaussian at the optimum (the
    Gauss-Newton covariance in the sampler's coordinates z, mapped onto the feasible set; priors not
    applied): a first look in seconds, not a posterior."""

    def __post_init__(self):
        if self.method not in METHODS:
            raise ValueError(f"[fit.posterior] method = {self.method!r}: choose one of {', '.join(METHODS)}")
        for k, least in (("draws", 1), ("warmup", 1), ("seed", 0)):
            v = getattr(self, k)
            if isinstance(v, bool) or not isinstance(v, int) or v < least:
                raise ValueError(f"[fit.posterior] {k} = {v!r}: must be an integer >= {least}")
        if self.chains is not None and (
            isinstance(self.chains, bool) or not isinstance(self.chains, int) or self.chains < 1
        ):
            raise ValueError(f"[fit.posterior] chains = {self.chains!r}: must be an integer >= 1")
        for n, p in self.priors.items():
            if p.kind not in PRIORS:
                raise ValueError(f"[fit.prior] {n}: unknown prior {p.kind!r}; choose one of {', '.join(PRIORS)}")
            if p.kind != "uniform" and not (
                math.isfinite(p.a) and math.isfinite(p.b) and p.b > 0 and (p.kind == "normal" or p.a > 0)
            ):
                raise ValueError(
                    f"[fit.prior] {n} = {p.kind}({p.a!r}, {p.b!r}): needs a finite "
                    + ("mean and sd > 0" if p.kind == "normal" else "median > 0 and sigma > 0")
                )

    def n_chains(self) -> int:
        from ..batching import default_workers

        return self.chains if self.chains is not None else default_workers()


def parse_prior(where: str, name: str, value) -> Prior:
    """A `[fit.prior]` entry: "uniform", {normal = [mean, sd]} or {lognormal = [median, sigma_log]}."""
    if value == "uniform":
        return Prior()
    if isinstance(value, dict) and len(value) == 1:
        ((kind, args),) = value.items()
        if (
            kind in ("normal", "lognormal")
            and isinstance(args, list)
            and len(args) == 2
            and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in args)
        ):
            return Prior(kind, float(args[0]), float(args[1]))
        if kind not in PRIORS:
            raise ValueError(f"{where}: [fit.prior] {name}: unknown prior {kind!r}; choose one of {', '.join(PRIORS)}")
    raise ValueError(
        f'{where}: [fit.prior] {name} = {value!r}: give "uniform", {{normal = [mean, sd]}} or '
        "{lognormal = [median, sigma_log]}"
    )


def noise_scales(problem, residuals, known_noise: bool) -> np.ndarray:
    """The variance factor of every residual (N,): 1 with known noise, else per signal of each run
    (and per slip-curve table) mean(r^2) N_g / (N_g - P N_g / N) at the optimum (0-weight entries: 1)."""
    r = np.asarray(residuals, float)
    if known_noise:
        return np.ones_like(r)
    group = np.zeros(r.size, int)
    n_series = int(np.prod(problem.meas.shape[-3:])) if problem.n_runs else 0
    if n_series:
        R, S, L = problem.meas.shape[-3:]
        group[:n_series] = (np.arange(R)[:, None, None] * S + np.arange(S)[None, :, None] + 0 * np.arange(L)).ravel()
    group[n_series:] = group[:n_series].max(initial=-1) + 1
    sqrtw = np.concatenate([np.asarray(problem.sqrtw).reshape(-1), np.asarray(problem.curve_sqrtw).reshape(-1)])
    used = sqrtw > 0
    N, P = int(used.sum()), problem.param.size
    c = np.ones_like(r)
    for g in np.unique(group[used]):
        m = used & (group == g)
        n_g = int(m.sum())
        c[m] = max(float(np.sum(r[m] ** 2)) / max(n_g - P * n_g / N, 1.0), 1e-300)
    return c


def _loglik(theta, problem, inv_c):
    from .problem import linearise_posterior

    r, _ = linearise_posterior(problem, theta)
    return -0.5 * (inv_c * r) @ r


def _loglik_fwd(perturbed, theta, problem, inv_c):
    from .problem import linearise_posterior

    r, J = linearise_posterior(problem, theta)
    return -0.5 * (inv_c * r) @ r, -(J.T @ (inv_c * r))


def _loglik_bwd(grad, ct, perturbed, theta, problem, inv_c):
    return ct * grad


_LOGLIK = None


def _loglik_vjp():
    """The Gaussian log likelihood of theta, whose reverse-mode gradient is J^T C^-1 r from the
    forward-mode Jacobian (made on first use: equinox is imported then, not with this module)."""
    global _LOGLIK
    if _LOGLIK is None:
        import equinox as eqx

        fn = eqx.filter_custom_vjp(_loglik)
        fn.def_fwd(_loglik_fwd)
        fn.def_bwd(_loglik_bwd)
        _LOGLIK = fn
    return _LOGLIK


def unwhiten(problem, z_opt, W, x):
    """(theta, physical values, log Jacobian of the uniform prior) at the whitened point x: z = z_opt + W x,
    u = sigmoid(z) in (0, 1), theta = arcsin(2 u - 1), the values `problem.param.from_unit(u)`. The log
    Jacobian is that of the map z -> values: d p_k / d z_k = |d p_k / d u_k| u_k (1 - u_k)."""
    import jax
    import jax.numpy as jnp

    z = z_opt + W @ x
    u = jax.nn.sigmoid(z)
    p, log_span = problem.param.from_unit(u)
    return jnp.arcsin(2.0 * u - 1.0), p, log_span + jnp.sum(jax.nn.log_sigmoid(z) + jax.nn.log_sigmoid(-z))


def _target_class():
    import equinox as eqx
    import jax
    import jax.numpy as jnp

    class Target(eqx.Module):
        """The log posterior density of the whitened coordinates x (z = z_opt + W x), up to a constant:
        a pytree, so one compiled chain serves every data set of the same shapes."""

        problem: object
        inv_c: jax.Array
        W: jax.Array
        z_opt: jax.Array
        priors: tuple = eqx.field(static=True)

        def __call__(self, x):
            theta, p, logj = unwhiten(self.problem, self.z_opt, self.W, x)  # the uniform prior on the feasible set
            for n, pr in self.priors:
                if pr.kind == "normal":
                    logj = logj - 0.5 * ((p[n] - pr.a) / pr.b) ** 2
                elif pr.kind == "lognormal":
                    logj = logj - 0.5 * ((jnp.log(p[n]) - math.log(pr.a)) / pr.b) ** 2 - jnp.log(p[n])
            return _loglik_vjp()(theta, self.problem, self.inv_c) + logj

    return Target


_TARGET: list = []


def target(problem, scales, W, z_opt, priors: dict):
    """The log density NUTS samples (see `_target_class`)."""
    import jax.numpy as jnp

    if not _TARGET:
        _TARGET.append(_target_class())
    pri = tuple(sorted((n, p) for n, p in priors.items() if p.kind != "uniform"))
    return _TARGET[0](problem, jnp.asarray(1.0 / np.asarray(scales)), jnp.asarray(W), jnp.asarray(z_opt), pri)


def z_of_theta(theta) -> np.ndarray:
    """The sampler's coordinates z = logit(u) of the optimiser's theta (u = (1 + sin theta) / 2)."""
    u = np.clip(0.5 * (1.0 + np.sin(np.asarray(theta, float))), 1e-12, 1 - 1e-12)
    return np.log(u) - np.log1p(-u)


@dataclasses.dataclass
class Posterior:
    """NUTS draws of the fitted parameters."""

    names: tuple
    draws: np.ndarray
    """(chains, draws, P) physical values."""
    diverging: np.ndarray
    """(chains, draws) bool."""
    acceptance: np.ndarray
    """(chains, draws) mean acceptance probability of each transition."""
    steps: np.ndarray
    """(chains, draws) leapfrog steps of each transition."""
    step_size: np.ndarray
    """(chains,) adapted step sizes."""
    wall_time: float
    compile_time: float
    settings: PosteriorSettings
    library: str = "blackjax"

    def inference_data(self, units: dict | None = None):
        """An `arviz.InferenceData`: posterior (chain, draw, one variable per parameter) and
        sample_stats (diverging, acceptance_rate, n_steps, step_size)."""
        az = _arviz()
        post = {n: self.draws[:, :, k] for k, n in enumerate(self.names)}
        stats = {
            "diverging": self.diverging,
            "acceptance_rate": self.acceptance,
            "n_steps": self.steps,
            "step_size": np.broadcast_to(self.step_size[:, None], self.diverging.shape),
        }
        with _quiet():
            idata = az.from_dict(posterior=post, sample_stats=stats)
        for n in self.names:
            idata.posterior[n].attrs["units"] = (units or {}).get(n, "")
        idata.posterior.attrs.update(sampler=self.sampler, warmup=self.settings.warmup, seed=self.settings.seed)
        return idata

    def summary(self) -> dict:
        """{name: {mean, sd, q5, q95, r_hat, ess_bulk}} and the divergences."""
        az = _arviz()
        idata = self.inference_data()
        with _quiet():
            s = az.summary(idata, hdi_prob=0.9, kind="all", round_to="none")
        q = {n: np.quantile(self.draws[:, :, k], [0.05, 0.95]) for k, n in enumerate(self.names)}
        out = {
            n: {
                "mean": float(s.loc[n, "mean"]),
                "sd": float(s.loc[n, "sd"]),
                "q5": float(q[n][0]),
                "q95": float(q[n][1]),
                "r_hat": float(s.loc[n, "r_hat"]),
                "ess_bulk": float(s.loc[n, "ess_bulk"]),
            }
            for n in self.names
        }
        return {
            "parameters": out,
            "divergences": int(self.diverging.sum()),
            "chains": int(self.draws.shape[0]),
            "draws": int(self.draws.shape[1]),
            "warmup": self.settings.warmup,
            "seed": self.settings.seed,
            "sampler": self.sampler,
            "wall_time_s": self.wall_time,
            "compile_time_s": self.compile_time,
        }

    @property
    def sampler(self) -> str:
        return "Laplace (Gaussian at the optimum)" if self.library == "laplace" else f"NUTS ({self.library})"

    def table(self) -> str:
        s = self.summary()
        wn = max([14] + [len(n) for n in self.names])
        head = f"{'parameter':<{wn}} {'mean':>11} {'sd':>10} {'5 %':>11} {'95 %':>11} {'R-hat':>7} {'ESS bulk':>9}"
        lines = [head, "-" * len(head)]
        for n, v in s["parameters"].items():
            lines.append(
                f"{n:<{wn}} {v['mean']:>11.5g} {v['sd']:>10.3g} {v['q5']:>11.5g} {v['q95']:>11.5g} "
                f"{v['r_hat']:>7.3f} {v['ess_bulk']:>9.0f}"
            )
        lines.append(
            f"{s['chains']} chains x {s['draws']} draws (after {s['warmup']} warmup), {s['divergences']} divergences"
        )
        return "\n".join(lines)


@contextlib.contextmanager
def _quiet():
    """The libraries' FutureWarnings and DeprecationWarnings (ArviZ's migration notice) kept off the console."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        warnings.simplefilter("ignore", DeprecationWarning)
        yield


def _arviz():
    with _quiet():
        import arviz as az
    return az


def whitening(theta, jacobian, scales) -> np.ndarray:
    """A factor W (P, P) with W W^T the Gauss-Newton covariance of z at the optimum: (J_z^T C^-1 J_z)^-1,
    J_z = d r / d z = J diag(sqrt(u (1 - u))) (theta = arcsin(2 u - 1), u = sigmoid(z)). NUTS then
    samples x with z = z_opt + W x, where the posterior is close to a unit normal: the step size
    stays near 1 with a few leapfrog steps per draw instead of tens in z (the fitted parameters are
    correlated, and their standard errors span orders of magnitude). Directions the data do not
    determine keep a unit scale."""
    u = 0.5 * (1.0 + np.sin(np.asarray(theta, float)))
    Jz = np.asarray(jacobian, float) * np.sqrt(u * (1 - u))[None, :]
    H = Jz.T @ (Jz / np.asarray(scales)[:, None])
    w, V = np.linalg.eigh(0.5 * (H + H.T))
    w = np.where(w > 1e-12 * max(w.max(), 1e-300), w, 1.0)
    return V @ np.diag(1.0 / np.sqrt(w))


def sample_posterior(
    problem,
    theta,
    residuals,
    settings: PosteriorSettings,
    *,
    known_noise: bool = False,
    jacobian=None,
    progress=None,
    on_draws=None,
) -> Posterior:
    """NUTS from the fitted optimum `theta` (the optimiser's coordinates) with its `residuals`.

    Every chain starts at the optimum with its own key (`settings.seed`, chain index); warmup is
    blackjax's window adaptation (step size to 0.8 acceptance, diagonal mass matrix), then
    `settings.draws` draws. One compiled program serves every chain; the chains run on one thread
    per core. `progress(chain)` is called as each chain ends, `on_draws(chain, done, draws, divergences,
    step_size)` after its warmup and at every quarter of its draws (from inside the compiled chain).
    `settings.method = "laplace"` draws from the Gaussian at the optimum instead (no chain, no compile)."""
    import jax
    import jax.numpy as jnp

    from ..batching import default_workers
    from .fit import CompileClock

    if problem.vehicle is not None and settings.method != "laplace":
        raise ValueError(
            "NUTS samples the posterior of wheel fits (time series and slip curves); a vehicle fit takes "
            'method = "laplace"'
        )
    from .problem import linearise_starts

    scales = noise_scales(problem, residuals, known_noise)
    if jacobian is None:
        jacobian = linearise_starts(problem, np.asarray(theta, float)[None])[1][0]
    W = whitening(theta, jacobian, scales)
    z_opt = z_of_theta(theta)
    C = settings.n_chains()
    if settings.method == "laplace":
        return _laplace(problem, W, z_opt, settings, C)
    log_density = target(problem, scales, W, z_opt, settings.priors)
    z0 = jnp.zeros(z_opt.shape)
    run = _chain_program(settings.warmup, settings.draws)
    keys = jax.random.split(jax.random.PRNGKey(settings.seed), C)
    t0 = time.perf_counter()
    outs: list = [None] * C
    _PROGRESS[:] = [on_draws]
    with CompileClock() as clock:
        # compiled ahead of the chains, which then all run at once (one thread per core)
        leaves, tree = jax.tree_util.tree_flatten(log_density)
        key = (settings.warmup, settings.draws, tree, tuple((np.shape(a), np.result_type(a)) for a in leaves))
        if key not in _COMPILED:
            _COMPILED[key] = run.lower(log_density, keys[0], z0, jnp.int32(0)).compile()
        compiled = _COMPILED[key]
        call = lambda c: jax.tree_util.tree_map(np.asarray, compiled(log_density, keys[c], z0, jnp.int32(c)))
        if C == 1:
            outs[0] = call(0)
            if progress is not None:
                progress(0)
        else:
            from concurrent.futures import ThreadPoolExecutor

            with ThreadPoolExecutor(min(C, default_workers()), thread_name_prefix="jaxwheel-nuts") as pool:
                for c, out in zip(range(C), pool.map(call, range(C))):
                    outs[c] = out
                    if progress is not None:
                        progress(c)
    _PROGRESS[:] = [None]
    wall = time.perf_counter() - t0
    zs = z_opt + np.stack([o[0] for o in outs]) @ W.T
    draws = problem.param.physical_many(np.arcsin(2.0 / (1.0 + np.exp(-zs.reshape(-1, zs.shape[-1]))) - 1.0))
    return Posterior(
        names=problem.param.names,
        draws=draws.reshape(zs.shape),
        diverging=np.stack([o[1] for o in outs]),
        acceptance=np.stack([o[2] for o in outs]),
        steps=np.stack([o[3] for o in outs]),
        step_size=np.array([float(o[4]) for o in outs]),
        wall_time=wall,
        compile_time=clock.seconds,
        settings=settings,
    )


def _laplace(problem, W, z_opt, settings: PosteriorSettings, chains: int) -> Posterior:
    """Independent draws z = z_opt + W x, x ~ N(0, I), mapped onto the feasible set (the priors unused)."""
    t0 = time.perf_counter()
    x = np.random.default_rng(settings.seed).standard_normal((chains, settings.draws, z_opt.size))
    zs = z_opt + x @ W.T
    draws = problem.param.physical_many(np.arcsin(2.0 / (1.0 + np.exp(-zs.reshape(-1, zs.shape[-1]))) - 1.0))
    shape = (chains, settings.draws)
    return Posterior(
        names=problem.param.names,
        draws=draws.reshape(zs.shape),
        diverging=np.zeros(shape, bool),
        acceptance=np.ones(shape),
        steps=np.zeros(shape, int),
        step_size=np.full(chains, np.nan),
        wall_time=time.perf_counter() - t0,
        compile_time=0.0,
        settings=settings,
        library="laplace",
    )


_PROGRESS: list = [None]
"""The sink of the chains' progress reports while `sample_posterior` runs: on_draws(chain, draws done,
draws, divergences so far, step size) (None: silent)."""


def _report(chain, done, total, divergences, step_size):
    sink = _PROGRESS[0]
    if sink is not None:
        sink(int(chain), int(done), int(total), int(divergences), float(step_size))


def _chain_program(warmup: int, draws: int):
    import equinox as eqx

    return _CHAIN_PROGRAMS.setdefault(
        (warmup, draws),
        eqx.filter_jit(lambda log_density, key, z0, chain: _chain(log_density, key, z0, chain, warmup, draws)),
    )


_CHAIN_PROGRAMS: dict = {}
_COMPILED: dict = {}
"""The compiled chains, by (warmup, draws, the target's structure and shapes): a posterior of other data
of the same shapes (another noise seed) reuses one."""


def _chain(log_density, key, z0, chain, warmup: int, draws: int):
    import blackjax
    import jax
    import jax.numpy as jnp

    k_warm, k_draw = jax.random.split(key)
    adapt = blackjax.window_adaptation(blackjax.nuts, log_density, target_acceptance_rate=0.8)
    (state, params), _ = adapt.run(k_warm, z0, num_steps=warmup)
    kernel = blackjax.nuts(log_density, **params)
    every = max(draws // 4, 1)
    jax.debug.callback(_report, chain, 0, draws, 0, params["step_size"])

    def step(carry, args):
        state, n_div = carry
        k, i = args
        state, info = kernel.step(k, state)
        n_div = n_div + info.is_divergent.astype(jnp.int32)
        jax.lax.cond(
            (i + 1) % every == 0,
            lambda: jax.debug.callback(_report, chain, i + 1, draws, n_div, params["step_size"]),
            lambda: None,
        )
        return (state, n_div), (state.position, info.is_divergent, info.acceptance_rate, info.num_integration_steps)

    _, (zs, div, acc, n) = jax.lax.scan(
        step, (state, jnp.int32(0)), (jax.random.split(k_draw, draws), jnp.arange(draws))
    )
    return zs, div, acc, n, params["step_size"]

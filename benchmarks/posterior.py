"""What moves the NUTS posterior of configs/fit_example.toml (issue 31, item 5).

Run on demand (not a test):

    python benchmarks/posterior.py [--warmup 200] [--draws 200] [--full]

The fit first (`report.run_fit`, as `jaxwheel fit` does, on the legacy runtime `jaxwheel fit` takes
for wheel fits), then one chain per variant, each compiled before it is timed:

- `forward`: the shipped target (gradient J^T C^-1 r from the forward-mode Jacobian, 4 tangents
  through each run's solve; `jaxwheel.identify.posterior`);
- `reverse`: the same log density differentiated by reverse mode through the solve
  (`Problem.residuals(theta, "reverse")`: the runs vmapped, RecursiveCheckpointAdjoint);
- `depth N`: the shipped target with NUTS's tree depth capped at N doublings;
- `step only`: the shipped target, warmup adapting the step size alone (dual averaging, the mass
  matrix left at the identity: the chains already move in coordinates whitened by the LM covariance).

Columns: leapfrog steps per draw, milliseconds per gradient (wall / leapfrog steps of the draws),
milliseconds per iteration, and the projection to 4 chains x (1000 draws + 1000 warmup) on the
machine's cores (iterations x ms per iteration x 4 / cores). `--full` also times the shipped
`sample_posterior` with 4 chains x 1000 draws after 1000 warmup (`--full-warmups 1000,200`: after each). The machine's load is printed.
"""

import argparse
import os
import time
from pathlib import Path

import jax

from jaxwheel.runtime import apply_legacy_fixes, use_fast_cpu_runtime

if use_fast_cpu_runtime() == "legacy":
    apply_legacy_fixes()
jax.config.update("jax_enable_x64", True)

import equinox as eqx  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from jaxwheel.config.fit import load_fit_config  # noqa: E402
from jaxwheel.identify import posterior as post  # noqa: E402
from jaxwheel.identify.report import run_fit  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


class ReverseTarget(eqx.Module):
    """The shipped target's log density (uniform prior), its gradient by reverse mode through the solve."""

    problem: object
    inv_c: jax.Array
    W: jax.Array
    z_opt: jax.Array

    def __call__(self, x):
        theta, _, logj = post.unwhiten(self.problem, self.z_opt, self.W, x)
        r = self.problem.residuals(theta, "reverse")
        return -0.5 * (self.inv_c * r) @ r + logj


def chain(log_density, key, z0, warmup, draws, depth=10, step_only=False):
    import blackjax

    k_warm, k_draw = jax.random.split(key)
    if step_only:
        from blackjax.adaptation.step_size import dual_averaging_adaptation

        init, update, final = dual_averaging_adaptation(0.8)
        kernel0 = lambda h: blackjax.nuts(log_density, jnp.exp(h), jnp.ones(z0.shape), max_num_doublings=depth)

        def warm(carry, k):
            state, da = carry
            state, info = kernel0(da.log_step_size).step(k, state)
            return (state, update(da, info.acceptance_rate)), None

        state0 = blackjax.nuts(log_density, 1.0, jnp.ones(z0.shape)).init(z0)
        (state, da), _ = jax.lax.scan(warm, (state0, init(1.0)), jax.random.split(k_warm, warmup))
        params = {"step_size": final(da), "inverse_mass_matrix": jnp.ones(z0.shape)}
    else:
        adapt = blackjax.window_adaptation(
            blackjax.nuts, log_density, target_acceptance_rate=0.8, max_num_doublings=depth
        )
        (state, params), _ = adapt.run(k_warm, z0, num_steps=warmup)
    kernel = blackjax.nuts(log_density, params["step_size"], params["inverse_mass_matrix"], max_num_doublings=depth)

    def step(state, k):
        state, info = kernel.step(k, state)
        return state, (state.position, info.num_integration_steps, info.is_divergent)

    _, (zs, n, div) = jax.lax.scan(step, state, jax.random.split(k_draw, draws))
    return zs, n, div, params["step_size"]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--warmup", type=int, default=200)
    ap.add_argument("--draws", type=int, default=200)
    ap.add_argument("--full", action="store_true")
    ap.add_argument(
        "--full-warmups",
        default="1000",
        help="with --full: the warmup lengths to time the shipped sampler with (4 x 1000 draws each), e.g. 1000,200",
    )
    ap.add_argument("--variants", default="forward,reverse,depth 3,step only")
    args = ap.parse_args()
    print(f"load before: {os.getloadavg()}")
    cfg = load_fit_config(ROOT / "configs" / "fit_example.toml")
    t = time.perf_counter()
    problem, res = run_fit(cfg, progress=False)
    print(f"fit: {time.perf_counter() - t:.1f} s (compile included), loss {res.loss:.6g}")
    scales = post.noise_scales(problem, res.residuals, cfg.known_noise)
    W = post.whitening(res.theta, res.jacobian, scales)
    z_opt = post.z_of_theta(res.theta)
    fwd = post.target(problem, scales, W, z_opt, {})
    rev = ReverseTarget(problem, jnp.asarray(1.0 / scales), jnp.asarray(W), jnp.asarray(z_opt))
    z0 = jnp.zeros(z_opt.shape)
    key = jax.random.PRNGKey(0)
    cores = os.cpu_count() or 1
    rows = []
    for name in filter(None, args.variants.split(",")):
        target = rev if name == "reverse" else fwd
        depth = int(name.split()[1]) if name.startswith("depth") else 10
        step_only = name == "step only"
        fn = eqx.filter_jit(lambda ld, k, z, d=depth, s=step_only: chain(ld, k, z, args.warmup, args.draws, d, s))
        t = time.perf_counter()
        compiled = fn.lower(target, key, z0).compile() if hasattr(fn, "lower") else fn
        t_compile = time.perf_counter() - t
        t = time.perf_counter()
        zs, n, div, h = jax.tree_util.tree_map(np.asarray, compiled(target, key, z0))
        wall = time.perf_counter() - t
        steps = float(n.mean())
        # the warmup's steps are not reported by every variant: take the draws' mean for both phases
        per_iter = wall / (args.warmup + args.draws)
        per_grad = per_iter / steps
        sd = (z_opt + zs @ W.T).std(axis=0)
        rows.append(
            (name, t_compile, steps, 1e3 * per_grad, 1e3 * per_iter, 2000 * per_iter * 4 / cores, h, div.sum(), sd)
        )
        print(
            f"{name:<10} compile {t_compile:6.1f} s  steps/draw {steps:5.2f}  ms/gradient {1e3 * per_grad:7.2f}  "
            f"ms/iteration {1e3 * per_iter:7.2f}  4 x 2000 on {cores} cores {2000 * per_iter * 4 / cores:6.1f} s  "
            f"step size {float(h):.3f}  divergences {int(div.sum())}  sd(z) {np.array2string(sd, precision=3)}  "
            f"load {os.getloadavg()[0]:.1f}",
            flush=True,
        )
    for warmup in map(int, args.full_warmups.split(",")) if args.full else ():
        s = post.PosteriorSettings(draws=1000, warmup=warmup, chains=4)
        p = post.sample_posterior(
            problem, res.theta, res.residuals, s, known_noise=cfg.known_noise, jacobian=res.jacobian
        )
        print(
            f"shipped 4 x (1000 + {warmup}): {p.wall_time:.1f} s after {p.compile_time:.1f} s compile; "
            f"load {os.getloadavg()}"
        )
        print(p.table())
    print(f"load after: {os.getloadavg()}")


if __name__ == "__main__":
    main()

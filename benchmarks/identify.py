"""Tire identification benchmark: cost of the derivatives, and the optimisers compared.

Run on demand (not a test):

    python benchmarks/identify.py [--starts 4] [--samples 51] [--reverse] [--out FILE]
    python benchmarks/identify.py --targets [--chains 4] [--out FILE]   # issue 21's rows, with verdicts

The problem: the four synthetic manoeuvres of `jaxwheel.identify.synthetic` (1 s each,
`--samples` samples, 1 % noise, seed 0), fitting mu_A, mu_S, sAdhesion, sSlide from
`--starts` random starts (log-uniform within a factor 1.6 of the truth, the first one 30 %
off in every parameter: the setup of experiments/identify_synthetic.py).

Table 1, one parameter vector, all four runs: wall time of one forward solve (residuals),
one reverse-mode gradient of the loss (RecursiveCheckpointAdjoint), one forward-mode
gradient (jax.jacfwd of the loss, ForwardMode) and one forward-mode Jacobian of the
residuals, each relative to the forward solve, plus each one's compile time.

Table 3 (`--numba`, also in the default run): the optimisation itself, compilation excluded,
against a plain numba + scipy script on the same data, weights and starts: the numba-compiled
Tsit5 of `benchmarks/reference.py` (no torque input, so the torque-free manoeuvres burnout and
sideslip, and the state-derived signals w_axis, v_0_x, v_0_z) inside
`scipy.optimize.least_squares` (trust-region reflective, box bounds, 2-point finite
differences), one start after another; jaxwheel fits the same problem by LM from the same
starts in lockstep (`fit`, no global phase).

Table 2, the optimisers from the same starts (gradient methods with forward-mode
gradients; `--reverse` adds Adam and L-BFGS with reverse-mode gradients): iterations,
model evaluations (line-search trials included), final loss, largest error of the best
start against the truth, starts that agree with the best, and the wall time of the fit
after `jax.clear_caches()`, split into compilation (tracing, lowering and XLA compilation,
from jax.monitoring's events) and the rest. One process, so the rows are comparable; the
machine's load is printed with them.
"""

import argparse
import os
import time

import jax

from jaxwheel.runtime import apply_legacy_fixes, use_fast_cpu_runtime

# the runtime `jaxwheel fit` takes for wheel fits (jaxwheel.cli.common.choose_runtime)
if use_fast_cpu_runtime() == "legacy":
    apply_legacy_fixes()
jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import jaxwheel  # noqa: E402

from jaxwheel import identify as idf  # noqa: E402
from jaxwheel.identify import problem as lsq  # noqa: E402
from jaxwheel.identify import synthetic as syn  # noqa: E402
from timing import timed  # noqa: E402

NAMES = ("mu_A", "mu_S", "sAdhesion", "sSlide")


def problem_and_starts(samples, starts, seed=0):
    runs = syn.generate(noise=0.01, duration=1.0, n_samples=samples, seed=seed)
    base = syn.reference_wheel()
    truth = {k: syn.TRUTH[k] for k in NAMES}
    bounds = {k: (v / 1.6, v * 1.6) for k, v in truth.items()}
    param = idf.Parametrisation(NAMES, idf.base_values(base), bounds=bounds)
    # the first start 30 % off in every parameter, the others a shifted Halton sample of the box
    first = param.unconstrained({k: v * 1.3 for k, v in truth.items()}, margin=idf.params.START_MARGIN)
    theta0s = np.concatenate([first[None], param.sample(starts - 1, seed + 1)])
    return idf.Problem.build(base, runs, param), theta0s, truth


def derivative_costs(problem, theta, repeat, clock):
    forward_gradient = jax.jit(lambda pb, th: jax.jacfwd(lambda t: pb.loss(t, "forward"))(th))
    rows = [
        ("forward solve (residuals)", lambda: lsq.residuals(problem, theta)),
        ("gradient, reverse mode", lambda: lsq.loss_and_grad(problem, theta)),
        ("gradient, forward mode", lambda: forward_gradient(problem, theta)),
        ("Jacobian, forward mode (4 columns)", lambda: lsq.jacobian(problem, theta)),
    ]
    out = []
    for name, fn in rows:
        t = time.perf_counter()
        _, run, _ = timed(fn, repeat)
        out.append((name, clock.since(t), run))
    return out


class CompileClock:
    """Wall time JAX spends tracing, lowering and compiling (jax.monitoring events; nested
    traces overlap, so the union of the intervals is taken)."""

    def __init__(self):
        self.intervals = []
        jax.monitoring.register_event_duration_secs_listener(self._event)

    def _event(self, name, duration, **kwargs):
        if name.startswith("/jax/core/compile/"):
            now = time.perf_counter()
            self.intervals.append((now - duration, now))

    def since(self, t0):
        total, end = 0.0, t0
        for a, b in sorted(iv for iv in self.intervals if iv[1] > t0):
            a = max(a, end)
            if b > a:
                total, end = total + b - a, b
        return total


def compare(problem, theta0s, truth, runs, clock):
    out = []
    for label, optimizer, steps, gradient in runs:
        kw = dict(optimizer=optimizer, steps=steps, gradient=gradient, learning_rate=0.05, with_uncertainty=False)
        jax.clear_caches()  # every row pays its own compilation
        t = time.perf_counter()
        res = idf.fit(problem, theta0s, **kw)
        wall = time.perf_counter() - t
        comp = clock.since(t)
        err = max(abs(res.fitted[n] / truth[n] - 1) for n in NAMES) * 100
        out.append(
            dict(
                label=label,
                steps=steps,
                it_median=int(np.median(res.iterations)),
                it_max=int(np.max(res.iterations)),
                evals=res.evaluations,
                loss=res.loss,
                err=err,
                agree=res.agree,
                starts=len(res.losses),
                fit=wall - comp,
                compile=comp,
            )
        )
        print(f"  {label}: {wall - comp:.1f} s fit, {comp:.1f} s compile", flush=True)
    return out


def numba_comparison(samples, starts, seed=0):
    """Table 3's rows: (label, wall time of the optimisation [s], best loss, max error [%], function
    evaluations or iterations)."""
    import numba  # noqa: F401  (the bench extra)
    from scipy.optimize import least_squares

    import reference as ref
    from jaxwheel.state import initial_state

    names = ("burnout", "sideslip")
    signals = ("w_axis", "v_0_x", "v_0_z")
    table = {k: (v[0], v[1], signals) for k, v in syn.manoeuvres(1.0).items() if k in names}
    runs = syn.generate(names, noise=0.01, duration=1.0, n_samples=samples, seed=seed, table=table)
    base = syn.reference_wheel()
    box = {"mu_A": (0.5, 1.5), "mu_S": (0.3, 1.2), "sAdhesion": (0.02, 0.1), "sSlide": (0.06, 0.3)}
    param = idf.Parametrisation(NAMES, idf.base_values(base), bounds=box)
    problem = idf.Problem.build(base, runs, param)
    truth = np.array([syn.TRUTH[k] for k in NAMES])
    theta0s = param.sample(starts, seed + 7)
    phys0 = param.physical_many(theta0s)
    rows = []

    # jaxwheel: compile first (one throwaway fit of the same shapes), then time the fit
    idf.fit(problem, theta0s, steps=2, with_uncertainty=False)
    t = time.perf_counter()
    res = idf.fit(problem, theta0s, steps=40, with_uncertainty=False)
    wall = time.perf_counter() - t
    rows.append(
        (
            "jaxwheel LM (optimistix steps, forward-mode Jacobian), per-element engine, a group per core",
            wall,
            res.loss,
            100 * np.max(np.abs(res.fitted_all[res.best] / truth - 1)),
            int(np.sum(res.iterations)),
            res.compile_time,
        )
    )

    # numba + scipy on the very same grids, data and weights
    ts, meas, sqrtw = (np.asarray(a) for a in (problem.ts, problem.meas, problem.sqrtw))
    y0s = [ref.state_of(initial_state(base, **r.initial)) for r in runs]
    p_base = ref.params_of(base)
    idx = {n: ref.PARAMS.index(n) for n in NAMES}

    def model(y):
        qn = np.sqrt(np.sum(y[:, 4:8] ** 2, axis=1))
        qw, qx, qy, qz = (y[:, 4 + k] / qn for k in range(4))
        axis = np.stack([2 * (qx * qz + qw * qy), 2 * (qy * qz - qw * qx), 1 - 2 * (qx * qx + qy * qy)], axis=1)
        return {"w_axis": np.sum(y[:, 8:11] * axis, axis=1), "v_0_x": y[:, 2], "v_0_z": y[:, 3]}

    def resid(x):
        p = p_base.copy()
        for k, n in enumerate(NAMES):
            p[idx[n]] = x[k]
        out = []
        for i, y0 in enumerate(y0s):
            y, _, _ = ref.numba_solve(y0, p, ts[i], problem.rtol, problem.atol)
            m = model(y)
            out.append(np.stack([sqrtw[i, j] * (m[s] - meas[i, j]) for j, s in enumerate(problem.signals)]).ravel())
        return np.concatenate(out)

    r_truth = resid(truth)  # numba compiles here (cached on disk after the first run)
    lo = [box[n][0] for n in NAMES]
    hi = [box[n][1] for n in NAMES]
    t = time.perf_counter()
    fits = [
        least_squares(resid, x0, bounds=(lo, hi), method="trf", diff_step=1e-6, x_scale="jac", max_nfev=400)
        for x0 in phys0
    ]
    wall = time.perf_counter() - t
    best = min(fits, key=lambda f: f.cost)
    rows.append(
        (
            "numba Tsit5 + scipy least_squares (trf, 2-point differences), one start after another",
            wall,
            float(best.cost),
            100 * np.max(np.abs(best.x / truth - 1)),
            int(sum(f.nfev for f in fits)),
            0.0,
        )
    )
    agree = float(0.5 * np.sum(r_truth**2))
    return rows, agree


ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def command_times():
    """`jaxwheel fit configs/fit_example.toml` as a user runs it (figures in the background): wall time
    with an empty compilation cache, then again with the cache it filled."""
    import subprocess
    import sys
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        out = []
        for _ in range(2):
            t = time.perf_counter()
            p = subprocess.run(
                [
                    sys.executable,
                    "-m",
                    "jaxwheel.cli",
                    "fit",
                    "configs/fit_example.toml",
                    "--no-progress",
                    "--compilation-cache",
                    f"{tmp}/cache",
                    "--output-dir",
                    f"{tmp}/out",
                ],
                cwd=ROOT,
                capture_output=True,
                text=True,
            )
            out.append(time.perf_counter() - t)
            assert p.returncode == 0, p.stderr
        time.sleep(15)  # the background figures, before the folder goes
    return out


def corner_rows():
    """From each of the 12 feasible corners of the 35 % box (noise-free data of the four manoeuvres, 51
    samples, the example's box): does LM from the corner alone reach the truth (0.1 %), and does the
    default fit (global phase of 256 points, the corner and the 3 best points) reach it, and how long
    each default fit takes (the compiled program warm after the first)."""
    import itertools

    from jaxwheel.identify.fit import CONTINUATION

    names = NAMES
    truth = {k: syn.TRUTH[k] for k in names}
    true = np.array([truth[k] for k in names])
    box = {"mu_A": (0.5, 1.5), "mu_S": (0.3, 1.2), "sAdhesion": (0.02, 0.1), "sSlide": (0.06, 0.3)}
    base = syn.reference_wheel(mu_A=0.8, mu_S=0.6, sAdhesion=0.04, sSlide=0.12)
    param = idf.Parametrisation(names, idf.base_values(base), bounds=box)
    pb = idf.Problem.build(base, syn.generate(noise=0.0, duration=1.0, n_samples=51), param)
    corners = [
        v
        for signs in itertools.product((-1, 1), repeat=4)
        if param.feasible(v := {k: truth[k] * (1 + 0.35 * s) for k, s in zip(names, signs)})
    ]
    alone = default = 0
    walls = []
    for v in corners:
        th = param.unconstrained(v, margin=idf.params.START_MARGIN)[None]
        res = idf.fit(pb, th, steps=40, with_uncertainty=False, continuation=CONTINUATION)
        alone += bool(np.abs(res.fitted_all[0] / true - 1).max() < 1e-3)
        t = time.perf_counter()
        res = idf.fit_global(
            pb, th, samples=256, best=3, seed=0, steps=40, with_uncertainty=False, continuation=CONTINUATION
        )
        walls.append(time.perf_counter() - t)
        default += bool(np.abs(res.fitted_all[res.best] / true - 1).max() < 1e-3)
    return len(corners), alone, default, float(np.median(walls[1:]))


def nuts_row(chains, draws=1000, warmup=1000):
    """NUTS on configs/fit_example.toml from its fit's optimum: wall time (compilation included), the
    worst R-hat and bulk ESS, the divergences."""
    from jaxwheel.config.fit import load_fit_config
    from jaxwheel.identify.posterior import PosteriorSettings, sample_posterior
    from jaxwheel.identify.report import run_fit

    cfg = load_fit_config(os.path.join(ROOT, "configs/fit_example.toml"))
    pb, res = run_fit(cfg, progress=False)
    t = time.perf_counter()
    post = sample_posterior(
        pb,
        res.theta,
        res.residuals,
        PosteriorSettings(draws=draws, warmup=warmup, chains=chains),
        jacobian=res.jacobian,
    )
    wall = time.perf_counter() - t
    s = post.summary()
    return (
        wall,
        post.compile_time,
        max(v["r_hat"] for v in s["parameters"].values()),
        min(v["ess_bulk"] for v in s["parameters"].values()),
        s["divergences"],
        float(post.steps.mean()),
    )


def library_rows(draws=300, warmup=300):
    """blackjax against numpyro on the same log density (the example's, whitened), one chain each,
    after compilation: wall time, leapfrog steps, worst bulk ESS per second."""
    import arviz as az
    import numpyro
    from numpyro.infer import MCMC, NUTS

    from jaxwheel.config.fit import load_fit_config
    from jaxwheel.identify import posterior as post_mod
    from jaxwheel.identify.report import run_fit

    cfg = load_fit_config(os.path.join(ROOT, "configs/fit_example.toml"))
    pb, res = run_fit(cfg, progress=False)
    scales = post_mod.noise_scales(pb, res.residuals, False)
    W = post_mod.whitening(res.theta, res.jacobian, scales)
    tgt = post_mod.target(pb, scales, W, post_mod.z_of_theta(res.theta), {})
    x0 = jnp.zeros(len(NAMES))
    rows = []
    run = post_mod._chain_program(warmup, draws)
    for k in range(2):  # the first call compiles
        t = time.perf_counter()
        zs, div, acc, n, _ = jax.block_until_ready(run(tgt, jax.random.PRNGKey(k), x0))
        wall = time.perf_counter() - t
    min_ess = lambda x: float(az.ess(az.convert_to_dataset(np.asarray(x)[None])).to_array().min())
    rows.append((f"blackjax {__import__('blackjax').__version__}", wall, float(np.mean(n)), min_ess(zs) / wall))
    pot = jax.jit(lambda x: -tgt(x))
    for k in range(2):
        mcmc = MCMC(
            NUTS(potential_fn=pot, target_accept_prob=0.8),
            num_warmup=warmup,
            num_samples=draws,
            num_chains=1,
            progress_bar=False,
        )
        t = time.perf_counter()
        mcmc.run(jax.random.PRNGKey(k), init_params=x0, extra_fields=("num_steps",))
        zs = np.asarray(mcmc.get_samples())
        wall = time.perf_counter() - t
    n = np.asarray(mcmc.get_extra_fields()["num_steps"])
    rows.append((f"numpyro {numpyro.__version__}", wall, float(np.mean(n)), min_ess(zs) / wall))
    return rows


def targets(args):
    load0 = os.getloadavg()[0]
    verdict = lambda ok: "met" if ok else "MISSED"
    cold, cached = command_times()
    print(f"  command: {cold:.1f} s cold, {cached:.1f} s cached", flush=True)
    rows, _ = numba_comparison(101, 4)
    ratio = rows[0][1] / rows[1][1]
    print(f"  LM {rows[0][1]:.2f} s, numba + scipy {rows[1][1]:.2f} s", flush=True)
    n, alone, default, median = corner_rows()
    print(f"  corners: {alone}/{n} alone, {default}/{n} default, median {median:.1f} s", flush=True)
    nuts = nuts_row(args.chains)
    print(f"  NUTS: {nuts}", flush=True)
    lines = [
        f"jax {jax.__version__}, runtime {jaxwheel.cpu_runtime()}, {os.cpu_count()} cores, load average "
        f"{load0:.1f} at the start",
        "",
        "| what | measured | target | verdict |",
        "|---|---|---|---|",
        f"| `jaxwheel fit configs/fit_example.toml`, whole command, cold | {cold:.1f} s | <= 10 s | {verdict(cold <= 10)} |",
        f"| the same with the compilation cache | {cached:.1f} s | <= 3 s | {verdict(cached <= 3)} |",
        f"| LM phase vs numba + scipy `least_squares` | {ratio:.2f}x ({rows[0][1]:.2f} s vs {rows[1][1]:.2f} s) "
        f"| <= 2x | {verdict(ratio <= 2)} |",
        f"| corners (every parameter +-35 %) where the guess's own start converges | {alone} of {n} "
        f"| >= 10 of 12 | {verdict(alone >= 10)} |",
        f"| every feasible corner recovered within 0.1 % by the default fit | {default}/{n}, median {median:.1f} s "
        f"| 12/12, median <= 8 s | {verdict(default == n and median <= 8)} |",
        f"| NUTS, {args.chains} chains x 1000 draws (1000 warmup) on fit_example | {nuts[0]:.0f} s (compile "
        f"{nuts[1]:.0f} s; R-hat {nuts[2]:.3f}, ESS {nuts[3]:.0f}, {nuts[4]} divergences, {nuts[5]:.1f} leapfrog "
        f"steps a draw) | <= 60 s | {verdict(nuts[0] <= 60)} |",
    ]
    if not args.no_libraries:
        lines += [
            "",
            "| NUTS library (one chain, 300 warmup + 300 draws, the same whitened log density) | wall [s] "
            "| leapfrog steps a draw | worst bulk ESS / s |",
            "|---|---|---|---|",
        ]
        for name, wall, steps, ess_s in library_rows():
            lines.append(f"| {name} | {wall:.1f} | {steps:.1f} | {ess_s:.1f} |")
    lines.append(f"\nload average {os.getloadavg()[0]:.1f} at the end")
    return "\n".join(lines)


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--starts", type=int, default=4)
    p.add_argument("--samples", type=int, default=51)
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--reverse", action="store_true", help="also Adam and L-BFGS with reverse-mode gradients")
    p.add_argument("--out", default=None, help="also write the tables (Markdown) to this file")
    p.add_argument("--numba", action="store_true", help="only table 3 (jaxwheel against numba + scipy)")
    p.add_argument("--targets", action="store_true", help="issue 21's target rows with verdicts")
    p.add_argument("--chains", type=int, default=4, help="chains of the NUTS row (--targets)")
    p.add_argument("--no-libraries", action="store_true", help="--targets without blackjax against numpyro")
    args = p.parse_args()
    if args.targets:
        text = targets(args)
        print(text)
        if args.out:
            with open(args.out, "w") as fh:
                fh.write(text + "\n")
        return
    if args.numba:
        rows, loss_truth = numba_comparison(args.samples, args.starts)
        text = numba_table(rows, loss_truth, args)
        print(text)
        if args.out:
            with open(args.out, "w") as fh:
                fh.write(text + "\n")
        return
    load0 = os.getloadavg()[0]
    clock = CompileClock()
    problem, theta0s, truth = problem_and_starts(args.samples, args.starts)
    theta = jnp.asarray(theta0s[0])

    costs = derivative_costs(problem, theta, args.repeat, clock)
    fwd = costs[0][2]
    lines = [
        f"jax {jax.__version__}, {jax.devices()[0].platform}, {os.cpu_count()} cores, "
        f"load average {load0:.1f} at the start",
        "",
        f"| evaluation (4 runs x {args.samples} samples, one parameter vector) | wall time [ms] "
        "| relative to forward | compile [s] |",
        "|---|---|---|---|",
    ]
    for name, comp, run in costs:
        lines.append(f"| {name} | {1e3 * run:.1f} | {run / fwd:.1f} | {comp:.1f} |")

    runs = [
        ("Levenberg-Marquardt (optimistix)", "lm", 40, "forward"),
        ("Gauss-Newton (optimistix)", "gauss-newton", 40, "forward"),
        ("Adam (optax, lr 0.05), forward-mode gradient", "adam", 200, "forward"),
        ("L-BFGS (optax, zoom line search), forward-mode gradient", "lbfgs", 40, "forward"),
    ]
    if args.reverse:
        runs += [
            ("Adam (optax, lr 0.05), reverse-mode gradient", "adam", 200, "reverse"),
            ("L-BFGS (optax, zoom line search), reverse-mode gradient", "lbfgs", 40, "reverse"),
        ]
    rows = compare(problem, theta0s, truth, runs, clock)
    lines += [
        "",
        f"| optimiser ({args.starts} starts, 1 % noise) | max iterations | iterations (median / max) "
        "| evaluations | best final loss | max error of best [%] | starts agreeing | fit [s] | compile [s] |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['label']} | {r['steps']} | {r['it_median']} / {r['it_max']} | {r['evals']} | {r['loss']:.6g} "
            f"| {r['err']:.3f} | {r['agree']}/{r['starts']} | {r['fit']:.1f} | {r['compile']:.1f} |"
        )
    lines.append(f"\nload average {os.getloadavg()[0]:.1f} at the end")
    text = "\n".join(lines)
    print(text)
    if args.out:
        with open(args.out, "w") as fh:
            fh.write(text + "\n")


def numba_table(rows, loss_truth, args):
    lines = [
        f"| optimisation ({args.starts} starts, burnout + sideslip, {args.samples} samples, 1 % noise) "
        "| wall [s] | best loss | max error [%] | evaluations | compile [s] |",
        "|---|---|---|---|---|---|",
    ]
    for label, wall, loss, err, n, comp in rows:
        lines.append(f"| {label} | {wall:.2f} | {loss:.6g} | {err:.3f} | {n} | {comp:.1f} |")
    lines.append(
        f"\n(loss of the numba model at the truth: {loss_truth:.6g}; jaxwheel / numba+scipy wall time "
        f"{rows[0][1] / rows[1][1]:.2f}; load average {os.getloadavg()[0]:.1f})"
    )
    return "\n".join(lines)


if __name__ == "__main__":
    main()

"""jaxwheel against a compiled reference (numba) and scipy, on the sliding-launch scenario.

    pip install -e ".[bench]"
    python benchmarks/compare.py            # add --big for the 100 000-element batch

Scenario (issue 7): upright wheel launched at 5 m/s without spin, 2 s, rtol 1e-6,
atol 1e-8, 201 saved points for single runs; batches vary mu_A in [0.7, 1.1] and
mu_S/mu_A in [0.6, 0.9] and keep only the final state (2 output times) in every
peer. All rows come from this one process, so their ratios are comparable.
"""

import argparse
import os
import resource
import subprocess
import sys
import time

import jax

jax.config.update("jax_enable_x64", True)

import equinox as eqx  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import jaxwheel as jw  # noqa: E402

sys.path.insert(0, os.path.dirname(__file__))
import reference as ref  # noqa: E402

RTOL, ATOL = 1e-6, 1e-8
TS = np.linspace(0.0, 2.0, 201)
WHEEL = jw.SlippingWheel(jw.SlipWheelJoint(), jw.WheelBody(m=2.0))
STATE0 = jw.initial_state(WHEEL, vx=5.0)


def median_time(fn, repeat):
    fn()
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return float(np.median(times))


def batch_params(n, seed=0):
    rng = np.random.default_rng(seed)
    mu_A = rng.uniform(0.7, 1.1, n)
    return mu_A, mu_A * rng.uniform(0.6, 0.9, n)


def jax_batch(n, batch_size):
    mu_A, mu_S = batch_params(n)
    wheel = eqx.tree_at(lambda w: (w.joint.mu_A, w.joint.mu_S), WHEEL, (mu_A, mu_S))
    ts = TS[[0, -1]]

    def run():
        tr = jw.simulate_batch(wheel, STATE0, ts, rtol=RTOL, atol=ATOL, batch_size=batch_size)
        jax.block_until_ready(tr.x)
        return tr

    return run


def numba_batch(n):
    mu_A, mu_S = batch_params(n)
    ps = np.tile(ref.params_of(WHEEL), (n, 1))
    ps[:, 5], ps[:, 6] = mu_A, mu_S
    y0s = np.tile(ref.state_of(STATE0), (n, 1))
    return lambda: ref.numba_solve_batch(y0s, ps, TS[[0, -1]], RTOL, ATOL)


def peak_memory_subprocess(n, batch_size):
    code = (
        "import sys; sys.path.insert(0, 'benchmarks'); import compare, resource; "
        f"compare.jax_batch({n}, {batch_size})(); "
        "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return int(out.stdout.split()[-1]) / 1024  # MiB


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--repeat", type=int, default=10)
    p.add_argument("--big", action="store_true", help="also run the 100 000-element batch")
    args = p.parse_args()
    rows = []

    # --- single run ------------------------------------------------------------
    t = time.perf_counter()
    tr = jw.simulate(WHEEL, STATE0, TS, rtol=RTOL, atol=ATOL)
    jax.block_until_ready(tr.x)
    compile_fwd = time.perf_counter() - t
    t_jax = median_time(lambda: jax.block_until_ready(jw.simulate(WHEEL, STATE0, TS, rtol=RTOL, atol=ATOL).x), args.repeat)
    y0, prm = ref.state_of(STATE0), ref.params_of(WHEEL)
    t = time.perf_counter()
    out, acc, nfev = ref.numba_solve(y0, prm, TS, RTOL, ATOL)
    compile_numba = time.perf_counter() - t
    t_numba = median_time(lambda: ref.numba_solve(y0, prm, TS, RTOL, ATOL), args.repeat * 10)
    ys_scipy, nfev_scipy = ref.scipy_solve(y0, prm, TS, RTOL, ATOL)
    t_scipy = median_time(lambda: ref.scipy_solve(y0, prm, TS, RTOL, ATOL), 3)
    jax_steps = int(tr.num_accepted_steps)
    rows.append(("single run", "jaxwheel", f"{t_jax * 1e6:.0f} us", f"{jax_steps} acc / {int(tr.num_steps)} tot", f"~{6 * int(tr.num_steps) + 2}"))
    rows.append(("single run", "numba Tsit5", f"{t_numba * 1e6:.0f} us", f"{acc} acc", f"{nfev}"))
    rows.append(("single run", "scipy RK45", f"{t_scipy * 1e3:.1f} ms", "", f"{nfev_scipy}"))
    dev = np.max(np.abs(out[:, 0] - np.asarray(tr.x)))

    # the compiled reference solves the same equations: at tight tolerance it matches
    tight = jw.initial_state(WHEEL, angles=(0, 0, 0.3), der_angles=(-12 * np.sin(0.3) + 0.8, 12 * np.cos(0.3), 0.4), vx=-3.24)
    tr_t = jw.simulate(WHEEL, tight, TS, rtol=1e-10, atol=1e-10)
    out_t, _, _ = ref.numba_solve(ref.state_of(tight), prm, TS, 1e-10, 1e-10)
    dev_tight = np.max(np.abs(out_t[:, [0, 1]] - np.stack([tr_t.x, tr_t.z], -1)))

    # --- gradient ----------------------------------------------------------------
    names = ("mu_A", "mu_S", "sAdhesion", "sSlide", "vAdhesion_min", "vSlide_min")

    @jax.jit
    def grad(pv):
        def loss(pv):
            w = jw.SlippingWheel(jw.SlipWheelJoint(**dict(zip(names, pv))), jw.WheelBody(m=2.0))
            t = jw.simulate(w, STATE0, TS, rtol=RTOL, atol=ATOL, outputs=("x", "w_roll"))
            return jnp.mean(t.x**2) + jnp.mean(t.w_roll**2)

        return jax.grad(loss)(pv)

    p0 = jnp.array([0.8, 0.6, 0.04, 0.12, 0.05, 0.15])
    t = time.perf_counter()
    jax.block_until_ready(grad(p0))
    compile_grad = time.perf_counter() - t
    t_grad = median_time(lambda: jax.block_until_ready(grad(p0)), args.repeat)

    # --- batches -------------------------------------------------------------------
    sizes = [1, 100, 1000, 10000] + ([100000] if args.big else [])
    brows = []
    for n in sizes:
        reps = max(1, min(args.repeat, 2000 // max(n, 1)))
        vm = median_time(jax_batch(n, None), reps)
        ch = median_time(jax_batch(n, 1000), reps) if n >= 1000 else float("nan")
        nb = median_time(numba_batch(n), reps)
        brows.append((n, n / vm, n / ch if ch == ch else float("nan"), n / nb))

    print(f"jax {jax.__version__} on {os.cpu_count()} cores; numba threads: {ref.numba_threads()}")
    print(f"compile: jaxwheel forward {compile_fwd:.1f} s, gradient {compile_grad:.1f} s; numba {compile_numba:.1f} s (cached after the first run)")
    print(f"numba vs jaxwheel trajectory: max |x| difference {dev:.1e} m at rtol 1e-6, {dev_tight:.1e} m at rtol 1e-10")
    print()
    print(f"{'case':12s} {'peer':12s} {'time':>10s} {'steps':>22s} {'RHS evals':>10s}")
    for r in rows:
        print(f"{r[0]:12s} {r[1]:12s} {r[2]:>10s} {r[3]:>22s} {r[4]:>10s}")
    print(f"ratios: jaxwheel / numba = {t_jax / t_numba:.1f}x, scipy / jaxwheel = {t_scipy / t_jax:.1f}x")
    print(f"gradient w.r.t. 6 friction parameters: {t_grad * 1e3:.1f} ms = {t_grad / t_jax:.2f}x one forward run")
    print()
    print(f"{'batch':>7s} {'jax vmap sims/s':>16s} {'jax lax.map(1000)':>18s} {'numba 2 thr sims/s':>19s} {'numba / jax best':>17s}")
    for n, a, b, c in brows:
        best = np.nanmax([a, b])
        print(f"{n:7d} {a:16.0f} {b:18.0f} {c:19.0f} {c / best:17.1f}")
    if args.big:
        print()
        for bs in (None, 1000):
            print(f"peak RSS, 100 000-element batch, batch_size={bs}: {peak_memory_subprocess(100000, bs):.0f} MiB")


if __name__ == "__main__":
    main()

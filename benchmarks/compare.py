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
import subprocess
import sys
import time

import jax

jax.config.update("jax_enable_x64", True)

import diffrax  # noqa: E402
import equinox as eqx  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import jaxwheel as jw  # noqa: E402
from jaxwheel.batching import DEFAULT_GROUP_SIZE, default_workers  # noqa: E402

sys.path.insert(0, os.path.dirname(__file__))
import reference as ref  # noqa: E402
from timing import timed  # noqa: E402

RTOL, ATOL = 1e-6, 1e-8
TS = np.linspace(0.0, 2.0, 201)
WHEEL = jw.SlippingWheel(jw.SlipWheelJoint(), jw.WheelBody(m=2.0))
STATE0 = jw.initial_state(WHEEL, vx=5.0)


def median_time(fn, repeat):
    return timed(fn, repeat)[1]


def batch_params(n, seed=0):
    rng = np.random.default_rng(seed)
    mu_A = rng.uniform(0.7, 1.1, n)
    return mu_A, mu_A * rng.uniform(0.6, 0.9, n)


def jax_batch(n, batch_size=DEFAULT_GROUP_SIZE):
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


def where_the_time_goes(repeat):
    """Per-step cost split: the right-hand side alone, and diffrax's loop around a trivial one."""
    from jaxwheel.dynamics import pack, vector_field

    y0 = pack(WHEEL, STATE0)
    n = 2000

    @jax.jit
    def rhs_loop(y):
        return jax.lax.fori_loop(0, n, lambda i, y: y + 1e-9 * vector_field(0.0, y, WHEEL), y)

    def trivial(save):
        @jax.jit
        def solve(y):
            sol = diffrax.diffeqsolve(
                diffrax.ODETerm(lambda t, y, args: -100.0 * y), diffrax.Tsit5(), 0.0, 2.0, None, y,
                saveat=diffrax.SaveAt(ts=jnp.asarray(TS)) if save else diffrax.SaveAt(t1=True),
                stepsize_controller=diffrax.PIDController(rtol=RTOL, atol=ATOL), max_steps=4096, throw=False,
            )
            return sol.ys, sol.stats["num_steps"]

        steps = int(solve(y0)[1])
        return median_time(lambda: jax.block_until_ready(solve(y0)), repeat) / steps

    t_rhs = median_time(lambda: jax.block_until_ready(rhs_loop(y0)), repeat) / n
    return t_rhs, trivial(False), trivial(True)


def implicit_rows(repeat):
    """Tsit5 against diffrax's Kvaerno5 (L-stable ESDIRK) on a long, slow, nearly rolling run and on the launch."""
    slow = jw.initial_state(WHEEL, vx=0.2, der_angles=(0.0, -0.2 / 0.3 * 0.9, 0.0))
    ts_slow = np.linspace(0.0, 20.0, 201)
    out = []
    for label, s0, ts in (("slow rolling 20 s", slow, ts_slow), ("sliding launch 2 s", STATE0, TS)):
        for name, solver in (("Tsit5", diffrax.Tsit5()), ("Kvaerno5", diffrax.Kvaerno5())):
            t = time.perf_counter()
            tr = jw.simulate(WHEEL, s0, ts, rtol=RTOL, atol=ATOL, solver=solver)
            jax.block_until_ready(tr.x)
            comp = time.perf_counter() - t
            run = median_time(lambda: jax.block_until_ready(jw.simulate(WHEEL, s0, ts, rtol=RTOL, atol=ATOL, solver=solver).x), max(3, repeat // 3))
            out.append((label, name, comp - run, run, int(tr.num_steps), float(tr.x[-1])))
    return out


def peak_memory_subprocess(n, batch_size):
    """Peak resident memory [MiB] of a fresh process (jaxwheel only, no numba) solving the n-element batch."""
    code = (
        "import jax; jax.config.update('jax_enable_x64', True)\n"
        "import numpy as np, equinox as eqx, jaxwheel as jw\n"
        "w = jw.SlippingWheel(jw.SlipWheelJoint(), jw.WheelBody(m=2.0)); s0 = jw.initial_state(w, vx=5.0)\n"
        f"rng = np.random.default_rng(0); mu_A = rng.uniform(0.7, 1.1, {n}); mu_S = mu_A * rng.uniform(0.6, 0.9, {n})\n"
        "w = eqx.tree_at(lambda w: (w.joint.mu_A, w.joint.mu_S), w, (mu_A, mu_S))\n"
        f"tr = jw.simulate_batch(w, s0, np.array([0.0, 2.0]), rtol={RTOL}, atol={ATOL}, batch_size={batch_size})\n"
        "jax.block_until_ready(tr.x)\n"
        "print(dict(l.split(':', 1) for l in open('/proc/self/status'))['VmHWM'].split()[0])\n"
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

    @jax.jit
    def grad_fwd(pv):
        # 6 parameters, 201 x 2 outputs: forward mode carries 6 tangents through one solve
        def loss(pv):
            w = jw.SlippingWheel(jw.SlipWheelJoint(**dict(zip(names, pv))), jw.WheelBody(m=2.0))
            t = jw.simulate(w, STATE0, TS, rtol=RTOL, atol=ATOL, outputs=("x", "w_roll"), adjoint=diffrax.ForwardMode())
            return jnp.mean(t.x**2) + jnp.mean(t.w_roll**2)

        return jax.jacfwd(loss)(pv)

    p0 = jnp.array([0.8, 0.6, 0.04, 0.12, 0.05, 0.15])
    t = time.perf_counter()
    g_rev = jax.block_until_ready(grad(p0))
    compile_grad = time.perf_counter() - t
    t_grad = median_time(lambda: jax.block_until_ready(grad(p0)), args.repeat)
    t = time.perf_counter()
    g_fwd = jax.block_until_ready(grad_fwd(p0))
    compile_grad_fwd = time.perf_counter() - t
    t_grad_fwd = median_time(lambda: jax.block_until_ready(grad_fwd(p0)), args.repeat)
    grad_dev = float(jnp.max(jnp.abs(g_rev - g_fwd) / jnp.maximum(jnp.abs(g_rev), 1e-12)))
    t_loss_fwd = median_time(
        lambda: jax.block_until_ready(jw.simulate(WHEEL, STATE0, TS, rtol=RTOL, atol=ATOL, outputs=("x", "w_roll")).x), args.repeat
    )
    t_rhs, t_floor_t1, t_floor_ts = where_the_time_goes(args.repeat)
    imp = implicit_rows(args.repeat)

    # --- batches -------------------------------------------------------------------
    sizes = [1, 100, 1000, 10000] + ([100000] if args.big else [])
    brows = []
    for n in sizes:
        reps = max(1, min(args.repeat, 2000 // max(n, 1)))
        vm = median_time(jax_batch(n, None), reps)
        ch = median_time(jax_batch(n), reps) if n > 256 else float("nan")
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
    print(f"gradient w.r.t. 6 friction parameters, reverse mode: {t_grad * 1e3:.1f} ms = {t_grad / t_loss_fwd:.2f}x the loss's forward run ({t_loss_fwd * 1e3:.1f} ms); compile {compile_grad:.1f} s")
    print(f"gradient w.r.t. 6 friction parameters, forward mode: {t_grad_fwd * 1e3:.1f} ms = {t_grad_fwd / t_loss_fwd:.2f}x; compile {compile_grad_fwd:.1f} s; max rel. difference to reverse {grad_dev:.1e}")
    steps = int(tr.num_steps)
    print()
    print(f"where a jaxwheel step goes ({steps} steps, {t_jax / steps * 1e6:.1f} us per step in the single run above):")
    print(f"  right-hand side inside a compiled loop: {t_rhs * 1e6:.2f} us per evaluation ({6 * t_rhs * 1e6:.1f} us per step at 6 evaluations)")
    print(f"  diffrax Tsit5 + PID around a trivial right-hand side (13 states): {t_floor_t1 * 1e6:.1f} us per step saving t1 only, {t_floor_ts * 1e6:.1f} us saving 201 points")
    print(f"  numba reference: {t_numba / acc * 1e6:.2f} us per accepted step, everything included")
    print()
    print(f"{'explicit vs implicit':22s} {'solver':9s} {'compile [s]':>11s} {'run [ms]':>9s} {'steps':>6s} {'x(t1) [m]':>12s}")
    for label, name, comp, run, nst, x1 in imp:
        print(f"{label:22s} {name:9s} {comp:11.1f} {run * 1e3:9.1f} {nst:6d} {x1:12.7f}")
    print()
    print(f"{'batch':>7s} {'one vmap sims/s':>16s} {'groups of 256':>18s} {'numba 2 thr sims/s':>19s} {'numba / jax best':>17s}")
    print(f"{'':7s} {'':16s} {f'({default_workers()} threads)':>18s}")
    for n, a, b, c in brows:
        best = np.nanmax([a, b])
        print(f"{n:7d} {a:16.0f} {b:18.0f} {c:19.0f} {c / best:17.1f}")
    if args.big:
        print()
        print("peak RSS of a fresh process (all outputs at 2 times; the outputs alone are ~130 MB per 100 000):")
        for n, bs in ((10000, 256), (100000, 256), (100000, None)):
            print(f"  {n:6d} elements, batch_size={bs}: {peak_memory_subprocess(n, bs):.0f} MiB")


if __name__ == "__main__":
    main()

"""jaxwheel against a compiled reference (numba) and scipy, on the sliding-launch scenario.

    pip install -e ".[bench]"
    python benchmarks/compare.py

Scenario: upright wheel launched at 5 m/s without spin (the sliding launch), 2 s,
rtol 1e-6, atol 1e-8, 201 saved points for single runs; batches draw mu_A, mu_S,
sAdhesion and sSlide at random and keep only the final state (2 output times) in
every peer. The in-process rows come from this one process, so their ratios are
comparable; the command-line rows run `jaxwheel` in fresh subprocesses.

Prints one table with every target of the performance issue: this machine's
figures, the references, the target and a verdict.

    python benchmarks/compare.py [--repeat N] [--skip-cli] [--skip-stiff]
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
from jaxwheel.batching import DEFAULT_GROUP_SIZE  # noqa: E402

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
    """Random mu_A, mu_S, sAdhesion, sSlide (valid: mu_S < mu_A, sAdhesion < sSlide)."""
    rng = np.random.default_rng(seed)
    mu_A = rng.uniform(0.7, 1.1, n)
    s_adh = rng.uniform(0.02, 0.08, n)
    return mu_A, mu_A * rng.uniform(0.6, 0.9, n), s_adh, s_adh * rng.uniform(1.5, 4.0, n)


def jax_batch(n, batch_size=DEFAULT_GROUP_SIZE):
    mu_A, mu_S, s_adh, s_sl = batch_params(n)
    wheel = eqx.tree_at(lambda w: (w.joint.mu_A, w.joint.mu_S, w.joint.sAdhesion, w.joint.sSlide), WHEEL,
                        (mu_A, mu_S, s_adh, s_sl))
    ts = TS[[0, -1]]

    def run():
        tr = jw.simulate_batch(wheel, STATE0, ts, rtol=RTOL, atol=ATOL, batch_size=batch_size)
        jax.block_until_ready(tr.x)
        return tr

    return run


def numba_batch(n):
    mu_A, mu_S, s_adh, s_sl = batch_params(n)
    ps = np.tile(ref.params_of(WHEEL), (n, 1))
    ps[:, 5], ps[:, 6], ps[:, 3], ps[:, 4] = mu_A, mu_S, s_adh, s_sl
    y0s = np.tile(ref.state_of(STATE0), (n, 1))
    return lambda: ref.numba_solve_batch(y0s, ps, TS[[0, -1]], RTOL, ATOL)


def vector_field_cost(repeat, batch=256, n_eval=200):
    """ns per element and evaluation of the vmapped vector field (every parameter batched, as
    simulate_batch passes them), and the fusions / arithmetic ops / divisions / square roots
    of its optimised HLO."""
    import collections
    import re

    from jaxwheel.dynamics import pack, vector_field

    rng = np.random.default_rng(1)
    s0 = jw.initial_state(WHEEL, vx=5.0, der_angles=(0, 3.0, 0))
    y0 = pack(WHEEL, s0)
    ys = jnp.asarray(y0 + 1e-3 * rng.standard_normal((batch, y0.shape[0])))
    wb = jax.tree_util.tree_map(lambda l: jnp.broadcast_to(jnp.asarray(l, float), (batch,) + jnp.shape(l)), WHEEL)
    wb = eqx.tree_at(lambda w: w.joint.mu_A, wb, jnp.asarray(rng.uniform(0.7, 1.1, batch)))
    vf = jax.vmap(lambda y, w: vector_field(0.0, y, w))

    @eqx.filter_jit
    def loop(ys, wb):
        return jax.lax.fori_loop(0, n_eval, lambda i, ys: ys + 1e-9 * vf(ys, wb), ys)

    hlo = jax.jit(vf).lower(ys, wb).compile().as_text()
    ops = collections.Counter(re.findall(r"= f64\[[^\]]*\][^ ]* (\w+)\(", hlo))
    arith = sum(v for k, v in ops.items() if k in ("add", "subtract", "multiply", "divide", "sqrt", "rsqrt", "maximum",
                                                   "minimum", "select", "compare", "negate", "abs", "clamp", "power"))
    fusions = len(re.findall(r"^\s*\S+ = \S+ fusion\(", hlo, re.M))
    t = median_time(lambda: jax.block_until_ready(loop(ys, wb)), repeat)
    return t / n_eval / batch, fusions, arith, ops["divide"], ops["sqrt"] + ops["rsqrt"]


def bare_solve(repeat):
    """A bare diffrax.diffeqsolve of the same vector field, solver, controller and SaveAt as `simulate`."""
    from jaxwheel.dynamics import pack, vector_field

    y0 = pack(WHEEL, STATE0)
    ts = jnp.asarray(TS)

    @jax.jit
    def solve(y0, wheel):
        sol = diffrax.diffeqsolve(
            diffrax.ODETerm(vector_field), diffrax.Tsit5(), ts[0], ts[-1], None, y0, args=wheel,
            saveat=diffrax.SaveAt(subs=[diffrax.SubSaveAt(ts=ts), diffrax.SubSaveAt(t1=True)]),
            stepsize_controller=diffrax.PIDController(rtol=RTOL, atol=ATOL), max_steps=65536, throw=False)
        return sol.ys

    solve(y0, WHEEL)
    return median_time(lambda: jax.block_until_ready(solve(y0, WHEEL)), repeat)


def implicit_rows(repeat):
    """Tsit5 against diffrax's Kvaerno5 (L-stable ESDIRK) on a long, slow, nearly rolling run and on the launch."""
    slow = jw.initial_state(WHEEL, vx=0.2, der_angles=(0.0, -0.2 / 0.3 * 0.9, 0.0))
    ts_slow = np.linspace(0.0, 20.0, 201)
    out = []
    for label, s0, ts in (("slow rolling 20 s", slow, ts_slow), ("sliding launch 2 s", STATE0, TS)):
        for name, solver in (("Tsit5", None), ("UnrolledTsit5", "unrolled_tsit5"), ("Kvaerno5", "stiff")):
            t = time.perf_counter()
            tr = jw.simulate(WHEEL, s0, ts, rtol=RTOL, atol=ATOL, solver=solver)
            jax.block_until_ready(tr.x)
            comp = time.perf_counter() - t
            run = median_time(lambda: jax.block_until_ready(jw.simulate(WHEEL, s0, ts, rtol=RTOL, atol=ATOL, solver=solver).x), max(3, repeat // 3))
            out.append((label, name, comp - run, run, int(tr.num_steps), float(tr.x[-1])))
    return out


def random_wheels(n, seed=0):
    """The stiff-case population: vAdhesion_min down to 1e-3 m/s, masses 0.1-100 kg on the
    default wheel inertia (heavy wheels with little inertia are the stiff ones), 1 s runs."""
    rng = np.random.default_rng(seed)
    lu = lambda lo, hi: np.exp(rng.uniform(np.log(lo), np.log(hi), n))
    m, r = lu(0.1, 100.0), rng.uniform(0.2, 0.4, n)
    v_adh = lu(1e-3, 0.1)
    mu_A = rng.uniform(0.4, 1.2, n)
    s_adh = rng.uniform(0.01, 0.1, n)
    joint = jw.SlipWheelJoint(radius=r, mu_A=mu_A, mu_S=mu_A * rng.uniform(0.5, 0.95, n), sAdhesion=s_adh,
                              sSlide=s_adh * rng.uniform(1.5, 4.0, n), vAdhesion_min=v_adh,
                              vSlide_min=v_adh * rng.uniform(1.5, 4.0, n))
    wheel = jw.SlippingWheel(joint, jw.WheelBody(m=m))
    vx = rng.uniform(0.5, 10.0, n)
    spin = rng.uniform(-1.0, 1.0, n) * vx / r
    return wheel, jw.initial_state(wheel, vx=vx, der_angles=np.stack([np.zeros(n), spin, np.zeros(n)], -1))


def stiff_rows(n):
    wheel, s0 = random_wheels(n)
    out = {}
    for name in ("tsit5", "auto"):
        t = time.perf_counter()
        tr = jw.simulate_batch(wheel, s0, np.array([0.0, 1.0]), max_steps=20000, solver=name, outputs=("x",))
        st = np.asarray(tr.status)
        physical = (st == jw.Status.success) | (st == jw.Status.negative_normal_force) | (st == jw.Status.wheel_lying_flat)
        out[name] = (float(np.mean(physical)), time.perf_counter() - t)
    return out


def car_standstill_rows():
    """Cost of the split-mu braking car to a standstill over 6 s against its first 3 s."""
    from jaxwheel.config.vehicle import load_vehicle_config

    cfg = load_vehicle_config(os.path.join(os.path.dirname(__file__), "..", "configs", "car_split_mu_braking.toml"))
    y0 = cfg.state0()
    out = {}
    for solver in ("tsit5", "stiff"):
        costs = []
        for t1 in (3.0, 6.0):
            ts = np.linspace(0.0, t1, 301)
            run = lambda: jw.simulate_vehicle(cfg.model, y0, ts, rtol=cfg.rtol, atol=cfg.atol, max_steps=cfg.max_steps,
                                              solver=solver).status
            _, t_run, _ = timed(run, 1)
            tr = jw.simulate_vehicle(cfg.model, y0, ts, rtol=cfg.rtol, atol=cfg.atol, max_steps=cfg.max_steps, solver=solver)
            costs.append((t_run, int(tr.num_steps), int(tr.status)))
        out[solver] = costs
    return out


def cli_rows(tmp):
    """Wall time of `jaxwheel simulate configs/default.toml` in fresh processes: cold (empty
    compilation cache), then again with the cache; and `jaxwheel sweep` on 1 and 2 devices."""
    root = os.path.join(os.path.dirname(__file__), "..")
    exe = [sys.executable, "-m", "jaxwheel.cli"]
    env = dict(os.environ, XDG_CACHE_HOME=os.path.join(tmp, "xdg"))

    def wall(args):
        t = time.perf_counter()
        subprocess.run(exe + args, cwd=root, env=env, check=True, capture_output=True, text=True)
        return time.perf_counter() - t

    out_dir = ["--output-dir", os.path.join(tmp, "out")]
    cold = wall(["simulate", "configs/default.toml", *out_dir])
    cached = wall(["simulate", "configs/default.toml", *out_dir])
    sweep = lambda d: wall(["sweep", "configs/sweep_braking.toml", *out_dir, "--overwrite", "--no-progress", "--devices", str(d)])
    sweep(2)  # fills the compilation cache, so both timed runs below compare solving, not compiling
    return cold, cached, sweep(1), sweep(2)


def verdict(value, target, higher_is_better=False):
    ok = value >= target if higher_is_better else value <= target
    return "met" if ok else "missed"


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--repeat", type=int, default=10)
    p.add_argument("--skip-cli", action="store_true", help="skip the command-line rows (fresh processes, ~3 min)")
    p.add_argument("--skip-stiff", action="store_true", help="skip the stiff-case rows (~2 min)")
    p.add_argument("--stiff-n", type=int, default=2000, help="random wheels in the stiff-case row")
    args = p.parse_args()
    rows = []  # (what, jaxwheel, reference, ratio, target, verdict)

    # --- single run and compile -----------------------------------------------------
    t = time.perf_counter()
    tr = jw.simulate(WHEEL, STATE0, TS, rtol=RTOL, atol=ATOL)
    jax.block_until_ready(tr.x)
    compile_fwd = time.perf_counter() - t
    t_jax = median_time(lambda: jax.block_until_ready(jw.simulate(WHEEL, STATE0, TS, rtol=RTOL, atol=ATOL).x), args.repeat)
    t_bare = bare_solve(args.repeat)
    y0, prm = ref.state_of(STATE0), ref.params_of(WHEEL)
    out, acc, nfev = ref.numba_solve(y0, prm, TS, RTOL, ATOL)
    t_numba = median_time(lambda: ref.numba_solve(y0, prm, TS, RTOL, ATOL), args.repeat * 10)
    t_scipy = median_time(lambda: ref.scipy_solve(y0, prm, TS, RTOL, ATOL), 3)
    dev = np.max(np.abs(out[:, 0] - np.asarray(tr.x)))

    # --- gradients ----------------------------------------------------------------------
    names = ("mu_A", "mu_S", "sAdhesion", "sSlide", "vAdhesion_min", "vSlide_min")

    def loss_of(adjoint):
        def loss(pv):
            w = jw.SlippingWheel(jw.SlipWheelJoint(**dict(zip(names, pv))), jw.WheelBody(m=2.0))
            t = jw.simulate(w, STATE0, TS, rtol=RTOL, atol=ATOL, outputs=("x", "w_roll"), adjoint=adjoint)
            return jnp.mean(t.x**2) + jnp.mean(t.w_roll**2)

        return loss

    p0 = jnp.array([0.8, 0.6, 0.04, 0.12, 0.05, 0.15])
    grads = {
        "reverse (jax.grad, RecursiveCheckpointAdjoint)": jax.jit(jax.grad(loss_of(diffrax.RecursiveCheckpointAdjoint()))),
        "forward (jax.jacfwd, ForwardMode)": jax.jit(jax.jacfwd(loss_of(diffrax.ForwardMode()))),
    }
    loss_fwd = jax.jit(loss_of(diffrax.RecursiveCheckpointAdjoint()))
    _, t_loss, _ = timed(lambda: loss_fwd(p0), args.repeat)
    grad_res = {}
    for label, g in grads.items():
        c, tg, val = timed(lambda: g(p0), args.repeat)
        grad_res[label] = (c, tg, np.asarray(val))
    best_grad = min(grad_res, key=lambda k: grad_res[k][1])
    g_vals = [v[2] for v in grad_res.values()]
    grad_dev = float(np.max(np.abs(g_vals[0] - g_vals[1]) / np.maximum(np.abs(g_vals[0]), 1e-12)))

    # --- vector field, batches ------------------------------------------------------------
    ns_vf, fusions, arith, divides, sqrts = vector_field_cost(args.repeat)
    brows = []
    for n in (1000, 10000):
        reps = max(1, min(args.repeat, 20000 // n))
        ch = median_time(jax_batch(n), reps)
        vm = median_time(jax_batch(n, None), reps)
        nb = median_time(numba_batch(n), reps)
        brows.append((n, n / ch, n / vm, n / nb))
    imp = implicit_rows(args.repeat)
    stiff = None if args.skip_stiff else stiff_rows(args.stiff_n)
    car = None if args.skip_stiff else car_standstill_rows()
    if not args.skip_cli:
        import tempfile

        with tempfile.TemporaryDirectory() as tmp:
            cli = cli_rows(tmp)

    # --- the table --------------------------------------------------------------------------
    n10k = brows[-1]
    rows.append(("batch of 10 000 (random mu_A, mu_S, sAdhesion, sSlide), sims/s, 2 threads",
                 f"{n10k[1]:.0f}", f"numba {n10k[3]:.0f}", f"{n10k[1] / n10k[3]:.2f}x", ">= 1.0x (stretch 2x)",
                 verdict(n10k[1] / n10k[3], 1.0, True)))
    rows.append(("vmapped vector field, ns per element and evaluation", f"{ns_vf * 1e9:.0f} ns",
                 f"{fusions} fusions, {arith} ops, {divides} div, {sqrts} sqrt", "", "<= 60 ns", verdict(ns_vf * 1e9, 60)))
    rows.append(("one simulate vs a bare diffeqsolve (same vector field, solver, SaveAt)", f"{t_jax * 1e3:.2f} ms",
                 f"bare {t_bare * 1e3:.2f} ms", f"{t_jax / t_bare:.2f}x", "<= 1.2x", verdict(t_jax / t_bare, 1.2)))
    rows.append(("one simulate vs numba (201 points)", f"{t_jax * 1e3:.2f} ms", f"numba {t_numba * 1e3:.3f} ms",
                 f"{t_jax / t_numba:.1f}x", "<= 15x", verdict(t_jax / t_numba, 15)))
    rows.append(("one simulate vs scipy RK45", f"{t_jax * 1e3:.2f} ms", f"scipy {t_scipy * 1e3:.1f} ms",
                 f"{t_scipy / t_jax:.1f}x faster", "", ""))
    for label, (c, tg, _) in grad_res.items():
        rows.append((f"gradient, 6 friction parameters, {label}", f"{tg * 1e3:.1f} ms", f"loss {t_loss * 1e3:.1f} ms",
                     f"{tg / t_loss:.2f}x", "<= 3x" if label == best_grad else "", verdict(tg / t_loss, 3) if label == best_grad else ""))
    rows.append(("forward compile (first simulate in this process)", f"{compile_fwd:.1f} s", "", "", "<= 4 s", verdict(compile_fwd, 4)))
    c_best = grad_res[best_grad][0]
    rows.append((f"gradient compile ({best_grad.split(' ')[0]} mode)", f"{c_best:.1f} s", "", "", "<= 10 s", verdict(c_best, 10)))
    if not args.skip_cli:
        cold, cached, s1, s2 = cli
        rows.append(("first `jaxwheel simulate configs/default.toml`, fresh process, cold", f"{cold:.1f} s", "", "",
                     "<= 10 s", verdict(cold, 10)))
        rows.append(("second `jaxwheel simulate configs/default.toml`, compilation cache", f"{cached:.1f} s", "", "",
                     "<= 3 s", verdict(cached, 3)))
        rows.append(("`jaxwheel sweep configs/sweep_braking.toml`, 2 devices vs 1 (cache warm)", f"{s2:.1f} s",
                     f"1 device {s1:.1f} s", f"{s1 / s2:.2f}x", ">= 1.7x", verdict(s1 / s2, 1.7, True)))
    if stiff is not None:
        frac_d, t_d = stiff["tsit5"]
        frac_a, t_a = stiff["auto"]
        rows.append((f"{args.stiff_n} random stiff wheels, 1 s, max_steps 20 000: success or physical status",
                     f"auto {100 * frac_a:.2f} % ({t_a:.0f} s)", f"default {100 * frac_d:.2f} % ({t_d:.0f} s)", "",
                     ">= 99.5 %", verdict(frac_a, 0.995, True)))
        for solver, ((t3, n3, _), (t6, n6, st6)) in car.items():
            rows.append((f"car split-mu braking to standstill, 6 s vs 3 s, solver {solver}", f"{t6 * 1e3:.0f} ms ({n6} steps)",
                         f"3 s: {t3 * 1e3:.0f} ms ({n3} steps)", f"{t6 / t3:.2f}x", "<= 2x" if solver == "stiff" else "",
                         verdict(t6 / t3, 2) if solver == "stiff" else ""))

    print(f"jax {jax.__version__}, {os.cpu_count()} cores, numba threads {ref.numba_threads()}; "
          f"numba vs jaxwheel max |x| difference {dev:.1e} m at rtol 1e-6; gradients' modes agree to {grad_dev:.1e}")
    print()
    print("| what | jaxwheel | reference | ratio | target | verdict |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print("| " + " | ".join(r) + " |")
    print()
    print("batches [sims/s]: n, default groups of 256 on threads, one vmap, numba (2 threads)")
    for n, a, b, c in brows:
        print(f"  {n:6d} {a:9.0f} {b:9.0f} {c:9.0f}")
    print(f"single run: {int(tr.num_accepted_steps)} accepted / {int(tr.num_steps)} steps; numba {acc} accepted, {nfev} evaluations")
    print()
    print(f"{'explicit vs implicit':22s} {'solver':14s} {'compile [s]':>11s} {'run [ms]':>9s} {'steps':>6s} {'x(t1) [m]':>12s}")
    for label, name, comp, run, nst, x1 in imp:
        print(f"{label:22s} {name:14s} {comp:11.1f} {run * 1e3:9.1f} {nst:6d} {x1:12.7f}")


if __name__ == "__main__":
    main()

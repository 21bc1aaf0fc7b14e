"""jaxwheel against a compiled reference (numba) and scipy, on the sliding-launch scenario.

    pip install -e ".[bench,cpu]"
    python benchmarks/compare.py                   # this process's jax and runtime
    python benchmarks/compare.py --both-runtimes   # XLA:CPU's legacy and thunk runtimes, side by side

Scenario: upright wheel launched at 5 m/s without spin (the sliding launch), 2 s,
rtol 1e-6, atol 1e-8, 201 saved points for single runs; batches draw mu_A, mu_S,
sAdhesion and sSlide at random and keep only the final state (2 output times) in
every peer. The in-process rows come from one process, so their ratios are
comparable; the command-line rows run `jaxwheel` in fresh subprocesses.

Prints one table with every target of the performance issue (Performance III): this
machine's figures, the references, the target and a verdict, headed by the jax version
and the XLA:CPU runtime it ran on. With --both-runtimes each runtime runs in a fresh
process of its own (XLA reads its flags once) and the table shows both columns.

    python benchmarks/compare.py [--repeat N] [--skip-cli] [--skip-stiff] [--stiff-n N] [--json FILE]
    python benchmarks/compare.py --warm-start      # only the warm-start rows (benchmarks/warm_start.py)
    python benchmarks/compare.py --both-runtimes --engines-only [--engine-n N]   # the engines alone

The engine rows time `simulate_batch` with each engine and group size beside
`jaxwheel.simulate.default_engine()`, which follows the runtime (issue 32).
"""

import os
import sys

if "--warm-start" in sys.argv:  # fresh processes only: nothing of this process's JAX set-up below
    sys.path.insert(0, os.path.dirname(__file__))
    import warm_start

    warm_start.main()
    sys.exit(0)

# Before JAX starts: the runtime asked for (the parent of --both-runtimes sets XLA_FLAGS for
# each child) or else the fast one, and one XLA CPU device per core, as the command line does.
if "--thunk" in sys.argv:
    os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " --xla_cpu_use_thunk_runtime=true").strip()
from jaxwheel.runtime import use_fast_cpu_runtime  # noqa: E402

use_fast_cpu_runtime()

import argparse  # noqa: E402
import json  # noqa: E402
import subprocess  # noqa: E402
import time  # noqa: E402

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_num_cpu_devices", os.cpu_count() or 1)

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


def jax_batch(n, batch_size=DEFAULT_GROUP_SIZE, engine=None, solver=None):
    mu_A, mu_S, s_adh, s_sl = batch_params(n)
    wheel = eqx.tree_at(
        lambda w: (w.joint.mu_A, w.joint.mu_S, w.joint.sAdhesion, w.joint.sSlide), WHEEL, (mu_A, mu_S, s_adh, s_sl)
    )
    ts = TS[[0, -1]]

    def run():
        tr = jw.simulate_batch(
            wheel, STATE0, ts, rtol=RTOL, atol=ATOL, batch_size=batch_size, engine=engine, solver=solver
        )
        jax.block_until_ready(tr.x)
        return tr

    return run


def numba_batch(n):
    mu_A, mu_S, s_adh, s_sl = batch_params(n)
    ps = np.tile(ref.params_of(WHEEL), (n, 1))
    ps[:, 5], ps[:, 6], ps[:, 3], ps[:, 4] = mu_A, mu_S, s_adh, s_sl
    y0s = np.tile(ref.state_of(STATE0), (n, 1))
    return lambda: ref.numba_solve_batch(y0s, ps, TS[[0, -1]], RTOL, ATOL)


def bare_solve(repeat):
    """A bare diffrax.diffeqsolve of the same vector field, solver, controller and SaveAt as `simulate`."""
    from jaxwheel.dynamics import pack, vector_field

    y0 = pack(WHEEL, STATE0)
    ts = jnp.asarray(TS)

    @jax.jit
    def solve(y0, wheel):
        sol = diffrax.diffeqsolve(
            diffrax.ODETerm(vector_field),
            diffrax.Tsit5(),
            ts[0],
            ts[-1],
            None,
            y0,
            args=wheel,
            saveat=diffrax.SaveAt(subs=[diffrax.SubSaveAt(ts=ts), diffrax.SubSaveAt(t1=True)]),
            stepsize_controller=diffrax.PIDController(rtol=RTOL, atol=ATOL),
            max_steps=65536,
            throw=False,
        )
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
            run = median_time(
                lambda: jax.block_until_ready(jw.simulate(WHEEL, s0, ts, rtol=RTOL, atol=ATOL, solver=solver).x),
                max(3, repeat // 3),
            )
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
    joint = jw.SlipWheelJoint(
        radius=r,
        mu_A=mu_A,
        mu_S=mu_A * rng.uniform(0.5, 0.95, n),
        sAdhesion=s_adh,
        sSlide=s_adh * rng.uniform(1.5, 4.0, n),
        vAdhesion_min=v_adh,
        vSlide_min=v_adh * rng.uniform(1.5, 4.0, n),
    )
    wheel = jw.SlippingWheel(joint, jw.WheelBody(m=m))
    vx = rng.uniform(0.5, 10.0, n)
    spin = rng.uniform(-1.0, 1.0, n) * vx / r
    return wheel, jw.initial_state(wheel, vx=vx, der_angles=np.stack([np.zeros(n), spin, np.zeros(n)], -1))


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
            run = lambda: (
                jw.simulate_vehicle(
                    cfg.model, y0, ts, rtol=cfg.rtol, atol=cfg.atol, max_steps=cfg.max_steps, solver=solver
                ).status
            )
            _, t_run, _ = timed(run, 1)
            tr = jw.simulate_vehicle(
                cfg.model, y0, ts, rtol=cfg.rtol, atol=cfg.atol, max_steps=cfg.max_steps, solver=solver
            )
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
    sweep = lambda d: wall(
        ["sweep", "configs/sweep_braking.toml", *out_dir, "--overwrite", "--no-progress", "--devices", str(d)]
    )
    sweep(2)  # fills the compilation cache, so both timed runs below compare solving, not compiling
    return cold, cached, sweep(1), sweep(2)


def verdict(value, target, higher_is_better=False):
    ok = value >= target if higher_is_better else value <= target
    return "met" if ok else "missed"


def extreme_rows(n):
    """The extreme population (`random_wheels`) with solver "auto": the share that ends in
    max_steps_reached, the share with a physical status, and the wall time."""
    wheel, s0 = random_wheels(n)
    t = time.perf_counter()
    tr = jw.simulate_batch(wheel, s0, np.array([0.0, 1.0]), max_steps=20000, solver="auto", outputs=("x",))
    st = np.asarray(tr.status)
    wall = time.perf_counter() - t
    physical = (st == jw.Status.success) | (st == jw.Status.negative_normal_force) | (st == jw.Status.wheel_lying_flat)
    return float(np.mean(st == jw.Status.max_steps_reached)), float(np.mean(physical)), wall


def cli_cost_rows(repeat):
    """Drawing the default run's dashboard and writing its NetCDF, in this process (imports done)."""
    from jaxwheel.config import load_config
    from jaxwheel.storage.netcdf import save_trajectory, to_dataset
    from jaxwheel.viz.plots import plot_trajectory
    import tempfile

    cfg = load_config(os.path.join(os.path.dirname(__file__), "..", "configs", "default.toml"))
    tr = jw.simulate(cfg.wheel, cfg.state0(), cfg.ts, rtol=cfg.rtol, atol=cfg.atol)
    ds = to_dataset(tr, cfg.wheel)
    with tempfile.TemporaryDirectory() as tmp:
        t_plot = median_time(lambda: plot_trajectory(ds, os.path.join(tmp, "d.png")), max(1, repeat // 5))
        t_nc = median_time(lambda: save_trajectory(os.path.join(tmp, "d.nc"), tr, cfg.wheel), max(1, repeat // 5))
    return t_plot, t_nc


# --- the engines on this runtime (issue 32, item 1) ----------------------------------------------
ENGINE_GROUPS = (("map", DEFAULT_GROUP_SIZE), ("vmap", 64), ("vmap", DEFAULT_GROUP_SIZE), ("vmap", 1024))
"""(engine, group size) pairs that `engine_rows` measures beside `default_engine()`."""


def engine_rows(n, repeat):
    """sims/s of `simulate_batch` on `n` random wheels (final state only) for each of `ENGINE_GROUPS`,
    and numba's, in this process: {"default": name, "numba": sims/s, "map 256": sims/s, ...}."""
    from jaxwheel.simulate import default_engine

    reps = max(1, min(repeat, 20000 // n))
    out = {"default": default_engine(), "n": n, "numba": n / median_time(numba_batch(n), reps)}
    for engine, size in ENGINE_GROUPS:
        out[f"{engine} {size}"] = n / median_time(jax_batch(n, batch_size=size, engine=engine), reps)
    return out


def engine_table(results):
    """Rows (what, one cell per runtime): each engine and group size against numba, the default marked."""
    rows = []
    for engine, size in ENGINE_GROUPS:
        key = f"{engine} {size}"

        def cell(r, key=key, engine=engine, size=size):
            e = r["engines"]
            mark = " (default)" if e["default"] == engine and size == DEFAULT_GROUP_SIZE else ""
            return f"{e[key]:.0f} sims/s = {e[key] / e['numba']:.2f}x numba{mark}"

        rows.append(
            (
                f"{results[0]['engines']['n']} random wheels, engine {engine}, groups of {size}",
                *[cell(r) for r in results],
            )
        )
    rows.append(("numba, 2 threads", *[f"{r['engines']['numba']:.0f} sims/s" for r in results]))
    return rows


def measure(args):
    """Every figure of the table, in this process: a dict (JSON-able)."""
    r = {
        "jax": jax.__version__,
        "runtime": jw.cpu_runtime(),
        "devices": len(jax.devices("cpu")),
        "cores": os.cpu_count(),
        "numba_threads": ref.numba_threads(),
    }
    if args.engines_only:
        r["engines"] = engine_rows(args.engine_n, args.repeat)
        return r
    # --- single run and compile -----------------------------------------------------
    t = time.perf_counter()
    tr = jw.simulate(WHEEL, STATE0, TS, rtol=RTOL, atol=ATOL)
    jax.block_until_ready(tr.x)
    r["compile_fwd"] = time.perf_counter() - t
    r["simulate"] = median_time(
        lambda: jax.block_until_ready(jw.simulate(WHEEL, STATE0, TS, rtol=RTOL, atol=ATOL).x), args.repeat
    )
    r["bare"] = bare_solve(args.repeat)
    y0, prm = ref.state_of(STATE0), ref.params_of(WHEEL)
    out, acc, nfev = ref.numba_solve(y0, prm, TS, RTOL, ATOL)
    r["numba"] = median_time(lambda: ref.numba_solve(y0, prm, TS, RTOL, ATOL), args.repeat * 10)
    r["scipy"] = median_time(lambda: ref.scipy_solve(y0, prm, TS, RTOL, ATOL), 3)
    r["dev"] = float(np.max(np.abs(out[:, 0] - np.asarray(tr.x))))
    r["steps"] = (int(tr.num_accepted_steps), int(tr.num_steps), int(acc), int(nfev))
    t = time.perf_counter()
    jax.block_until_ready(jw.simulate(WHEEL, STATE0, TS, rtol=RTOL, atol=ATOL, solver="unrolled_tsit5").x)
    r["compile_fwd_unrolled"] = time.perf_counter() - t
    r["simulate_unrolled"] = median_time(
        lambda: jax.block_until_ready(jw.simulate(WHEEL, STATE0, TS, rtol=RTOL, atol=ATOL, solver="unrolled_tsit5").x),
        args.repeat,
    )

    # --- gradients ----------------------------------------------------------------------
    names = ("mu_A", "mu_S", "sAdhesion", "sSlide", "vAdhesion_min", "vSlide_min")

    def loss_of(adjoint, solver=None):
        def loss(pv):
            w = jw.SlippingWheel(jw.SlipWheelJoint(**dict(zip(names, pv))), jw.WheelBody(m=2.0))
            t = jw.simulate(
                w, STATE0, TS, rtol=RTOL, atol=ATOL, outputs=("x", "w_roll"), adjoint=adjoint, solver=solver
            )
            return jnp.mean(t.x**2) + jnp.mean(t.w_roll**2)

        return loss

    p0 = jnp.array([0.8, 0.6, 0.04, 0.12, 0.05, 0.15])
    loss_fwd = jax.jit(loss_of(diffrax.RecursiveCheckpointAdjoint()))
    _, r["loss"], _ = timed(lambda: loss_fwd(p0), args.repeat)
    vals = {}
    for solver in (None, "unrolled_tsit5"):
        tag = "" if solver is None else "_unrolled"
        for mode, g in (
            ("reverse", jax.jit(jax.grad(loss_of(diffrax.RecursiveCheckpointAdjoint(), solver)))),
            ("forward", jax.jit(jax.jacfwd(loss_of(diffrax.ForwardMode(), solver)))),
        ):
            c, tg, val = timed(lambda: g(p0), args.repeat)
            r[f"grad_{mode}{tag}"], r[f"grad_{mode}_compile{tag}"] = tg, c
            vals[mode + tag] = np.asarray(val)
    r["grad_dev"] = float(
        np.max(np.abs(vals["reverse"] - vals["forward"]) / np.maximum(np.abs(vals["reverse"]), 1e-12))
    )

    r["field_tangents"] = field_tangent_rows(args.repeat)
    r["specialise"] = specialise_rows(args.repeat)

    # --- batches --------------------------------------------------------------------------
    for n in (1000, 10000):
        reps = max(1, min(args.repeat, 20000 // n))
        r[f"batch_{n}"] = {
            "default": n / median_time(jax_batch(n), reps),
            "map": n / median_time(jax_batch(n, engine="map"), reps),
            "vmap": n / median_time(jax_batch(n, engine="vmap"), reps),
            "default_unrolled": n / median_time(jax_batch(n, solver="unrolled_tsit5"), reps),
            "numba": n / median_time(numba_batch(n), reps),
        }
    r["engines"] = engine_rows(args.engine_n, args.repeat)
    r["implicit"] = implicit_rows(args.repeat)
    if not args.skip_stiff:
        r["extreme"] = extreme_rows(args.stiff_n)
        r["car"] = car_standstill_rows()
    r["plot"], r["netcdf"] = cli_cost_rows(args.repeat)
    if not args.skip_cli:
        import tempfile

        with tempfile.TemporaryDirectory() as tmp:
            r["cli"] = cli_rows(tmp)
    return r


def field_tangent_rows(repeat, n=2000):
    """ns per evaluation of the vector field in a fori_loop: primal, one jvp, six tangents (vmap of jvp,
    the primal shared): what forward mode's cost is made of (benchmarks/forward_mode.py --profile)."""
    from field_tangents import P0, field_programs

    p0 = jnp.asarray(P0)
    return [timed(lambda fn=fn: fn(p0), repeat)[1] / n for fn in field_programs(n).values()]


def specialise_rows(repeat):
    """The fastest of interleaved rounds of one simulate (x only) of the closed-form flat field, the same
    plane as a surface road (`FlatRoad()`) and an all-zero torque table (benchmarks/specialise.py)."""
    body = jw.WheelBody(m=2.0)
    wheels = (
        jw.SlippingWheel(jw.SlipWheelJoint(), body),
        jw.SlippingWheel(jw.SlipWheelJoint(surface=True), body, road=jw.FlatRoad()),
        jw.SlippingWheel(jw.SlipWheelJoint(), body, tau=jw.PiecewiseLinearTorque(np.linspace(0, 2, 5), np.zeros(5))),
    )
    runs = [
        lambda w=w, s0=jw.initial_state(w, vx=5.0): jax.block_until_ready(
            jw.simulate(w, s0, TS, rtol=RTOL, atol=ATOL, outputs=("x",)).x
        )
        for w in wheels
    ]
    for fn in runs:
        fn()
    best = [float("inf")] * len(runs)
    for _ in range(max(repeat, 20)):  # interleaved rounds, the fastest of each: the machine is shared
        for i, fn in enumerate(runs):
            t = time.perf_counter()
            fn()
            best[i] = min(best[i], time.perf_counter() - t)
    return best


def table(results):
    """The rows (what, one column per runtime, target, verdict of the first runtime) from `measure` results."""
    rows = []

    def row(what, fmt, target="", check=None):
        cells = [fmt(r) for r in results]
        v = check(results[0]) if check else ""
        rows.append((what, *cells, target, v))

    row(
        "batch of 10 000 (random mu_A, mu_S, sAdhesion, sSlide), the default engine vs numba, 2 threads",
        lambda r: (
            f"{r['batch_10000']['default']:.0f} sims/s = "
            f"{r['batch_10000']['default'] / r['batch_10000']['numba']:.2f}x numba ({r['batch_10000']['numba']:.0f}; "
            f"{r['engines']['default']})"
        ),
        ">= 1.0x (stretch 1.5x)",
        lambda r: verdict(r["batch_10000"]["default"] / r["batch_10000"]["numba"], 1.0, True),
    )
    row(
        "the same batch, per-element engine (map) vs numba",
        lambda r: f"{r['batch_10000']['map']:.0f} sims/s = {r['batch_10000']['map'] / r['batch_10000']['numba']:.2f}x",
    )
    row(
        "the same batch, lockstep vmap engine vs numba",
        lambda r: (
            f"{r['batch_10000']['vmap']:.0f} sims/s = {r['batch_10000']['vmap'] / r['batch_10000']['numba']:.2f}x"
        ),
    )
    row(
        "one simulate vs numba (201 points)",
        lambda r: f"{r['simulate'] * 1e3:.2f} ms = {r['simulate'] / r['numba']:.1f}x ({r['numba'] * 1e3:.3f} ms)",
        "<= 3x",
        lambda r: verdict(r["simulate"] / r["numba"], 3),
    )
    row(
        "one simulate vs a bare diffeqsolve (same field, solver, SaveAt)",
        lambda r: f"{r['simulate'] / r['bare']:.2f}x (bare {r['bare'] * 1e3:.2f} ms)",
        "<= 1.2x",
        lambda r: verdict(r["simulate"] / r["bare"], 1.2),
    )
    row("one simulate vs scipy RK45", lambda r: f"{r['scipy'] / r['simulate']:.0f}x faster")
    row(
        "forward-mode gradient (jacfwd), 6 params, vs one forward solve",
        lambda r: f"{r['grad_forward'] * 1e3:.1f} ms = {r['grad_forward'] / r['loss']:.2f}x ({r['loss'] * 1e3:.2f} ms)",
        "<= 3x",
        lambda r: verdict(r["grad_forward"] / r["loss"], 3),
    )
    row(
        "reverse-mode gradient (grad), 6 params, vs one forward solve",
        lambda r: f"{r['grad_reverse'] * 1e3:.1f} ms = {r['grad_reverse'] / r['loss']:.2f}x",
        "<= 4x",
        lambda r: verdict(r["grad_reverse"] / r["loss"], 4),
    )
    row(
        "forward compile / forward-mode gradient compile",
        lambda r: f"{r['compile_fwd']:.1f} s / {r['grad_forward_compile']:.1f} s",
        "<= 4 s / <= 10 s",
        lambda r: verdict(max(r["compile_fwd"] / 4, r["grad_forward_compile"] / 10), 1),
    )
    row("reverse-mode gradient compile", lambda r: f"{r['grad_reverse_compile']:.1f} s")
    row(
        "the vector field: six tangents (vmap of jvp) / one jvp, vs one primal evaluation",
        lambda r: (
            f"{r['field_tangents'][2] / r['field_tangents'][0]:.1f}x / {r['field_tangents'][1] / r['field_tangents'][0]:.1f}x "
            f"({r['field_tangents'][0] * 1e9:.0f} ns)"
        ),
        "<= 3x (what jacfwd <= 3x needs)",
        lambda r: verdict(r["field_tangents"][2] / r["field_tangents"][0], 3),
    )
    row(
        "flat plane as a surface road (FlatRoad) / an all-zero torque table, vs the closed-form field",
        lambda r: f"{r['specialise'][1] / r['specialise'][0]:.2f}x / {r['specialise'][2] / r['specialise'][0]:.2f}x",
        "specialise if >= 1.1x",
        lambda r: "not worth it" if max(r["specialise"][1:]) / r["specialise"][0] < 1.1 else "would pay: specialise",
    )
    if all("cli" in r for r in results):
        row(
            "`jaxwheel simulate configs/default.toml`, fresh process, cold / cached",
            lambda r: f"{r['cli'][0]:.1f} s / {r['cli'][1]:.1f} s",
            "<= 8 s / <= 2.5 s",
            lambda r: verdict(max(r["cli"][0] / 8, r["cli"][1] / 2.5), 1),
        )
        row(
            "`jaxwheel sweep configs/sweep_braking.toml`, 2 devices vs 1 (cache warm)",
            lambda r: f"{r['cli'][3]:.1f} s vs {r['cli'][2]:.1f} s = {r['cli'][2] / r['cli'][3]:.2f}x",
            ">= 1.8x",
            lambda r: verdict(r["cli"][2] / r["cli"][3], 1.8, True),
        )
    row(
        "dashboard figure of the default run / its NetCDF file (in process)",
        lambda r: f"{r['plot']:.2f} s / {r['netcdf']:.2f} s",
        "<= 1 s / <= 0.3 s",
        lambda r: verdict(max(r["plot"], r["netcdf"] / 0.3), 1),
    )
    if all("extreme" in r for r in results):
        n = results[0]["extreme_n"]
        row(
            f"{n} extreme wheels (vAdhesion_min 1e-3..0.1, m 0.1..100 kg), 1 s, solver auto: max_steps share",
            lambda r: f"{100 * r['extreme'][0]:.2f} % ({r['extreme'][2]:.0f} s)",
            "<= 0.5 %",
            lambda r: verdict(r["extreme"][0], 0.005),
        )
        row(
            "the same: success or a physical status",
            lambda r: f"{100 * r['extreme'][1]:.2f} %",
            ">= 99.5 %",
            lambda r: verdict(r["extreme"][1], 0.995, True),
        )
    row("UnrolledTsit5 / Tsit5: one simulate", lambda r: f"{r['simulate_unrolled'] / r['simulate']:.2f}x")
    row(
        "UnrolledTsit5 / Tsit5: batch of 10 000 (the default engine)",
        lambda r: f"{r['batch_10000']['default'] / r['batch_10000']['default_unrolled']:.2f}x",
    )
    row(
        "UnrolledTsit5 / Tsit5: forward / reverse gradient",
        lambda r: (
            f"{r['grad_forward_unrolled'] / r['grad_forward']:.2f}x / {r['grad_reverse_unrolled'] / r['grad_reverse']:.2f}x"
        ),
    )
    row(
        "UnrolledTsit5 / Tsit5: compile forward / fwd grad / rev grad",
        lambda r: (
            f"{r['compile_fwd_unrolled'] / r['compile_fwd']:.2f}x / "
            f"{r['grad_forward_compile_unrolled'] / r['grad_forward_compile']:.2f}x / "
            f"{r['grad_reverse_compile_unrolled'] / r['grad_reverse_compile']:.2f}x"
        ),
    )
    return rows


def print_engines(results):
    heads = [f"jax {r['jax']}, {r['runtime']} runtime" for r in results]
    print("Engines (`simulate_batch`, final state only; `jaxwheel.simulate.default_engine` per runtime):")
    print()
    print("| what | " + " | ".join(heads) + " |")
    print("|---|" + "---|" * len(heads))
    for row in engine_table(results):
        print("| " + " | ".join(row) + " |")


def print_report(results):
    heads = [f"jax {r['jax']}, {r['runtime']} runtime" for r in results]
    r0 = results[0]
    print(
        f"{r0['cores']} cores, {r0['devices']} XLA CPU devices, numba threads {r0['numba_threads']}; numba vs jaxwheel "
        f"max |x| difference {r0['dev']:.1e} m at rtol 1e-6; gradients' modes agree to {r0['grad_dev']:.1e}"
    )
    print()
    print("| what | " + " | ".join(heads) + " | target | verdict |")
    print("|---|" + "---|" * len(heads) + "---|---|")
    for row in table(results):
        print("| " + " | ".join(row) + " |")
    print()
    print_engines(results)
    for r, head in zip(results, heads):
        print()
        print(f"{head}: batches [sims/s]: n, default engine, per-element engine, lockstep vmap, numba")
        for n in (1000, 10000):
            b = r[f"batch_{n}"]
            print(f"  {n:6d} {b['default']:9.0f} {b['map']:9.0f} {b['vmap']:9.0f} {b['numba']:9.0f}")
        acc, steps, nacc, nfev = r["steps"]
        print(f"single run: {acc} accepted / {steps} steps; numba {nacc} accepted, {nfev} evaluations")
        print(
            f"{'explicit vs implicit':22s} {'solver':14s} {'compile [s]':>11s} {'run [ms]':>9s} {'steps':>6s} {'x(t1) [m]':>12s}"
        )
        for label, name, comp, run, nst, x1 in r["implicit"]:
            print(f"{label:22s} {name:14s} {comp:11.1f} {run * 1e3:9.1f} {nst:6d} {x1:12.7f}")
        for solver, ((t3, n3, _), (t6, n6, st6)) in r.get("car", {}).items():
            print(
                f"car split-mu braking to standstill, solver {solver}: 6 s {t6 * 1e3:.0f} ms ({n6} steps), "
                f"3 s {t3 * 1e3:.0f} ms ({n3} steps)"
            )


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--repeat", type=int, default=10)
    p.add_argument("--skip-cli", action="store_true", help="skip the command-line rows (fresh processes, ~3 min)")
    p.add_argument("--skip-stiff", action="store_true", help="skip the extreme-wheel and car rows")
    p.add_argument("--stiff-n", type=int, default=10000, help="wheels in the extreme-wheel row")
    p.add_argument("--engine-n", type=int, default=2000, help="wheels in the engine and group-size rows")
    p.add_argument("--engines-only", action="store_true", help="only the engine and group-size rows")
    p.add_argument(
        "--both-runtimes",
        action="store_true",
        help="run the legacy and the thunk runtime, each in a fresh process, and print both columns",
    )
    p.add_argument("--thunk", action="store_true", help="run on the thunk runtime (set before JAX starts)")
    p.add_argument("--json", metavar="FILE", help="also write the measured figures to FILE")
    p.add_argument(
        "--warm-start",
        action="store_true",
        help="only the warm-start rows: the commands cold and cached against JAX's start-up, the first call, "
        "the imports (benchmarks/warm_start.py; handled before anything else)",
    )
    args = p.parse_args()
    if args.both_runtimes:
        import tempfile

        results = []
        passed = [a for a in sys.argv[1:] if a not in ("--both-runtimes", "--thunk")]
        with tempfile.TemporaryDirectory() as tmp:
            for extra in ([], ["--thunk"]):
                out = os.path.join(tmp, "r.json")
                env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
                subprocess.run(
                    [sys.executable, __file__, *passed, *extra, "--json", out],
                    check=True,
                    env=env,
                    stdout=subprocess.DEVNULL,
                )
                with open(out) as f:
                    results.append(json.load(f))
    else:
        r = measure(args)
        r["extreme_n"] = args.stiff_n
        results = [r]
        if args.json:
            with open(args.json, "w") as f:
                json.dump(r, f)
    print_engines(results) if args.engines_only else print_report(results)


if __name__ == "__main__":
    main()

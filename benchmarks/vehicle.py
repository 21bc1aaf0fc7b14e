"""Vehicle speed tables: cost per simulated second, the targets of Vehicles III with verdicts, a compile profile.

    python benchmarks/vehicle.py            # all tables (about 10 min on the 2-core development machine)
    python benchmarks/vehicle.py --quick    # no `jaxwheel fit` and no experiments/tune_abs.py rows
    python benchmarks/vehicle.py --runtimes # issue 29's targets on both XLA:CPU runtimes (a few minutes)

Every "first call" (trace + lowering + XLA compile + run) is measured in a fresh Python
process with no compilation cache, so no program or trace of an earlier row is reused;
"run" is the best of 3 calls after compiling, and "gradient / forward" divides two runs
of the same process. The profile table shows where a first call goes: the size of the
car's vector field (jaxpr equations), and the program's trace, lowering and XLA compile.
"""

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TARGETS = dict(abs_rev_first=60.0, time_rev_first=45.0, fwd_first=10.0, ratio=5.0, fit=20.0, tune=300.0, stiff=2.0)


# ---------------------------------------------------------------------------- one measurement per child process
def _setup():
    import jax

    jax.config.update("jax_enable_x64", True)
    return jax


def _best(jax, fn, n=3):
    tic = time.perf_counter()
    jax.block_until_ready(fn())
    first = time.perf_counter() - tic
    runs = []
    for _ in range(n):
        tic = time.perf_counter()
        jax.block_until_ready(fn())
        runs.append(time.perf_counter() - tic)
    return first, min(runs)


def _case(name):
    """(model, state0, ts, rtol, atol, select): the 3 s braking runs of the gradient rows."""
    import equinox as eqx
    import jax.numpy as jnp

    from jaxwheel.config.vehicle import load_vehicle_config

    abs_cfg = load_vehicle_config(ROOT / "configs/car_abs_braking.toml")
    ts = jnp.linspace(0.0, 3.0, 301)
    if name == "abs":
        ctl = lambda m: m.controller.controllers  # noqa: E731
        select = lambda m: (
            ctl(m)[1].slip_target,
            ctl(m)[1].sharpness,
            ctl(m)[1].authority,
            ctl(m)[0].gain,  # noqa: E731
            ctl(m)[0].release,
        )
        return abs_cfg.model, abs_cfg.state0(), ts, abs_cfg.rtol, abs_cfg.atol, select
    plain = load_vehicle_config(ROOT / "configs/car_split_mu_braking.toml")
    model = eqx.tree_at(
        lambda m: tuple(c.brake for c in m.corners), plain.model, tuple(c.brake for c in abs_cfg.model.corners)
    )
    select = lambda m: tuple(c.brake.values for c in m.corners) + (m.corners[0].joint.mu_A,)  # noqa: E731
    return model, plain.state0(), ts, plain.rtol, plain.atol, select


def child_gradient(case, mode):
    """First call and run of `mode` (fwd, rev: value_and_grad, jvp: jacfwd with ForwardMode), then the
    forward run in the same process; with the split of the first call into trace, lower, compile."""
    jax = _setup()
    import diffrax
    import equinox as eqx
    import jax.numpy as jnp

    import jaxwheel as jw

    model, s0, ts, rtol, atol, select = _case(case)
    params = tuple(jnp.asarray(x, dtype=float) for x in select(model))

    def distance(params, adjoint=None):
        car = eqx.tree_at(select, model, params)
        return jw.simulate_vehicle(car, s0, ts, rtol=rtol, atol=atol, outputs=("r",), adjoint=adjoint).r[-1, 0]

    fn = {
        "fwd": distance,
        "rev": jax.value_and_grad(distance),
        "jvp": jax.jacfwd(lambda p: distance(p, diffrax.ForwardMode())),
    }[mode]
    tic = time.perf_counter()
    traced = jax.jit(fn).trace(params)
    t_trace = time.perf_counter() - tic
    lowered = traced.lower()
    t_lower = time.perf_counter() - tic - t_trace
    compiled = lowered.compile()
    t_compile = time.perf_counter() - tic - t_trace - t_lower
    first, run = _best(jax, lambda: compiled(params))
    first += t_trace + t_lower + t_compile
    fwd = run if mode == "fwd" else _best(jax, lambda: jax.jit(distance)(params))[1]
    return dict(
        first=first,
        run=run,
        fwd_run=fwd,
        trace=t_trace,
        lower=t_lower,
        compile=t_compile,
        n=sum(int(p.size) for p in params),
        hlo_lines=lowered.as_text().count("\n"),
    )


def child_vector_field():
    """jaxpr equations of the car's vector field (plain and with ABS + yaw control) and its reverse pass."""
    jax = _setup()
    import jax.numpy as jnp

    from jaxwheel.config.vehicle import load_vehicle_config
    from jaxwheel.vehicle.dynamics import mechanics
    from jaxwheel.vehicle.simulate import initial_array

    def count(jaxpr):
        n = 0
        for e in jaxpr.eqns:
            n += 1
            for p in e.params.values():
                for sub in p if isinstance(p, (list, tuple)) else [p]:
                    inner = getattr(sub, "jaxpr", sub)
                    if hasattr(inner, "eqns"):
                        n += count(inner)
        return n

    out = {}
    for name in ("car_split_mu_braking", "car_abs_braking"):
        cfg = load_vehicle_config(ROOT / f"configs/{name}.toml")
        y0 = initial_array(cfg.model, cfg.state0())
        f = lambda y: mechanics(cfg.model, y, jnp.asarray(0.1), observe=False)["deriv"]  # noqa: E731
        out[name] = dict(
            vf=count(jax.make_jaxpr(f)(y0).jaxpr),
            vjp=count(jax.make_jaxpr(lambda y, c: jax.vjp(f, y)[1](c))(y0, y0).jaxpr),
        )
    return out


def child_scenarios():
    """Cost per simulated second of the example cars (one process: the first row's compile is shared by the
    second; each config is a structure of its own)."""
    jax = _setup()
    import jax.numpy as jnp

    import jaxwheel as jw
    from jaxwheel.config.vehicle import load_vehicle_config

    rows = []

    def bench(label, model, state0, ts, rtol, atol):
        ts = jnp.asarray(ts)
        tr = None

        def f():
            nonlocal tr
            tr = jw.simulate_vehicle(model, state0, ts, rtol=rtol, atol=atol)
            return tr.f_n

        first, best = _best(jax, f)
        rows.append(
            dict(
                label=label,
                span=float(ts[-1] - ts[0]),
                first=first,
                run=best,
                steps=int(tr.num_steps),
                accepted=int(tr.num_accepted_steps),
            )
        )

    cfg = load_vehicle_config(ROOT / "configs/car_step_steer.toml")
    bench("car step steer, 20 m/s (configs/car_step_steer.toml)", cfg.model, cfg.state0(), cfg.ts, cfg.rtol, cfg.atol)
    rest = jw.vehicle_initial_state(cfg.model)
    bench(
        "same car at rest (stiff slip law at zero speed)",
        cfg.model,
        rest,
        jnp.linspace(0.0, 1.0, len(cfg.ts)),
        cfg.rtol,
        cfg.atol,
    )
    cfg = load_vehicle_config(ROOT / "configs/car_split_mu_braking.toml")
    bench(
        "car split-mu braking, 25 m/s (configs/car_split_mu_braking.toml)",
        cfg.model,
        cfg.state0(),
        cfg.ts,
        cfg.rtol,
        cfg.atol,
    )
    cfg = load_vehicle_config(ROOT / "configs/quarter_car_shaker.toml")
    bench("quarter car on the shaker, 1 mm at 1.2 Hz (rtol 1e-8)", cfg.model, cfg.state0(), cfg.ts, cfg.rtol, cfg.atol)
    cfg = load_vehicle_config(ROOT / "configs/car_abs_braking.toml")
    bench(
        "car ABS + yaw control, split mu, 25 m/s, 3 s (configs/car_abs_braking.toml)",
        cfg.model,
        cfg.state0(),
        jnp.linspace(0.0, 3.0, 301),
        cfg.rtol,
        cfg.atol,
    )
    return rows


def child_stiff():
    """Braking to standstill on split mu (configs/car_split_mu_braking.toml, 6 s): each solver's run against
    Tsit5 on the first 3 s (still moving)."""
    jax = _setup()
    import jax.numpy as jnp

    import jaxwheel as jw
    from jaxwheel.config.vehicle import load_vehicle_config

    cfg = load_vehicle_config(ROOT / "configs/car_split_mu_braking.toml")
    s0 = cfg.state0()
    rows = {}

    def run(t1, solver, max_steps=262144, n=2):
        ts = jnp.linspace(0.0, t1, 61)
        tr = None

        def f():
            nonlocal tr
            tr = jw.simulate_vehicle(
                cfg.model, s0, ts, rtol=cfg.rtol, atol=cfg.atol, solver=solver, outputs=("v",), max_steps=max_steps
            )
            return tr.v

        first, best = _best(jax, f, n=n)
        return dict(
            first=first,
            run=best,
            steps=int(tr.num_steps),
            accepted=int(tr.num_accepted_steps),
            status=int(tr.status),
            speed=float(jnp.linalg.norm(tr.v[-1])),
        )

    rows["tsit5 3 s"] = run(3.0, "tsit5")
    rows["tsit5 6 s"] = run(6.0, "tsit5")
    rows["kvaerno5 6 s"] = run(6.0, "kvaerno5", n=1)
    # the IMEX split (wheel spin implicit): it does not reach the stop in thousands of steps, so capped
    rows["kencarp3 6 s, max_steps 2000"] = run(6.0, "kencarp3", max_steps=2000, n=1)
    return rows


def _timed(jax, fn, n=3):
    """(first call [s], best wall [s], best CPU time of this process [s]) of `fn`: on a machine shared with
    other work the CPU time is the steadier measure (a solve on the legacy runtime runs on one thread)."""
    tic = time.perf_counter()
    jax.block_until_ready(fn())
    first = time.perf_counter() - tic
    wall, cpu = [], []
    for _ in range(n):
        tic, c0 = time.perf_counter(), time.process_time()
        jax.block_until_ready(fn())
        wall.append(time.perf_counter() - tic)
        cpu.append(time.process_time() - c0)
    return first, min(wall), min(cpu)


def child_runtime():
    """Issue 29's rows on this process's runtime: the quarter car and the step-steer car (second call), a
    Kvaerno5 step of the wheel, and the split-mu stop with `solver="auto"` against Tsit5's first 3 s."""
    jax = _setup()
    import jax.numpy as jnp

    import jaxwheel as jw
    from jaxwheel.config.vehicle import load_vehicle_config

    out = {"runtime": jw.cpu_runtime()}

    def vehicle(name, ts, **kw):
        cfg = load_vehicle_config(ROOT / f"configs/{name}.toml")
        tr = None

        def f():
            nonlocal tr
            tr = jw.simulate_vehicle(cfg.model, cfg.state0(), ts, rtol=cfg.rtol, atol=cfg.atol, **kw)
            return tr.r

        first, wall, cpu = _timed(jax, f)
        return dict(
            first=first,
            wall=wall,
            cpu=cpu,
            steps=int(tr.num_steps),
            status=int(tr.status),
            r=[float(x) for x in tr.r[-1]],
        )

    out["quarter"] = vehicle("quarter_car_shaker", jnp.linspace(0.0, 4.0, 801))
    out["steer"] = vehicle("car_step_steer", jnp.linspace(0.0, 3.0, 301))
    wheel = jw.SlippingWheel(jw.SlipWheelJoint(), jw.WheelBody(m=2.0))
    for label, s0, t1 in (
        ("launch", jw.initial_state(wheel, vx=5.0), 2.0),
        ("slow roll", jw.initial_state(wheel, vx=0.2, der_angles=(0.0, -0.2 / 0.3 * 0.9, 0.0)), 20.0),
    ):
        for solver in ("tsit5", "stiff"):
            tr = None

            def g():
                nonlocal tr
                tr = jw.simulate(
                    wheel, s0, jnp.linspace(0.0, t1, 201), solver=solver, outputs=("x",), rtol=1e-8, atol=1e-10
                )
                return tr.x

            first, wall, cpu = _timed(jax, g)
            out[f"wheel {label} {solver}"] = dict(first=first, wall=wall, cpu=cpu, steps=int(tr.num_steps))
    split = load_vehicle_config(ROOT / "configs/car_split_mu_braking.toml")
    for label, t1, solver in (("tsit5 3 s", 3.0, "tsit5"), ("auto 6 s", 6.0, "auto")):
        tr = None

        def h():
            nonlocal tr
            tr = jw.simulate_vehicle(
                split.model,
                split.state0(),
                jnp.linspace(0.0, t1, 61),
                rtol=split.rtol,
                atol=split.atol,
                solver=solver,
                outputs=("v",),
            )
            return tr.v

        first, wall, cpu = _timed(jax, h, n=2)
        out[f"split {label}"] = dict(first=first, wall=wall, cpu=cpu, steps=int(tr.num_steps), status=int(tr.status))
    return out


def runtimes_table():
    """Issue 29's target table: each row on both runtimes (one child process each), with a verdict."""
    from jaxwheel.runtime import LEGACY_FLAG

    print(
        f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores (times: best of 3, CPU time of the process; wall)"
    )
    res = {}
    for rt, flag in (("legacy", LEGACY_FLAG), ("thunk", "--xla_cpu_use_thunk_runtime=true")):
        res[rt] = _run_child("runtime", env=dict(XLA_FLAGS=flag))
        assert res[rt]["runtime"] == rt, res[rt]["runtime"]
    L, T = res["legacy"], res["thunk"]
    both = lambda f: f"{f(L)} | {f(T)}"  # noqa: E731
    ms = lambda k: lambda r: f"{r[k]['cpu'] * 1e3:.1f} ms CPU ({r[k]['wall'] * 1e3:.0f} wall), {r[k]['steps']} steps"  # noqa: E731

    def kv_step(r):
        return r["wheel launch stiff"]["cpu"] / r["wheel launch stiff"]["steps"]

    def split(r):
        return r["split auto 6 s"]["cpu"] / r["split tsit5 3 s"]["cpu"]

    rows = [
        (
            "quarter car, shaker, 4 s, 801 points, second call",
            "0.104 s",
            both(ms("quarter")),
            "<= 15 ms",
            L["quarter"]["cpu"] <= 0.015,
        ),
        ("car step steer 3 s, second call", "0.297 s", both(ms("steer")), "<= 100 ms", L["steer"]["cpu"] <= 0.100),
        (
            "car step steer 3 s, first call (compile)",
            "24-34 s",
            both(lambda r: f"{r['steer']['first']:.1f} s"),
            "",
            None,
        ),
        (
            "Kvaerno5 step on the wheel (sliding launch, rtol 1e-8)",
            "1.3 ms (legacy)",
            both(lambda r: f"{kv_step(r) * 1e6:.1f} us ({r['wheel launch stiff']['steps']} steps)"),
            "<= 20 us (legacy)",
            kv_step(L) <= 20e-6,
        ),
        (
            "Kvaerno5 / Tsit5, slow roll 20 s (whole solve)",
            "",
            both(
                lambda r: (
                    f"{r['wheel slow roll stiff']['cpu'] / r['wheel slow roll tsit5']['cpu']:.2f}x "
                    f"({r['wheel slow roll stiff']['steps']} vs {r['wheel slow roll tsit5']['steps']} steps)"
                )
            ),
            "",
            None,
        ),
        (
            "split-mu stop to standstill, `auto` 6 s vs Tsit5 on its first 3 s",
            "7.6x",
            both(
                lambda r: f"{split(r):.1f}x ({r['split auto 6 s']['steps']} vs {r['split tsit5 3 s']['steps']} steps)"
            ),
            "<= 2x",
            split(L) <= 2.0,
        ),
    ]
    print("\n| what (issue 29) | before | legacy runtime | thunk runtime | target | verdict (legacy) |")
    print("|---|---|---|---|---|---|")
    for what, before, cells, target, ok in rows:
        verdict = "" if ok is None else ("met" if ok else "missed")
        print(f"| {what} | {before} | {cells} | {target} | {verdict} |")
    same = all(L[k]["steps"] == T[k]["steps"] or abs(L[k]["steps"] - T[k]["steps"]) <= 2 for k in ("quarter", "steer"))
    print(
        f"\nquarter car and step-steer car: steps {'the same' if same else 'DIFFER'} on both runtimes; final r "
        f"{L['steer']['r']} (legacy) vs {T['steer']['r']} (thunk)"
    )
    print(
        "Not in this table (run the full benchmark): the ABS car's reverse-gradient first call, the gradient / "
        "forward ratio, `jaxwheel fit configs/fit_car.toml`, experiments/tune_abs.py, the Dask store, "
        "the 10 000 extreme wheels."
    )
    print(f"load average {os.getloadavg()[0]:.1f} at the end")


def _run_child(*args, timeout=1800, env=None):
    env = dict(os.environ, JAXWHEEL_COMPILATION_CACHE="off", **(env or {}))
    cmd = [sys.executable, __file__, "--child", json.dumps(args)]
    out = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=timeout, cwd=ROOT)
    if out.returncode != 0:
        raise RuntimeError(f"{args}: {out.stderr[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def _wall(cmd, env=None, timeout=3600):
    tic = time.perf_counter()
    out = subprocess.run(
        cmd, capture_output=True, text=True, env=dict(os.environ, **(env or {})), timeout=timeout, cwd=ROOT
    )
    wall = time.perf_counter() - tic
    if out.returncode != 0:
        raise RuntimeError(f"{cmd}: {out.stderr[-2000:]}")
    return wall, out.stdout


def verdict(value, target):
    return "met" if value <= target else "missed"


def main(quick):
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    print(
        "\n| scenario | simulated [s] | first call [s] | compiled run [ms] | us per simulated s | steps (accepted) | us per step |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|")
    for r in _run_child("scenarios"):
        print(
            f"| {r['label']} | {r['span']:g} | {r['first']:.1f} | {r['run'] * 1e3:.0f} | {r['run'] / r['span'] * 1e6:,.0f} | "
            f"{r['steps']} ({r['accepted']}) | {r['run'] / r['steps'] * 1e6:.0f} |",
            flush=True,
        )
    g = {(case, mode): _run_child("gradient", case, mode) for case in ("abs", "time") for mode in ("fwd", "rev", "jvp")}
    print(
        "\n| x(3 s) of a 3 s braking run from 25 m/s | parameters | mode | first call [s] | trace / lower / compile [s] | "
        "run [ms] | forward run [ms] | run / forward |"
    )
    print("|---|---:|---|---:|---|---:|---:|---:|")
    names = {
        "abs": "ABS + yaw control (car_abs_braking.toml), the 5 controller gains",
        "time": "time inputs, split mu (the brake tables of car_abs_braking, no controller), 8 + 1",
    }
    modes = {"fwd": "forward solve", "rev": "reverse gradient", "jvp": "forward-mode Jacobian"}
    for (case, mode), r in g.items():
        print(
            f"| {names[case]} | {r['n']} | {modes[mode]} | {r['first']:.1f} | {r['trace']:.1f} / {r['lower']:.1f} / "
            f"{r['compile']:.1f} | {r['run'] * 1e3:.0f} | {r['fwd_run'] * 1e3:.0f} | {r['run'] / r['fwd_run']:.1f} |",
            flush=True,
        )

    rows = [
        (
            "ABS + yaw car, reverse gradient of 5 gains, first call [s]",
            g["abs", "rev"]["first"],
            TARGETS["abs_rev_first"],
        ),
        (
            "time-input car, reverse gradient of 9 parameters, first call [s]",
            g["time", "rev"]["first"],
            TARGETS["time_rev_first"],
        ),
        (
            "car forward, first call [s] (the slower of the two cars)",
            max(g["abs", "fwd"]["first"], g["time", "fwd"]["first"]),
            TARGETS["fwd_first"],
        ),
        (
            "gradient vs forward run, reverse (the larger of the two cars)",
            max(g[c, "rev"]["run"] / g[c, "rev"]["fwd_run"] for c in ("abs", "time")),
            TARGETS["ratio"],
        ),
        (
            "gradient vs forward run, the faster mode per car (the larger of the two)",
            max(min(g[c, m]["run"] / g[c, m]["fwd_run"] for m in ("rev", "jvp")) for c in ("abs", "time")),
            TARGETS["ratio"],
        ),
    ]
    s = _run_child("stiff")
    best = min((v["run"], k) for k, v in s.items() if k.endswith("6 s") and v["status"] == 0)
    rows.append(
        (
            f"split-mu stop to standstill, 6 s, best solver ({best[1].split()[0]}) vs Tsit5 on the first 3 s",
            best[0] / s["tsit5 3 s"]["run"],
            TARGETS["stiff"],
        )
    )
    if not quick:
        env = dict(JAXWHEEL_COMPILATION_CACHE=str(ROOT / "out/bench_cache"))
        _wall([sys.executable, "-m", "jaxwheel", "fit", "configs/fit_car.toml"], env)  # fills the cache
        fit, _ = _wall([sys.executable, "-m", "jaxwheel", "fit", "configs/fit_car.toml"], env)
        rows.append(("`jaxwheel fit configs/fit_car.toml`, whole command, warm cache [s]", fit, TARGETS["fit"]))
        tune, _ = _wall([sys.executable, "experiments/tune_abs.py"], dict(JAXWHEEL_COMPILATION_CACHE="off"))
        rows.append(("`experiments/tune_abs.py`, whole script [s]", tune, TARGETS["tune"]))

    print(
        "\n| solver (split-mu stop, configs/car_split_mu_braking.toml) | first call [s] | run [ms] | steps (accepted) | status | final speed [m/s] |"
    )
    print("|---|---:|---:|---:|---:|---:|")
    for k, v in s.items():
        print(
            f"| {k} | {v['first']:.1f} | {v['run'] * 1e3:.0f} | {v['steps']} ({v['accepted']}) | {v['status']} | {v['speed']:.3f} |"
        )

    vf = _run_child("vector_field")
    print("\n| vector field | jaxpr equations | its reverse pass |")
    print("|---|---:|---:|")
    for k, v in vf.items():
        print(f"| {k} | {v['vf']} | {v['vjp']} |")

    print("\n| target (Vehicles III) | measured | target | verdict |")
    print("|---|---:|---:|---|")
    for label, value, target in rows:
        print(f"| {label} | {value:.1f} | <= {target:g} | {verdict(value, target)} |")
    print(f"\nload average {os.getloadavg()[0]:.1f} at the end")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="leave out the fit command and experiments/tune_abs.py")
    ap.add_argument("--runtimes", action="store_true", help="issue 29's targets on both XLA:CPU runtimes")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.child:
        kind, *rest = json.loads(a.child)
        result = {
            "gradient": child_gradient,
            "vector_field": child_vector_field,
            "stiff": child_stiff,
            "scenarios": child_scenarios,
            "runtime": child_runtime,
        }[kind](*rest)
        print(json.dumps(result))
    elif a.runtimes:
        runtimes_table()
    else:
        main(a.quick)

"""The size of a car fit's programs, Magic Formula against triple-S tires (issue 31, item 3).

    python benchmarks/car_tangents.py --law mf --program real --params front.tire.PKY1 --runs step_steer

One program per process (its peak RSS is the program's), of the fit config's car (configs/fit_car_mf.toml
or fit_car.toml) on the runs and window asked for: the primal residuals, one `jax.jvp` of them,
`jax.jacfwd` (the LM linearisation), `fit` (that under the vmap over starts), each with the problem
closed over (its arrays constants of the program), or `real`: the library's own jitted
`linearise_vmapped`, the problem an argument, as the fit compiles it; `vector_field`, `field_jvp`: the
car's vector field alone. Prints the jaxpr's equation count (sub-jaxprs included), the lowered
StableHLO's size and op count, the optimised HLO's op count, trace / lower / compile / run times and the
peak RSS. `--stop-rss GB` ends the process (exit 3) once its resident memory passes that.
"""

import argparse
import dataclasses
import os
import re
import resource
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def rss_gb() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1e6
    return 0.0


def watchdog(limit_gb: float):
    def run():
        while True:
            if rss_gb() > limit_gb:
                print(f"STOPPED: resident memory {rss_gb():.2f} GB > {limit_gb} GB", flush=True)
                os._exit(3)
            time.sleep(0.5)

    threading.Thread(target=run, daemon=True).start()


def count_eqns(jaxpr) -> int:
    """Equations of a jaxpr and of every sub-jaxpr (loop bodies, conds, custom rules, pjit)."""
    from jax.extend.core import ClosedJaxpr, Jaxpr

    n = 0
    for eqn in jaxpr.eqns:
        n += 1
        for v in eqn.params.values():
            for sub in v if isinstance(v, (tuple, list)) else (v,):
                if isinstance(sub, ClosedJaxpr):
                    n += count_eqns(sub.jaxpr)
                elif isinstance(sub, Jaxpr):
                    n += count_eqns(sub)
    return n


def hlo_ops(text: str) -> int:
    """Instructions of an HLO module's text (lines `name = type op(...)`)."""
    return sum(1 for line in text.splitlines() if re.match(r"\s*(ROOT )?%?[\w.\-]+ = ", line))


def mlir_ops(text: str) -> int:
    return sum(
        1 for line in text.splitlines() if re.search(r"= (stablehlo|chlo|mhlo|func)\.|^\s*(stablehlo|func)\.", line)
    )


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--law", choices=("mf", "triple_s"), default="mf")
    ap.add_argument(
        "--program", choices=("primal", "jvp", "jacfwd", "fit", "real", "vector_field", "field_jvp"), default="jvp"
    )
    ap.add_argument("--params", default="1", help="the first N of the config's parameters, or names (comma-separated)")
    ap.add_argument("--runs", default="step_steer", help="comma-separated run names, or 'all'")
    ap.add_argument("--window", type=float, default=0.3, help="end of the window [s]")
    ap.add_argument("--runtime", choices=("legacy", "thunk"), default="legacy")
    ap.add_argument("--stop-rss", type=float, default=7.5)
    ap.add_argument("--no-compile", action="store_true")
    ap.add_argument("--dump", help="write the optimised HLO here")
    args = ap.parse_args()
    if args.runtime == "legacy":
        os.environ["XLA_FLAGS"] = os.environ.get("XLA_FLAGS", "") + " --xla_cpu_use_thunk_runtime=false"
    watchdog(args.stop_rss)

    import jax

    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp
    import numpy as np

    from jaxwheel.config.fit import load_fit_config
    from jaxwheel.identify.problem import Problem
    from jaxwheel.runtime import apply_legacy_fixes, cpu_runtime

    if cpu_runtime() == "legacy":
        apply_legacy_fixes()
    config = ROOT / "configs" / ("fit_car_mf.toml" if args.law == "mf" else "fit_car.toml")
    cfg = load_fit_config(config)
    names = cfg.param.names[: int(args.params)] if args.params.isdigit() else tuple(args.params.split(","))
    bounds = {k: v for k, v in dict(cfg.param.bounds).items() if k in names}
    param = dataclasses.replace(cfg.param, names=tuple(names), bounds=bounds)
    runs = [r for r in cfg.runs if args.runs == "all" or r.name in args.runs.split(",")]
    runs = [dataclasses.replace(r, window=(0.0, args.window)) for r in runs]
    pb = Problem.build(None, runs, param, rtol=cfg.rtol, atol=cfg.atol, max_steps=cfg.max_steps)
    theta = jnp.asarray(param.unconstrained({n: cfg.truth[n] for n in names}))

    if args.program in ("vector_field", "field_jvp"):
        from jaxwheel.identify.params import apply
        from jaxwheel.vehicle.dynamics import vector_field

        car0 = jax.tree_util.tree_map(lambda a: a[0] if hasattr(a, "shape") and a.ndim else a, pb.vehicle.models)
        y0 = pb.vehicle.y0[0]

        def field(th):
            car = apply(car0, param.physical(th))
            return vector_field(0.0, y0, (car, True))

        fn = field if args.program == "vector_field" else (lambda th: jax.jvp(field, (th,), (jnp.ones_like(th),)))
    elif args.program == "primal":
        fn = lambda th: pb.residuals(th, "forward")
    elif args.program == "jvp":
        fn = lambda th: jax.jvp(lambda t: pb.residuals(t, "forward"), (th,), (jnp.ones_like(th),))
    elif args.program == "jacfwd":
        fn = jax.jacfwd(lambda t: pb.residuals(t, "forward"))
    else:  # the fit's own program: linearise_vmapped of one start (vmap over starts of jacfwd)
        from jaxwheel.identify.problem import _each, _jacfwd_residuals, per_start

        pb1 = per_start(pb, 1)
        fn = lambda th: _each(pb1, _jacfwd_residuals, th[None])

    if args.program == "real":  # the library's own jitted program, the problem an argument (not constants)
        from jaxwheel.identify.problem import linearise_vmapped, per_start

        pb1, th1 = per_start(pb, 1), theta[None]
        t0 = time.perf_counter()
        lowered = linearise_vmapped.lower(pb1, th1)
        text = lowered.as_text()
        print(
            f"StableHLO: {len(text) / 1e6:.2f} MB, {mlir_ops(text)} ops, traced and lowered in "
            f"{time.perf_counter() - t0:.1f} s; rss {rss_gb():.2f} GB",
            flush=True,
        )
        t0 = time.perf_counter()
        compiled = lowered.compile()
        hlo = compiled.as_text() if hasattr(compiled, "as_text") else ""
        print(
            f"compiled in {time.perf_counter() - t0:.1f} s; optimised HLO {len(hlo) / 1e6:.2f} MB, "
            f"{hlo_ops(hlo)} instructions; rss {rss_gb():.2f} GB",
            flush=True,
        )
        t0 = time.perf_counter()
        out = jax.block_until_ready(linearise_vmapped(pb1, th1))
        print(f"ran in {time.perf_counter() - t0:.2f} s")
        print(f"peak RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6:.2f} GB")
        return
    print(
        f"{args.law} {args.program} params={list(names)} runs={[r.name for r in runs]} window={args.window} "
        f"runtime={cpu_runtime()}",
        flush=True,
    )
    t0 = time.perf_counter()
    jaxpr = jax.make_jaxpr(fn)(theta)
    t1 = time.perf_counter()
    print(
        f"jaxpr: {count_eqns(jaxpr.jaxpr)} equations (top level {len(jaxpr.jaxpr.eqns)}), traced in {t1 - t0:.1f} s",
        flush=True,
    )
    t0 = time.perf_counter()
    lowered = jax.jit(fn).lower(theta)
    text = lowered.as_text()
    t1 = time.perf_counter()
    print(
        f"StableHLO: {len(text) / 1e6:.2f} MB, {mlir_ops(text)} ops, lowered in {t1 - t0:.1f} s; rss {rss_gb():.2f} GB",
        flush=True,
    )
    if args.no_compile:
        return
    t0 = time.perf_counter()
    compiled = lowered.compile()
    t1 = time.perf_counter()
    hlo = compiled.as_text()
    print(
        f"compiled in {t1 - t0:.1f} s; optimised HLO {len(hlo) / 1e6:.2f} MB, {hlo_ops(hlo)} instructions; "
        f"rss {rss_gb():.2f} GB",
        flush=True,
    )
    if args.dump:
        Path(args.dump).write_text(hlo)
    t0 = time.perf_counter()
    out = jax.block_until_ready(compiled(theta))
    t1 = time.perf_counter()
    print(
        f"ran in {t1 - t0:.2f} s; finite: {all(bool(np.all(np.isfinite(x))) for x in jax.tree_util.tree_leaves(out))}"
    )
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6
    print(f"peak RSS {peak:.2f} GB")


if __name__ == "__main__":
    sys.exit(main())

"""Sweep throughput: plain vmap versus chunked, cost-ordered, multi-device solving.

Run on demand (not a test):
    python benchmarks/sweep.py                       # sizes 1 100 1000 10000 100000
    python benchmarks/sweep.py --sizes 1 100 1000    # a quicker table

Scenario: the default config (slip wheel in world) over 2 s, 201 output points,
with per-case random mu_A in [0.5, 1.2], mu_S in [0.3, 0.7] and spin
der_angles[2] in [5, 40] rad/s (seed 0), so cases differ in cost as in a real
sweep. Every (method, size) runs in a fresh subprocess, so its peak RSS is its
own. sims/s excludes compilation (reported separately); the chunked methods
include writing the metrics store (zarr, in a temporary directory).

Methods:
- vmap: one `jax.vmap` over all cases (simulate_batch with batch_size=None):
  every element steps in lockstep until the slowest finishes.
- chunks: chunks of up to 1024 cases, each a `jax.lax.map` over lockstep
  groups of 64, in case order (unsorted), one device.
- sorted: the same with cases ordered by expected cost inside each chunk.
- sorted x2: sorted chunks on 2 XLA CPU devices, one thread each (the default).
"""

import argparse
import json
import subprocess
import sys
import tempfile
import time

METHODS = {
    "vmap": dict(devices=1, plain=True),
    "chunks": dict(devices=1, sort=False),
    "sorted": dict(devices=1, sort=True),
    "sorted x2": dict(devices=2, sort=True),
}
BATCH = 64
MAX_CHUNK = 1024


def sweep_text(n, chunk, sort, batch=BATCH):
    base = open("configs/default.toml").read().split("[output]")[0]
    base = base.replace("t1 = 3.0", "t1 = 2.0").replace("n_save = 301", "n_save = 201")
    return (
        base
        + f"""
[sweep]
samples = {n}
seed = 0
chunk_size = {chunk}
batch_size = {min(batch, chunk)}
sort = {str(sort).lower()}
[sweep.parameters]
"joint.mu_A" = {{uniform = [0.5, 1.2]}}
"joint.mu_S" = {{uniform = [0.3, 0.7]}}
"initial.der_angles[2]" = {{uniform = [5.0, 40.0]}}
[output]
metrics = "all"
"""
    )


def one(method, n):
    """Measure one (method, size) in this process; print a JSON line."""
    import resource

    opts = METHODS[method]
    import jax

    jax.config.update("jax_enable_x64", True)
    jax.config.update("jax_num_cpu_devices", opts["devices"])
    import jax.numpy as jnp

    from jaxwheel.sweep import run_sweep
    from jaxwheel.sweep.chunk import make_chunk_solver, solve_chunk
    from jaxwheel.sweep.spec import parse_sweep

    devices = jax.devices("cpu")
    if opts.get("plain"):
        spec = parse_sweep(sweep_text(n, n, False, batch=n))
        solve = make_chunk_solver(spec, batch_size=None, sort=False)
        values = jnp.asarray(spec.cases[spec.chunk_slice(0)])  # one full chunk (n cases, chunk_size n)
        t = time.perf_counter()
        jax.block_until_ready(solve(values))  # compile + run
        first = time.perf_counter() - t
        if n <= 1000:  # small: time a second, warm call
            t = time.perf_counter()
            out = jax.block_until_ready(solve(values))
            run = time.perf_counter() - t
        else:  # large: a second run costs minutes; compile time measured on a 1-case batch of the same code
            spec1 = parse_sweep(sweep_text(1, 1, False))
            t = time.perf_counter()
            jax.jit(lambda v: make_chunk_solver(spec1, batch_size=None, sort=False)(v)).lower(
                jnp.asarray(spec1.cases)
            ).compile()
            compile_est = time.perf_counter() - t
            run = first - compile_est
            out = None
        compile_s = first - run
        steps = None if out is None else float(jnp.mean(out["num_steps"]))
    else:
        chunk = min(MAX_CHUNK, max(BATCH, -(-n // (opts["devices"] * BATCH)) * BATCH)) if n > 1 else 1
        spec = parse_sweep(sweep_text(n, chunk, opts["sort"]))
        t = time.perf_counter()
        import threading

        threads = [threading.Thread(target=solve_chunk, args=(spec, 0, d)) for d in devices]  # compile per device
        [th.start() for th in threads]
        [th.join() for th in threads]
        compile_s = time.perf_counter() - t
        import dask.array  # noqa: F401 - imports done before timing, as in any long sweep
        import zarr  # noqa: F401

        with tempfile.TemporaryDirectory() as tmp:
            t = time.perf_counter()
            res = run_sweep(spec, store=f"{tmp}/b.zarr", devices=devices)
            run = time.perf_counter() - t
            steps = None
        assert res.complete, res.summary()
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(
        json.dumps(
            dict(
                method=method,
                n=n,
                sims_per_s=n / run,
                run_s=run,
                compile_s=compile_s,
                peak_rss_mb=rss,
                mean_steps=steps,
            )
        )
    )


def memory(n):
    """Peak RSS of a full-trajectory sweep (7 variables, 201 points) of n cases in chunks of 512."""
    import resource

    import jax

    jax.config.update("jax_enable_x64", True)
    jax.config.update("jax_num_cpu_devices", 2)
    from jaxwheel.sweep import run_sweep
    from jaxwheel.sweep.spec import parse_sweep

    text = sweep_text(n, 512, True).replace(
        'metrics = "all"', 'metrics = "all"\ntrajectories = ["x", "z", "v_0", "w_0", "f_long", "f_n", "slip_ratio"]'
    )
    spec = parse_sweep(text)
    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        res = run_sweep(spec, store=f"{tmp}/m.zarr")
        wall = time.perf_counter() - t
        size = sum(f.stat().st_size for f in __import__("pathlib").Path(tmp).rglob("*") if f.is_file())
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(json.dumps(dict(n=n, wall_s=wall, peak_rss_mb=rss, store_mb=size / 1e6, complete=res.complete)))


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--sizes", type=int, nargs="+", default=[1, 100, 1000, 10000, 100000])
    p.add_argument("--methods", nargs="+", default=list(METHODS), choices=list(METHODS))
    p.add_argument(
        "--max-n",
        type=json.loads,
        default={"chunks": 10000, "sorted": 10000},
        help="JSON {method: largest size}, to keep the run to minutes",
    )
    p.add_argument(
        "--memory",
        type=int,
        nargs="+",
        metavar="N",
        help="instead: peak RSS of full-trajectory sweeps of these sizes (each in a subprocess)",
    )
    p.add_argument("--one", nargs=2, metavar=("METHOD", "N"), help=argparse.SUPPRESS)
    p.add_argument("--one-memory", type=int, help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.one:
        return one(args.one[0], int(args.one[1]))
    if args.one_memory:
        return memory(args.one_memory)
    if args.memory:
        print("\n| cases | trajectory data [MB] | store on disk [MB] | wall [s] | peak RSS [MB] |")
        print("|---:|---:|---:|---:|---:|")
        for n in args.memory:
            r = subprocess.run([sys.executable, __file__, "--one-memory", str(n)], capture_output=True, text=True)
            if r.returncode:
                print(r.stderr[-2000:], file=sys.stderr)
                continue
            row = json.loads(r.stdout.strip().splitlines()[-1])
            raw = n * 201 * (4 + 2 * 3 + 1) * 8 / 1e6
            print(
                f"| {n} | {raw:.0f} | {row['store_mb']:.0f} | {row['wall_s']:.0f} | {row['peak_rss_mb']:.0f} |",
                flush=True,
            )
        return
    rows = []
    for n in args.sizes:
        for method in args.methods:
            if n > args.max_n.get(method, 10**9):
                continue
            r = subprocess.run([sys.executable, __file__, "--one", method, str(n)], capture_output=True, text=True)
            if r.returncode:
                print(f"{method} n={n} failed:\n{r.stderr[-2000:]}", file=sys.stderr)
                continue
            row = json.loads(r.stdout.strip().splitlines()[-1])
            rows.append(row)
            print(
                f"  {method:10s} n={n:>6d}: {row['sims_per_s']:8.0f} sims/s  run {row['run_s']:7.1f} s  "
                f"compile {row['compile_s']:5.1f} s  peak RSS {row['peak_rss_mb']:6.0f} MB",
                file=sys.stderr,
                flush=True,
            )
    print("\n| cases | method | sims/s | run [s] | compile [s] | peak RSS [MB] |")
    print("|---:|---|---:|---:|---:|---:|")
    for r in rows:
        print(
            f"| {r['n']} | {r['method']} | {r['sims_per_s']:.0f} | {r['run_s']:.2f} | {r['compile_s']:.1f} | "
            f"{r['peak_rss_mb']:.0f} |"
        )


if __name__ == "__main__":
    main()

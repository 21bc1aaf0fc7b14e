"""The warm start (issue 30): the command line cold and cached against JAX's own start-up, the first
call in a fresh Python process, and what each command imports.

    python benchmarks/compare.py --warm-start    # or: python benchmarks/warm_start.py

Every row runs fresh processes, the way a user starts them, each with its own compilation-cache
directory (a temporary one, never the user's). JAX's start-up is `python -c "import jax;
jax.numpy.zeros(1)"`, the median of three, measured in the same run: the targets are multiples of it.
"""

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
HEAVY = ("matplotlib", "arviz", "blackjax", "dask", "zarr", "xarray")

FIRST_CALL = """
import json, sys, time
t0 = time.perf_counter()
import jax
jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp
import jaxwheel as jw
jw.use_compilation_cache(sys.argv[1])
import jaxwheel.simulate, jaxwheel.state  # the imports a solve needs, before the clock
jnp.zeros(1).block_until_ready()
t1 = time.perf_counter()
wheel = jw.SlippingWheel(jw.SlipWheelJoint(), jw.WheelBody(m=2.0))
traj = jw.simulate(wheel, jw.initial_state(wheel, vx=5.0), jnp.linspace(0.0, 2.0, 201))
traj.x.block_until_ready()
t2 = time.perf_counter()
from jaxwheel import exported
print(json.dumps({"imports": t1 - t0, "first_call": t2 - t1, **exported.STATS}))
"""

MODULES = """
import json, sys
from jaxwheel.cli.main import main
rc = main(sys.argv[1:])
import threading
for t in threading.enumerate():  # the prefetching thread, if any, finishes its imports
    if t.name == "jaxwheel-prefetch":
        t.join()
print(json.dumps({"rc": rc, "heavy": sorted(m for m in %r if m in sys.modules)}))
""" % (HEAVY,)


def env_with(cache: Path) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("EQX_ON_ERROR", "XLA_FLAGS")}
    env.update(JAXWHEEL_COMPILATION_CACHE=str(cache), PYTHONPATH=str(ROOT))
    return env


def wall(args, env, cwd=ROOT) -> float:
    t = time.perf_counter()
    p = subprocess.run(args, cwd=cwd, env=env, capture_output=True, text=True, timeout=900)
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(map(str, args))} failed:\n{p.stderr[-2000:]}")
    return time.perf_counter() - t


def jax_start(env) -> float:
    return statistics.median(wall([sys.executable, "-c", "import jax; jax.numpy.zeros(1)"], env) for _ in range(3))


def command_rows(tmp: Path, env_base: dict) -> dict:
    """Cold (empty cache) and cached wall times of the three commands."""
    cli = [sys.executable, "-m", "jaxwheel"]
    commands = {
        "simulate": ["simulate", "configs/default.toml", "--no-plot"],
        "fit": ["fit", "configs/fit_example.toml", "--no-plot", "--no-progress"],
        "sweep": ["sweep", "configs/sweep_small.toml", "--no-progress", "--overwrite"],
    }
    out = {}
    for name, args in commands.items():
        env = env_with(tmp / f"cache-{name}")
        target = ["--output-dir", str(tmp / f"out-{name}")]
        cold = wall(cli + args + target, env)
        cached = wall(cli + args + target, env)
        out[name] = (cold, cached)
    return out


def first_call_row(tmp: Path) -> dict:
    env = env_with(tmp / "cache-first")
    run = lambda: json.loads(  # noqa: E731
        subprocess.run(
            [sys.executable, "-c", FIRST_CALL, str(tmp / "cache-first")],
            env=env,
            capture_output=True,
            text=True,
            check=True,
            timeout=900,
        ).stdout.splitlines()[-1]
    )
    cold = run()
    warm = run()
    return {"cold": cold, "warm": warm}


def imports_of(tmp: Path, args) -> list[str]:
    env = env_with(tmp / "cache-modules")
    p = subprocess.run(
        [sys.executable, "-c", MODULES, *args, "--output-dir", str(tmp / "out-modules"), "-q"],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        check=True,
        timeout=900,
    )
    return json.loads(p.stdout.splitlines()[-1])["heavy"]


def import_times(env) -> dict:
    out = {}
    for module in (
        "jax",
        "jaxwheel.simulate",
        "jaxwheel.storage.netcdf",
        "xarray",
        "matplotlib.pyplot",
        "zarr",
        "arviz",
        "blackjax",
    ):
        out[module] = statistics.median(wall([sys.executable, "-c", f"import {module}"], env) for _ in range(2))
    return out


WRITER = """
import json, sys, time
import jax
jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp
import jaxwheel as jw
wheel = jw.SlippingWheel(jw.SlipWheelJoint(), jw.WheelBody(m=2.0))
traj = jw.simulate(wheel, jw.initial_state(wheel, vx=5.0), jnp.linspace(0.0, 2.0, 201))
t = time.perf_counter()
from jaxwheel.storage.netcdf import save_trajectory
save_trajectory(sys.argv[1], traj, wheel)
t_first = time.perf_counter() - t
t = time.perf_counter()
save_trajectory(sys.argv[1], traj, wheel)
print(json.dumps({"first": t_first, "again": time.perf_counter() - t}))
"""


def writer_row(tmp: Path, env) -> dict:
    p = subprocess.run(
        [sys.executable, "-c", WRITER, str(tmp / "w.nc")],
        env=env,
        capture_output=True,
        text=True,
        check=True,
        timeout=900,
    )
    return json.loads(p.stdout.splitlines()[-1])


def verdict(value, target) -> str:
    return "met" if value <= target else "missed"


def measure() -> dict:
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        env = env_with(tmp / "cache-none")
        r = {"load": os.getloadavg(), "jax_start": jax_start(env)}
        r["commands"] = command_rows(tmp, env)
        r["first_call"] = first_call_row(tmp)
        r["imports_simulate"] = imports_of(tmp, ["simulate", "configs/default.toml", "--no-plot"])
        r["writer"] = writer_row(tmp, env)
        r["import_times"] = import_times(env)
        r["load_end"] = os.getloadavg()
    return r


def print_report(r: dict) -> None:
    j = r["jax_start"]
    print(
        f"load average {r['load'][0]:.1f} at the start, {r['load_end'][0]:.1f} at the end; JAX's own start-up {j:.2f} s"
    )
    print()
    print("| what | measured | target | verdict |")
    print("|---|---|---|---|")
    targets = {"simulate": (5, 2), "fit": (8, 3), "sweep": (None, None)}
    for name, (cold, cached) in r["commands"].items():
        t_cold, t_cached = targets[name]
        what = {
            "simulate": "`jaxwheel simulate configs/default.toml --no-plot`",
            "fit": "`jaxwheel fit configs/fit_example.toml --no-plot`",
            "sweep": "`jaxwheel sweep configs/sweep_small.toml`",
        }[name]
        for label, t, target in (("empty cache", cold, t_cold), ("cache warm", cached, t_cached)):
            goal = f"<= {target}x JAX's start" if target else ""
            v = verdict(t / j, target) if target else ""
            print(f"| {what}, {label} | {t:.1f} s ({t / j:.1f}x) | {goal} | {v} |")
    fc = r["first_call"]
    print(
        f"| first `simulate` in a fresh process, cache empty, beyond its imports | {fc['cold']['first_call']:.2f} s "
        f"({fc['cold']['traced']} program(s) traced) |  |  |"
    )
    print(
        f"| the same, `use_compilation_cache()` warm | {fc['warm']['first_call']:.2f} s ({fc['warm']['traced']} traced, "
        f"{fc['warm']['loaded']} exported program(s) loaded) | <= 1.0 s | {verdict(fc['warm']['first_call'], 1.0)} |"
    )
    heavy = r["imports_simulate"]
    print(
        f"| heavy modules that `simulate --no-plot` imports (of {', '.join(HEAVY)}) | {', '.join(heavy) or 'none'} "
        f"| none | {'met' if not heavy else 'missed'} |"
    )
    w = r["writer"]
    print(
        f"| NetCDF writer of one trajectory, first call with its imports / again | {w['first']:.2f} s / "
        f"{w['again'] * 1e3:.0f} ms | <= 0.3 s | {verdict(w['first'], 0.3)} |"
    )
    print()
    print(
        "import times, each alone in a fresh process (interpreter start included): "
        + ", ".join(f"{m} {t:.2f} s" for m, t in r["import_times"].items())
    )


def main() -> None:
    print_report(measure())


if __name__ == "__main__":
    main()

"""Tire-model benchmark: a car with Magic Formula tires against the triple-S law, and a rig fit.

Run on demand (not a test):

    python benchmarks/tire.py [--repeats 5]

Row 1 and 2: the steered car of experiments/car_anti_roll_mf.py (20 m/s, 0.04 rad, 3 s, 31 outputs)
with the spec's triple-S tires and with configs/tires/passenger_mf52.tir; the best of `--repeats`
runs once compiled, and the ratio (target: MF <= 1.3x triple-S). Both run in this process, one after
the other, so the ratio is comparable under the machine's load (printed).

Row 3 and 4: the rig fit of configs/fit_mf_rig.toml (12 coefficients, 3 loads x 2 curves, 186
forces): `jaxwheel fit` in a subprocess with a persistent compilation cache warmed by a first run
(the command's own `fit:` stage line: loading the program from the cache and solving), and the same
fit in this process once compiled (target: <= 5 s with a warm cache).
"""

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "experiments"))


def best(f, repeats):
    out = []
    for _ in range(repeats):
        t = time.perf_counter()
        f()
        out.append(time.perf_counter() - t)
    return min(out)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    import jaxwheel as jw
    from car_anti_roll_mf import car
    from jaxwheel.config.fit import load_fit_config
    from jaxwheel.identify import Problem
    from jaxwheel.identify import fit as engine_fit
    from jaxwheel.identify.params import START_MARGIN
    from jaxwheel.tire.magic_formula import from_tir

    print(f"load before: {os.getloadavg()[0]:.2f} (1-min average), {os.cpu_count()} cores, {jax.devices()[0]}")
    ts = jnp.linspace(0.0, 3.0, 31)
    times = {}
    for name, law in (("triple_s", None), ("magic_formula", from_tir(ROOT / "configs/tires/passenger_mf52.tir"))):
        model = car(law, (0.0, 0.0), 0.04)
        s0 = jw.vehicle_initial_state(model, speed=20.0)
        run = lambda: jax.block_until_ready(jw.simulate_vehicle(model, s0, ts).omega_body)
        t = time.perf_counter()
        run()
        compile_s = time.perf_counter() - t
        times[name] = best(run, args.repeats)
        steps = int(jw.simulate_vehicle(model, s0, ts).num_steps)
        print(f"| car, 3 s, {name} tires | first run {compile_s:.1f} s | {times[name] * 1e3:.1f} ms | {steps} steps |")
    ratio = times["magic_formula"] / times["triple_s"]
    print(f"| MF / triple-S | | {ratio:.2f}x | target <= 1.3x: {'met' if ratio <= 1.3 else 'MISSED'} |")

    cfg = load_fit_config(ROOT / "configs/fit_mf_rig.toml")
    pb = Problem.build(cfg.wheel, [], cfg.param, curves=cfg.curves)
    th0 = cfg.param.unconstrained(cfg.start, margin=START_MARGIN)[None]
    fit = lambda: engine_fit(pb, th0, optimizer="lm", steps=cfg.steps, known_noise=True)
    first = fit().wall_time
    warm = min(fit().wall_time for _ in range(args.repeats))
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "XDG_CACHE_HOME": tmp}
        env.pop("JAXWHEEL_COMPILATION_CACHE", None)
        cmd = [
            sys.executable,
            "-m",
            "jaxwheel",
            "fit",
            str(ROOT / "configs/fit_mf_rig.toml"),
            "--output-dir",
            str(Path(tmp) / "out"),
        ]
        stage = []
        for _ in range(2):  # the first run fills the cache, the second loads from it
            t = time.perf_counter()
            r = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
            wall = time.perf_counter() - t
            stage.append((float(re.search(r"fit: ([0-9.]+) s", r.stderr).group(1)), wall))
    print(f"| rig fit, 12 coefficients, in process | first {first:.2f} s | {warm * 1e3:.1f} ms compiled |")
    print(
        f"| rig fit, `jaxwheel fit` | cold cache: fit stage {stage[0][0]:.2f} s (command {stage[0][1]:.1f} s) | "
        f"warm cache: fit stage {stage[1][0]:.2f} s (command {stage[1][1]:.1f} s) | target <= 5 s: "
        f"{'met' if stage[1][0] <= 5 else 'MISSED'} |"
    )
    print(f"load after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()

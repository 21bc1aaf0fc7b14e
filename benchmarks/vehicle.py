"""Vehicle speed table: compile time and cost per simulated second (on-demand, not a test).

    python benchmarks/vehicle.py

Each row: the first call (trace + XLA compile + run) and the best of 3 compiled runs,
converted to microseconds per simulated second, with the solver's step count. All rows
come from this one process (the same machine state), in a fresh JAX cache.
"""

import jax

jax.config.update("jax_enable_x64", True)

import os  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import jax.numpy as jnp  # noqa: E402

import jaxwheel as jw  # noqa: E402
from jaxwheel.config.vehicle import load_vehicle_config  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def bench(label, model, state0, ts, rtol, atol):
    ts = jnp.asarray(ts)
    tic = time.perf_counter()
    tr = jw.simulate_vehicle(model, state0, ts, rtol=rtol, atol=atol)
    jax.block_until_ready(tr.f_n)
    first = time.perf_counter() - tic
    runs = []
    for _ in range(3):
        tic = time.perf_counter()
        tr = jw.simulate_vehicle(model, state0, ts, rtol=rtol, atol=atol)
        jax.block_until_ready(tr.f_n)
        runs.append(time.perf_counter() - tic)
    span = float(ts[-1] - ts[0])
    best = min(runs)
    print(f"| {label} | {span:g} | {first:.1f} | {best * 1e3:.0f} | {best / span * 1e6:,.0f} | {int(tr.num_steps)} ({int(tr.num_accepted_steps)}) | "
          f"{best / int(tr.num_steps) * 1e6:.0f} |", flush=True)


def main():
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores, jax {jax.__version__}")
    print("| scenario | simulated [s] | first call [s] | compiled run [ms] | us per simulated s | steps (accepted) | us per step |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    cfg = load_vehicle_config(ROOT / "configs/car_step_steer.toml")
    bench("car step steer, 20 m/s (configs/car_step_steer.toml)", cfg.model, cfg.state0(), cfg.ts, cfg.rtol, cfg.atol)
    rest = jw.vehicle_initial_state(cfg.model)  # same model structure: no new compilation
    bench("same car at rest (stiff slip law at zero speed)", cfg.model, rest, jnp.linspace(0.0, 1.0, len(cfg.ts)), cfg.rtol, cfg.atol)
    cfg = load_vehicle_config(ROOT / "configs/car_split_mu_braking.toml")
    bench("car split-mu braking, 25 m/s (configs/car_split_mu_braking.toml)", cfg.model, cfg.state0(), cfg.ts, cfg.rtol, cfg.atol)
    cfg = load_vehicle_config(ROOT / "configs/quarter_car_shaker.toml")
    bench("quarter car on the shaker, 1 mm at 1.2 Hz (rtol 1e-8)", cfg.model, cfg.state0(), cfg.ts, cfg.rtol, cfg.atol)


if __name__ == "__main__":
    main()

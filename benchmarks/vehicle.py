"""Vehicle speed table: compile time and cost per simulated second (on-demand, not a test).

    python benchmarks/vehicle.py

Each row: the first call (trace + XLA compile + run) and the best of 3 compiled runs,
converted to microseconds per simulated second, with the solver's step count. All rows
come from this one process (the same machine state), in a fresh JAX cache.

The second table: one reverse-mode gradient of the distance travelled in a 3 s braking
run (the mass centre's x at t = 3 s) with respect to the brake torques and the tire's
mu_A (time inputs), and to the ABS / yaw-controller parameters (configs/car_abs_braking.toml),
against the forward run of the same program: compile (first call) and compiled times.
Forward mode (jax.jvp) does not go through `simulate_vehicle`: its diffrax solve uses
the default RecursiveCheckpointAdjoint, which defines reverse mode only.
"""

import jax

jax.config.update("jax_enable_x64", True)

import os  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import equinox as eqx  # noqa: E402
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


def _best(fn, n=3):
    tic = time.perf_counter()
    jax.block_until_ready(fn())
    first = time.perf_counter() - tic
    runs = []
    for _ in range(n):
        tic = time.perf_counter()
        jax.block_until_ready(fn())
        runs.append(time.perf_counter() - tic)
    return first, min(runs)


def bench_gradient(label, model, state0, ts, rtol, atol, select):
    """Forward and reverse-mode cost of x(t_end) of a run, differentiated w.r.t. the leaves `select(model)`."""
    ts = jnp.asarray(ts)
    params = tuple(jnp.asarray(x, dtype=float) for x in select(model))

    def distance(params):
        car = eqx.tree_at(select, model, params)
        return jw.simulate_vehicle(car, state0, ts, rtol=rtol, atol=atol, outputs=("r",)).r[-1, 0]

    fwd = jax.jit(distance)
    grad = jax.jit(jax.value_and_grad(distance))
    f_first, f_best = _best(lambda: fwd(params))
    g_first, g_best = _best(lambda: grad(params))
    n = sum(int(p.size) for p in params)
    print(f"| {label} | {n} | {f_first:.1f} | {f_best * 1e3:.0f} | {g_first:.1f} | {g_best * 1e3:.0f} | {g_best / f_best:.1f} |", flush=True)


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
    cfg = load_vehicle_config(ROOT / "configs/car_abs_braking.toml")
    ts3 = jnp.linspace(0.0, 3.0, 301)
    bench("car ABS + yaw control, split mu, 25 m/s (configs/car_abs_braking.toml)", cfg.model, cfg.state0(), ts3, cfg.rtol, cfg.atol)

    print()
    print("| gradient of x(3 s), 3 s braking from 25 m/s | parameters | forward: first call [s] | forward run [ms] | "
          "gradient: first call [s] | gradient run [ms] | gradient / forward |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    plain = load_vehicle_config(ROOT / "configs/car_split_mu_braking.toml")
    plain_model = eqx.tree_at(lambda m: tuple(c.brake for c in m.corners), plain.model, tuple(c.brake for c in cfg.model.corners))
    bench_gradient("time inputs, split mu (brake tables of car_abs_braking, no controller)", plain_model, plain.state0(), ts3,
                   plain.rtol, plain.atol, lambda m: tuple(c.brake.values for c in m.corners) + (m.corners[0].joint.mu_A,))
    bench_gradient("ABS + yaw control (car_abs_braking.toml), w.r.t. the 5 controller gains", cfg.model, cfg.state0(), ts3,
                   cfg.rtol, cfg.atol, lambda m: (m.controller.controllers[1].slip_target, m.controller.controllers[1].sharpness,
                                                  m.controller.controllers[1].authority, m.controller.controllers[0].gain,
                                                  m.controller.controllers[0].release))


if __name__ == "__main__":
    main()

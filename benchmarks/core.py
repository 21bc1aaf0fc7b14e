"""Core simulator benchmark: compile time, time per simulation, steps per simulation.

Run on demand (not a test):  python benchmarks/core.py [--repeat 20]
Prints one table; each row is measured in this process, so ratios are comparable.
"""

import argparse

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402

import jaxwheel as jw  # noqa: E402
from jaxwheel.config import load_config  # noqa: E402
from timing import timed  # noqa: E402


def scenarios():
    cfg = load_config("configs/default.toml")
    yield (
        "default (slip wheel in world, 3 s, 301 pts)",
        cfg.wheel,
        cfg.state0(),
        jnp.asarray(cfg.ts),
        cfg.rtol,
        cfg.atol,
    )
    wheel = jw.SlippingWheel(jw.SlipWheelJoint(), jw.WheelBody(m=2.0))
    yield (
        "sliding launch 5 m/s (2 s, 201 pts)",
        wheel,
        jw.initial_state(wheel, vx=5.0),
        jnp.linspace(0, 2, 201),
        1e-6,
        1e-8,
    )
    elastic = jw.SlippingWheel(jw.SlipWheelJoint(elastic_contact=True), jw.WheelBody(m=2.0))
    s0 = jw.initial_state(elastic, vx=5.0, y=0.3 - 2 * 9.80665 / 250000)
    yield "sliding launch, elastic contact", elastic, s0, jnp.linspace(0, 2, 201), 1e-6, 1e-8


def main():
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--repeat", type=int, default=20)
    args = p.parse_args()
    rows = []
    for name, wheel, s0, ts, rtol, atol in scenarios():
        first, run, tr = timed(lambda: jw.simulate(wheel, s0, ts, rtol=rtol, atol=atol), args.repeat)
        steps, acc = int(tr.num_steps), int(tr.num_accepted_steps)
        rows.append((name, "forward", first - run, run * 1e6, steps, acc, run * 1e6 / steps))

    # one gradient of a trajectory loss w.r.t. the six friction parameters
    names = ("mu_A", "mu_S", "sAdhesion", "sSlide", "vAdhesion_min", "vSlide_min")
    base = jw.SlippingWheel(jw.SlipWheelJoint(), jw.WheelBody(m=2.0))
    s0 = jw.initial_state(base, vx=5.0)
    ts = jnp.linspace(0, 2, 201)

    @jax.jit
    def grad(p):
        def loss(p):
            wheel = jw.SlippingWheel(jw.SlipWheelJoint(**dict(zip(names, p))), jw.WheelBody(m=2.0))
            tr = jw.simulate(wheel, s0, ts)
            return jnp.mean(tr.x**2) + jnp.mean(tr.w_roll**2)

        return jax.grad(loss)(p)

    p0 = jnp.array([0.8, 0.6, 0.04, 0.12, 0.05, 0.15])
    first, run, _ = timed(lambda: grad(p0), args.repeat)
    fwd = rows[1][3]
    rows.append(
        (
            "sliding launch: grad of loss (6 params)",
            "reverse",
            first - run,
            run * 1e6,
            rows[1][4],
            rows[1][5],
            run / (fwd * 1e-6),
        )
    )

    print(f"jax {jax.__version__}, devices {jax.devices()}")
    print(
        f"{'scenario':48s} {'mode':8s} {'compile [s]':>11s} {'run [us]':>10s} {'steps':>6s} {'accepted':>8s} {'us/step | grad/fwd':>18s}"
    )
    for name, mode, comp, run_us, steps, acc, per in rows:
        print(f"{name:48s} {mode:8s} {comp:11.2f} {run_us:10.0f} {steps:6d} {acc:8d} {per:18.2f}")


if __name__ == "__main__":
    main()

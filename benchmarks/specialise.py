"""What a flat road and no torque would save if the vector field specialised on them (issue 32, part 5).

    python benchmarks/specialise.py [--thunk] [--repeat N]

The 2 s sliding launch (201 times, x only), one process, the variants timed in interleaved rounds (the
fastest and the median round of each):

- the flat plane y = 0 (`joint.surface = false`): the closed-form contact, no road, a `ConstantTorque`
  (what a static structure already selects: no height lookup, no torque table);
- the same plane as a road, `FlatRoad()` with `surface = true` (what a config's `[road] type = "flat"`
  builds): the general contact of `jaxwheel.contact` on a planar road;
- the closed-form plane with an all-zero `PiecewiseLinearTorque` table (five points): the table lookup in
  the field and its times given to the step-size controller as jump times.
"""

import os
import sys

if "--thunk" in sys.argv:
    os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " --xla_cpu_use_thunk_runtime=true").strip()
from jaxwheel.runtime import use_fast_cpu_runtime  # noqa: E402

use_fast_cpu_runtime()

import argparse  # noqa: E402
import time  # noqa: E402

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

import jaxwheel as jw  # noqa: E402

TS = np.linspace(0.0, 2.0, 201)


def variants():
    body = jw.WheelBody(m=2.0)
    plane = jw.SlippingWheel(jw.SlipWheelJoint(), body)
    road = jw.SlippingWheel(jw.SlipWheelJoint(surface=True), body, road=jw.FlatRoad())
    table = jw.SlippingWheel(
        jw.SlipWheelJoint(), body, tau=jw.PiecewiseLinearTorque(np.linspace(0.0, 2.0, 5), np.zeros(5))
    )
    return {
        "flat plane, closed form, no torque (today's static choice)": plane,
        "FlatRoad() as a surface road": road,
        "flat plane, an all-zero torque table": table,
    }


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--repeat", type=int, default=100)
    p.add_argument("--thunk", action="store_true", help="run on the thunk runtime (set before JAX starts)")
    args = p.parse_args()
    from jaxwheel.selfcheck import self_check

    self_check()  # the legacy runtime's known answers, before the first call timed here
    runs, first, steps, x_end = {}, {}, {}, {}
    for label, wheel in variants().items():
        s0 = jw.initial_state(wheel, vx=5.0)
        t = time.perf_counter()
        tr = jw.simulate(wheel, s0, TS, outputs=("x",))
        jax.block_until_ready(tr.x)
        first[label] = time.perf_counter() - t
        steps[label], x_end[label] = int(tr.num_steps), float(tr.x[-1])
        runs[label] = lambda wheel=wheel, s0=s0: jax.block_until_ready(jw.simulate(wheel, s0, TS, outputs=("x",)).x)
    times = {k: [] for k in runs}
    for _ in range(args.repeat):
        for k, fn in runs.items():
            t = time.perf_counter()
            fn()
            times[k].append(time.perf_counter() - t)
    base = min(next(iter(times.values())))
    print(f"jax {jax.__version__}, {jw.cpu_runtime()} runtime; load {os.getloadavg()[0]:.1f}")
    print()
    print("| variant | first call [s] | fastest / median [ms] | vs the closed form | steps | x(2 s) [m] |")
    print("|---|---|---|---|---|---|")
    for k, v in times.items():
        print(
            f"| {k} | {first[k]:.1f} | {min(v) * 1e3:.3f} / {np.median(v) * 1e3:.3f} | {min(v) / base:.2f}x "
            f"| {steps[k]} | {x_end[k]:.9f} |"
        )


if __name__ == "__main__":
    main()

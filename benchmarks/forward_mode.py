"""Where forward mode's cost goes: one tangent, six batched (`jax.jacfwd`), six one after another (issue 32).

    python benchmarks/forward_mode.py [--thunk] [--repeat N]

The loss of benchmarks/compare.py's gradient rows (mean x^2 + mean w_roll^2 of the 2 s sliding launch,
201 times, rtol 1e-6) as a function of the six slip-law parameters, with `diffrax.ForwardMode()`:
its forward solve, one `jax.jvp` (one tangent: passed in, or a constant XLA can fold), `jax.jacfwd`
(six tangents in one vmapped solve) and six `jax.jvp`s in a `jax.lax.map`. Prints each as a multiple of the forward solve (one process).
"""

import os
import sys

if "--thunk" in sys.argv:
    os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " --xla_cpu_use_thunk_runtime=true").strip()
from jaxwheel.runtime import use_fast_cpu_runtime  # noqa: E402

use_fast_cpu_runtime()

import argparse  # noqa: E402

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import diffrax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import jaxwheel as jw  # noqa: E402

sys.path.insert(0, os.path.dirname(__file__))
from timing import timed  # noqa: E402

NAMES = ("mu_A", "mu_S", "sAdhesion", "sSlide", "vAdhesion_min", "vSlide_min")
P0 = jnp.array([0.8, 0.6, 0.04, 0.12, 0.05, 0.15])
TS = np.linspace(0.0, 2.0, 201)


def loss_of(adjoint):
    state0 = jw.initial_state(jw.SlippingWheel(jw.SlipWheelJoint(), jw.WheelBody(m=2.0)), vx=5.0)

    def loss(pv):
        wheel = jw.SlippingWheel(jw.SlipWheelJoint(**dict(zip(NAMES, pv))), jw.WheelBody(m=2.0))
        tr = jw.simulate(wheel, state0, TS, rtol=1e-6, atol=1e-8, outputs=("x", "w_roll"), adjoint=adjoint)
        return jnp.mean(tr.x**2) + jnp.mean(tr.w_roll**2)

    return loss


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--repeat", type=int, default=10)
    p.add_argument("--thunk", action="store_true", help="run on the thunk runtime (set before JAX starts)")
    args = p.parse_args()
    fwd = loss_of(diffrax.ForwardMode())
    jvp = jax.jit(lambda pv, e: jax.jvp(fwd, (pv,), (e,))[1])
    variants = {
        "forward solve": jax.jit(loss_of(diffrax.RecursiveCheckpointAdjoint())),
        "one jvp, tangent (1, 0, 0, 0, 0, 0) as an argument": lambda pv: jvp(pv, jnp.eye(6)[0]),
        "one jvp, tangent of ones as an argument": lambda pv: jvp(pv, jnp.ones(6)),
        "one jvp, tangent of ones a constant of the program": jax.jit(
            lambda pv: jax.jvp(fwd, (pv,), (jnp.ones(6),))[1]
        ),
        "jacfwd (six tangents, vmapped)": jax.jit(jax.jacfwd(fwd)),
        "six jvps in a lax.map": jax.jit(lambda pv: jax.lax.map(lambda e: jax.jvp(fwd, (pv,), (e,))[1], jnp.eye(6))),
    }
    print(f"jax {jax.__version__}, {jw.cpu_runtime()} runtime; load {os.getloadavg()[0]:.1f}")
    print()
    print("| what | compile [s] | run [ms] | vs the forward solve |")
    print("|---|---|---|---|")
    base = None
    for label, fn in variants.items():
        first, run, _ = timed(lambda fn=fn: fn(P0), args.repeat)
        base = run if base is None else base
        print(f"| {label} | {first - run:.1f} | {run * 1e3:.2f} | {run / base:.1f}x |", flush=True)


if __name__ == "__main__":
    main()

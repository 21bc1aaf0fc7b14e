"""Where forward mode's cost goes: one tangent, six batched (`jax.jacfwd`), six one after another (issue 32).

    python benchmarks/forward_mode.py [--thunk] [--repeat N]

The loss of benchmarks/compare.py's gradient rows (mean x^2 + mean w_roll^2 of the 2 s sliding launch,
201 times, rtol 1e-6) as a function of the six slip-law parameters, with `diffrax.ForwardMode()`:
its forward solve, one `jax.jvp` (one tangent: passed in, or a constant XLA can fold), `jax.jacfwd`
(six tangents in one vmapped solve) and six `jax.jvp`s in a `jax.lax.map`. Prints each as a multiple of the forward solve (one process).

`--profile` (issue 32, where the cost goes) adds three tables:

- the vector field alone, in a `fori_loop` of 2 000 evaluations: primal, one `jax.jvp`, six tangents
  (`vmap` of `jvp`, the primal shared): ns per evaluation;
- the operations XLA runs per Runge-Kutta stage (the stage loop's body, fusions opened) of the compiled
  forward solve, its `jvp` and its `jacfwd`;
- the forward-sensitivity system (the 12 states and their 12 x 6 sensitivities as one 84-state ODE, step
  sizes from the 12 states alone: the same derivative as ForwardMode's) against `jacfwd`.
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
STATE0 = jw.initial_state(jw.SlippingWheel(jw.SlipWheelJoint(), jw.WheelBody(m=2.0)), vx=5.0)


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
    p.add_argument("--profile", action="store_true", help="add the vector field, op count and sensitivity tables")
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
    if args.profile:
        profile(args.repeat)
        print(f"load {os.getloadavg()[0]:.1f}")


def wheel_of(pv):
    return jw.SlippingWheel(jw.SlipWheelJoint(**dict(zip(NAMES, pv))), jw.WheelBody(m=2.0))


def field_rows(repeat, n=2000):
    from field_tangents import field_programs

    rows = field_programs(n)
    print()
    print("| the vector field, per evaluation | ns | vs the primal |")
    print("|---|---|---|")
    base = None
    for label, fn in rows.items():
        _, run, _ = timed(lambda fn=fn: fn(P0), repeat)
        base = run if base is None else base
        print(f"| {label} | {run / n * 1e9:.0f} | {run / base:.2f}x |", flush=True)


def stage_ops(fn):
    """Operations in the compiled stage loop's body (the while body with the most), fusions opened."""
    import re

    text = jax.jit(fn).lower(P0).compile().as_text()
    comps = {}
    for block in re.split(r"\n(?=\S)", text):
        m = re.match(r"(?:ENTRY )?%?([\w.\-]+)", block)
        if m:
            comps[m.group(1)] = block
    skip = ("get-tuple-element", "parameter", "constant", "tuple", "bitcast")

    def count(name):
        total = 0
        for line in comps.get(name, "").split("\n")[1:]:
            m = re.search(r"= \S+ ([\w\-]+)\(", line)
            if not m or m.group(1) in skip:
                continue
            called = re.search(r"calls=%?([\w.\-]+)", line) if m.group(1) == "fusion" else None
            total += count(called.group(1)) if called else 1
        return total

    return max(count(b) for b in re.findall(r"while\(.*?body=%?([\w.\-]+)", text))


def sensitivity_loss(pv):
    """The loss and its gradient from the forward-sensitivity system of the bare solve (no `simulate`)."""
    import optimistix as optx

    from jaxwheel.dynamics import flat_road_flatness, pack, vector_field

    n, P = 12, 6
    y0 = pack(wheel_of(pv), STATE0)

    def field(t, Y, q):
        y, S = Y[:n], Y[n:].reshape(P, n)
        jvp = lambda e, s: jax.jvp(lambda q, yy: vector_field(t, yy, wheel_of(q)), (q, y), (e, s))
        out, tan = jax.vmap(jvp, out_axes=(None, 0))(jnp.eye(P), S)
        return jnp.concatenate([out, tan.reshape(-1)])

    flat = lambda t, Y, q, **kw: flat_road_flatness(wheel_of(q), Y[:n]) >= 0.99
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(field),
        diffrax.Tsit5(),
        0.0,
        2.0,
        None,
        jnp.concatenate([y0, jnp.zeros(n * P)]),
        args=pv,
        saveat=diffrax.SaveAt(ts=TS),
        stepsize_controller=diffrax.PIDController(rtol=1e-6, atol=1e-8, norm=lambda e: optx.rms_norm(e[:n])),
        event=diffrax.Event(flat),
        adjoint=diffrax.ForwardMode(),
        max_steps=65536,
        throw=False,
    )
    ys, S = sol.ys[:, :n], sol.ys[:, n:].reshape(-1, P, n)
    return jnp.sum(ys**2), jnp.einsum("ti,tpi->p", 2 * ys, S)


def bare_loss(pv):
    from jaxwheel.dynamics import flat_road_flatness, pack, vector_field

    flat = lambda t, y, q, **kw: flat_road_flatness(wheel_of(q), y) >= 0.99
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(lambda t, y, q: vector_field(t, y, wheel_of(q))),
        diffrax.Tsit5(),
        0.0,
        2.0,
        None,
        pack(wheel_of(pv), STATE0),
        args=pv,
        saveat=diffrax.SaveAt(ts=TS),
        stepsize_controller=diffrax.PIDController(rtol=1e-6, atol=1e-8),
        event=diffrax.Event(flat),
        adjoint=diffrax.ForwardMode(),
        max_steps=65536,
        throw=False,
    )
    return jnp.sum(sol.ys**2)


def profile(repeat):
    field_rows(repeat)
    e0 = jnp.eye(6)[0]
    print()
    print("| bare solve (sum of squared states at 201 times) | ops per stage | run [ms] | vs its forward solve |")
    print("|---|---|---|---|")
    rows = {
        "forward solve": bare_loss,
        "one jvp": lambda pv: jax.jvp(bare_loss, (pv,), (e0,))[1],
        "jacfwd": jax.jacfwd(bare_loss),
        "forward-sensitivity system (84 states)": lambda pv: sensitivity_loss(pv)[1],
    }
    base, got = None, {}
    for label, fn in rows.items():
        ops = stage_ops(fn)
        _, run, got[label] = timed(lambda fn=jax.jit(fn): fn(P0), repeat)
        base = run if base is None else base
        print(f"| {label} | {ops} | {run * 1e3:.2f} | {run / base:.1f}x |", flush=True)
    a, b = np.asarray(got["jacfwd"]), np.asarray(got["forward-sensitivity system (84 states)"])
    print(
        f"sensitivity system vs jacfwd: largest difference {np.max(np.abs(a - b)) / np.max(np.abs(a)):.1e} of the largest entry"
    )


if __name__ == "__main__":
    main()

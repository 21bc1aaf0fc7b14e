"""What saving at output times costs one solve, and the alternatives to `diffrax.SaveAt(ts=...)` (issue 32).

    python benchmarks/saving.py [--thunk] [--repeat N]

A bare `diffrax.diffeqsolve` of `jaxwheel.dynamics.vector_field` (Tsit5, PID rtol 1e-6 / atol 1e-8,
the 2 s sliding launch, 229 steps), timed in one process, with each way of getting the states out:

- the final state only (`SaveAt(t1=True)`): the floor;
- `SaveAt(ts=...)` (what `simulate` does), at 3, 201 and 2 001 times;
- `SaveAt(steps=True)` and `SaveAt(dense=True)`: every step into a buffer of `max_steps` rows,
  to be interpolated afterwards (at max_steps 4 096 and at `simulate`'s 65 536);
- `InStepSave`: the solver's dense interpolant evaluated inside its step, written into a buffer carried
  in the solver state (no loop nested in the step, save for steps past more than `block` times).

Prints one row per variant: microseconds per solve, nanoseconds per step and the largest difference
from `SaveAt(ts=...)`'s states at the same times.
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

import diffrax  # noqa: E402
import equinox as eqx  # noqa: E402
import equinox.internal as eqxi  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import jaxwheel as jw  # noqa: E402
from jaxwheel.dynamics import pack, vector_field  # noqa: E402

WHEEL = jw.SlippingWheel(jw.SlipWheelJoint(), jw.WheelBody(m=2.0))
STATE0 = jw.initial_state(WHEEL, vx=5.0)
T1 = 2.0


class InStepSave(diffrax.AbstractAdaptiveSolver):
    """An explicit solver that records its dense output at `ts` inside its step (the alternative measured).

    Each step evaluates the wrapped solver's interpolant at the next `block` output times at once and
    writes those inside the step into a buffer in the solver state; diffrax restores the solver state of
    a rejected step, buffer included. A step past more than `block` times takes the rest in a loop.
    """

    solver: diffrax.AbstractAdaptiveSolver
    ts: jax.Array
    block: int = eqx.field(static=True, default=1)
    kind: str = eqx.field(static=True, default="checkpointed")

    term_structure = diffrax.AbstractTerm

    @property
    def interpolation_cls(self):  # type: ignore[override]
        return self.solver.interpolation_cls

    def order(self, terms):
        return self.solver.order(terms)

    def func(self, terms, t0, y0, args):
        return self.solver.func(terms, t0, y0, args)

    def init(self, terms, t0, t1, y0, args):
        buffer = jnp.full((self.ts.shape[0] + self.block,) + y0.shape, jnp.inf)
        return self.solver.init(terms, t0, t1, y0, args), jnp.zeros((), jnp.int32), buffer

    def step(self, terms, t0, t1, y0, args, solver_state, made_jump):
        inner, index, buffer = solver_state
        y1, y_error, dense_info, inner, result = self.solver.step(terms, t0, t1, y0, args, inner, made_jump)
        interp = self.solver.interpolation_cls(t0=t0, t1=t1, **dense_info)
        ts, n, block = self.ts, self.ts.shape[0], self.block

        def write(carry):
            index, buffer = carry
            rows = index + jnp.arange(block)
            t = ts[jnp.minimum(rows, n - 1)]
            take = (rows < n) & (t <= t1)
            old = jax.lax.dynamic_slice_in_dim(buffer, index, block)
            new = jnp.where(take[:, None], jax.vmap(interp.evaluate)(t), old)
            return index + jnp.sum(take, dtype=index.dtype), jax.lax.dynamic_update_slice_in_dim(buffer, new, index, 0)

        more = lambda c: (c[0] < n) & (ts[jnp.minimum(c[0], n - 1)] <= t1)
        index, buffer = eqxi.while_loop(more, write, write((index, buffer)), max_steps=-(-n // block), kind=self.kind)
        return y1, y_error, dense_info, (inner, index, buffer), result


def solver_fn(saveat, solver=diffrax.Tsit5(), max_steps=65536, read=lambda sol: sol.ys):
    @jax.jit
    def run(y0, wheel):
        sol = diffrax.diffeqsolve(
            diffrax.ODETerm(vector_field),
            solver,
            0.0,
            T1,
            None,
            y0,
            args=wheel,
            saveat=saveat,
            stepsize_controller=diffrax.PIDController(rtol=1e-6, atol=1e-8),
            max_steps=max_steps,
            throw=False,
        )
        return read(sol), sol.stats["num_steps"]

    return run


def median_us(fn, repeat):
    jax.block_until_ready(fn())
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        jax.block_until_ready(fn())
        times.append(time.perf_counter() - t)
    return 1e6 * float(np.median(times))


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--repeat", type=int, default=30)
    p.add_argument("--thunk", action="store_true", help="run on the thunk runtime (set before JAX starts)")
    args = p.parse_args()
    y0 = pack(WHEEL, STATE0)
    variants = [("final state only, SaveAt(t1=True)", None, solver_fn(diffrax.SaveAt(t1=True)))]
    for n in (3, 201, 2001):
        ts = jnp.linspace(0.0, T1, n)
        variants.append((f"SaveAt(ts=...), {n} times (today's)", ts, solver_fn(diffrax.SaveAt(ts=ts))))
    for ms in (4096, 65536):
        variants.append(
            (f"SaveAt(steps=True), max_steps {ms}", None, solver_fn(diffrax.SaveAt(steps=True), max_steps=ms))
        )
    variants.append(
        ("SaveAt(dense=True), max_steps 4096", None, solver_fn(diffrax.SaveAt(t1=True, dense=True), max_steps=4096))
    )
    for n, block in ((201, 1), (201, 4), (2001, 1), (2001, 16)):
        ts = jnp.linspace(0.0, T1, n)
        read = lambda sol, n=n: sol.solver_state[2][:n]
        variants.append(
            (
                f"InStepSave, {n} times, block {block}",
                ts,
                solver_fn(
                    diffrax.SaveAt(t1=True, solver_state=True), InStepSave(diffrax.Tsit5(), ts, block), read=read
                ),
            )
        )
    reference = {}
    print(f"jax {jax.__version__}, {jw.cpu_runtime()} runtime; load {os.getloadavg()[0]:.1f}")
    print()
    print("| saving | us per solve | ns per step | max difference from SaveAt(ts) |")
    print("|---|---|---|---|")
    for label, ts, fn in variants:
        ys, steps = fn(y0, WHEEL)
        dev = ""
        if ts is not None and "today" in label:
            reference[ts.shape[0]] = np.asarray(ys)
        elif ts is not None:
            dev = f"{np.max(np.abs(np.asarray(ys) - reference[ts.shape[0]])):.1e}"
        us = median_us(lambda fn=fn: fn(y0, WHEEL), args.repeat)
        print(f"| {label} | {us:.0f} | {1e3 * us / int(steps):.0f} | {dev} |", flush=True)


if __name__ == "__main__":
    main()

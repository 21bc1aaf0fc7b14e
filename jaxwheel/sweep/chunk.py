"""Solving one chunk of a sweep: cases -> batched wheels -> ordered lockstep solve -> outputs.

Chunks are the groups of `batching.run_groups`, the one host batching engine
(it pads the last chunk, puts each on a device and runs them on a thread pool).

A chunk's cases are solved by one jitted function: it builds the batched
parameter modules and initial states from the case table, orders the cases by
an expected cost so that each lockstep group of `batch_size` elements
(`jax.lax.map`) finishes together, solves, computes the metrics, and undoes the
ordering, so where a result lands never depends on the ordering. Only the kept
outputs leave the function: XLA drops every observable nobody asked for.
"""

import functools
import threading

import jax
import jax.numpy as jnp
import numpy as np

from .. import exported, parameters
from ..batching import expected_cost, run_groups
from ..simulate import default_engine, simulate_batch
from ..state import initial_state
from . import metrics
from .spec import SweepSpec

_SOLVERS: dict = {}
"""Jitted chunk solvers by sweep structure (one compiled program per structure and device)."""
_SOLVERS_LOCK = threading.Lock()


def batched_inputs(names, wheel, initial, values, t0=0.0):
    """The batched (wheel, state0) of cases `values` (n, len(names)); traceable.

    `wheel`, `initial`: the base case (a `SlippingWheel`, `initial_state` keywords);
    `t0`: the start time (where a moving road is evaluated).
    """
    cols = {name: values[:, j] for j, name in enumerate(names)}
    wheel = parameters.with_values(wheel, {k: v for k, v in cols.items() if not k.startswith("initial.")})
    initial = parameters.initial_values(
        initial, {k: v for k, v in cols.items() if k.startswith("initial.")}, n=values.shape[0]
    )
    return wheel, initial_state(wheel, **initial, t0=t0)


def _solve_impl(
    values, wheel, initial, *, names, ts, rtol, atol, max_steps, batch_size, sort, metric_names, trajectories
):
    perm = None
    if sort:
        w, s0 = batched_inputs(names, wheel, initial, values, ts[0])
        cost = jnp.broadcast_to(expected_cost(w, s0, ts[-1] - ts[0]), values.shape[:1])
        perm = jnp.argsort(cost)
        values = values[perm]
    w, s0 = batched_inputs(names, wheel, initial, values, ts[0])
    # one solve per element on a CPU (lax.map), whichever the runtime: a case then equals its unbatched
    # simulation to 1e-9 (tests/sweep/test_sweep_chunk.py; lockstep rounds differently, 4e-9 seen on
    # the thunk runtime, where `default_engine()` is "vmap"); lockstep groups of batch_size on a GPU
    engine = "map" if jax.default_backend() == "cpu" else default_engine()
    tr = simulate_batch(w, s0, ts, rtol=rtol, atol=atol, max_steps=max_steps, batch_size=batch_size, engine=engine)
    m = metrics.compute(tr, jnp.asarray(ts))
    out = {k: m[k] for k in metric_names}
    out.update({f"traj/{k}": getattr(tr, k) for k in trajectories})
    if perm is not None:
        inv = jnp.argsort(perm)
        out = {k: v[inv] for k, v in out.items()}
    return out


def _base_args(spec: SweepSpec):
    """The base case as traced arguments: its values never cause a recompile."""
    wheel = jax.tree_util.tree_map(jnp.asarray, spec.base.wheel)
    initial = {k: jnp.asarray(v, dtype=float) for k, v in spec.base.initial.items()}
    return wheel, initial


def make_chunk_solver(spec: SweepSpec, *, batch_size: int | None | str = "spec", sort: bool | None = None):
    """A function: cases (chunk_size, len(names)) -> dict of the kept outputs (jitted inside).

    `batch_size`: lockstep group size for `jax.lax.map` (None: one vmap over the
    chunk, the plain-vmap baseline); default from the spec. `sort`: order by
    `expected_cost` inside the chunk; default from the spec. The compiled code
    depends only on the sweep's structure (swept names, chunk and batch size,
    time grid, tolerances, outputs), so sweeps that differ in values share it.
    """
    if spec.kind == "vehicle":  # the other kind of case: a car built from its config
        from . import vehicle

        return vehicle.make_solver(spec, batch_size=batch_size)
    bs = spec.batch_size if batch_size == "spec" else batch_size
    sort = spec.sort if sort is None else sort
    cfg = spec.base
    ts = np.asarray(cfg.ts)
    key = (spec.names, ts.tobytes(), cfg.rtol, cfg.atol, cfg.max_steps, bs, sort, spec.metrics, spec.trajectories)
    with _SOLVERS_LOCK:
        fn = _SOLVERS.get(key)
        if fn is None:
            impl = functools.partial(
                _solve_impl,
                names=spec.names,
                ts=ts,
                rtol=cfg.rtol,
                atol=cfg.atol,
                max_steps=cfg.max_steps,
                batch_size=bs,
                sort=sort,
                metric_names=spec.metrics,
                trajectories=spec.trajectories,
            )
            fn = _SOLVERS[key] = exported.program(impl, exported.partial_ident(impl))
    wheel, initial = _base_args(spec)
    return lambda values: fn(values, wheel, initial)


def solve_chunk(spec: SweepSpec, i: int, device=None) -> dict:
    """Solve chunk i (on `device`, default JAX's first) and return NumPy arrays of its true size.

    One lockstep group of `batching.run_groups` (which pads a short last chunk to
    chunk_size by repeating its last case, so every chunk shares one compiled solver).
    """
    values = spec.cases[spec.chunk_slice(i)]
    return run_groups(
        make_chunk_solver(spec),
        (values,),
        values.shape[0],
        None,
        group_size=spec.chunk_size,
        workers=1,
        devices=[jax.devices()[0] if device is None else device],
    )

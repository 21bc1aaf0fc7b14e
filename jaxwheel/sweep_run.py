"""Solving one chunk of a sweep: cases -> batched wheels -> ordered lockstep solve -> outputs.

A chunk's cases are solved by one jitted function: it builds the batched
parameter modules and initial states from the case table, orders the cases by
an expected cost so that each lockstep group of `batch_size` elements
(`jax.lax.map`) finishes together, solves, computes the metrics, and undoes the
ordering, so where a result lands never depends on the ordering. Only the kept
outputs leave the function: XLA drops every observable nobody asked for.
"""

import functools
import re
import threading

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .batching import expected_cost
from .simulate import simulate_batch
from .state import initial_state
from .sweep_spec import SweepSpec

_SOLVERS: dict = {}
"""Jitted chunk solvers by sweep structure (one compiled program per structure and device)."""
_SOLVERS_LOCK = threading.Lock()
_INDEXED = re.compile(r"^initial\.(angles|der_angles)\[([123])\]$")


def batched_inputs(names, wheel, initial, values, t0=0.0):
    """The batched (wheel, state0) of cases `values` (n, len(names)); traceable.

    `wheel`, `initial`: the base case (a `SlippingWheel`, `initial_state` keywords);
    `t0`: the start time (where a moving road is evaluated).
    """
    n = values.shape[0]
    initial = dict(initial)
    for j, name in enumerate(names):
        col = values[:, j]
        section, _, key = name.partition(".")
        if section == "joint":
            wheel = eqx.tree_at(lambda w, k=key: getattr(w.joint, k), wheel, col)
        elif section == "body":
            wheel = eqx.tree_at(lambda w, k=key: getattr(w.body, k), wheel, col)
        elif section == "world":
            wheel = eqx.tree_at(lambda w, k=key: getattr(w, k), wheel, col)
        elif section == "tau":  # a constant axle torque (checked when the sweep is parsed)
            wheel = eqx.tree_at(lambda w: w.tau.value, wheel, col)
        elif section == "road":  # a field of the base road (checked when the sweep is parsed)
            wheel = eqx.tree_at(lambda w, k=key: getattr(w.road, k), wheel, col)
        else:
            m = _INDEXED.match(name)
            if m:
                vec, i = m.group(1), int(m.group(2)) - 1
                cur = jnp.broadcast_to(jnp.asarray(initial.get(vec, (0.0, 0.0, 0.0)), dtype=float), (n, 3))
                initial[vec] = cur.at[:, i].set(col)
            else:
                initial[key] = col
    return wheel, initial_state(wheel, **initial, t0=t0)


def _path_length(x, z, upto=None):
    d = jnp.hypot(jnp.diff(x, axis=-1), jnp.diff(z, axis=-1))
    if upto is not None:  # segments that end at or before index `upto`
        idx = jnp.arange(1, x.shape[-1])
        d = jnp.where(idx[None, :] <= upto[:, None], d, 0.0)
    return jnp.nansum(d, axis=-1)


def metrics(tr, ts) -> dict:
    """The scalar metrics of `sweep_spec.METRICS` for a batched trajectory (batch, times)."""
    valid = jnp.isfinite(tr.x)
    n_valid = jnp.sum(valid, axis=-1)
    last = jnp.maximum(n_valid - 1, 0)  # samples stop early, never start late
    at_last = lambda a: jnp.take_along_axis(a, last[:, None], axis=1)[:, 0]
    none = n_valid == 0
    nan_if_none = lambda a: jnp.where(none, jnp.nan, a)
    speed = jnp.linalg.norm(tr.v_0, axis=-1)
    rolling = valid & (tr.v_slip < tr.vAdhesion)
    idx = jnp.arange(ts.shape[0])
    # first index from which every simulated sample is rolling
    last_not = jnp.max(jnp.where(valid & ~rolling, idx[None, :], -1), axis=-1)
    rolls = at_last(rolling) & ~none
    i_roll = jnp.where(rolls, last_not + 1, 0)
    ignore_nan_max = lambda a: jnp.where(none, jnp.nan, jnp.max(jnp.where(valid, a, -jnp.inf), axis=-1))
    return dict(
        status=tr.status,
        t_end=tr.t_end,
        num_steps=tr.num_steps,
        final_speed=nan_if_none(at_last(speed)),
        final_w_axis=nan_if_none(at_last(tr.w_axis)),
        distance=nan_if_none(_path_length(tr.x, tr.z)),
        time_to_rolling=jnp.where(rolls, ts[i_roll], jnp.nan),
        braking_distance=jnp.where(rolls, _path_length(tr.x, tr.z, i_roll), jnp.nan),
        peak_f_long=ignore_nan_max(jnp.abs(tr.f_long)),
        max_slip_ratio=ignore_nan_max(jnp.abs(tr.slip_ratio)),
        min_f_n=-ignore_nan_max(-tr.f_n),
        energy_dissipated=nan_if_none(tr.energy[:, 0] - at_last(tr.energy)),
    )


def _solve_impl(values, wheel, initial, *, names, ts, rtol, atol, max_steps, batch_size, sort, metric_names,
                trajectories):
    perm = None
    if sort:
        w, s0 = batched_inputs(names, wheel, initial, values, ts[0])
        cost = jnp.broadcast_to(expected_cost(w, s0, ts[-1] - ts[0]), values.shape[:1])
        perm = jnp.argsort(cost)
        values = values[perm]
    w, s0 = batched_inputs(names, wheel, initial, values, ts[0])
    tr = simulate_batch(w, s0, ts, rtol=rtol, atol=atol, max_steps=max_steps, batch_size=batch_size)
    m = metrics(tr, jnp.asarray(ts))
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
    bs = spec.batch_size if batch_size == "spec" else batch_size
    sort = spec.sort if sort is None else sort
    cfg = spec.base
    ts = np.asarray(cfg.ts)
    key = (spec.names, ts.tobytes(), cfg.rtol, cfg.atol, cfg.max_steps, bs, sort, spec.metrics, spec.trajectories)
    with _SOLVERS_LOCK:
        fn = _SOLVERS.get(key)
        if fn is None:
            fn = _SOLVERS[key] = jax.jit(functools.partial(
                _solve_impl, names=spec.names, ts=ts, rtol=cfg.rtol, atol=cfg.atol, max_steps=cfg.max_steps,
                batch_size=bs, sort=sort, metric_names=spec.metrics, trajectories=spec.trajectories))
    wheel, initial = _base_args(spec)
    return lambda values: fn(values, wheel, initial)


def padded_cases(spec: SweepSpec, i: int) -> tuple[np.ndarray, int]:
    """Chunk i's cases padded to chunk_size by repeating its last case; and the true count."""
    block = spec.cases[spec.chunk_slice(i)]
    n = block.shape[0]
    if n < spec.chunk_size:
        block = np.concatenate([block, np.repeat(block[-1:], spec.chunk_size - n, axis=0)])
    return block, n


def solve_chunk(spec: SweepSpec, i: int, device=None) -> dict:
    """Solve chunk i (on `device`, default JAX's) and return NumPy arrays cut to its true size."""
    values, n = padded_cases(spec, i)
    # always committed to a device: committed and uncommitted inputs compile separately
    x = jax.device_put(values, jax.devices()[0] if device is None else device)
    out = make_chunk_solver(spec)(x)
    return {k: np.asarray(v)[:n] for k, v in out.items()}

"""Big batches on the host: cost-ordered lockstep groups, solved in parallel on every core.

A vmapped diffrax solve runs in lockstep: every element of the vmap waits for the
slowest one, and on XLA:CPU one executable uses one core. So a concrete batch
(not traced by the caller's jit or grad) is ordered by `expected_cost`, cut into
groups of `group_size` elements that need similar step counts, and the groups
run concurrently on a thread pool (XLA releases the GIL while it runs; every
group has the same shape, so they share one compiled solver). With several XLA
CPU devices (`jax.config.update("jax_num_cpu_devices", n)` before JAX starts)
group k runs on device k mod n. Results are put back in the caller's order, so
the grouping never changes where (or what) a result is.
"""

import os
import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor, as_completed

import jax
import jax.numpy as jnp
import numpy as np

DEFAULT_GROUP_SIZE = 256
"""Lockstep group size. On a 2-core AVX-512 machine 128 to 512 are within noise of
each other and ~1.3x faster per element than one vmap over 4096 (the working set
stays in cache and the lockstep waste is smaller); benchmarks/compare.py."""


def expected_cost(wheel, state0, t_span):
    """A rough, cheap estimate of solver steps per element (for ordering only).

    After the contact reaches adhesion an explicit solver's step is capped by the
    slip law's stiffness lambda = g (1.5 mu_A / vAdhesion)(1 + k), k = m r^2 / I_axis
    (docs/model.md, "Closed forms on flat ground"); while sliding, steps are few. The sliding phase lasts about
    |v_slip(0)| / (mu_S g (1 + k)).
    """
    j, b = wheel.joint, wheel.body
    r = j.radius
    k = b.m * r**2 / b.I_axis
    delta = jnp.stack([jnp.zeros_like(r), -r, jnp.zeros_like(r)], axis=-1)
    v_c = state0.v_0 + jnp.cross(state0.w_0, jnp.broadcast_to(delta, state0.w_0.shape))
    slip = jnp.hypot(v_c[..., 0], v_c[..., 2])
    g = jnp.maximum(wheel.g, 1e-3)
    t_slide = jnp.clip(slip / (jnp.maximum(j.mu_S, 1e-3) * g * (1 + k)), 0.0, t_span)
    speed = jnp.linalg.norm(state0.v_0, axis=-1) + r * jnp.linalg.norm(state0.w_0, axis=-1)
    v_adh = jnp.maximum(j.vAdhesion_min, j.sAdhesion * speed / (1 + k))
    lam = g * 1.5 * jnp.maximum(j.mu_A, 1e-3) / v_adh * (1 + k)
    cost = lam * (t_span - t_slide) / 3.0 + 50.0 * t_slide
    return jnp.where(jnp.isfinite(cost), cost, 0.0)


def default_workers() -> int:
    """Threads for a host batch: the XLA CPU devices if there are several, else the usable cores."""
    n_dev = len(jax.devices("cpu"))
    if n_dev > 1:
        return n_dev
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def group_order(cost: np.ndarray | None, n: int, group_size: int) -> np.ndarray:
    """Element indices in solve order, cut into rows of `group_size` (the last padded by repeating its last index).

    With a `cost`, sorted by it and then dealt so that consecutive groups alternate
    between the expensive and the cheap end: the thread pool then starts with a
    mix rather than leaving the slowest groups for last. `cost` None: input order.
    """
    n_groups = -(-n // group_size)
    order = np.arange(n) if cost is None else np.argsort(np.asarray(cost), kind="stable")
    order = np.concatenate([order, np.repeat(order[-1:], n_groups * group_size - n)])
    groups = order.reshape(n_groups, group_size)
    if cost is None:
        return groups
    deal = np.empty(n_groups, dtype=int)
    deal[0::2] = np.arange(n_groups - 1, n_groups - 1 - len(deal[0::2]), -1)
    deal[1::2] = np.arange(len(deal[1::2]))
    return groups[deal]


def run_groups(
    solve: Callable,
    trees: tuple,
    n: int,
    cost: np.ndarray | None,
    *,
    group_size: int,
    workers: int,
    devices=None,
    on_group: Callable | None = None,
) -> dict[str, np.ndarray] | None:
    """solve(*trees) over n elements (leading axis of every leaf) in groups; NumPy outputs in input order.

    `solve` maps trees with leading axis `group_size` to a dict of arrays with
    that leading axis. `cost` None keeps the input order (group k is then
    elements k * group_size, ...). `devices`: where group k runs is
    devices[k mod len(devices)]; default every XLA CPU device.

    `on_group(k, idx, out)`: hand each group's outputs over as soon as it is
    solved, in the thread that solved it, instead of assembling them: `idx` are
    its element indices (the last group padded by repeating its last element) and
    `out` its NumPy outputs, row for row. A sweep writes a chunk to its store this
    way, so a run of any size holds one group per thread. run_groups then returns None.
    """
    groups = group_order(cost, n, group_size)
    leaves, treedef = jax.tree_util.tree_flatten(trees)
    leaves = [np.asarray(leaf) for leaf in leaves]
    devices = jax.devices("cpu") if devices is None else list(devices)

    def one(k):
        idx = groups[k]
        part = [leaf[idx] for leaf in leaves]
        # always committed: committed and uncommitted inputs would compile separately
        part = jax.device_put(part, devices[k % len(devices)])
        out = solve(*jax.tree_util.tree_unflatten(treedef, part))
        out = {key: np.asarray(v) for key, v in out.items()}
        if on_group is None:
            return out
        on_group(k, idx, out)
        return None

    # Set by the first failing group (or Ctrl-C): the groups not yet started are then dropped by the
    # workers themselves, however far the main thread has got in submitting or waiting.
    stop = threading.Event()

    def guarded(k):
        if stop.is_set():
            return None
        try:
            return one(k)
        except BaseException:
            stop.set()
            raise

    first = one(0)  # compiles once, before the pool shares the executable
    pool = ThreadPoolExecutor(max(1, min(workers, len(groups) - 1)), thread_name_prefix="jaxwheel-batch")
    futures = [pool.submit(guarded, k) for k in range(1, len(groups))]
    try:
        for fut in as_completed(futures):
            fut.result()  # the first failure stops the run at once, whichever group it is
    except BaseException:
        # Ctrl-C or a failing group: drop the queued groups instead of waiting for them
        # (the groups already running finish; XLA cannot be interrupted)
        stop.set()
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown()
    if on_group is not None:
        return None
    rest = [fut.result() for fut in futures]
    result = {}
    flat = groups.ravel()
    for key, v0 in first.items():
        stacked = np.concatenate([v0] + [r[key] for r in rest])
        out = np.empty((n,) + v0.shape[1:], dtype=v0.dtype)
        out[flat] = stacked  # padding repeats an element with its own (identical) result
        result[key] = out
    return result

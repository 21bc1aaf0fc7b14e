"""Calling a compiled function on a pytree of many small host arrays in one transfer.

A wheel, its state, the times and the tolerances are about 80 small float64 leaves,
most of them NumPy scalars. Handing them to a jitted function one by one costs a
host-to-device transfer and an abstract-value lookup each, and takes JAX's slow
Python dispatch path: measured, that was most of a single `simulate` on XLA:CPU's
legacy runtime, where the solve itself takes well under a millisecond. `packed_call`
concatenates the leaves into one float64 vector on the host and splits it again
inside the compiled program, so a call is one transfer and one cached dispatch.
"""

import math

import jax
import numpy as np

from .exported import Program


def _float_leaf(leaf) -> bool:
    if isinstance(leaf, (float, np.floating)):
        return True
    return isinstance(leaf, (np.ndarray, jax.Array)) and leaf.dtype == np.float64


def pack(tree):
    """(flat float64 vector, layout) of a pytree whose leaves are all concrete float64 arrays
    on the host or on one device; None if some leaf is not (a tracer, an integer array, ...)."""
    leaves, treedef = jax.tree_util.tree_flatten(tree)
    if not all(_float_leaf(leaf) and not isinstance(leaf, jax.core.Tracer) for leaf in leaves):
        return None
    arrays = [np.asarray(leaf) for leaf in leaves]
    flat = np.concatenate([a.ravel() for a in arrays]) if arrays else np.zeros(0)
    return flat, (treedef, tuple(a.shape for a in arrays))


def _unpack(flat, layout):
    treedef, shapes = layout
    leaves, start = [], 0
    for shape in shapes:
        size = math.prod(shape)
        leaves.append(flat[start : start + size].reshape(shape))
        start += size
    return jax.tree_util.tree_unflatten(treedef, leaves)


_COMPILED: dict = {}
"""One jitted function per (fn, layout, static): a call with one array argument and no static
arguments takes JAX's C++ dispatch path. Each is an exported `Program` (`jaxwheel.exported`): with
the compilation cache on, a later process loads it instead of tracing it."""


def _compiled(fn, layout, static: tuple):
    """The cached `jax.jit` of fn(**static): on the packed vector of `layout`, or (layout None)
    on the arguments as they are."""
    key = (id(fn), layout, static)
    jitted = _COMPILED.get(key)
    if jitted is None:
        kwargs = dict(static)
        ident = (fn.__module__, fn.__qualname__, layout, static)
        if layout is None:
            jitted = Program(lambda *a: fn(*a, **kwargs), ident)
        else:
            jitted = Program(lambda flat: fn(*_unpack(flat, layout), **kwargs), ident)
        _COMPILED[key] = jitted
    return jitted


def device_of(tree):
    """The one device that the committed JAX arrays of `tree` live on, or None."""
    devices = {
        d
        for leaf in jax.tree_util.tree_leaves(tree)
        if isinstance(leaf, jax.Array) and leaf.committed
        for d in leaf.devices()
    }
    return devices.pop() if len(devices) == 1 else None


def packed_call(fn, args: tuple, static: dict):
    """fn(*args, **static), compiled once per (fn, the args' structure and shapes, static).

    `fn` is a module-level function (its identity is part of the cache key); `static`
    holds hashable keyword arguments. Falls back to a plain call (which `fn`'s own jit
    then dispatches) when `args` are not all concrete float64 arrays. The call runs on
    the device the committed arrays of `args` live on (default: JAX's default device).
    """
    packed = pack(args)
    if packed is None:
        return fn(*args, **static)
    flat, layout = packed
    device = device_of(args)
    flat = jax.device_put(flat, device) if device is not None else flat
    return _compiled(fn, layout, tuple(sorted(static.items())))(flat)


def jitted_call(fn, args: tuple, static: dict):
    """fn(*args, **static) through a plain `jax.jit` cached per (fn, static): for arguments
    already on a device (a solve's outputs), whose dispatch then stays on JAX's C++ path."""
    return _compiled(fn, None, tuple(sorted(static.items())))(*args)

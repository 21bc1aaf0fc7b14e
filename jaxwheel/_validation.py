"""Parameter bounds (the tables of `jaxwheel.bounds` and the modules), checked twice from one table.

Outside jit (concrete values) a violated bound is a `ValueError` naming the
parameter, its value and the allowed range. Inside jit (traced values, e.g. one
element of a batch) the same table gives a boolean that marks the trajectory as
`Status.invalid_parameters` instead of letting NaNs through.
"""

import math

import jax
import jax.numpy as jnp
import numpy as np

from .bounds import Bound as Bound  # noqa: F401  (the rule type, re-exported for the modules' tables)
from .bounds import nonnegative as nonnegative  # noqa: F401
from .bounds import positive as positive  # noqa: F401


def as_real(value):
    """Keep JAX arrays and tracers as they are; make everything else a float64 NumPy array."""
    if isinstance(value, (jax.Array, jax.core.Tracer)):
        return value
    return np.asarray(value, dtype=np.float64)


CORE_NDIM = {"color": 1, "n": 1, "times": 1, "values": 1, "heights": 2}
"""Fields whose unbatched value is a vector; every other field is a scalar."""


def all_finite(tree) -> jax.Array:
    """A traced bool: every leaf of the pytree is finite (True for a tree without leaves)."""
    leaves = [jnp.all(jnp.isfinite(jnp.asarray(leaf))) for leaf in jax.tree_util.tree_leaves(tree)]
    return jnp.all(jnp.stack(leaves)) if leaves else jnp.array(True)


_NAMES: dict = {}
"""Leaf field names by tree structure (flattening with paths is slow; this runs before every solve)."""


def field_names(tree) -> list[tuple[str, object]]:
    """(field name, leaf) pairs of a module pytree's array leaves (the name is the leaf's own field)."""
    leaves, treedef = jax.tree_util.tree_flatten(tree)
    names = _NAMES.get(treedef)
    if names is None:
        paths = jax.tree_util.tree_flatten_with_path(tree)[0]
        names = _NAMES[treedef] = tuple(getattr(path[-1], "name", str(path[-1])) for path, _ in paths)
    return list(zip(names, leaves))


def is_concrete(x) -> bool:
    return not isinstance(x, jax.core.Tracer)


def _fmt(v) -> str:
    v = np.asarray(v)
    return repr(v.item()) if v.ndim == 0 else np.array2string(v, threshold=8)


def check_concrete(owner: str, module, bounds: tuple[Bound, ...], *, scalar_only: bool):
    """Raise ValueError for the first violated bound, using NumPy on concrete values.

    With `scalar_only`, bounds that involve a batched (ndim > 0 beyond the
    field's own shape) or traced value are skipped: those are checked per
    element inside the solve.
    """
    # Each value is read once; a 0-d one becomes a Python float, so that the common
    # all-scalar wheel is checked with float comparisons, not NumPy calls (this runs
    # before every `simulate`).
    values = {}
    for name in dict.fromkeys(f for b in bounds for f in b.fields):
        value = getattr(module, name)
        if not is_concrete(value):
            continue
        a = np.asarray(value, dtype=np.float64)
        a = a.item() if a.ndim == 0 else a
        if not (math.isfinite(a) if isinstance(a, float) else np.all(np.isfinite(a))):
            raise ValueError(f"{owner}.{name} = {_fmt(value)}: must be finite")
        values[name] = a
    for bound in bounds:
        if not all(f in values for f in bound.fields):
            continue
        arrays = [values[f] for f in bound.fields]
        if scalar_only and any(np.ndim(a) > CORE_NDIM.get(f, 0) for f, a in zip(bound.fields, arrays)):
            continue
        ok = bound.test(np, *arrays)
        if not (ok is True or np.all(ok)):
            shown = ", ".join(f"{f} = {_fmt(a)}" for f, a in zip(bound.fields, arrays))
            raise ValueError(f"{owner}: {shown} violates {bound.allowed}")


def traced_valid(module, bounds: tuple[Bound, ...]) -> jax.Array:
    """True where every bound holds and every value is finite (works under jit/vmap)."""
    ok = jnp.array(True)
    for name in dict.fromkeys(f for b in bounds for f in b.fields):
        ok = ok & jnp.all(jnp.isfinite(jnp.asarray(getattr(module, name))))
    for bound in bounds:
        values = [jnp.asarray(getattr(module, f)) for f in bound.fields]
        ok = ok & jnp.all(bound.test(jnp, *values))
    return ok

"""Small dense linear algebra inside solve loops: the one place that chooses how it is computed.

On XLA:CPU's legacy runtime (`jaxwheel.runtime`) every LAPACK custom call (potrf, trsm, getrf)
inside a compiled loop costs 100-300 us, while a plain XLA op costs well under a microsecond.
There the factorisations below are written in `lax` ops: a `fori_loop` over the columns, each
iteration a few vector operations on the whole matrix, so XLA compiles them into the loop and the
compile time does not grow with n. On the thunk runtime and on GPUs the loop's iterations are
dispatched one by one, and LAPACK (cuSOLVER) is the faster one: there these functions call JAX's
own (`jax.scipy.linalg`, `jax.lax.linalg`). Measured in benchmarks/linalg.py (docs/performance.md):

| one solve inside a loop, n = 14 | thunk runtime | legacy runtime |
|---|---|---|
| Cholesky, LAPACK / `fori_loop` | 2.3 / 18 us | 290 / 1.5 us |
| LU with partial pivoting, LAPACK / `fori_loop` | 3.3 / 42 us | 200 / 3.4 us |

Both agree with `numpy.linalg.solve` to a few ulps (tests/test_linalg.py). No model code branches on
the runtime: `in_loop()` is the one switch, read when a program is traced.

Derivatives: `spd_solve` and `solve` are `jax.lax.custom_linear_solve`s, so JAX differentiates the
solution implicitly (dx = A^{-1} (db - dA x)), never through the factorisation's loop. `InLoopLU`
is the same LU as a lineax solver, for diffrax's implicit solvers (`implicit_root_finder`), whose
Newton systems lineax differentiates itself (`solver.implicit_root_finder`).
"""

import math
from typing import Any

import equinox.internal as eqxi
import jax
import jax.numpy as jnp
import lineax as lx
from jax import lax
from jax.flatten_util import ravel_pytree

from ._types import Array, Float, Int


def in_loop() -> bool:
    """Whether the factorisations are written in `lax` ops (XLA:CPU's legacy runtime) rather than LAPACK.

    Read at trace time: the CPU backend on the legacy runtime (`jaxwheel.runtime.cpu_runtime`).
    """
    from .runtime import cpu_runtime

    return jax.default_backend() == "cpu" and cpu_runtime() == "legacy"


# ---------------------------------------------------------------------------- the lax factorisations
UNROLL_MAX = 8
"""Loops over at most this many columns are unrolled in Python (static indices, which XLA folds into
the surrounding fusions); longer ones are a `lax.fori_loop`, whose program does not grow with n.
Measured on the quarter car (n = 3) on the legacy runtime: a `fori_loop` per solve made a step 3.7x dearer."""


def _columns(n: int, body, init):
    """`lax.fori_loop(0, n, body, init)`, unrolled for n <= UNROLL_MAX."""
    if n > UNROLL_MAX:
        return lax.fori_loop(0, n, body, init)
    for i in range(n):
        init = body(i, init)
    return init


def _cholesky_loop(a: Float[Array, "n n"]) -> Float[Array, "n n"]:
    """Lower Cholesky factor by columns (left-looking): L[:, j] from A[:, j] - L L[j, :]^T."""
    a = jnp.asarray(a)
    n = a.shape[-1]
    idx = jnp.arange(n)

    def column(j, low):
        v = a[:, j] - low @ low[j, :]  # columns >= j of `low` are still zero
        d = jnp.sqrt(v[j])
        return low.at[:, j].set(jnp.where(idx > j, v / d, jnp.where(idx == j, d, 0.0)))

    return _columns(n, column, jnp.zeros_like(a))


def _lower_solve(low, b, *, unit: bool):
    """x with L x = b for a lower-triangular L (forward substitution)."""
    b = jnp.asarray(b)
    n = low.shape[-1]

    def row(i, x):
        r = b[i] - low[i, :] @ x  # entries >= i of x are still zero
        return x.at[i].set(r if unit else r / low[i, i])

    return _columns(n, row, jnp.zeros_like(b))


def _upper_solve(up, b, *, unit: bool = False):
    """x with U x = b for an upper-triangular U (back substitution)."""
    b = jnp.asarray(b)
    n = up.shape[-1]

    def row(k, x):
        i = n - 1 - k
        r = b[i] - up[i, :] @ x  # entries <= i of x are still zero
        return x.at[i].set(r if unit else r / up[i, i])

    return _columns(n, row, jnp.zeros_like(b))


def _lu_loop(a: Float[Array, "n n"]) -> tuple[Float[Array, "n n"], Int[Array, " n"]]:
    """(lu, perm) with a[perm] = L U (L unit lower, U upper, packed in lu): right-looking, row pivoting."""
    a = jnp.asarray(a)
    n = a.shape[-1]
    idx = jnp.arange(n)

    def column(k, carry):
        lu, perm = carry
        p = jnp.argmax(jnp.where(idx >= k, jnp.abs(lu[:, k]), -1.0))
        row_k, row_p = lu[k], lu[p]
        lu = lu.at[k].set(row_p).at[p].set(row_k)
        perm_k, perm_p = perm[k], perm[p]
        perm = perm.at[k].set(perm_p).at[p].set(perm_k)
        mult = jnp.where(idx > k, lu[:, k] / lu[k, k], 0.0)
        lu = lu - jnp.outer(mult, jnp.where(idx > k, lu[k], 0.0))
        return lu.at[:, k].set(jnp.where(idx > k, mult, lu[:, k])), perm

    return _columns(n, column, (a, idx))


# ---------------------------------------------------------------------------- the public functions
def cholesky(a: Float[Array, "n n"]) -> Float[Array, "n n"]:
    """The lower Cholesky factor of a symmetric positive definite matrix (not differentiable: use `spd_solve`)."""
    return _cholesky_loop(a) if in_loop() else jnp.linalg.cholesky(a)


def cholesky_substitute(low: Float[Array, "n n"], b: Float[Array, " n"]) -> Float[Array, " n"]:
    """x with L L^T x = b, from `cholesky`'s factor L."""
    if in_loop():
        return _upper_solve(low.T, _lower_solve(low, b, unit=False))
    return jax.scipy.linalg.cho_solve((low, True), b)


def spd_solve(a: Float[Array, "n n"], b: Float[Array, " n"]) -> Float[Array, " n"]:
    """x with a x = b for a symmetric positive definite `a` (Cholesky), differentiable in `a` and `b`."""
    low = lax.stop_gradient(cholesky(a))
    return lax.custom_linear_solve(lambda x: a @ x, b, solve=lambda _, r: cholesky_substitute(low, r), symmetric=True)


def lu_factor(a: Float[Array, "n n"]) -> tuple[Float[Array, "n n"], Int[Array, " n"]]:
    """(lu, perm): a[perm] = L U with L unit lower and U upper triangular, packed in lu (partial pivoting)."""
    if in_loop():
        return _lu_loop(a)
    lu, _, perm = lax.linalg.lu(a)
    return lu, perm


def lu_substitute(
    factors: tuple[Float[Array, "n n"], Int[Array, " n"]], b: Float[Array, " n"], *, transpose: bool = False
) -> Float[Array, " n"]:
    """x with a x = b (or a^T x = b with `transpose`) from `lu_factor`'s factors of a."""
    lu, perm = factors
    b = jnp.asarray(b)
    if not in_loop():
        solve = jax.scipy.linalg.solve_triangular
        if not transpose:
            return solve(lu, solve(lu, b[perm], lower=True, unit_diagonal=True), lower=False)
        w = solve(lu, solve(lu, b, trans=1, lower=False), trans=1, lower=True, unit_diagonal=True)
        return jnp.zeros_like(w).at[perm].set(w)
    if not transpose:  # L U x = b[perm]
        return _upper_solve(lu, _lower_solve(lu, b[perm], unit=True))
    # a^T = U^T L^T P: U^T z = b, L^T w = z, x[perm] = w
    w = _upper_solve(lu.T, _lower_solve(lu.T, b, unit=False), unit=True)
    return jnp.zeros_like(w).at[perm].set(w)


def solve(a: Float[Array, "n n"], b: Float[Array, " n"]) -> Float[Array, " n"]:
    """x with a x = b for a square nonsingular `a` (LU with partial pivoting), differentiable in `a` and `b`."""
    factors = lax.stop_gradient(lu_factor(a))
    return lax.custom_linear_solve(
        lambda x: a @ x,
        b,
        solve=lambda _, r: lu_substitute(factors, r),
        transpose_solve=lambda _, r: lu_substitute(factors, r, transpose=True),
    )


# ---------------------------------------------------------------------------- lineax
def _layout(structure) -> eqxi.Static:
    """A pytree of ShapeDtypeStructs as static data (tree structure, shapes and dtypes: hashable)."""
    leaves, tree = jax.tree_util.tree_flatten(structure)
    return eqxi.Static((tree, tuple((tuple(x.shape), jnp.dtype(x.dtype)) for x in leaves)))


def _unravel(layout: eqxi.Static, flat):
    tree, leaves = layout.value
    parts, start = [], 0
    for shape, dtype in leaves:
        size = math.prod(shape)
        parts.append(flat[start : start + size].reshape(shape).astype(dtype))
        start += size
    return jax.tree_util.tree_unflatten(tree, parts)


class InLoopLU(lx.AbstractLinearSolver):
    """lineax's `LU` with `lu_factor` / `lu_substitute`: in `lax` ops on the legacy runtime, LAPACK elsewhere.

    For square nonsingular operators (an implicit solver's Newton matrix, `solver.implicit_root_finder`).
    """

    def init(self, operator: lx.AbstractLinearOperator, options: dict[str, Any]):
        del options
        if operator.in_size() != operator.out_size():
            raise ValueError("InLoopLU: the operator must be square")
        factors = lu_factor(operator.as_matrix())
        return factors, (_layout(operator.in_structure()), _layout(operator.out_structure())), eqxi.Static(False)

    def compute(self, state, vector, options: dict[str, Any]):
        del options
        factors, (solution_layout, _), transposed = state
        flat, _ = ravel_pytree(vector)
        x = lu_substitute(factors, flat, transpose=transposed.value)
        return _unravel(solution_layout, x), lx.RESULTS.successful, {}

    def transpose(self, state, options: dict[str, Any]):
        factors, (in_layout, out_layout), transposed = state
        return (factors, (out_layout, in_layout), eqxi.Static(not transposed.value)), {}

    def conj(self, state, options: dict[str, Any]):
        (lu, perm), layouts, transposed = state
        return ((lu.conj(), perm), layouts, transposed), {}

    def assume_full_rank(self):
        return True

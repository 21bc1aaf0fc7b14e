"""jaxwheel.linalg against NumPy: both of its paths (lax loops and LAPACK) in this process, whatever its runtime.

`in_loop()` picks one path by runtime; the tests force each in turn (monkeypatching the switch before
tracing), so the legacy path is checked on the default runtime too. Matrices: random SPD and general
ones of the sizes that occur (a quarter car's 3, a car's 14 speeds, a wheel's 13 states, a car's 33),
and the loop bound beside the unrolled one (`UNROLL_MAX`)."""

import jax
import jax.numpy as jnp
import lineax as lx
import numpy as np
import pytest

from jaxwheel import linalg
from jaxwheel.runtime import cpu_runtime

SIZES = [3, linalg.UNROLL_MAX + 1, 14, 33]


@pytest.fixture(params=[True, False], ids=["loop", "lapack"])
def path(request, monkeypatch):
    monkeypatch.setattr(linalg, "in_loop", lambda: request.param)
    return request.param


def _spd(n, seed=0):
    rng = np.random.default_rng(seed)
    x = rng.standard_normal((n, n))
    return x @ x.T + n * np.eye(n), rng.standard_normal(n)


def _general(n, seed=1):
    rng = np.random.default_rng(seed)
    return rng.standard_normal((n, n)) + 0.5 * np.eye(n), rng.standard_normal(n)


@pytest.mark.parametrize("n", SIZES)
def test_solves_match_numpy(path, n):
    a, b = _spd(n)
    cond = np.linalg.cond(a)
    want = np.linalg.solve(a, b)
    got = np.asarray(jax.jit(linalg.spd_solve)(a, b))
    assert np.max(np.abs(got - want)) <= 20 * cond * np.finfo(float).eps * np.max(np.abs(want))
    low = np.asarray(jax.jit(linalg.cholesky)(a))
    np.testing.assert_allclose(np.tril(low), low, rtol=0, atol=0)  # lower triangular
    np.testing.assert_allclose(low @ low.T, a, rtol=0, atol=1e-13 * np.max(np.abs(a)))

    g, b = _general(n)
    cond = np.linalg.cond(g)
    for transpose, m in ((False, g), (True, g.T)):
        want = np.linalg.solve(m, b)
        got = np.asarray(jax.jit(lambda g, b: linalg.lu_substitute(linalg.lu_factor(g), b, transpose=transpose))(g, b))
        assert np.max(np.abs(got - want)) <= 50 * cond * np.finfo(float).eps * np.max(np.abs(want)), transpose
    lu, perm = (np.asarray(x) for x in jax.jit(linalg.lu_factor)(g))
    low, up = np.tril(lu, -1) + np.eye(n), np.triu(lu)
    np.testing.assert_allclose(low @ up, g[perm], rtol=0, atol=1e-13 * np.max(np.abs(g)))
    assert np.all(np.abs(low) <= 1.0 + 1e-15)  # partial pivoting: no multiplier above 1


def test_pivoting_solves_a_matrix_with_a_zero_leading_entry(path):
    g = np.array([[0.0, 2.0, 1.0], [1.0, 1.0, 0.0], [3.0, 0.0, 1.0]])
    b = np.array([1.0, 2.0, 3.0])
    np.testing.assert_allclose(jax.jit(linalg.solve)(g, b), np.linalg.solve(g, b), rtol=1e-14)


@pytest.mark.parametrize("n", [3, 14])
def test_derivatives_are_the_implicit_ones(path, n):
    """d x / d(a, b) of x = a^-1 b: -a^-1 (da) x + a^-1 db, against the same through jnp.linalg.solve."""
    if not path and cpu_runtime() == "legacy":
        # measured: LAPACK's path differentiated on jaxlib 0.6.2's legacy runtime is off by 0.19 (n = 3), while
        # its solutions are right; jaxwheel.linalg never takes that path there (in_loop() is True)
        pytest.skip("LAPACK's derivative path is wrong on the legacy runtime, which takes the loop path")
    a, b = _spd(n)
    g, _ = _general(n)
    for solve, m, ref in ((linalg.spd_solve, a, jnp.linalg.solve), (linalg.solve, g, jnp.linalg.solve)):
        if solve is linalg.spd_solve:  # a symmetric perturbation keeps a SPD
            fn = lambda m, b, s=solve: s(0.5 * (m + m.T), b)  # noqa: E731
            fr = lambda m, b: ref(0.5 * (m + m.T), b)  # noqa: E731
        else:
            fn, fr = solve, ref
        loss = lambda f: lambda m, b: jnp.sum(jnp.sin(f(m, b)))  # noqa: E731
        got = jax.grad(loss(fn), argnums=(0, 1))(m, b)
        want = jax.grad(loss(fr), argnums=(0, 1))(m, b)
        for x, y in zip(got, want):
            np.testing.assert_allclose(x, y, rtol=0, atol=1e-12 * np.max(np.abs(y)))
        jf = jax.jacfwd(fn)(m, b)
        np.testing.assert_allclose(jf, jax.jacfwd(fr)(m, b), rtol=0, atol=1e-12 * np.max(np.abs(jf)))


def test_in_loop_lu_is_a_lineax_solver(path):
    """lineax.linear_solve with InLoopLU: the solution, the transposed operator's, and the gradient
    with respect to the operator (lineax's own rule, which calls `transpose`)."""
    g, b = _general(13)
    op = lx.MatrixLinearOperator(jnp.asarray(g))
    sol = lx.linear_solve(op, jnp.asarray(b), linalg.InLoopLU())
    np.testing.assert_allclose(sol.value, np.linalg.solve(g, b), rtol=1e-12)
    sol = lx.linear_solve(op.T, jnp.asarray(b), linalg.InLoopLU())
    np.testing.assert_allclose(sol.value, np.linalg.solve(g.T, b), rtol=1e-12)

    def loss(m, solver):
        return jnp.sum(lx.linear_solve(lx.MatrixLinearOperator(m), jnp.asarray(b), solver).value ** 2)

    np.testing.assert_allclose(
        jax.grad(loss)(jnp.asarray(g), linalg.InLoopLU()), jax.grad(loss)(jnp.asarray(g), lx.LU()), rtol=1e-10
    )
    with pytest.raises(ValueError, match="square"):
        linalg.InLoopLU().init(lx.MatrixLinearOperator(jnp.ones((3, 2))), {})


def test_the_loop_path_has_no_lapack_call():
    """What the module is for: on the loop path the compiled program calls no LAPACK kernel."""
    a, b = _spd(14)
    g, _ = _general(14)
    original = linalg.in_loop
    try:
        linalg.in_loop = lambda: True
        text = jax.jit(lambda a, g, b: (linalg.spd_solve(a, b), linalg.solve(g, b))).lower(a, g, b).as_text()
    finally:
        linalg.in_loop = original
    assert "lapack" not in text.lower() and "custom_call" not in text

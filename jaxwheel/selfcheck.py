"""The legacy runtime's self-check: known answers computed once per process, before its first solve.

jaxlib 0.6.2's legacy CPU runtime got a one-column triangular solve wrong (`runtime.apply_legacy_fixes`);
this module checks, on the runtime in use, that the computations jaxwheel's solves are built from give their
known answers. A module of its own because it uses `jaxwheel.linalg`, which reads `jaxwheel.runtime`.
"""

import concurrent.futures

from .runtime import LEGACY_FLAG, OPT_IN, apply_legacy_fixes, cpu_runtime

SELF_CHECK_TOLERANCE = 1e-10
"""The largest error any known answer of `known_answer_errors` may have (they are exact to ~1e-15)."""

_self_checked = False


def known_answer_errors() -> dict[str, float]:
    """The largest error of each known-answer computation on this process's runtime, compiled as two small
    programs: a one-column triangular solve (what jaxlib 0.6.2's legacy runtime got wrong), then LAPACK's
    Cholesky and LU solves, `jaxwheel.linalg`'s, and 100 Tsit5 steps of y' = [[-1/2, 2], [-2, -1/2]] y
    from (1, 0) over 1 s, whose solution is e^(-t/2) (cos 2t, -sin 2t). Starts JAX."""
    import diffrax
    import jax
    import jax.numpy as jnp
    import numpy as np

    from .linalg import solve, spd_solve

    rng = np.random.default_rng(29)
    m = rng.standard_normal((5, 5)) + 5 * np.eye(5)
    low, spd, b = np.tril(m), m @ m.T, rng.standard_normal(5)
    field = np.array([[-0.5, 2.0], [-2.0, -0.5]])

    def program(low, spd, gen, b, field):
        term = diffrax.ODETerm(lambda t, y, args: field @ y)
        tsit5 = diffrax.Tsit5()
        y0 = jnp.array([1.0, 0.0])
        state = tsit5.init(term, 0.0, 0.01, y0, None)

        def step(i, carry):
            y, state = carry
            y, _, _, state, _ = tsit5.step(term, i * 0.01, (i + 1) * 0.01, y, None, state, False)
            return y, state

        return dict(
            lapack_cholesky=jax.scipy.linalg.cho_solve(jax.scipy.linalg.cho_factor(spd), b),
            lapack_lu=jnp.linalg.solve(gen, b),
            jaxwheel_cholesky=spd_solve(spd, b),
            jaxwheel_lu=solve(gen, b),
            tsit5=jax.lax.fori_loop(0, 100, step, (y0, state))[0],
        )

    got = jax.jit(program)(low, spd, m, b, field)
    # a program of its own: inside the larger one XLA lays the solve out differently and the error does not show
    got["triangular_solve"] = jax.jit(lambda low, b: jax.scipy.linalg.solve_triangular(low, b, lower=True))(low, b)
    want = dict(
        triangular_solve=np.linalg.solve(low, b),
        lapack_cholesky=np.linalg.solve(spd, b),
        lapack_lu=np.linalg.solve(m, b),
        jaxwheel_cholesky=np.linalg.solve(spd, b),
        jaxwheel_lu=np.linalg.solve(m, b),
        tsit5=np.exp(-0.5) * np.array([np.cos(2.0), -np.sin(2.0)]),
    )
    return {k: float(np.max(np.abs(np.asarray(got[k]) - want[k]))) for k in want}


def self_check() -> None:
    """Once per process, before the first solve on XLA:CPU's legacy runtime: `apply_legacy_fixes`, then
    `known_answer_errors` (nothing on another runtime or backend).

    **Raises:** `RuntimeError` naming the wrong computations and the way out (the default runtime). JAX's
    backend has started by then, and XLA reads its runtime flag only when it starts, so the process cannot
    change runtime any more.
    """
    global _self_checked
    import jax

    if _self_checked or jax.default_backend() != "cpu" or cpu_runtime() != "legacy":
        return
    _self_checked = True
    apply_legacy_fixes()
    # on a thread of its own: the first solve may be traced inside a caller's jit (a sweep chunk's program), and
    # JAX's trace state is per thread, so the known answers are computed, not staged into that trace
    with concurrent.futures.ThreadPoolExecutor(1) as pool:
        errors = pool.submit(known_answer_errors).result()
    wrong = {k: e for k, e in errors.items() if not e <= SELF_CHECK_TOLERANCE}
    if wrong:
        listed = ", ".join(f"{k} (error {e:.2g})" for k, e in wrong.items())
        raise RuntimeError(
            f"jaxwheel: XLA:CPU's legacy runtime computes wrong answers in this process: {listed}. "
            f"Run on the default runtime: set XLA_FLAGS=--xla_cpu_use_thunk_runtime=true (or drop {LEGACY_FLAG} "
            f"and {OPT_IN})"
        )

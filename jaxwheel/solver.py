"""The default ODE solver: diffrax's Tsit5 with its Runge-Kutta stages unrolled.

`diffrax.Tsit5` runs its seven stages in a while loop over a (7, n) stage buffer
that it contracts with the Butcher tableau at every stage. For the wheel's
12-13 scalar states that loop, not arithmetic, dominates a step: under `vmap` it
cost about 1 000 of 1 170 ns per element and step (see docs/performance.md).
`UnrolledTsit5` takes the same step with the stages written out: no stage loop, no stage buffer,
one small contraction per stage.

Everything else is diffrax's: the tableau (`diffrax.Tsit5.tableau`), the dense
interpolation (`diffrax.Tsit5.interpolation_cls`), and `diffrax.diffeqsolve`
with its step-size controller, SaveAt, events and adjoints, which only see an
`AbstractAdaptiveSolver`. Each stage's combination is the same contraction as
diffrax's, so a step rounds exactly as diffrax.Tsit5's does (tests/test_solver.py
checks the accepted steps, solutions and gradients against `diffrax.Tsit5`).
"""

from collections.abc import Callable
from typing import ClassVar

import diffrax
import equinox.internal as eqxi
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx

from .linalg import InLoopLU

_TABLEAU = diffrax.Tsit5.tableau
_A = tuple(np.asarray(row) for row in _TABLEAU.a_lower)
_C = tuple(float(c) for c in _TABLEAU.c)
_B_ERROR = np.asarray(_TABLEAU.b_error)
# Tsit5 is FSAL and "solution as last stage": the seventh stage is evaluated at y1,
# which is b_sol's combination of the first six, and becomes the next step's first.
assert np.all(np.asarray(_TABLEAU.b_sol[:-1]) == np.asarray(_TABLEAU.a_lower[-1]))
assert _TABLEAU.b_sol[-1] == 0 and _TABLEAU.fsal


def _dot(coefficients, ks):
    """sum_j coefficients[j] * ks[j] for each leaf, as diffrax's tableau contraction computes it.

    The same `tensordot` (at HIGHEST precision) as diffrax's `vector_tree_dot`, so the
    stages, the solution and the error estimate round exactly as diffrax.Tsit5's do and
    the step-size controller takes the same decisions.
    """
    a = np.asarray(coefficients)
    return jax.tree_util.tree_map(
        lambda *k: jnp.tensordot(a, jnp.stack(k), axes=1, precision=jax.lax.Precision.HIGHEST), *ks[: len(a)]
    )


class UnrolledTsit5(diffrax.AbstractAdaptiveSolver):
    """Tsitouras' 5(4) method, as `diffrax.Tsit5`, with its stages unrolled.

    A drop-in replacement for `diffrax.Tsit5()` in `diffrax.diffeqsolve`
    (`solver="unrolled_tsit5"`). It is not jaxwheel's default: measured in one
    process on this project's 2-core machine it is faster for one forward run
    (3.7 vs 4.9 ms on the sliding launch) but slower on lockstep batches (3 489 vs
    4 379 sims/s at 4 096 elements: with every parameter batched, diffrax's stage
    loop is not the bottleneck) and for gradients (reverse mode 15x vs 6.6x a
    forward run, compile 46 vs 17 s: six inlined copies of the vector field and
    its transpose). See docs/performance.md.
    """

    term_structure: ClassVar = diffrax.AbstractTerm
    interpolation_cls: ClassVar[Callable[..., diffrax.AbstractLocalInterpolation]] = diffrax.Tsit5.interpolation_cls

    def order(self, terms):
        return 5

    def init(self, terms, t0, t1, y0, args):
        # (first step, f0): as diffrax's FSAL solvers, the first stage is evaluated in the first step.
        return jnp.array(True), jax.tree_util.tree_map(jnp.zeros_like, y0)

    def func(self, terms, t0, y0, args):
        return terms.vf(t0, y0, args)

    def step(self, terms, t0, t1, y0, args, solver_state, made_jump):
        first_step, f0 = solver_state
        control = terms.contr(t0, t1)
        dt = t1 - t0
        # Re-evaluate the first stage only where it is not carried over (first step,
        # or a jump in the vector field at t0). Under vmap the branch is taken when
        # any element needs it, as in diffrax, so a batch does not pay it every step.
        needs_f0 = first_step | made_jump
        f0 = jax.lax.cond(
            eqxi.unvmap_any(needs_f0),
            lambda: jax.tree_util.tree_map(lambda a, b: jnp.where(needs_f0, a, b), terms.vf(t0, y0, args), f0),
            lambda: f0,
        )
        ks = [terms.prod(f0, control)]
        f = f0
        for c, a_row in zip(_C, _A):
            y_i = jax.tree_util.tree_map(jnp.add, y0, _dot(a_row, ks))
            t_i = t1 if c == 1.0 else t0 + c * dt
            f = terms.vf(t_i, y_i, args)
            ks.append(terms.prod(f, control))
        y1 = y_i  # the last stage is evaluated at the solution (b_sol == last tableau row)
        y_error = _dot(_B_ERROR, ks)
        dense_info = dict(y0=y0, y1=y1, k=jax.tree_util.tree_map(lambda *k: jnp.stack(k), *ks))
        return y1, y_error, dense_info, (jnp.array(False), f), diffrax.RESULTS.successful


def implicit_root_finder() -> optx.AbstractRootFinder:
    """The Newton (chord) iteration of every implicit and IMEX solver here: diffrax's default
    (`VeryChord` at the step-size controller's tolerances), with its Newton systems solved by
    `jaxwheel.linalg.InLoopLU` (no LAPACK call inside the solve loop on XLA:CPU's legacy runtime)."""
    return diffrax.with_stepsize_controller_tols(diffrax.VeryChord)(linear_solver=InLoopLU())


STIFF_SOLVER = diffrax.Kvaerno5(root_finder=implicit_root_finder())
"""`solver="stiff"`: diffrax's L-stable ESDIRK method. Near rolling the slip law acts as
a stiff damper (slip decays at g (1.5 mu_A / vAdhesion)(1 + m r^2 / I_axis) per second),
which caps an explicit step at a few times the inverse of that rate; an implicit
method steps over it."""

AUTO_STIFF_STEPS = 4096.0
"""`solver="auto"` takes the stiff solver where `batching.expected_cost` estimates more
explicit steps than this (XLA:CPU's thunk runtime, and GPUs)."""

AUTO_STIFF_STEPS_LEGACY = 8192.0
"""The same on XLA:CPU's legacy runtime. There a Tsit5 step of the wheel costs about 1.2 us of CPU time
and a Kvaerno5 step 23-34 us (its Newton systems solved by `jaxwheel.linalg` inside the loop; it was
1.3 ms with LAPACK's calls): 20-30 Tsit5 steps, against 10-14 on the thunk runtime, hence twice the
thunk threshold (measured 2026-12-22, docs/performance.md)."""


def auto_stiff_steps() -> float:
    """The `solver="auto"` threshold for the runtime this process's solves run on."""
    import jax

    from .runtime import cpu_runtime

    if jax.default_backend() == "cpu" and cpu_runtime() == "legacy":
        return AUTO_STIFF_STEPS_LEGACY
    return AUTO_STIFF_STEPS


SOLVER_NAMES = ("tsit5", "unrolled_tsit5", "stiff", "kvaerno5", "auto")
"""Names accepted for `solver=` and the config's [solver] method: the default
(`diffrax.Tsit5`), `UnrolledTsit5`, the stiff solver (`kvaerno5` is the same), and
`auto`, which chooses per element between the default and the stiff one."""


DEFAULT_SOLVER = diffrax.Tsit5()
"""The solver used when none is given. `UnrolledTsit5` ("unrolled_tsit5") takes bitwise
the same steps but measured slower on batches and gradients (docs/performance.md)."""


def check_solver(solver) -> None:
    """ValueError unless `solver` is None, a diffrax solver or one of `SOLVER_NAMES`."""
    if (
        isinstance(solver, str)
        and solver in SOLVER_NAMES
        or solver is None
        or isinstance(solver, diffrax.AbstractSolver)
    ):
        return
    raise ValueError(f"solver = {solver!r}: must be a diffrax solver or one of {', '.join(map(repr, SOLVER_NAMES))}")


def named_solver(name: str) -> diffrax.AbstractSolver:
    """The solver a name of `SOLVER_NAMES` stands for (not "auto", which is decided per element)."""
    if name == "unrolled_tsit5":
        return UnrolledTsit5()
    if name == "tsit5":
        return diffrax.Tsit5()
    if name in ("stiff", "kvaerno5"):
        return STIFF_SOLVER
    raise ValueError(f"solver = {name!r}: must be a diffrax solver or one of {', '.join(map(repr, SOLVER_NAMES))}")


def resolve_solver(solver) -> diffrax.AbstractSolver:
    """The diffrax solver for a `solver=` argument: None is `DEFAULT_SOLVER`, a name is `named_solver`'s."""
    check_solver(solver)
    if solver is None:
        return DEFAULT_SOLVER
    return named_solver(solver) if isinstance(solver, str) else solver

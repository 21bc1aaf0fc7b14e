"""UnrolledTsit5 ("unrolled_tsit5") against diffrax.Tsit5 (the default and reference) on the core scenarios.

The two take the same step algebraically; only the order of floating-point sums
differs. So at rtol 1e-10 they must accept the same steps (within one) and agree
to 1e-12 relative, in forward runs and in forward- and reverse-mode gradients.
"""

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxwheel as jw
from jaxwheel.dynamics import pack, vector_field
from jaxwheel.runtime import cpu_runtime, jaxlib_version
from jaxwheel.solver import UnrolledTsit5

from conftest import grid
from test_simulate import tilted_spinning_state

TOL = 1e-10
SOLVERS = {"unrolled": UnrolledTsit5(), "diffrax": diffrax.Tsit5()}

FUSED = jax.default_backend() == "cpu" and (cpu_runtime() == "legacy" or (jaxlib_version() or (0,)) < (0, 7, 2))
"""Whether XLA compiles the two formulations into kernels that round differently. On the legacy
runtime a whole step is one LLVM function, and jaxlib 0.6.2's thunk runtime fuses the stages'
contractions too; either contracts the two formulations' multiply-adds into fused ones
differently, so their round-off differs a few times more (measured on the legacy runtime:
3.4e-12 relative in the elastic contact's pen where a few-ulp nudge changes nothing, 2.8e-6 in
the tilted roll's f_n, 1.7e-6 in the reference gradient's own spread). The thunk runtime of
jaxlib 0.7.2 and later runs each contraction as its own kernel: bitwise, below 1e-12 and 1e-6."""
FLOOR = 1e-11 if FUSED else 1e-12
"""Relative agreement that round-off alone can spoil."""
CAP = 1e-5 if FUSED else 1e-6
"""Relative differences still far below the physics' scales."""


def rel(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def scenarios(wheel):
    return {
        # Multibody.jl's slip wheel in world: set down spinning, slips, then rolls
        "spin_down": jw.initial_state(wheel, x=0.2, z=0.2, der_angles=(0, 25, 0.1)),
        # sliding launch: thrown forward without spin, friction spins it up
        "launch": jw.initial_state(wheel, vx=5.0),
        # leaning, spinning and turning: every term of the contact frame is active
        "tilted": tilted_spinning_state(wheel),
    }


def test_one_step_is_bitwise_diffrax_tsit5(reference_wheel):
    """From the same state, one step gives exactly diffrax.Tsit5's solution and error estimate.

    Bitwise where each stage's contraction runs as its own kernel (the thunk runtime of jaxlib
    0.7.2 and later). Where XLA fuses the step (`FUSED`: the legacy runtime, and jaxlib 0.6.2),
    LLVM contracts the two
    formulations' multiply-adds differently: there the solution agrees to a few ulp and the
    error estimate (about 1e-20 here, against atol 1e-8) to 1e-15 |y|, far below anything the
    step-size controller can see (the next tests check that it takes the same steps)."""
    bitwise = not FUSED
    term = diffrax.ODETerm(vector_field)
    states = [pack(reference_wheel, s0) for s0 in scenarios(reference_wheel).values()]

    def step(solver, y0, dt):
        state = solver.init(term, 0.0, dt, y0, reference_wheel)
        return solver.step(term, 0.0, dt, y0, reference_wheel, state, False)[:2]

    for y0 in states:
        for dt in (1e-4, 3e-3):
            a = jax.jit(lambda y: step(SOLVERS["unrolled"], y, dt))(y0)
            b = jax.jit(lambda y: step(SOLVERS["diffrax"], y, dt))(y0)
            for u, v in zip(a, b):
                if bitwise:
                    np.testing.assert_array_equal(np.asarray(u), np.asarray(v))
                else:
                    np.testing.assert_allclose(
                        np.asarray(u), np.asarray(v), rtol=0, atol=1e-15 * float(np.max(np.abs(np.asarray(y0))))
                    )


SLIDING = 0.15
"""[s]: the launch's sliding phase on the plateau mu_S (rolling starts at about 0.25 s)."""


def test_sliding_launch_same_steps_and_solution_as_diffrax_tsit5(reference_wheel):
    """While the wheel slides, the step sizes follow the error estimate, not the stability limit
    of rolling, and the two solvers take the same steps to 1e-12."""
    s0 = scenarios(reference_wheel)["launch"]
    out = {k: jw.simulate(reference_wheel, s0, grid(SLIDING), rtol=TOL, atol=TOL, solver=s) for k, s in SOLVERS.items()}
    a, b = out["unrolled"], out["diffrax"]
    assert a.status == b.status == jw.Status.success
    assert abs(int(a.num_accepted_steps) - int(b.num_accepted_steps)) <= 1
    assert int(a.num_accepted_steps) > 10  # a real adaptive run, not a handful of steps
    assert float(jnp.min(a.v_slip)) > 0.2  # still sliding at the end
    for var in ("x", "w_roll", "f_n", "v_slip_long", "f_long", "energy"):
        assert rel(getattr(a, var), getattr(b, var)) < 1e-12, var


def _nudged(s0, eps=1e-14):
    """The initial state with its velocities changed by a relative eps (a few ulps)."""
    return eqx.tree_at(lambda s: (s.v_0, s.w_0), s0, (np.asarray(s0.v_0) * (1 + eps), np.asarray(s0.w_0) * (1 + eps)))


@pytest.mark.parametrize("name", ["spin_down", "launch", "tilted"])
def test_roundoff_sensitive_scenarios_agree_as_closely_as_tsit5_with_itself(reference_wheel, name):
    """Rolling wheels sit at Tsit5's stability limit (the slip law is a stiff damper there), where
    accepting or rejecting a step turns on the last bits of the error estimate. There even
    diffrax.Tsit5 answers a few-ulp change of the initial state with a different step sequence, so
    the two solvers agree as closely as the reference agrees with itself, not to 1e-12."""
    s0 = scenarios(reference_wheel)[name]
    run = lambda s, solver: jw.simulate(reference_wheel, s, grid(2.0), rtol=TOL, atol=TOL, solver=solver)
    a, b, b_nudged = run(s0, SOLVERS["unrolled"]), run(s0, SOLVERS["diffrax"]), run(_nudged(s0), SOLVERS["diffrax"])
    assert a.status == b.status == jw.Status.success
    n_b = int(b.num_accepted_steps)
    assert abs(int(a.num_accepted_steps) - n_b) <= max(1, 2 * abs(int(b_nudged.num_accepted_steps) - n_b), n_b // 100)
    for var in ("x", "w_roll", "f_n", "e_axis_0"):
        own = rel(getattr(b_nudged, var), getattr(b, var))
        assert rel(getattr(a, var), getattr(b, var)) < max(10 * own, FLOOR), var
        assert rel(getattr(a, var), getattr(b, var)) < CAP, var  # far below the physics' scales


def test_elastic_contact_same_as_diffrax_tsit5():
    wheel = jw.SlippingWheel(jw.SlipWheelJoint(elastic_contact=True, c_z=1e5, d_z=300.0), jw.WheelBody(m=2.0))
    s0 = jw.initial_state(wheel, y="static", vx=5.0)
    run = lambda s, solver: jw.simulate(wheel, s, grid(SLIDING), rtol=TOL, atol=TOL, solver=solver)
    a, b, b_nudged = run(s0, SOLVERS["unrolled"]), run(s0, SOLVERS["diffrax"]), run(_nudged(s0), SOLVERS["diffrax"])
    assert a.status == b.status == jw.Status.success
    assert abs(int(a.num_accepted_steps) - int(b.num_accepted_steps)) <= 1
    for var in ("x", "y", "pen", "f_n", "w_roll"):
        own = rel(getattr(b_nudged, var), getattr(b, var))
        assert rel(getattr(a, var), getattr(b, var)) < max(10 * own, FLOOR), var


NAMES = ("mu_A", "mu_S", "sAdhesion", "sSlide")
P0 = np.array([0.95, 0.6, 0.04, 0.12])


def _loss(solver, adjoint):
    def loss(p, eps):
        wheel = jw.SlippingWheel(
            jw.SlipWheelJoint(**dict(zip(NAMES, p))), jw.WheelBody(m=2.0, I_axis=0.06, I_long=0.12)
        )
        s0 = jw.initial_state(wheel, vx=5.0 * (1 + eps))  # the sliding launch
        tr = jw.simulate(
            wheel, s0, grid(0.3), rtol=TOL, atol=TOL, solver=solver, adjoint=adjoint, outputs=("x", "w_roll")
        )
        return jnp.mean(tr.x**2) + 0.01 * jnp.mean(tr.w_roll**2)

    return loss


@pytest.mark.parametrize("mode", ["forward", "reverse"])
def test_gradients_same_as_diffrax_tsit5(mode):
    """Gradients through the adaptive solve also differentiate the step sizes, which come from
    the error estimate, a difference of nearly equal stages: its derivative carries the
    round-off of the step. So the two solvers' gradients agree as closely as diffrax.Tsit5's
    own gradient agrees with itself after a few-ulp change of the initial state."""
    # one compiled gradient per solver: the nudge `eps` is an argument, so the nudged run reuses the program
    if mode == "forward":
        g = {k: jax.jit(jax.jacfwd(_loss(s, diffrax.ForwardMode()))) for k, s in SOLVERS.items()}
    else:
        g = {k: jax.jit(jax.grad(_loss(s, diffrax.RecursiveCheckpointAdjoint()))) for k, s in SOLVERS.items()}
    a, b, b_nudged = (np.asarray(x) for x in (g["unrolled"](P0, 0.0), g["diffrax"](P0, 0.0), g["diffrax"](P0, 1e-14)))
    assert np.all(np.isfinite(a)) and np.all(np.abs(a) > 0)  # every parameter acts on this loss
    own = np.max(np.abs(b_nudged - b) / np.abs(b))
    assert 0 < own < CAP  # the reference's own spread: small, but far above 1e-12
    assert np.max(np.abs(a - b) / np.abs(b)) < 10 * own


def test_batched_default_solver_equals_single_runs(reference_wheel):
    """vmapped lockstep solves with the default solver give each element's own trajectory (the
    per-element engine's agreement with lockstep is tests/test_simulate.py's). The tilted roll
    is round-off sensitive (see above): on the thunk runtime the batch and the single runs take
    the same steps to 1e-12; on the legacy one, whose vectorised and scalar code round
    differently, they agree as closely as a single run agrees with itself after a few-ulp nudge."""
    mu_A = np.array([0.7, 0.9, 1.2])
    batch = eqx.tree_at(lambda w: w.joint.mu_A, reference_wheel, mu_A)
    s0 = scenarios(reference_wheel)["tilted"]
    trs = jw.simulate_batch(batch, s0, grid(2.0), rtol=TOL, atol=TOL, engine="vmap")
    for i, mu in enumerate(mu_A):
        wheel = eqx.tree_at(lambda w: w.joint.mu_A, reference_wheel, mu)
        one = jw.simulate(wheel, s0, grid(2.0), rtol=TOL, atol=TOL)
        if not FUSED:
            assert int(trs.num_accepted_steps[i]) == int(one.num_accepted_steps)
            for var in ("x", "z", "w_roll", "f_n"):
                assert rel(getattr(trs, var)[i], getattr(one, var)) < 1e-12, var
            continue
        nudged = jw.simulate(wheel, _nudged(s0), grid(2.0), rtol=TOL, atol=TOL)
        n = int(one.num_accepted_steps)
        spread = abs(int(nudged.num_accepted_steps) - n)
        assert abs(int(trs.num_accepted_steps[i]) - n) <= max(1, 2 * spread, n // 100)
        for var in ("x", "z", "w_roll", "f_n"):
            own = rel(getattr(nudged, var), getattr(one, var))
            assert rel(getattr(trs, var)[i], getattr(one, var)) < max(10 * own, FLOOR), var
            assert rel(getattr(trs, var)[i], getattr(one, var)) < CAP, var


@pytest.mark.parametrize("scenario", ["launch", "slow_roll"])
def test_the_stiff_solver_finishes_in_few_steps_and_agrees_with_tsit5(scenario):
    """Kvaerno5 ("stiff"), with the linear solver and root finder of the installed lineax and
    optimistix, solves the sliding launch (2 s) and a slow, nearly rolling run (20 s, where
    Tsit5 needs thousands of steps at its stability limit) in a few hundred steps to the same
    final state. On jax 0.6.2 with equinox 0.12.2, lineax 0.1.0 and optimistix 0.1.0 both ran
    into max_steps with NaN states; this is the test that would have caught it."""
    wheel = jw.SlippingWheel(jw.SlipWheelJoint(), jw.WheelBody(m=2.0))
    if scenario == "launch":
        s0, t1 = jw.initial_state(wheel, vx=5.0), 2.0
    else:
        s0, t1 = jw.initial_state(wheel, vx=0.2, der_angles=(0.0, -0.2 / 0.3 * 0.9, 0.0)), 20.0
    tol = dict(rtol=1e-8, atol=1e-10)
    stiff = jw.simulate(wheel, s0, grid(t1), solver="stiff", outputs=("x", "w_roll"), **tol)
    explicit = jw.simulate(wheel, s0, grid(t1), outputs=("x", "w_roll"), **tol)
    assert int(stiff.status) == int(explicit.status) == jw.Status.success
    assert int(stiff.num_steps) < 1000
    assert np.all(np.isfinite(np.asarray(stiff.x)))
    np.testing.assert_allclose(stiff.x, explicit.x, rtol=0, atol=1e-6)
    np.testing.assert_allclose(stiff.w_roll, explicit.w_roll, rtol=0, atol=1e-5 * np.max(np.abs(explicit.w_roll)))
    if scenario == "slow_roll":  # the point of the stiff solver: far fewer steps where rolling is stiff
        assert int(stiff.num_steps) < int(explicit.num_steps) / 5


def test_auto_retries_with_the_stiff_solver_what_the_explicit_one_leaves_at_max_steps():
    """A 5 s launch (Tsit5: 568 steps) beside a slow 5 s roll (Tsit5: 1 715 steps), with a budget of
    1 000: "auto" keeps the explicit result of the first and the stiff one of the second."""
    wheel = jw.SlippingWheel(jw.SlipWheelJoint(), jw.WheelBody(m=2.0))
    launch = jw.initial_state(wheel, vx=5.0)
    roll = jw.initial_state(wheel, vx=0.2, der_angles=(0.0, -0.2 / 0.3 * 0.9, 0.0))
    both = jax.tree_util.tree_map(lambda a, b: np.stack([a, b]), launch, roll)
    kw = dict(max_steps=1000, outputs=("x",))
    ts = grid(5.0)
    # the per-element engine, whichever the runtime's default: each element is then its own solve, equal to a
    # single simulate's to round-off (lockstep vmap, the thunk runtime's default, rounds 2e-11 apart here)
    auto = jw.simulate_batch(wheel, both, ts, solver="auto", engine="map", **kw)
    explicit = [jw.simulate(wheel, s, ts, **kw) for s in (launch, roll)]
    stiff = jw.simulate(wheel, roll, ts, solver="stiff", **kw)
    assert int(explicit[1].status) == jw.Status.max_steps_reached
    np.testing.assert_array_equal(auto.status, [jw.Status.success, jw.Status.success])
    np.testing.assert_array_equal(auto.num_steps, [int(explicit[0].num_steps), int(stiff.num_steps)])
    np.testing.assert_allclose(auto.x[0], explicit[0].x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(auto.x[1], stiff.x, rtol=0, atol=1e-12)
    one = jw.simulate(wheel, roll, ts, solver="auto", **kw)  # one wheel: the same retry
    assert int(one.status) == jw.Status.success and int(one.num_steps) == int(stiff.num_steps)

"""Gradients through the diffrax solve: reverse mode (the default adjoint) and forward mode
(`adjoint=diffrax.ForwardMode()`) agree with each other and with finite differences."""

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxwheel as jw
from conftest import grid

NAMES = ("mu_A", "mu_S", "sAdhesion", "sSlide", "vAdhesion_min", "vSlide_min")
P0 = np.array([0.8, 0.6, 0.04, 0.12, 0.05, 0.15])


def make_loss(adjoint=diffrax.RecursiveCheckpointAdjoint()):
    ts = grid(0.6)

    def loss(p, state0):
        joint = jw.SlipWheelJoint(**dict(zip(NAMES, p)))
        wheel = jw.SlippingWheel(joint, jw.WheelBody(m=2.0))
        tr = jw.simulate(wheel, state0, ts, rtol=1e-10, atol=1e-10, adjoint=adjoint)
        # a trajectory loss on what a test rig measures
        return jnp.mean(tr.x**2 + tr.z**2) + 0.01 * jnp.mean(tr.w_roll**2) + 1e-4 * jnp.mean(tr.f_long**2)

    return jax.jit(loss), jax.jit(jax.jacrev(loss))


@pytest.fixture(scope="module")
def loss_and_grad():
    return make_loss()


def central_differences(loss, p, state0):
    fd = np.empty(p.size)
    for i in range(p.size):
        h = 1e-4 * p[i]  # small enough for O(h^2), large against the 1e-10 solver noise
        e = np.zeros(p.size)
        e[i] = h
        fd[i] = (float(loss(jnp.asarray(p + e), state0)) - float(loss(jnp.asarray(p - e), state0))) / (2 * h)
    return fd


SCENARIOS = {
    # spin-up from rest: the thresholds sAdhesion*|r w| dominate
    "spin_up_from_rest": dict(der_angles=(0, 25, 0.1), x=0.2, z=0.2),
    # a slow sliding launch: the minimum thresholds vAdhesion_min, vSlide_min are active
    "slow_launch": dict(vx=1.0, angles=(0.3, 0, 0.1)),
}


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_gradient_matches_central_differences(loss_and_grad, scenario):
    loss, grad = loss_and_grad
    wheel = jw.SlippingWheel(jw.SlipWheelJoint(), jw.WheelBody(m=2.0))
    s0 = jw.initial_state(wheel, **SCENARIOS[scenario])
    g = np.asarray(grad(jnp.asarray(P0), s0))
    assert np.all(np.isfinite(g))
    fd = central_differences(loss, P0, s0)
    scale = np.max(np.abs(fd))
    np.testing.assert_allclose(g, fd, rtol=1e-3, atol=1e-4 * scale)
    assert scale > 0


def test_gradients_finite_for_a_wheel_at_rest(loss_and_grad):
    """No slip at all: v_slip = v_small, where a naive sqrt would give NaN gradients."""
    _, grad = loss_and_grad
    wheel = jw.SlippingWheel(jw.SlipWheelJoint(), jw.WheelBody(m=2.0))
    g = np.asarray(grad(jnp.asarray(P0), jw.initial_state(wheel, x=0.2)))
    assert np.all(np.isfinite(g))
    np.testing.assert_allclose(g, 0.0, atol=1e-12)


def test_forward_mode_jacobian_matches_reverse_mode_and_central_differences(loss_and_grad):
    """jax.jacfwd through simulate(adjoint=ForwardMode()) equals jax.jacrev through the default
    adjoint (the same discretisation, differentiated two ways: to rounding) and central differences."""
    loss, grad = loss_and_grad
    loss_fwd, _ = make_loss(diffrax.ForwardMode())
    jac_fwd = jax.jit(jax.jacfwd(loss_fwd))
    wheel = jw.SlippingWheel(jw.SlipWheelJoint(), jw.WheelBody(m=2.0))
    s0 = jw.initial_state(wheel, **SCENARIOS["spin_up_from_rest"])
    p = jnp.asarray(P0)
    jf, jr = np.asarray(jac_fwd(p, s0)), np.asarray(grad(p, s0))
    assert float(loss_fwd(p, s0)) == pytest.approx(float(loss(p, s0)), rel=1e-14)
    scale = np.max(np.abs(jr))
    assert scale > 0 and np.all(np.isfinite(jf))
    np.testing.assert_allclose(jf, jr, rtol=1e-8, atol=1e-10 * scale)
    np.testing.assert_allclose(jf, central_differences(loss, P0, s0), rtol=1e-3, atol=1e-4 * scale)


def test_reverse_mode_through_forward_adjoint_fails_clearly():
    loss, _ = make_loss(diffrax.ForwardMode())
    wheel = jw.SlippingWheel(jw.SlipWheelJoint(), jw.WheelBody(m=2.0))
    s0 = jw.initial_state(wheel, x=0.2)
    with pytest.raises(Exception, match="[Rr]everse-mode"):
        jax.grad(loss)(jnp.asarray(P0), s0)


def test_adjoint_must_be_a_diffrax_adjoint():
    wheel = jw.SlippingWheel(jw.SlipWheelJoint(), jw.WheelBody(m=2.0))
    with pytest.raises(ValueError, match="adjoint = 'forward'"):
        jw.simulate(wheel, jw.initial_state(wheel, x=0.2), grid(0.1), adjoint="forward")


def test_reverse_and_forward_mode_agree_on_a_fixed_step_grid():
    # The vector field's derivatives are the same in both AD modes: on a frozen step
    # sequence (diffrax.StepTo, steps landing on the torque table's kinks) the two
    # gradients of a loss through 500 Tsit5 steps agree to round-off. (With the adaptive
    # controller diffrax's two adjoints differ at ~1e-6 relative, below the gradient's
    # discretisation error: tests/identify/test_identify_fit.py.)
    from jaxwheel.dynamics import pack, vector_field

    tau = jw.PiecewiseLinearTorque(np.array([0.0, 0.25, 0.2502, 0.6, 1.0]), np.array([0.0, 2.0, -1.0, -1.0, 0.5]))
    steps = np.unique(np.concatenate([np.linspace(0.0, 1.0, 500), tau.times]))

    def loss(p, adjoint):
        wheel = jw.SlippingWheel(jw.SlipWheelJoint(**dict(zip(NAMES[:4], p))), jw.WheelBody(m=2.0), tau=tau)
        y0 = pack(wheel, jw.initial_state(wheel, vx=3.0, der_angles=(0.0, 3.0, 0.0)))
        sol = diffrax.diffeqsolve(
            diffrax.ODETerm(vector_field),
            diffrax.Tsit5(),
            0.0,
            1.0,
            None,
            y0,
            args=wheel,
            saveat=diffrax.SaveAt(ts=jnp.linspace(0.0, 1.0, 51)),
            stepsize_controller=diffrax.StepTo(ts=jnp.asarray(steps)),
            max_steps=len(steps),
            adjoint=adjoint,
        )
        return jnp.sum(sol.ys[:, 0] ** 2) + jnp.sum(sol.ys[:, 8:11] ** 2)

    p = jnp.asarray(P0[:4])
    g_rev = jax.jit(jax.grad(lambda p: loss(p, diffrax.RecursiveCheckpointAdjoint())))(p)
    g_fwd = jax.jit(jax.jacfwd(lambda p: loss(p, diffrax.ForwardMode())))(p)
    assert np.all(np.abs(np.asarray(g_fwd)) > 1e-3)  # every parameter matters here
    np.testing.assert_allclose(np.asarray(g_rev), np.asarray(g_fwd), rtol=1e-12)

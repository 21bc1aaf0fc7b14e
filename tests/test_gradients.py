"""Reverse-mode gradients through the diffrax solve agree with finite differences."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxwheel as jw
from conftest import grid

NAMES = ("mu_A", "mu_S", "sAdhesion", "sSlide", "vAdhesion_min", "vSlide_min")
P0 = np.array([0.8, 0.6, 0.04, 0.12, 0.05, 0.15])


def make_loss():
    ts = grid(0.6)

    def loss(p, state0):
        joint = jw.SlipWheelJoint(**dict(zip(NAMES, p)))
        wheel = jw.SlippingWheel(joint, jw.WheelBody(m=2.0))
        tr = jw.simulate(wheel, state0, ts, rtol=1e-10, atol=1e-10)
        # a trajectory loss on what a test rig measures
        return jnp.mean(tr.x**2 + tr.z**2) + 0.01 * jnp.mean(tr.w_roll**2) + 1e-4 * jnp.mean(tr.f_long**2)

    return jax.jit(loss), jax.jit(jax.grad(loss))


@pytest.fixture(scope="module")
def loss_and_grad():
    return make_loss()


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
    fd = np.empty(6)
    for i in range(6):
        h = 1e-4 * P0[i]  # small enough for O(h^2), large against the 1e-10 solver noise
        e = np.zeros(6)
        e[i] = h
        fd[i] = (float(loss(jnp.asarray(P0 + e), s0)) - float(loss(jnp.asarray(P0 - e), s0))) / (2 * h)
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

"""The no-slip reference wheel (RollingWheelJoint) and its agreement with the slipping wheel."""

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest

import jaxwheel as jw
from jaxwheel.rolling import RollingWheel, simulate_rolling
from conftest import grid

G = 9.80665
SW = jw.SlippingWheel(jw.SlipWheelJoint(), jw.WheelBody(m=2.0, I_axis=0.06, I_long=0.12))


@pytest.fixture(scope="module")
def multibody_example():
    """Multibody.jl's 'wheel in world': RollingWheel radius 0.3, m 2, x0 = z0 = 0.2,
    der_angles = [0, -5, -1], 4 s, Tsit5 at 1e-8."""
    s0 = jw.initial_state(SW, x=0.2, z=0.2, der_angles=(0, -5, -1))
    return simulate_rolling(RollingWheel.like(SW), s0, grid(4.0), rtol=1e-8, atol=1e-8)


def test_reproduces_multibody_rolling_wheel(multibody_example):
    tr = multibody_example
    assert tr.status == jw.Status.success
    # Multibody.jl's test: sol(4, idxs=[x, z]) ≈ [0.162547, -2.23778] atol=1e-3
    np.testing.assert_allclose([float(tr.x[-1]), float(tr.z[-1])], [0.162547, -2.23778], atol=1e-3)


def test_rolling_is_conservative_and_slip_free(multibody_example):
    tr = multibody_example
    e = np.asarray(tr.energy)
    assert np.max(np.abs(e - e[0])) < 1e-6 * abs(e[0])
    np.testing.assert_allclose(tr.vContact_0, 0.0, atol=1e-13)
    np.testing.assert_allclose(tr.y, 0.3 * np.sqrt(1 - np.asarray(tr.e_axis_0)[:, 1] ** 2), atol=1e-14)
    assert float(jnp.min(tr.f_n)) > 0
    assert float(jnp.ptp(tr.e_axis_0[:, 1])) > 0.05  # it leans and steers, not a trivial run


def test_incline_gives_the_analytic_rolling_acceleration():
    """Gravity tilted by 45 degrees is the 45-degree incline of Multibody.jl's test:
    a = g sin(45) / (1 + I_axis / (m r^2)) = 5.2007 m/s^2, constant spin acceleration."""
    theta = np.pi / 4
    wheel = eqx.tree_at(lambda w: w.n, RollingWheel.like(SW), np.array([np.sin(theta), -np.cos(theta), 0.0]))
    tr = simulate_rolling(wheel, jw.initial_state(SW), grid(4.0), rtol=1e-10, atol=1e-10)
    a = G * np.sin(theta) / (1 + 0.06 / (2.0 * 0.09))
    assert a == pytest.approx(5.2007, abs=1e-4)
    t = np.asarray(tr.ts)
    np.testing.assert_allclose(tr.v_0[:, 0], a * t, atol=1e-8)
    np.testing.assert_allclose(tr.w_axis, -a / 0.3 * t, atol=1e-7)  # der_angles[2] = -vx / r
    np.testing.assert_allclose(tr.f_n, 2.0 * G * np.cos(theta), rtol=1e-10)


def test_slipping_wheel_converges_to_rolling_as_friction_stiffens():
    s0 = jw.initial_state(SW, x=0.2, z=0.2, der_angles=(0, -5, -1), vx=1.5, vz=-0.3)  # rolling start
    ts = grid(0.5)
    roll = simulate_rolling(RollingWheel.like(SW), s0, ts, rtol=1e-10, atol=1e-10)
    errs = []
    for vA in (0.05, 0.01):
        joint = jw.SlipWheelJoint(mu_A=3.0, mu_S=3.0, sAdhesion=0.0, sSlide=1e-3, vAdhesion_min=vA, vSlide_min=2 * vA)
        slip = jw.simulate(jw.SlippingWheel(joint, SW.body), s0, ts, rtol=1e-9, atol=1e-9)
        assert slip.status == jw.Status.success
        errs.append(float(jnp.max(jnp.abs(slip.x - roll.x)) + jnp.max(jnp.abs(slip.z - roll.z))))
    assert errs[1] < errs[0] / 3
    assert errs[1] < 5e-3

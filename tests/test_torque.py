"""The applied axle torque tau(t)."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxwheel as jw
from jaxwheel.torque import ConstantTorque, FunctionTorque, PiecewiseLinearTorque
from conftest import grid

G = 9.80665


def make(tau, **joint):
    return jw.SlippingWheel(jw.SlipWheelJoint(**joint), jw.WheelBody(m=2.0), tau=tau)


def test_frictionless_constant_torque_spins_up_linearly():
    tau = 0.3
    wheel = make(ConstantTorque(tau), mu_A=0.0, mu_S=0.0)
    s0 = jw.initial_state(wheel, der_angles=(0, 4.0, 0), vx=1.0)
    tr = jw.simulate(wheel, s0, grid(1.0), rtol=1e-10, atol=1e-10)
    t = np.asarray(tr.ts)
    np.testing.assert_allclose(tr.w_axis, 4.0 + tau / 0.06 * t, rtol=1e-9)
    np.testing.assert_allclose(tr.tau, tau)
    # all the torque's work goes into spin: E(t) - E(0) = integral of tau w_axis dt
    work = tau * (4.0 * t + tau / 0.06 * t**2 / 2)
    np.testing.assert_allclose(tr.energy - tr.energy[0], work, atol=1e-8)
    np.testing.assert_allclose(tr.v_0[:, 0], 1.0, atol=1e-12)


def test_drive_torque_rolls_at_the_analytic_acceleration():
    """Rolling with small slip: a = |tau| r / (I_axis + m r^2) = 0.625 m/s^2 for tau = -0.5."""
    wheel = make(ConstantTorque(-0.5))
    tr = jw.simulate(wheel, jw.initial_state(wheel), grid(2.0))
    i, j = 50, 200
    a = float((tr.v_0[j, 0] - tr.v_0[i, 0]) / (tr.ts[j] - tr.ts[i]))
    assert a == pytest.approx(0.5 * 0.3 / (0.06 + 2.0 * 0.09), rel=2e-3)
    # the ground pushes the wheel forward: f_wheel_0 along +x = m a
    assert float(tr.f_wheel_0[100, 0]) == pytest.approx(2.0 * a, rel=5e-3)


def test_zero_torque_leaves_the_core_scenario_unchanged():
    plain = jw.SlippingWheel(jw.SlipWheelJoint(), jw.WheelBody(m=2.0))
    table = make(PiecewiseLinearTorque([0.0, 0.5, 1.0], [0.0, 0.0, 0.0]))
    s0 = jw.initial_state(plain, vx=5.0, angles=(0.3, 0.0, 0.2))
    # the table's breakpoint at 0.5 s changes the step sequence, so compare at a
    # tolerance where that cannot matter
    a = jw.simulate(plain, s0, grid(1.0), rtol=1e-10, atol=1e-10)
    b = jw.simulate(table, s0, grid(1.0), rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(b.x, a.x, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(b.w_0, a.w_0, rtol=1e-8, atol=1e-8)


def test_braking_table_locks_the_wheel():
    """A ramped brake torque on a rolling wheel: slip grows until the wheel locks and slides."""
    v = 5.0
    wheel = make(PiecewiseLinearTorque([0.0, 0.2, 1.0], [0.0, 0.0, 20.0]))
    s0 = jw.initial_state(wheel, vx=v, der_angles=(0, -v / 0.3, 0))
    tr = jw.simulate(wheel, s0, grid(1.5))
    assert tr.status == jw.Status.success
    np.testing.assert_allclose(tr.tau[-1], 20.0)
    assert float(tr.tau[np.searchsorted(np.asarray(tr.ts), 0.6)]) == pytest.approx(10.0, rel=0.02)
    assert abs(float(tr.slip_ratio[0])) < 1e-6
    # a locked wheel slides at mu_S: sliding deceleration mu_S g
    assert float(jnp.min(tr.slip_ratio)) < -0.9
    late = np.asarray(tr.ts) > 1.2
    np.testing.assert_allclose(tr.f_long[late], 0.6 * 2.0 * G * np.sign(tr.v_slip_long[late]), rtol=1e-3)


def test_function_torque_and_gradient_through_table():
    wheel = make(FunctionTorque(lambda t: 0.1 * jnp.sin(3.0 * t)))
    tr = jw.simulate(wheel, jw.initial_state(wheel), grid(1.0))
    np.testing.assert_allclose(tr.tau, 0.1 * np.sin(3.0 * np.asarray(tr.ts)), atol=1e-15)

    # all torque tables in this file have 3 points: one compiled solver serves them
    base = make(PiecewiseLinearTorque([0.0, 0.5, 1.0], [0.0, -0.5, -1.0]))
    s0 = jw.initial_state(base)

    def loss(values):
        w = eqx.tree_at(lambda w: w.tau.values, base, values)
        return jw.simulate(w, s0, grid(1.0), rtol=1e-10, atol=1e-10).x[-1]

    v0 = jnp.array([0.0, -0.5, -1.0])
    g = jax.grad(loss)(v0)
    h = 1e-4
    fd = [(loss(v0 + h * e) - loss(v0 - h * e)) / (2 * h) for e in jnp.eye(3)]
    np.testing.assert_allclose(g, jnp.array(fd), rtol=1e-4, atol=1e-9)
    assert float(g[2]) < 0  # more negative (drive) torque pushes further toward +x


def test_batched_torques_and_invalid_table():
    base = make(PiecewiseLinearTorque([0.0, 0.5, 1.0], [0.0, -0.5, -1.0]))
    values = np.array([[0.0, -0.5, -1.0], [0.0, -1.0, -2.0], [0.0, 0.0, np.nan]])
    wheel = eqx.tree_at(lambda w: w.tau.values, base, values)
    tr = jw.simulate_batch(wheel, jw.initial_state(base), grid(1.0))
    np.testing.assert_array_equal(tr.status, [0, 0, jw.Status.invalid_parameters])
    assert float(tr.x[1, -1]) > float(tr.x[0, -1]) > 0


@pytest.mark.parametrize(
    "make_bad, fragment",
    [
        (lambda: PiecewiseLinearTorque([0.0, 0.0], [1.0, 2.0]), "strictly increasing"),
        (lambda: PiecewiseLinearTorque([0.0, 1.0, 2.0], [1.0, 2.0]), "same shape"),
        (lambda: ConstantTorque(np.inf), "finite"),
        (lambda: jw.SlippingWheel(tau=1.0), "must be a jaxwheel torque"),
    ],
)
def test_bad_torques(make_bad, fragment):
    with pytest.raises(ValueError, match=fragment):
        make_bad()

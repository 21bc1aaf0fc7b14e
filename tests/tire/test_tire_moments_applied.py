"""The law's moments acting on the wheel: My (rolling resistance) against the spin, Mz about the contact
normal of a free wheel (a car reports Mz: it has no steering degree of freedom)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxwheel as jw
from jaxwheel import dynamics
from jaxwheel.contact import ROLLING_MOMENT_SPEED
from jaxwheel.tire.magic_formula import MagicFormula

QSY1 = 0.015
LAW = MagicFormula(FNOMIN=10.0, QSY1=QSY1)


def wheel(law=LAW):
    return jw.SlippingWheel(joint=jw.SlipWheelJoint(elastic_contact=True, law=law))


@pytest.fixture(scope="module")
def rolling():
    """A free 1 kg wheel rolling straight at 8 m/s with no torque: only the rolling resistance slows it."""
    w = wheel()
    s0 = jw.initial_state(w, y="static", vx=8.0, der_angles=(0.0, -8.0 / (0.3 - 9.80665 / 250000.0), 0.0))
    return w, jw.simulate(w, s0, jnp.linspace(0.0, 1.0, 11))


def test_a_free_rolling_wheel_decelerates_at_the_rolling_resistance_rate(rolling):
    # Rolling on its loaded radius lam with the tread adhering (the slip stays ~1e-4), the spin
    # equation I_axis dw/dt = -M + lam F_x and the centre's m dv/dt = -F_x with v = lam w give
    #   dv/dt = -M lam / (I_axis + m lam^2),  M = R0 Fz QSY1 (MF 5.2: My = -R0 Fz QSY1 sign(v_long) LMY)
    w, tr = rolling
    assert tr.messages() == ["success"]
    m, I, g = float(w.body.m), float(w.body.I_axis), float(w.g)
    lam = float(np.linalg.norm(np.asarray(tr.delta_0[-1])))
    np.testing.assert_allclose(np.asarray(tr.f_n), m * g, rtol=1e-4)  # the static load (a small bounce)
    np.testing.assert_allclose(np.asarray(tr.My), -float(LAW.UNLOADED_RADIUS) * np.asarray(tr.f_n) * QSY1, rtol=1e-12)
    M = float(LAW.UNLOADED_RADIUS) * m * g * QSY1
    v = np.asarray(tr.v_0[:, 0])
    rate = (v[-1] - v[2]) / (float(tr.ts[-1]) - float(tr.ts[2]))
    np.testing.assert_allclose(rate, -M * lam / (I + m * lam**2), rtol=2e-3)
    # the spin slows with it, and My removes the energy: E drops at the power M w (the slip's share is ~1e-4)
    w_axis = np.asarray(tr.w_axis)
    assert np.all(np.diff(np.abs(w_axis)) < 0) and np.all(np.diff(np.asarray(tr.energy)) < 0)
    t = np.asarray(tr.ts)
    work = np.sum(0.5 * (np.abs(w_axis[1:]) + np.abs(w_axis[:-1])) * np.diff(t)) * M
    np.testing.assert_allclose(float(tr.energy[0] - tr.energy[-1]), work, rtol=2e-3)


def test_the_applied_moments_close_the_angular_momentum_balance():
    # At random states of a skewed, cambered, braked or driven wheel (Fy, Mz and My all nonzero), the vector
    # field's angular acceleration satisfies  I dw/dt + w x I w = delta x f + spin_torque e_axis + Mz e_n
    # with the law's own Mz and spin_torque = -My sign(v_long) tanh(-radius w . e_axis / 0.1 m/s).
    w = wheel(MagicFormula(FNOMIN=10.0, QSY1=QSY1, QDZ6=0.02, SSZ1=0.03, PHY1=0.01))
    obs = jax.jit(lambda s: dynamics.mechanics(w, s, 0.0))
    rng = np.random.default_rng(3)
    I_axis, I_long, r = float(w.body.I_axis), float(w.body.I_long), float(w.joint.radius)
    for _ in range(4):
        vx, vz = rng.uniform(2.0, 9.0), rng.uniform(-1.0, 1.0)
        spin = -vx / r * rng.uniform(0.8, 1.2)  # rolling forward: w . e_axis < 0
        s0 = jw.initial_state(
            w, y="static", vx=vx, vz=vz, angles=(0.0, 0.0, rng.uniform(-0.1, 0.1)), der_angles=(0.0, spin, 0.0)
        )
        o = obs(dynamics.pack(w, s0))
        e, om = np.asarray(o["e_axis_0"]), np.asarray(o["w_0"])
        inertia = I_long * np.eye(3) + (I_axis - I_long) * np.outer(e, e)
        wd = np.asarray(o["deriv"][10:13])
        lhs = inertia @ wd + np.cross(om, inertia @ om)
        v_long = float(np.dot(o["v_0"], o["e_long_0"]))
        spin_torque = -float(o["My"]) * np.sign(v_long) * np.tanh(-r * float(om @ e) / ROLLING_MOMENT_SPEED)
        assert abs(float(o["Mz"])) > 1e-3 and abs(spin_torque) > 1e-3
        rhs = np.cross(o["delta_0"], o["f_wheel_0"]) + spin_torque * e + float(o["Mz"]) * np.asarray(o["e_n_0"])
        np.testing.assert_allclose(lhs, rhs, rtol=1e-10, atol=1e-12)
        assert spin_torque * float(om @ e) < 0  # against the spin


def test_the_rolling_resistance_opposes_any_spin():
    # forward, backward and reversed spin against the travel: the applied torque's power is never positive
    from jaxwheel._vec import V3
    from jaxwheel.contact import elastic_contact, tire_force
    from jaxwheel.road import FlatRoad

    joint = jw.SlipWheelJoint(elastic_contact=True, law=LAW)
    e_axis = V3(0.0, 0.0, 1.0)
    for vx, w_axis in ((5.0, -16.0), (-5.0, 16.0), (5.0, 3.0), (-2.0, -1.0), (0.5, 0.0)):
        r_0 = V3(0.0, 0.29, 0.0)
        cp = elastic_contact(FlatRoad(), r_0, e_axis, 0.0)
        t = tire_force(joint, cp, V3(vx, 0.0, 0.0), V3(0.0, 0.0, w_axis), w_axis, f_n=10.0, e_axis=e_axis)
        power = float(t.spin_torque) * w_axis
        assert power <= 0.0
        assert (power < 0) == (w_axis != 0)


def test_the_quarter_cars_spin_feels_the_rolling_resistance():
    # the same state with QSY1 = 0 and QSY1 > 0: the tire force is the same (MF 5.2's Fx does not read My),
    # so the spin accelerations differ by the rolling resistance over the spin inertia, against the spin
    from jaxwheel.vehicle import dynamics as vd
    from jaxwheel.vehicle.simulate import initial_array

    cars = [jw.QuarterCar(joint=jw.vehicle_joint(law=MagicFormula(QSY1=q)), speed=12.0) for q in (0.0, QSY1)]
    y = initial_array(cars[0], jw.vehicle_initial_state(cars[0]))
    obs = jax.jit(lambda m, y: vd.mechanics(m, y, 0.0))
    a, b = obs(cars[0], y), obs(cars[1], y)
    np.testing.assert_array_equal(np.asarray(a["f_long"]), np.asarray(b["f_long"]))
    spin = cars[0].n_q + cars[0].n_u - 1
    I_axis = float(cars[0].wheel.I_axis)
    M = float(MagicFormula().UNLOADED_RADIUS) * float(b["f_n"][0]) * QSY1
    np.testing.assert_allclose(float(b["My"][0]), -M, rtol=1e-12)
    d = float(b["u_dot"][spin] - a["u_dot"][spin])
    np.testing.assert_allclose(abs(d), M / I_axis, rtol=1e-9)
    assert d * float(y[spin]) < 0

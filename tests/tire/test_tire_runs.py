"""Wheels and cars with the Magic Formula: the runs differentiate right with respect to its coefficients."""

import jax
import jax.numpy as jnp
import pytest

import jaxwheel as jw
from jaxwheel.tire.magic_formula import MagicFormula

A = lambda v: jnp.asarray(v, dtype=jnp.float64)
C = lambda v: jw.ConstantTorque(A(v))


def wheel_run(pkx1, pky1):
    """A 1 kg elastic wheel braked and skewed at 6 m/s: its final speed along x and z."""
    law = MagicFormula(FNOMIN=A(10.0), PKX1=pkx1, PKY1=pky1)
    wheel = jw.SlippingWheel(joint=jw.SlipWheelJoint(elastic_contact=True, law=law), tau=C(0.4))
    s0 = jw.initial_state(wheel, y="static", der_angles=(0.0, 19.0, 0.0), vx=0.6, vz=-6.0)
    tr = jw.simulate(wheel, s0, jnp.linspace(0.0, 0.2, 3))
    return jnp.stack([tr.v_0[-1, 0], tr.v_0[-1, 2]])


def car_run(pdy1, pky1):
    """A steered car at 15 m/s: yaw rate and chassis lateral velocity after 0.4 s."""
    law = MagicFormula(PDY1=pdy1, PKY1=pky1)
    car = jw.Vehicle.from_geometry(
        joint=jw.vehicle_joint(law=law), drive=[C(0.0)] * 4, brake=[C(0.0)] * 4, steering=C(0.04)
    )
    s0 = jw.vehicle_initial_state(car, speed=15.0)
    tr = jw.simulate_vehicle(car, s0, jnp.linspace(0.0, 0.4, 3))
    return jnp.stack([tr.f_lat[-1, 0], tr.f_lat[-1, 2]])


# the car's reverse-mode solve compiles for about 2.5 minutes: slow
@pytest.mark.parametrize(
    "run, x0",
    [(wheel_run, (20.0, -15.0)), pytest.param(car_run, (0.9, -15.0), marks=pytest.mark.slow)],
    ids=["wheel", "car"],
)
def test_run_gradients_match_finite_differences(run, x0):
    weights = A((1.0, 0.5))
    loss = lambda x: run(x[0], x[1]) @ weights
    f = jax.jit(loss)
    x0 = A(x0)
    g = jax.jit(jax.grad(loss))(x0)
    for i in range(2):
        h = 1e-6 * abs(float(x0[i]))
        e = jnp.zeros(2).at[i].set(h)
        fd = (f(x0 + e) - f(x0 - e)) / (2 * h)
        assert abs(float(g[i] * x0[i])) > 1e-3  # a real sensitivity: > 1 mm/s or 1 N per 100 % change
        assert float(g[i]) == pytest.approx(float(fd), rel=2e-4)


def test_a_wheel_reports_the_laws_moments_at_its_contact():
    """The free wheel's Mx, My, Mz outputs are the MF 6.1 law's moments at the run's own contact kinematics
    (slips from the slip velocities, load f_n, camber from the axis), beside its forces f_long = -Fx,
    f_lat = -Fy; the triple-S law has no moments (NaN)."""
    from pathlib import Path

    import numpy as np

    from jaxwheel.tire.magic_formula import from_tir

    law = from_tir(Path(__file__).resolve().parents[2] / "configs" / "tires" / "passenger_mf61.tir", FNOMIN=A(12.0))
    wheel = jw.SlippingWheel(joint=jw.SlipWheelJoint(elastic_contact=True, law=law), tau=C(0.3))
    s0 = jw.initial_state(wheel, y="static", der_angles=(0.0, 19.0, 0.0), vx=0.5, vz=-6.0, angles=(0.0, 0.05, 0.0))
    tr = jw.simulate(wheel, s0, jnp.linspace(0.0, 0.2, 5))
    assert tr.messages() == ["success"]
    v_long = np.einsum("ti,ti->t", tr.v_0, tr.e_long_0)
    V = np.where(np.abs(v_long) >= 1.0, np.abs(v_long), (v_long**2 + 1.0) / 2.0)
    kappa, alpha = -tr.v_slip_long / V, np.arctan(tr.v_slip_lat / V)
    gamma = np.arcsin(np.clip(-np.einsum("ti,ti->t", tr.e_axis_0, tr.e_n_0), -1, 1))
    want = law.evaluate(kappa, alpha, tr.f_n, gamma, 1.0, v_long)
    assert np.ptp(gamma) > 0 or abs(gamma[0]) > 0.01  # the wheel leans: camber terms are exercised
    np.testing.assert_allclose(tr.f_long, -want.Fx, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(tr.f_lat, -want.Fy, rtol=1e-9, atol=1e-9)
    for name in ("Mx", "My", "Mz"):
        got = np.asarray(getattr(tr, name))
        np.testing.assert_allclose(got, getattr(want, name), rtol=1e-9, atol=1e-12, err_msg=name)
        assert np.all(np.abs(got[1:]) > 1e-6), name  # a loaded, slipping wheel has every moment
    # the rolling resistance moment has the sign of -v_long (MF's: < 0 rolling forward); this wheel, driven and
    # sliding sideways, goes from forward to backward travel along its heading during the run
    assert np.all(tr.My * v_long < 0) and v_long[0] > 0 > v_long[-1]
    spec = jw.SlippingWheel(joint=jw.SlipWheelJoint(elastic_contact=True), tau=C(0.3))
    tr = jw.simulate(spec, jw.initial_state(spec, y="static", vx=0.5), jnp.linspace(0.0, 0.05, 2))
    assert np.all(np.isnan(tr.Mz)) and np.all(np.isnan(tr.My))

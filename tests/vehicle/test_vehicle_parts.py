"""The vehicle's parameter modules (jaxwheel.vehicle.parts, car, quarter): construction checks, bump stops."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxwheel as jw
from jaxwheel.vehicle.dynamics import mechanics
from jaxwheel.vehicle.parts import stop_energy, stop_force, suspension_force

from cars import G, N, A, shaker


@pytest.mark.parametrize(
    "build, message",
    [
        (lambda: jw.Chassis(m=-1.0), r"Chassis: m = -1.0 violates m > 0"),
        (lambda: jw.Chassis(inertia=(100.0, 100.0, 300.0)), "triangle inequalities"),
        (lambda: jw.Chassis(inertia=(100.0, 100.0)), "3 components"),
        (lambda: jw.Suspension(stiffness=0.0), r"Suspension: stiffness = 0.0 violates stiffness > 0"),
        (lambda: jw.Suspension(damping=-1.0), r"damping >= 0"),
        (lambda: jw.Suspension(bump_clearance=-0.01), r"bump_clearance = -0.01 violates bump_clearance >= 0"),
        (lambda: jw.Suspension(stop_stiffness=-1.0), r"stop_stiffness >= 0"),
        (lambda: jw.Suspension(stop_onset=0.0), r"stop_onset = 0.0 violates stop_onset > 0"),
        (lambda: jw.Vehicle.from_geometry(roll_stiffness=(-1.0, 0.0)), r"roll_stiffness = \[-1.0, 0.0\].*>= 0"),
        (lambda: jw.Vehicle.from_geometry(roll_stiffness=(1.0,)), r"roll_stiffness.*\(front, rear\)"),
        (lambda: jw.Vehicle.from_geometry(ackermann=1.5), r"ackermann = 1.5 violates 0 <= ackermann <= 1"),
        (lambda: jw.Vehicle.from_geometry(stop_stiffness=-2.0), r"stop_stiffness = -2.0 violates stop_stiffness >= 0"),
        (lambda: jw.Corner(joint=jw.SlipWheelJoint(angular_state=False)), "rigid contact.*not supported on a vehicle"),
        (lambda: jw.Corner(joint=jw.SlipWheelJoint(elastic_contact=True)), "angular_state = true"),
        (lambda: jw.Corner(joint=jw.vehicle_joint(mu_A=-0.1)), r"mu_A = -0.1 violates mu_A >= 0"),
        (lambda: jw.Corner(axis=(0.0, 0.0, 0.0)), r"axis != 0"),
        (lambda: jw.Corner(brake=jw.ConstantTorque(-5.0)), r"brake >= 0"),
        (lambda: jw.Corner(wheel=jw.WheelBody(m=40.0, I_axis=2.0, I_long=0.6)), r"I_axis <= 2 \* I_long"),
        (lambda: jw.Vehicle(corners=(jw.Corner(),) * 3), "tuple of 4 Corners"),
        (lambda: jw.Vehicle.from_geometry(cg_to_front=3.0), r"0 < cg_to_front < wheelbase"),
        (lambda: jw.Vehicle.from_geometry(brake_w_eps=0.0), r"brake_w_eps = 0.0 violates brake_w_eps > 0"),
        (lambda: jw.QuarterCar(sprung_mass=0.0), r"sprung_mass = 0.0 violates sprung_mass > 0"),
        (lambda: jw.QuarterCar(joint=jw.SlipWheelJoint()), "rigid contact"),
        (lambda: jw.SlippingWheel(jw.vehicle_joint(), jw.WheelBody()), "a free wheel needs its own orientation"),
    ],
)
def test_bad_parameters_are_rejected_at_construction(build, message):
    with pytest.raises(ValueError, match=message):
        build()


def test_stop_force_is_zero_inside_the_clearance_continuous_and_conservative():
    k, h = 2e5, 0.005
    e = jnp.linspace(0.0, 0.03, 3001)
    f = stop_force(e, k, h)
    # no kink at contact; C1 at the end of the onset, then linear at rate k
    points = jnp.array([0.0, h * (1 - 1e-9), h * (1 + 1e-9), 0.02])
    rate = jax.vmap(jax.grad(stop_force), (0, None, None))(points, k, h)
    assert float(f[0]) == 0.0 and float(rate[0]) == 0.0
    np.testing.assert_allclose(stop_force(points[1], k, h), stop_force(points[2], k, h), rtol=1e-8)
    np.testing.assert_allclose(rate[1], rate[2], rtol=1e-8)
    np.testing.assert_allclose(rate[3], k, rtol=1e-14)
    # the energy is its potential
    np.testing.assert_allclose(jax.vmap(jax.grad(stop_energy), (0, None, None))(e, k, h), f, rtol=1e-12, atol=1e-9)
    assert np.all(np.diff(np.asarray(f)) >= 0)
    # inside the clearances the suspension is exactly the linear spring-damper
    s = jw.Suspension(
        stiffness=25000.0,
        damping=1800.0,
        preload=3000.0,
        bump_clearance=0.05,
        rebound_clearance=0.07,
        stop_stiffness=k,
        stop_onset=h,
    )
    x = jnp.linspace(-0.05, 0.07, 121)
    np.testing.assert_array_equal(suspension_force(s, x, 0.3), 3000.0 - 25000.0 * x - 1800.0 * 0.3)
    assert float(suspension_force(s, -0.06, 0.0)) > 3000.0 + 25000.0 * 0.06  # the bump stop pushes out
    assert float(suspension_force(s, 0.08, 0.0)) < 3000.0 - 25000.0 * 0.08  # the rebound stop pulls in


def _stopped_quarter_car(preload, clearance, k_stop, h, damping=1800.0, d_z=500.0, c_z=250000.0):
    qc = shaker(0.0, 1.0)  # the shaker's structure (one compiled solver), with the road at rest
    return eqx.tree_at(
        lambda q: (
            q.suspension.preload,
            q.suspension.bump_clearance,
            q.suspension.stop_stiffness,
            q.suspension.stop_onset,
            q.suspension.damping,
            q.joint.d_z,
            q.joint.c_z,
        ),
        qc,
        (A(preload), A(clearance), A(k_stop), A(h), A(damping), A(d_z), A(c_z)),
    )


def test_bump_stop_carries_a_sagging_quarter_car_at_the_closed_form_travel():
    # Preload 40 % of the sprung weight: the spring alone would sag 0.094 m; the bump stop
    # at 0.03 m holds it at x = c + e with k x + k_b (e - h/2) = (1 - 0.4) W (e > h).
    m, k, c, k_b, h = 400.0, 25000.0, 0.03, 1.5e5, 0.005
    qc = _stopped_quarter_car(0.4 * m * G, c, k_b, h)
    dw = 0.6 * m * G
    e = (dw - k * c + k_b * h / 2) / (k + k_b)
    assert e > h
    s0 = jw.vehicle_initial_state(qc)
    np.testing.assert_allclose(-float(s0.travel), c + e, rtol=1e-12)


def _energy_drift_and_its_bound(qc, s1, ts, rtol, atol):
    """max |E(t) - E(0)| of one undamped run and the bound the solver's tolerances put on it [J].

    The exact flow conserves E, so E(y_N) - E(y_0) is the sum over the accepted steps of each step's
    local error in E, grad E . err. The step-size controller accepts a step when the RMS over the n state
    components of err_i / (atol + rtol |y_i|) is at most 1, so |grad E . err| <= sqrt(n) || grad E * w ||_2
    with w_i = atol + rtol |y_i| (Cauchy-Schwarz): the bound is the number of accepted steps times the
    largest of those along the run (at the saved states), with no cancellation between steps assumed.
    """
    tr = jw.simulate_vehicle(qc, s1, ts, rtol=rtol, atol=atol)
    e = np.asarray(tr.energy)
    col = lambda a: np.asarray(a).reshape(len(ts), -1)[:, 0]
    # the packed state (QuarterCar.pack, then the lift-off integral, which E does not depend on)
    ys = np.stack(
        [
            np.asarray(tr.r)[:, 1],
            col(tr.travel),
            col(tr.spin_angle),
            np.asarray(tr.v)[:, 1],
            col(tr.travel_rate),
            col(tr.spin_rate),
            np.zeros(len(ts)),
        ],
        axis=1,
    )
    energy = lambda y, t: mechanics(qc, y, t)["energy"]
    np.testing.assert_allclose(jax.jit(jax.vmap(energy))(ys, ts), e, rtol=1e-14)  # the state is the run's
    grad = np.asarray(jax.jit(jax.vmap(jax.grad(energy)))(ys, ts))
    w = atol + rtol * np.abs(ys)
    per_step = np.sqrt(ys.shape[1]) * np.sqrt(np.sum((grad * w) ** 2, axis=1)).max()
    return tr, float(np.abs(e - e[0]).max()), int(tr.num_accepted_steps) * per_step


def test_drop_onto_the_bump_stop_conserves_energy_and_limits_the_travel():
    # Undamped, on a stiff tire (c_z = 1e7 N/m, 400 k), the sprung mass hits at 1.5 m/s with
    # the spring preloaded by its weight. Its kinetic energy goes into the spring and the
    # stop: 0.5 m v^2 = 0.5 k x^2 + U_stop(x - c) at the peak compression x (a quadratic in
    # e = x - c once e > h): about clearance + peak stop force / k_b + h/2. Without the stop
    # the spring alone takes it: x = v sqrt(m / k) = 0.19 m.
    m, k, c, k_b, h, v = 400.0, 25000.0, 0.05, 2e5, 0.005, 1.5
    ts = jnp.linspace(0, 1, N)
    qc = _stopped_quarter_car(m * G, c, k_b, h, damping=0.0, d_z=0.0, c_z=1e7)
    s0 = jw.vehicle_initial_state(qc)
    s1 = eqx.tree_at(lambda s: (s.vy, s.travel_rate), s0, (A(-v), A(-v)))
    # Energy is conserved up to the integration error, which the tolerances bound and which vanishes as
    # they tighten (the same compiled solver: tolerances are traced). Measured on an AVX2 machine: drift
    # 8.5e-4, 2.4e-4 and 1.5e-7 J against bounds of 0.45, 0.010 and 2.5e-4 J (the drift does not fall
    # monotonically: the rebound throws the wheel off the road, and the tire force is only C0 at lift-off).
    drifts = {}
    for rtol in (1e-8, 1e-10, 1e-12):
        tr_r, drifts[rtol], bound = _energy_drift_and_its_bound(qc, s1, ts, rtol, rtol / 100)
        # undamped, the rebound may throw the wheel off the road (still conservative)
        assert int(tr_r.status) in (jw.VehicleStatus.success, jw.VehicleStatus.wheel_lifted_off)
        assert drifts[rtol] <= bound, (rtol, drifts[rtol], bound)
        if rtol == 1e-10:
            tr = tr_r
    assert drifts[1e-12] < 1e-2 * drifts[1e-8]  # it converges: measured 1.8e-4
    E = 0.5 * m * v**2
    qa, qb, qc_ = (k + k_b) / 2, k * c - k_b * h / 2, 0.5 * k * c**2 + k_b * h**2 / 6 - E
    e_max = (-qb + np.sqrt(qb * qb - 4 * qa * qc_)) / (2 * qa)
    assert e_max > h and c + e_max < 0.6 * v * np.sqrt(m / k)
    x_max = -float(np.min(np.asarray(tr.travel[:, 0])))
    np.testing.assert_allclose(x_max, c + e_max, rtol=1e-2)  # measured 0.6 % (the tire, the sampling)

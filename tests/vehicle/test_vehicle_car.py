"""The four-wheel car (jaxwheel.vehicle.car): driving straight, anti-roll bars, Ackermann steering."""

import equinox as eqx
import jax.numpy as jnp
import numpy as np

import jaxwheel as jw

from cars import G, L, M_S, M_U, A, B_CG, N, car, rolling, with_inputs  # noqa: F401  (fixtures)


def test_symmetric_car_driving_straight_stays_straight(car, rolling):
    driven = with_inputs(car, drive=(0, 0, 400, 400))
    tr = jw.simulate_vehicle(driven, rolling, jnp.linspace(0, 3, N))
    assert tr.messages() == ["success"]
    assert float(tr.v[-1, 0]) > 14.0  # it accelerated (400 N m per rear wheel)
    assert np.abs(np.asarray(tr.r[:, 2])).max() < 1e-9  # lateral drift [m]
    assert np.abs(np.asarray(tr.angles[:, 0])).max() < 1e-9  # yaw [rad]
    assert np.abs(np.asarray(tr.angles[:, 2])).max() < 1e-9  # roll [rad]
    np.testing.assert_allclose(np.asarray(tr.f_n[:, 0]), np.asarray(tr.f_n[:, 1]), rtol=1e-12)
    # the rear wheels drive (slip forward), the front wheels roll
    assert np.all(np.asarray(tr.slip_ratio[-1, 2:]) < -1e-3)


# ---------------------------------------------------------------- anti-roll bars and Ackermann steering
T_TRACK = 1.56  # Vehicle.from_geometry default track (front and rear)
K_SPRING = np.array([32000.0, 28000.0])  # default spring rates at the wheel, front and rear [N/m]
C_Z = 250000.0  # the default tire's vertical stiffness [N/m]


def steady_turn(car, bars, speed, steer, ackermann=0.0):
    """Run 3 s at constant steering from straight rolling; the state at 3 s (transients settled)."""
    car = eqx.tree_at(
        lambda c: (c.anti_roll, c.ackermann), car, (A(np.asarray(bars, dtype=float) / T_TRACK**2), A(ackermann))
    )
    car = with_inputs(car, steer=steer)
    tr = jw.simulate_vehicle(car, jw.vehicle_initial_state(car, speed=speed), jnp.linspace(0, 3, N))
    assert tr.messages() == ["success"]
    return tr


def test_anti_roll_bars_split_the_lateral_load_transfer_by_roll_stiffness(car):
    # Sliding-pillar suspensions put both roll centres on the ground, so the whole roll
    # moment goes through the roll stiffnesses: per axle the spring (k t^2/2) and bar K_bar
    # in series with the tires (c_z t^2/2); the chassis is rigid, so both axles roll alike
    # and the load transfer splits as the series stiffnesses. Low a_y: linear range.
    k_susp0 = K_SPRING * T_TRACK**2 / 2
    k_tire = C_Z * T_TRACK**2 / 2
    for bars in [(0.0, 0.0), (60000.0, 0.0), (0.0, 60000.0)]:
        tr = steady_turn(car, bars, speed=10.0, steer=0.03)
        f_n = np.asarray(tr.f_n[-1])
        transfer = np.array([f_n[1] - f_n[0], f_n[3] - f_n[2]]) / 2  # to the outer (right) wheel, per axle [N]
        k_eff = 1 / (1 / (k_susp0 + np.asarray(bars)) + 1 / k_tire)
        share = transfer[0] / transfer.sum()
        np.testing.assert_allclose(share, k_eff[0] / k_eff.sum(), atol=2e-3)
        # roll gradient: the moment of the sprung and unsprung inertia forces about the ground,
        # plus the sprung weight leaning with the roll and the spinning wheels' gyroscopic moment
        R = np.asarray(tr.R[-1])
        a_y = -float(np.asarray(tr.accel[-1]) @ R[:, 2])  # toward the turn centre (left) [m/s^2]
        h_u = float(np.mean(np.asarray(tr.r_0[-1, :, 1])))  # wheel-centre height [m]
        h_s = float(tr.r[-1, 1])  # sprung mass-centre height [m]
        yaw_rate = float(tr.omega_body[-1, 1])
        gyro = -1.0 * yaw_rate * float(np.sum(np.asarray(tr.spin_rate[-1])))  # I_axis = 1 kg m^2
        moment = M_S * h_s * a_y + 4 * M_U * h_u * a_y + gyro
        roll = moment / (k_eff.sum() - M_S * G * h_s)
        # measured: share to 3e-4, roll to 0.5% (left out: the wheels' camber and the pitch)
        np.testing.assert_allclose(share, k_eff[0] / k_eff.sum(), atol=1e-3)
        np.testing.assert_allclose(float(tr.angles[-1, 2]), roll, rtol=7e-3)


def test_front_roll_stiffness_increases_understeer(car):
    # Same speed and steering, 60 kN m/rad of anti-roll bar on the front or on the rear axle.
    # The spec's tire has no load sensitivity (friction = mu(v_slip) f_n), so the classic
    # mechanism works only through the slip law's nonlinearity near the limit: at
    # a_y = 1.1 m/s^2 the yaw rates agree to 3e-5; at a_y = 5.9 m/s^2 (mu_A g = 7.8) the
    # front-stiff car turns 2.7 % less (yaw rate 0.2969 against 0.3051 rad/s).
    yaw = {}
    for name, bars in (("front", (60000.0, 0.0)), ("none", (0.0, 0.0)), ("rear", (0.0, 60000.0))):
        tr = steady_turn(car, bars, speed=20.0, steer=0.04)
        yaw[name] = float(tr.omega_body[-1, 1])
    assert yaw["front"] < yaw["none"] < yaw["rear"]
    assert (yaw["rear"] - yaw["front"]) / yaw["none"] > 0.02


def test_ackermann_steering_geometry_and_low_speed_turning_radius(car):
    # Full Ackermann at walking pace: every wheel rolls about one centre on the rear axle
    # line, at R_rear = L cot(delta) from the rear axle's middle (delta: the steering input,
    # the mean of the wheels' cotangents); the mass centre, b ahead of the rear axle, circles
    # at sqrt(R_rear^2 + b^2). Tire slip angles are a few mrad here (a_y ~ 1 m/s^2), the
    # radius is off by 0.1 %. Parallel steering makes the front tires fight (opposite slip),
    # scrubbing speed and widening the turn.
    steer = 0.3
    radius = np.hypot(L / np.tan(steer), B_CG)
    out = {}
    for ackermann in (0.0, 1.0):
        tr = steady_turn(car, (0.0, 0.0), speed=3.0, steer=steer, ackermann=ackermann)
        d = np.asarray(tr.steer[0])
        if ackermann == 0:
            assert np.all(d[:2] == steer) and np.all(d[2:] == 0)  # parallel, exactly
        else:
            assert d[0] > steer > d[1]  # turning left: the left (inner) wheel steers more
        # cot(outer) - cot(inner) = ackermann * track / wheelbase, about the input's cotangent
        np.testing.assert_allclose(1 / np.tan(d[1]) - 1 / np.tan(d[0]), ackermann * T_TRACK / L, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose((1 / np.tan(d[0]) + 1 / np.tan(d[1])) / 2, 1 / np.tan(steer), rtol=1e-12)
        v = float(np.linalg.norm(np.asarray(tr.v[-1])))
        out[ackermann] = (v / float(tr.omega_body[-1, 1]), v, np.asarray(tr.v_slip_lat[-1]))
    r1, v1, slip1 = out[1.0]
    r0, v0, slip0 = out[0.0]
    assert abs(r1 / radius - 1) < 3e-3
    assert r0 / radius - 1 > 0.02  # parallel: 2.7 % wider
    assert abs(slip1[0] - slip1[1]) < 1e-3 < abs(slip0[0] - slip0[1])  # [m/s]: the front tires agree, or fight
    assert v0 < v1 - 0.1  # scrub [m/s]

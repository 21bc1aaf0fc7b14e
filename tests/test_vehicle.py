"""Vehicles: wheels on axles, the four-wheel car and the quarter car (jaxwheel.vehicle).

Every car test uses one model structure (flat road, constant inputs given as JAX
arrays), so one compiled solver serves them all; the quarter car has its own.
"""

from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxwheel as jw
from jaxwheel.road import OscillatingRoad
from jaxwheel.vehicle.dynamics import mechanics, static_forces
from jaxwheel.config.vehicle import load_vehicle_config, parse_vehicle_config

def A(x):
    """A strongly typed float64 JAX array (weakly typed values would retrace the solver)."""
    return jnp.asarray(x, dtype=jnp.float64)


N = 201
CONFIGS = Path(__file__).resolve().parents[1] / "configs"
G = 9.80665
M_S, M_U, L, A_CG = 1400.0, 40.0, 2.6, 1.1  # Vehicle.from_geometry defaults
B_CG = L - A_CG


def C(v):
    return jw.ConstantTorque(A(float(v)))


def make_car(**kw):
    """A car whose inputs are all constant torques holding JAX arrays (one solver structure)."""
    return jw.Vehicle.from_geometry(drive=[C(0) for _ in range(4)], brake=[C(0) for _ in range(4)], steering=C(0), **kw)


def with_inputs(car, drive=(0, 0, 0, 0), steer=0.0):
    return eqx.tree_at(
        lambda c: tuple(k.drive.value for k in c.corners) + (c.steering.value,),
        car,
        tuple(A(float(d)) for d in drive) + (A(float(steer)),),
    )


@pytest.fixture(scope="module")
def car():
    return make_car()


@pytest.fixture(scope="module")
def rest(car):
    return jw.vehicle_initial_state(car)


@pytest.fixture(scope="module")
def rolling(car):
    return jw.vehicle_initial_state(car, speed=10.0)


def static_loads():
    """Closed-form wheel loads: the sprung weight split by the mass centre's position, plus each wheel."""
    front = M_S * G * B_CG / L / 2 + M_U * G
    rear = M_S * G * A_CG / L / 2 + M_U * G
    return np.array([front, front, rear, rear])


# --------------------------------------------------------------------------- static equilibrium


def test_car_at_rest_has_the_static_loads_and_does_not_move(car, rest):
    tr = jw.simulate_vehicle(car, rest, jnp.linspace(0, 1, N))
    assert tr.messages() == ["success"]
    f_n = np.asarray(tr.f_n)
    # loads sum to the weight and split front/rear as F_front = m g b / L (+ the unsprung wheels)
    np.testing.assert_allclose(f_n.sum(axis=1), (M_S + 4 * M_U) * G, rtol=1e-12)
    np.testing.assert_allclose(f_n, np.broadcast_to(static_loads(), f_n.shape), rtol=1e-11)
    # nothing moves: no bounce, no creep
    assert np.abs(np.asarray(tr.r) - np.asarray(rest.r)).max() < 1e-12
    assert np.abs(np.asarray(tr.travel) - np.asarray(rest.travel)).max() < 1e-12
    assert np.abs(np.asarray(tr.angles)).max() < 1e-12


def test_equilibrium_of_an_asymmetric_car_balances_forces_and_moments(car):
    # softer front-left spring, heavier right rear wheel: the chassis rolls and pitches at rest
    odd = eqx.tree_at(
        lambda c: (c.corners[0].suspension.preload, c.corners[3].wheel.m, c.chassis.m),
        car,
        (A(3000.0), A(55.0), A(1500.0)),
    )
    s0 = jw.vehicle_initial_state(odd)
    q = odd.pack(s0)[: odd.n_q]
    assert float(jnp.abs(static_forces(odd, q, 0.0)).max()) < 1e-8
    tr = jw.simulate_vehicle(odd, s0, jnp.linspace(0, 0.01, N))
    f_n, contact = np.asarray(tr.f_n[0]), np.asarray(tr.r_road_0[0])
    masses = np.array([1500.0, 40.0, 40.0, 40.0, 55.0])
    centres = np.vstack([np.asarray(tr.r[0]), np.asarray(tr.r_0[0])])
    weight = masses.sum() * G
    np.testing.assert_allclose(f_n.sum(), weight, rtol=1e-12)
    # moments about the vertical through the system's mass centre vanish (contact points as they are)
    cg = masses @ centres / masses.sum()
    np.testing.assert_allclose(f_n @ (contact[:, [0, 2]] - cg[[0, 2]]), 0.0, atol=1e-9 * weight)
    assert abs(float(tr.angles[0, 1])) > 1e-4 and abs(float(tr.angles[0, 2])) > 1e-4  # really tilted


def test_dropped_car_settles_to_the_static_loads(car, rest):
    dropped = eqx.tree_at(lambda s: s.r, rest, rest.r + A([0.0, 0.01, 0.0]))  # 1 cm up, tires still touching
    tr = jw.simulate_vehicle(car, dropped, jnp.linspace(0, 6, N))
    assert tr.messages() == ["success"]
    assert float(np.abs(np.asarray(tr.f_n[0]) / static_loads() - 1).max()) > 0.5  # far from static at first
    np.testing.assert_allclose(np.asarray(tr.f_n[-1]), static_loads(), rtol=1e-8)
    np.testing.assert_allclose(float(tr.f_n[-1].sum()), (M_S + 4 * M_U) * G, rtol=1e-9)
    np.testing.assert_allclose(float(tr.r[-1, 1]), float(rest.r[1]), atol=1e-8)


def test_liftoff_is_reported_with_wheel_and_time(car, rest):
    high = eqx.tree_at(lambda s: s.r, rest, rest.r + A([0.0, 0.03, 0.0]))  # 3 cm up: all four wheels in the air
    tr = jw.simulate_vehicle(car, high, jnp.linspace(0, 0.5, N))
    assert int(tr.status) == jw.VehicleStatus.wheel_lifted_off
    np.testing.assert_array_equal(np.asarray(tr.liftoff_time), 0.0)
    assert np.all(np.asarray(tr.liftoff_impulse) > 0)
    assert tr.messages()[0].startswith("a wheel lost contact with the road (f_n = 0): front-left at t = 0 s")
    assert np.all(np.asarray(tr.f_n[0]) == 0) and np.all(np.asarray(tr.f_n[-1]) > 0)  # it lands


# --------------------------------------------------------------------------- driving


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


def test_axle_wheel_w_roll_is_the_spin_about_frame_a_z(car, rolling):
    # a steady left turn with the chassis pitching and rolling: frame_a moves in every way
    turning = with_inputs(car, drive=(0, 0, 100, 100), steer=0.04)
    tr = jw.simulate_vehicle(turning, rolling, jnp.linspace(0, 2, N))
    assert tr.messages() == ["success"]
    assert float(tr.omega[-1, 1]) > 0.1 and float(tr.angles[-1, 2]) > 0.01  # yaws left, rolls
    w_0, e_axis = np.asarray(tr.w_0), np.asarray(tr.e_axis_0)
    np.testing.assert_allclose(np.asarray(tr.w_roll), np.sum(w_0 * e_axis, axis=-1), atol=1e-12)
    # = spin relative to the carrier + the chassis' rotation about the axle (steering turns about y, normal to it)
    chassis_part = np.einsum("tj,twj->tw", np.asarray(tr.omega), e_axis)
    np.testing.assert_allclose(np.asarray(tr.w_roll), np.asarray(tr.spin_rate) + chassis_part, atol=1e-12)
    # frame_a z is the chassis z axis turned by the steering angle about chassis y
    d = np.asarray(tr.steer)
    expected = np.einsum("tij,twj->twi", np.asarray(tr.R), np.stack([np.sin(d), 0 * d, np.cos(d)], axis=-1))
    np.testing.assert_allclose(e_axis, expected, atol=1e-14)
    np.testing.assert_allclose(d[:, :2], 0.04)
    np.testing.assert_allclose(d[:, 2:], 0.0)


def test_energy_is_conserved_with_frictionless_undamped_tires():
    joint = jw.vehicle_joint(mu_A=A(0.0), mu_S=A(0.0), d_z=A(0.0))
    car = make_car(joint=joint, damping=(A(0.0), A(0.0)))
    s0 = jw.vehicle_initial_state(car, speed=10.0)
    # dropped 1 cm while heaving, pitching, travelling and with wheels spinning at odd rates
    s1 = eqx.tree_at(
        lambda s: (s.r, s.v, s.omega_body, s.spin_rate, s.travel_rate),
        s0,
        (s0.r + A([0, 0.01, 0]), s0.v + A([0, 0.3, 0]), A([0.0, 0.0, 0.4]), s0.spin_rate * A([1.0, 0.9, 1.1, 1.2]), A([0.1, 0.1, -0.1, -0.1])),
    )
    tr = jw.simulate_vehicle(car, s1, jnp.linspace(0, 2, N), rtol=1e-10, atol=1e-12)
    assert int(tr.status) in (jw.VehicleStatus.success, jw.VehicleStatus.wheel_lifted_off)
    e = np.asarray(tr.energy)
    assert np.ptp(np.asarray(tr.travel)) > 0.02 and np.ptp(np.asarray(tr.angles[:, 1])) > 0.01  # it really moves
    assert np.abs(e - e[0]).max() < 1e-10 * e[0]  # kinetic + gravity + springs + tires [J]
    # no horizontal force at all: the horizontal momentum is conserved too
    p_x = M_S * np.asarray(tr.v[:, 0]) + M_U * np.asarray(tr.v_0[:, :, 0]).sum(axis=1)
    assert np.abs(p_x - p_x[0]).max() < 1e-8 * abs(p_x[0])


def test_power_balance_of_the_elastic_contact_law():
    # dE/dt along the vector field equals the power the tire law does beyond its potential
    # 0.5 c_z pen^2: sum f_n (e_n_0 . vContact_0 + der(pen)). It vanishes for upright wheels;
    # on a cambered wheel the spec's pen (measured in the wheel plane) and f_n (along e_n_0)
    # are not work-conjugate, so the frictionless car is not exactly conservative when it rolls.
    joint = jw.vehicle_joint(mu_A=A(0.0), mu_S=A(0.0), d_z=A(0.0))
    car = make_car(joint=joint, damping=(A(0.0), A(0.0)))
    s0 = jw.vehicle_initial_state(car, speed=10.0)

    def energy_rate(s):
        y = jnp.concatenate([car.pack(s), jnp.zeros(4)])
        deriv = mechanics(car, y, 0.0, observe=False)["deriv"]
        _, de = jax.jvp(lambda y: mechanics(car, y, 0.0)["energy"], (y,), (deriv,))
        o = mechanics(car, y, 0.0)
        power = jnp.sum(o["f_n"] * (jnp.sum(o["e_n_0"] * o["vContact_0"], axis=-1) + o["der_pen"]))
        return de, power, o["e_axis_0"][:, 1]

    f = jax.jit(energy_rate)
    upright = eqx.tree_at(lambda s: (s.omega_body, s.travel_rate), s0, (A([0.0, 0.3, 0.4]), A([0.1, 0.1, -0.1, -0.1])))
    de, power, camber = f(upright)
    assert abs(float(power)) < 1e-9 and abs(float(de)) < 1e-8
    tilted = eqx.tree_at(lambda s: (s.quat, s.omega_body), upright, (A([np.cos(0.05), np.sin(0.05), 0, 0]), A([0.5, 0.3, 0.4])))
    de, power, camber = f(tilted)
    assert np.all(np.abs(np.asarray(camber)) > 0.09)  # the wheels lean by 0.1 rad
    assert abs(float(power)) > 1.0  # [W]
    np.testing.assert_allclose(float(de), float(power), rtol=1e-9)


# --------------------------------------------------------------------------- batches, gradients


# --------------------------------------------------------------------------- quarter car


def shaker(amplitude, frequency):
    return jw.QuarterCar(road=OscillatingRoad(amplitude=A(amplitude), frequency=A(frequency)))


def linear_response(qc, amplitude, frequency):
    """Complex amplitudes (Z_s, Z_u) of the sprung mass and the wheel centre for road = amplitude sin(w t)."""
    w = 2 * np.pi * frequency
    ms, mu = float(qc.sprung_mass), float(qc.wheel.m)
    k, c = float(qc.suspension.stiffness), float(qc.suspension.damping)
    kt, ct = float(qc.joint.c_z), float(qc.joint.d_z)
    K = np.array([[k + 1j * c * w - ms * w * w, -(k + 1j * c * w)], [-(k + 1j * c * w), k + 1j * c * w + kt + 1j * ct * w - mu * w * w]])
    zs, zu = np.linalg.solve(K, np.array([0.0, (kt + 1j * ct * w) * amplitude]))
    return zs, zu, w


def steady_state(qc, amplitude, frequency):
    """Static equilibrium plus the linear steady-state motion at t = 0 (so there is no transient)."""
    s0 = jw.vehicle_initial_state(qc)
    zs, zu, w = linear_response(qc, amplitude, frequency)
    return s0, jw.QuarterCarState(
        y=s0.y + zs.imag, travel=s0.travel + (zs - zu).imag, spin_angle=0.0,
        vy=w * zs.real, travel_rate=w * (zs - zu).real, spin_rate=0.0,
    )


@pytest.mark.parametrize("frequency", [1.2, 9.0])  # near the body and the wheel-hop resonances
def test_quarter_car_matches_the_linear_transfer_function(frequency):
    amplitude = 1e-3
    qc = shaker(amplitude, frequency)
    s0, s1 = steady_state(qc, amplitude, frequency)
    ts = jnp.linspace(0, 3, N)
    tr = jw.simulate_vehicle(qc, s1, ts, rtol=1e-10, atol=1e-12)
    assert tr.messages() == ["success"] and float(tr.f_n.min()) > 0.5 * float(tr.f_n.max())  # never near lift-off
    zs, zu, w = linear_response(qc, amplitude, frequency)
    t = np.asarray(ts)
    body = float(s0.y) + np.imag(zs * np.exp(1j * w * t))
    wheel = float(s0.y - s0.travel) + np.imag(zu * np.exp(1j * w * t))
    assert np.abs(np.asarray(tr.r[:, 1]) - body).max() < 1e-8 * abs(zs)
    assert np.abs(np.asarray(tr.r_0[:, 0, 1]) - wheel).max() < 1e-8 * abs(zu)
    # and the amplitude ratio is the classic 2-DOF one (body resonance ~1.2 Hz, isolation at 9 Hz)
    assert (abs(zs) / amplitude > 2.0) if frequency < 2 else (abs(zs) / amplitude < 0.15)


def test_quarter_car_liftoff_time_matches_the_linear_prediction():
    amplitude, frequency = 0.03, 9.0
    qc = shaker(amplitude, frequency)
    s0, s1 = steady_state(qc, amplitude, frequency)
    zs, zu, w = linear_response(qc, amplitude, frequency)
    kt, ct = float(qc.joint.c_z), float(qc.joint.d_z)
    pen0 = float(qc.joint.radius) - float(s0.y - s0.travel)
    # tire force of the linear motion: c_z pen + d_z der(pen), pen = pen0 + road - wheel
    t = np.linspace(0, 0.3, 300001)
    z = (amplitude - zu) * np.exp(1j * w * t)
    tension = kt * (pen0 + z.imag) + ct * w * z.real
    t_star = t[np.argmax(tension < 0)]
    ts = jnp.linspace(0, 0.3, N)
    tr = jw.simulate_vehicle(qc, s1, ts, rtol=1e-10, atol=1e-12)
    assert int(tr.status) == jw.VehicleStatus.wheel_lifted_off
    k = int(np.searchsorted(np.asarray(ts), t_star))  # first output time after the lift-off
    assert float(tr.liftoff_time[0]) == float(ts[k])
    assert tr.messages(("wheel",))[0] == f"a wheel lost contact with the road (f_n = 0): wheel at t = {float(ts[k]):.4g} s"


def test_gradient_matches_central_differences():
    qc = shaker(5e-3, 3.0)
    s0 = jw.vehicle_initial_state(qc)
    ts = jnp.linspace(0, 1, N)

    def loss(p):  # suspension damping and tire stiffness
        m = eqx.tree_at(lambda m: (m.suspension.damping, m.joint.c_z), qc, (p[0], p[1]))
        tr = jw.simulate_vehicle(m, s0, ts, rtol=1e-10, atol=1e-12, outputs=("r", "f_n"))
        return jnp.mean((tr.r[:, 1] - s0.y) ** 2) * 1e6 + jnp.mean(tr.f_n) * 1e-3

    p0 = jnp.array([1800.0, 250000.0])
    grad = np.asarray(jax.grad(loss)(p0))
    for i in range(2):
        h = float(p0[i]) * 1e-4
        e = jnp.zeros(2).at[i].set(h)
        cd = lambda h: (float(loss(p0 + e * h)) - float(loss(p0 - e * h))) / (2 * h * float(p0[i]) * 1e-4)
        richardson = (4 * cd(1.0) - cd(2.0)) / 3  # central differences with their h^2 error removed
        np.testing.assert_allclose(grad[i], richardson, rtol=1e-7)


def test_vmapped_batch_equals_single_runs():
    # a shaker sweep: frequency and suspension damping differ per element
    freqs, dampings = (1.2, 4.0, 9.0), (1800.0, 1200.0, 2500.0)
    models = [eqx.tree_at(lambda m: m.suspension.damping, shaker(5e-3, f), A(d)) for f, d in zip(freqs, dampings)]
    states = [jw.vehicle_initial_state(m) for m in models]
    ts = jnp.linspace(0, 2, N)
    stack = lambda xs: jax.tree.map(lambda *x: jnp.stack(x), *xs)
    trb = jw.simulate_vehicle_batch(stack(models), stack(states), ts, rtol=1e-10, atol=1e-12)
    assert trb.f_n.shape == (3, N, 1) and trb.r_road_0.shape == (3, N, 1, 3) and trb.status.shape == (3,)
    for i, (m, s0) in enumerate(zip(models, states)):
        tr = jw.simulate_vehicle(m, s0, ts, rtol=1e-10, atol=1e-12)
        assert int(trb.num_steps[i]) == int(tr.num_steps) and int(trb.status[i]) == int(tr.status) == 0
        # equal up to roundoff (vmapped arithmetic fuses differently), in each variable's units
        for name, tol in {"r": 1e-13, "r_0": 1e-13, "f_n": 1e-9, "travel": 1e-13, "spring_force": 1e-9}.items():
            a, b = np.asarray(getattr(trb, name)[i]), np.asarray(getattr(tr, name))
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=tol, err_msg=name)


@pytest.mark.slow  # a second compilation of the car's solver (vmapped): about a minute
def test_vmapped_car_batch_equals_single_runs(car, rolling):
    cars = [with_inputs(car, drive=(0, 0, 400, 400)), with_inputs(car, drive=(0, 0, 100, 100), steer=0.04)]
    cars[1] = eqx.tree_at(lambda c: tuple(k.joint.mu_A for k in c.corners), cars[1], (A(0.9),) * 4)
    ts = jnp.linspace(0, 2, N)
    batch = jax.tree.map(lambda *x: jnp.stack(x), *cars)
    states = jax.tree.map(lambda *x: jnp.stack(x), rolling, rolling)
    trb = jw.simulate_vehicle_batch(batch, states, ts)
    assert trb.f_n.shape == (2, N, 4) and trb.r_road_0.shape == (2, N, 4, 3)
    for i, c in enumerate(cars):
        tr = jw.simulate_vehicle(c, rolling, ts)
        assert int(trb.num_steps[i]) == int(tr.num_steps)
        # equal up to roundoff (vmapped arithmetic fuses differently), in each variable's units
        atol = {"r": 1e-12, "v": 1e-12, "angles": 1e-13, "f_n": 1e-8, "f_lat": 1e-8, "w_roll": 1e-9, "slip_ratio": 1e-10, "travel": 1e-13}
        for name, tol in atol.items():
            a, b = np.asarray(getattr(trb, name)[i]), np.asarray(getattr(tr, name))
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=tol, err_msg=name)


# --------------------------------------------------------------------------- inputs and errors


@pytest.mark.parametrize(
    "build, message",
    [
        (lambda: jw.Chassis(m=-1.0), r"Chassis: m = -1.0 violates m > 0"),
        (lambda: jw.Chassis(inertia=(100.0, 100.0, 300.0)), "triangle inequalities"),
        (lambda: jw.Chassis(inertia=(100.0, 100.0)), "3 components"),
        (lambda: jw.Suspension(stiffness=0.0), r"Suspension: stiffness = 0.0 violates stiffness > 0"),
        (lambda: jw.Suspension(damping=-1.0), r"damping >= 0"),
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


def test_bad_inputs_to_the_solver(car, rest):
    ts = jnp.linspace(0, 1, N)
    with pytest.raises(ValueError, match="ts: must be finite and strictly increasing"):
        jw.simulate_vehicle(car, rest, ts[::-1])
    with pytest.raises(ValueError, match="state0 does not fit the model"):
        jw.simulate_vehicle(jw.QuarterCar(), rest, ts)
    with pytest.raises(ValueError, match="unknown variable"):
        jw.simulate_vehicle(car, rest, ts, outputs=("f_n", "nonsense"))
    bad = eqx.tree_at(lambda c: c.corners[1].suspension.stiffness, car, np.array(-1.0))
    with pytest.raises(ValueError, match=r"Suspension: stiffness = -1.0 violates stiffness > 0"):
        jw.simulate_vehicle(bad, rest, ts)
    with pytest.raises(ValueError, match="must be a Vehicle or a QuarterCar"):
        jw.vehicle_initial_state(jw.SlippingWheel())
    # a wheel mounted 5 m above the chassis cannot reach the road
    high = eqx.tree_at(lambda c: c.corners[0].position, car, np.array([1.1, 5.0, -0.78]))
    with pytest.raises(ValueError, match="do not touch the road at equilibrium|did not converge"):
        jw.vehicle_initial_state(high)


def test_config_errors_name_file_and_key(tmp_path):
    with pytest.raises(ValueError, match=r"<config>: unknown key 'stiff' in \[vehicle\]"):
        parse_vehicle_config("[vehicle]\nstiff = 1.0\n")
    with pytest.raises(ValueError, match=r"exactly one of \[vehicle\]"):
        parse_vehicle_config("[tire]\nmu_A = 1.0\n")
    with pytest.raises(ValueError, match=r"\[road\] type = 'ice'"):
        parse_vehicle_config('[vehicle]\n[road]\ntype = "ice"\n')
    with pytest.raises(ValueError, match=r"\[vehicle\] stiffness = 1.0: must be a list of 2 numbers"):
        parse_vehicle_config("[vehicle]\nstiffness = 1.0\n")


@pytest.mark.parametrize("name", ["quarter_car_shaker", "car_step_steer", "car_split_mu_braking"])
def test_shipped_configs_load(name):
    cfg = load_vehicle_config(CONFIGS / f"{name}.toml")
    assert isinstance(cfg.model, jw.QuarterCar if name.startswith("quarter") else jw.Vehicle)
    assert cfg.ts[0] == 0.0 and cfg.ts[-1] > 1.0


def test_vehicle_status_shares_the_wheel_status_numbering():
    # simulate.solve_status maps diffrax results for both; only code 2's meaning differs
    shared = {s.name: s.value for s in jw.Status if s is not jw.Status.negative_normal_force}
    assert {s.name: s.value for s in jw.VehicleStatus if s is not jw.VehicleStatus.wheel_lifted_off} == shared
    assert jw.VehicleStatus.wheel_lifted_off == jw.Status.negative_normal_force == 2


def test_new_values_reuse_the_compiled_vehicle_solver(monkeypatch):
    """Changing numeric values never retraces (equinox's trace counter, no global in the library)."""
    import equinox as eqx

    from jaxwheel.vehicle import simulate as vsim

    counted = eqx.debug.assert_max_traces(vsim._solve_one, max_traces=1)
    monkeypatch.setattr(vsim, "_solve_one", counted)
    qc = jw.QuarterCar()
    ts = jnp.linspace(0.0, 0.05, 3)
    outputs = ("travel", "f_n", "r")  # an outputs tuple no other test uses: a fresh compile
    for m in (400.0, 350.0):
        model = eqx.tree_at(lambda q: q.sprung_mass, qc, jnp.asarray(m))
        jw.simulate_vehicle(model, jw.vehicle_initial_state(model), ts, outputs=outputs)
    assert eqx.debug.get_num_traces(counted) == 1

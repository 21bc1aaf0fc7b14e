"""The vehicle's vector field (jaxwheel.vehicle.dynamics): energy and the power of the elastic contact law."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

import jaxwheel as jw
from jaxwheel.vehicle.dynamics import mechanics

from cars import M_S, M_U, N, A, make_car


def test_energy_is_conserved_with_frictionless_undamped_tires():
    joint = jw.vehicle_joint(mu_A=A(0.0), mu_S=A(0.0), d_z=A(0.0))
    car = make_car(joint=joint, damping=(A(0.0), A(0.0)))
    s0 = jw.vehicle_initial_state(car, speed=10.0)
    # dropped 1 cm while heaving, pitching, travelling and with wheels spinning at odd rates
    s1 = eqx.tree_at(
        lambda s: (s.r, s.v, s.omega_body, s.spin_rate, s.travel_rate),
        s0,
        (
            s0.r + A([0, 0.01, 0]),
            s0.v + A([0, 0.3, 0]),
            A([0.0, 0.0, 0.4]),
            s0.spin_rate * A([1.0, 0.9, 1.1, 1.2]),
            A([0.1, 0.1, -0.1, -0.1]),
        ),
    )
    tr = jw.simulate_vehicle(car, s1, jnp.linspace(0, 2, N), rtol=1e-10, atol=1e-12)
    assert int(tr.status) in (jw.VehicleStatus.success, jw.VehicleStatus.wheel_lifted_off)
    e = np.asarray(tr.energy)
    assert np.ptp(np.asarray(tr.travel)) > 0.02 and np.ptp(np.asarray(tr.angles[:, 1])) > 0.01  # it really moves
    assert np.abs(e - e[0]).max() < 1e-10 * e[0]  # kinetic + gravity + springs + tires [J]
    # no horizontal force at all: the horizontal momentum is conserved too
    p_x = M_S * np.asarray(tr.v[:, 0]) + M_U * np.asarray(tr.v_0[:, :, 0]).sum(axis=1)
    assert np.abs(p_x - p_x[0]).max() < 1e-8 * abs(p_x[0])


@eqx.filter_jit
def energy_rate(car, s):
    """(dE/dt along the vector field, the tire law's power beyond its potential, e_axis_0 . y, E, spring_force)."""
    y = jnp.concatenate([car.pack(s), jnp.zeros(4)])
    deriv = mechanics(car, y, 0.0, observe=False)["deriv"]
    e, de = jax.jvp(lambda y: mechanics(car, y, 0.0)["energy"], (y,), (deriv,))
    o = mechanics(car, y, 0.0)
    power = jnp.sum(o["f_n"] * (jnp.sum(o["e_n_0"] * o["vContact_0"], axis=-1) + o["der_pen"]))
    return de, power, o["e_axis_0"][:, 1], e, o["spring_force"]


def test_power_balance_of_the_elastic_contact_law():
    # dE/dt along the vector field equals the power the tire law does beyond its potential
    # 0.5 c_z pen^2: sum f_n (e_n_0 . vContact_0 + der(pen)). It vanishes for upright wheels;
    # on a cambered wheel the spec's pen (measured in the wheel plane) and f_n (along e_n_0)
    # are not work-conjugate, so the frictionless car is not exactly conservative when it rolls.
    joint = jw.vehicle_joint(mu_A=A(0.0), mu_S=A(0.0), d_z=A(0.0))
    car = make_car(joint=joint, damping=(A(0.0), A(0.0)))
    s0 = jw.vehicle_initial_state(car, speed=10.0)
    f = lambda s: energy_rate(car, s)[:3]
    upright = eqx.tree_at(lambda s: (s.omega_body, s.travel_rate), s0, (A([0.0, 0.3, 0.4]), A([0.1, 0.1, -0.1, -0.1])))
    de, power, camber = f(upright)
    assert abs(float(power)) < 1e-9 and abs(float(de)) < 1e-8
    tilted = eqx.tree_at(
        lambda s: (s.quat, s.omega_body), upright, (A([np.cos(0.05), np.sin(0.05), 0, 0]), A([0.5, 0.3, 0.4]))
    )
    de, power, camber = f(tilted)
    assert np.all(np.abs(np.asarray(camber)) > 0.09)  # the wheels lean by 0.1 rad
    assert abs(float(power)) > 1.0  # [W]
    np.testing.assert_allclose(float(de), float(power), rtol=1e-9)


def test_anti_roll_bars_and_bump_stops_conserve_energy():
    # The bars (front 30, rear 20 kN m/rad) and the stops (5 mm clearances) add their
    # potentials to the spring energy: along the vector field of the frictionless, undamped
    # car, dE/dt = 0 at an upright pose (where the tire law is conservative too; see above)
    # with the travels left-right apart and both stops engaged, however the wheels move.
    joint = jw.vehicle_joint(mu_A=A(0.0), mu_S=A(0.0), d_z=A(0.0))
    car = make_car(joint=joint, damping=(A(0.0), A(0.0)))
    car = eqx.tree_at(
        lambda c: (
            (c.anti_roll,)
            + tuple(
                x
                for k in c.corners
                for x in (k.suspension.bump_clearance, k.suspension.rebound_clearance, k.suspension.stop_stiffness)
            )
        ),
        car,
        (A([30000.0, 20000.0]) / 1.56**2,) + (A(0.005), A(0.005), A(2e5)) * 4,
    )
    s0 = jw.vehicle_initial_state(car, speed=10.0)

    travel = A([-0.02, 0.012, -0.008, 0.003])  # FL in the bump stop, FR in the rebound stop
    moving = eqx.tree_at(
        lambda s: (s.travel, s.omega_body, s.travel_rate),
        s0,
        (s0.travel + travel, A([0.0, 0.3, 0.4]), A([0.3, -0.2, 0.1, -0.4])),
    )
    de, power, _, e, force = energy_rate(car, moving)
    *_, force0 = energy_rate(eqx.tree_at(lambda c: c.anti_roll, car, A([0.0, 0.0])), moving)
    # the bars do act (90 to 400 N), and they do no net work
    assert np.abs(np.asarray(force) - np.asarray(force0)).min() > 50.0
    assert abs(float(power)) < 1e-9 and abs(float(de)) < 1e-9 * float(e)


def test_imex_split_sums_to_the_vector_field():
    """The IMEX solver's two terms: the implicit one is each wheel's spin driven by its axle torque and
    the moment of its tire force about the axle over I_axis (nothing else), and the two sum to the field."""
    from jaxwheel.vehicle.dynamics import explicit_field, stiff_field, vector_field

    car = make_car()
    car = eqx.tree_at(
        lambda c: tuple(k.brake.value for k in c.corners), car, (A(1500.0), A(1500.0), A(300.0), A(300.0))
    )
    s0 = jw.vehicle_initial_state(car, speed=10.0)
    s1 = eqx.tree_at(lambda s: s.spin_rate, s0, s0.spin_rate * A([0.2, 0.5, 0.97, 1.0]))  # front wheels near lock
    y = jnp.concatenate([car.pack(s1), jnp.zeros(4)])
    args = (car, jnp.array(True))
    full, stiff, rest = (np.asarray(jax.jit(f)(0.0, y, args)) for f in (vector_field, stiff_field, explicit_field))
    np.testing.assert_allclose(stiff + rest, full, rtol=0, atol=1e-12 * np.abs(full).max())
    assert np.all(stiff[:25] == 0) and np.all(stiff[29:] == 0)  # only the four spin rates
    o = mechanics(car, y, 0.0)
    tire = np.sum(np.cross(np.asarray(o["delta_0"]), np.asarray(o["f_wheel_0"])) * np.asarray(o["e_axis_0"]), axis=-1)
    np.testing.assert_allclose(
        stiff[25:29], (np.asarray(o["axle_torque"]) + tire) / 1.0, rtol=1e-12
    )  # I_axis = 1 kg m^2
    assert np.all(np.abs(stiff[25:27]) > 100.0)  # [rad/s^2]: the locking front wheels are what is stiff

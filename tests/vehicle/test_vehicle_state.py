"""Static equilibrium (jaxwheel.vehicle.state): the car at rest, an asymmetric car, a dropped car settling."""

import equinox as eqx
import jax.numpy as jnp
import numpy as np

import jaxwheel as jw
from jaxwheel.vehicle.dynamics import static_forces

from cars import G, M_S, M_U, N, A, car, rest, static_loads  # noqa: F401  (fixtures)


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

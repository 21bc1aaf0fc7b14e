"""The four-wheel car (jaxwheel.vehicle.car): driving straight."""

import jax.numpy as jnp
import numpy as np

import jaxwheel as jw

from cars import N, car, rolling, with_inputs  # noqa: F401  (fixtures)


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

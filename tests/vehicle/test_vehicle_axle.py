"""A wheel on an axle (jaxwheel.vehicle.axle): its spin and axis in a steady turn."""

import jax.numpy as jnp
import numpy as np

import jaxwheel as jw

from cars import N, car, rolling, with_inputs  # noqa: F401  (fixtures)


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

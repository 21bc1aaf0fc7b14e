import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxwheel as jw
from jaxwheel.rotations import quat_to_matrix


@pytest.mark.parametrize("tilt", [0.0, 0.2, -0.5, 1.0])
@pytest.mark.parametrize("spin", [0.0, np.pi, -2 * np.pi])
def test_rigid_height_is_radius_cos_camber(reference_wheel, tilt, spin):
    # With angles[2] = 0 mod pi, angles[3] is the camber angle.
    s = jw.initial_state(reference_wheel, x=0.2, z=-0.1, angles=(0.4, spin, tilt))
    assert float(s.r_0[1]) == pytest.approx(0.3 * np.cos(tilt), abs=1e-14)
    np.testing.assert_allclose(s.r_0[::2], [0.2, -0.1])
    np.testing.assert_allclose(np.linalg.norm(s.q), 1.0, atol=1e-15)


def test_rigid_vertical_velocity_is_the_constraint_rate(reference_wheel):
    """vy = d/dt [radius cos(camber)] along the motion the angular velocity gives."""
    angles, der_angles = jnp.array([0.1, 0.2, 0.5]), jnp.array([0.3, 4.0, -1.5])
    s = jw.initial_state(reference_wheel, angles=angles, der_angles=der_angles)

    def height(t):
        st = jw.initial_state(reference_wheel, angles=angles + t * der_angles)
        return st.r_0[1]

    vy = jax.jvp(height, (0.0,), (1.0,))[1]
    assert float(s.v_0[1]) == pytest.approx(float(vy), rel=1e-12)


def test_given_y_must_agree_for_rigid_contact(reference_wheel):
    jw.initial_state(reference_wheel, y=0.3, vy=0.0)  # consistent: accepted
    with pytest.raises(ValueError, match="y = 0.25 contradicts the rigid contact constraint, which gives y = 0.3"):
        jw.initial_state(reference_wheel, y=0.25)
    with pytest.raises(ValueError, match="vy = 1.0 contradicts"):
        jw.initial_state(reference_wheel, vy=1.0)


def test_elastic_defaults_touching_and_at_rest():
    wheel = jw.SlippingWheel(jw.SlipWheelJoint(elastic_contact=True))
    s = jw.initial_state(wheel, angles=(0, 0, 0.3), der_angles=(0, 0, 2.0))
    assert float(s.r_0[1]) == pytest.approx(0.3 * np.cos(0.3))
    assert float(s.v_0[1]) == 0.0
    s2 = jw.initial_state(wheel, y=0.5, vy=-1.0)
    assert (float(s2.r_0[1]), float(s2.v_0[1])) == (0.5, -1.0)


def test_spec_convention_spin(reference_wheel):
    s = jw.initial_state(reference_wheel, der_angles=(0, 25, 0.1))
    np.testing.assert_allclose(s.w_0, [0.1, 0.0, 25.0])
    np.testing.assert_allclose(quat_to_matrix(jnp.asarray(s.q)), np.eye(3), atol=1e-15)


def test_flat_initial_orientation_rejected(reference_wheel):
    with pytest.raises(ValueError, match="nearly flat"):
        jw.initial_state(reference_wheel, angles=(0, 0, 1.45))


def test_batched_initial_states(reference_wheel):
    s = jw.initial_state(reference_wheel, vx=np.array([1.0, 2.0, 3.0]), angles=np.array([[0, 0, 0.1]] * 3))
    assert s.r_0.shape == (3, 3) and s.q.shape == (3, 4) and s.angles.shape == (3, 3)
    np.testing.assert_allclose(s.v_0[:, 0], [1, 2, 3])


def test_non_finite_inputs_rejected(reference_wheel):
    with pytest.raises(ValueError, match=r"der_angles = \[0.0, nan, 0.0\]: must be finite"):
        jw.initial_state(reference_wheel, der_angles=(0.0, float("nan"), 0.0))
    s = jw.initial_state(reference_wheel)
    bad = jw.WheelState(r_0=s.r_0, v_0=np.array([np.inf, 0, 0]), q=s.q, w_0=s.w_0, angles=s.angles)
    with pytest.raises(ValueError, match="state0.v_0 = \\[inf, 0.0, 0.0\\]: must be finite"):
        jw.simulate(reference_wheel, bad, np.linspace(0, 1, 3))

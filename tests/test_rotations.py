import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxwheel import rotations as rot


@pytest.mark.parametrize("sequence", rot.VALID_SEQUENCES)
def test_angles_roundtrip_and_quaternion(sequence):
    rng = np.random.default_rng(sum(sequence))
    for _ in range(20):
        a = jnp.array(rng.uniform(-1.3, 1.3, 3))
        if sequence[0] == sequence[2]:
            a = a.at[1].set(jnp.abs(a[1]) + 0.1)  # proper Euler: a2 in (0, pi)
        R = rot.angles_to_matrix(sequence, a)
        np.testing.assert_allclose(rot.quat_to_matrix(rot.angles_to_quat(sequence, a)), R, atol=1e-14)
        np.testing.assert_allclose(rot.matrix_to_angles(sequence, R), a, atol=1e-12)
        alt = rot.alternative_angles(sequence, a)
        np.testing.assert_allclose(rot.angles_to_matrix(sequence, alt), R, atol=1e-12)
        np.testing.assert_allclose(R @ R.T, jnp.eye(3), atol=1e-14)


@pytest.mark.parametrize("sequence", rot.VALID_SEQUENCES)
def test_rate_map_matches_finite_differences(sequence):
    rng = np.random.default_rng(7)
    a = jnp.array(rng.uniform(-1.0, 1.0, 3)).at[1].set(0.6)
    da = jnp.array(rng.normal(size=3))
    R, R_dot = jax.jvp(lambda a: rot.angles_to_matrix(sequence, a), (a,), (da,))
    W = R_dot @ R.T
    np.testing.assert_allclose(W, -W.T, atol=1e-13)
    w = jnp.array([W[2, 1], W[0, 2], W[1, 0]])
    np.testing.assert_allclose(rot.angles_rates_to_w(sequence, a, da), w, atol=1e-13)
    np.testing.assert_allclose(rot.w_to_angles_rates(sequence, a, w), da, atol=1e-12)
    assert float(rot.abs_middle_rate(sequence, R, w)) == pytest.approx(abs(float(da[1])), rel=1e-12)


def test_multibody_sign_convention():
    """At zero angles, der_angles = [d1, d2, d3] is world angular velocity [d3, d1, d2]."""
    w = rot.angles_rates_to_w((2, 3, 1), jnp.zeros(3), jnp.array([0.0, 25.0, 0.1]))
    np.testing.assert_allclose(w, [0.1, 0.0, 25.0])


def test_middle_rate_at_gimbal_lock_is_the_axial_spin():
    # Upright wheel rolled a quarter turn: frame_a's x axis is vertical (det = 0).
    R = rot.angles_to_matrix((2, 3, 1), jnp.array([0.0, np.pi / 2, 0.0]))
    w = jnp.array([0.0, 0.0, -7.0])
    assert float(rot.abs_middle_rate((2, 3, 1), R, w)) == pytest.approx(7.0)


def test_quaternion_derivative_is_rotation_rate():
    q = rot.angles_to_quat((2, 3, 1), jnp.array([0.3, -0.2, 0.5]))
    w = jnp.array([0.4, -1.1, 2.0])
    R, R_dot = jax.jvp(rot.quat_to_matrix, (q,), (rot.quat_derivative(q, w),))
    W = R_dot @ R.T
    np.testing.assert_allclose([W[2, 1], W[0, 2], W[1, 0]], w, atol=1e-13)


@pytest.mark.parametrize("bad", [(1, 1, 2), (2, 3, 3), (0, 1, 2), (1, 2), (1, 2, 4), (1.5, 2, 3), "abc"])
def test_invalid_sequences(bad):
    with pytest.raises(ValueError, match="sequence"):
        rot.check_sequence(bad)

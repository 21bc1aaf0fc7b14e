"""Rotations: unit quaternions for the state, Cardan angles for the spec's outputs.

Conventions (the spec's and Modelica's): a Cardan `sequence` [i, j, k] with
angles (a1, a2, a3) orients frame_a by rotating about world axis i by a1, then
about the new axis j by a2, then about the resulting axis k by a3. The matrix
that maps frame_a vectors to the world is therefore Rot_i(a1) Rot_j(a2) Rot_k(a3)
(`body_to_world`); the spec's `frame_a.R` is its transpose (world to frame_a).

The wheel's orientation is integrated as a quaternion because the spec's default
sequence [2, 3, 1] makes the spin the middle angle, whose rate map is singular
(determinant cos(a2)) twice per revolution of an upright wheel.
"""

import math

import jax.numpy as jnp

from ._types import Array, Float

VALID_SEQUENCES = tuple((i, j, k) for i in (1, 2, 3) for j in (1, 2, 3) for k in (1, 2, 3) if i != j and j != k)
"""All admissible axis sequences: Tait-Bryan (i, j, k distinct) and proper Euler
(k == i), 1-based like the spec."""


def check_sequence(sequence) -> tuple[int, int, int]:
    """Validate a Cardan sequence and return it as a tuple of ints."""
    try:
        seq = tuple(int(s) for s in sequence)
        if any(int(s) != s for s in sequence):
            raise TypeError
    except (TypeError, ValueError):
        raise ValueError(f"sequence = {sequence!r}: must be three axis numbers from {{1, 2, 3}}") from None
    if seq not in VALID_SEQUENCES:
        raise ValueError(
            f"sequence = {list(seq)!r}: must be three axis numbers from {{1, 2, 3}} "
            "with no axis repeated in consecutive positions, e.g. [2, 3, 1]"
        )
    return seq


def unit(axis: int) -> Array:
    """World unit vector of the 1-based axis number."""
    return jnp.eye(3)[axis - 1]


def quat_normalize(q: Float[Array, "4"]) -> Float[Array, "4"]:
    return q / jnp.sqrt(jnp.sum(q * q))


def quat_mul(p: Float[Array, "4"], q: Float[Array, "4"]) -> Float[Array, "4"]:
    """Hamilton product p * q of (w, x, y, z) quaternions."""
    pw, pv = p[0], p[1:]
    qw, qv = q[0], q[1:]
    w = pw * qw - jnp.dot(pv, qv)
    v = pw * qv + qw * pv + jnp.cross(pv, qv)
    return jnp.concatenate([w[None], v])


def quat_about(axis: int, angle) -> Float[Array, "4"]:
    """Quaternion of a rotation by `angle` about the 1-based world axis."""
    half = 0.5 * jnp.asarray(angle)
    return jnp.concatenate([jnp.cos(half)[None], jnp.sin(half) * unit(axis)])


def quat_to_matrix(q: Float[Array, "4"]) -> Float[Array, "3 3"]:
    """Body-to-world rotation matrix of a quaternion (normalised first)."""
    w, x, y, z = quat_normalize(q)
    return jnp.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def quat_derivative(q: Float[Array, "4"], w_0: Float[Array, "3"]) -> Float[Array, "4"]:
    """dq/dt for a world-frame angular velocity w_0: 0.5 (0, w_0) * q."""
    return 0.5 * quat_mul(jnp.concatenate([jnp.zeros(1), w_0]), q)


def axis_rotation(axis: int, angle) -> Float[Array, "3 3"]:
    """Active rotation matrix about a 1-based world axis."""
    c, s = jnp.cos(angle), jnp.sin(angle)
    i = axis - 1
    j, k = (i + 1) % 3, (i + 2) % 3
    m = jnp.zeros((3, 3)).at[i, i].set(1.0)
    m = m.at[j, j].set(c).at[k, k].set(c).at[j, k].set(-s).at[k, j].set(s)
    return m


def angles_to_quat(sequence, angles: Float[Array, "3"]) -> Float[Array, "4"]:
    """Quaternion of body_to_world = Rot_i(a1) Rot_j(a2) Rot_k(a3)."""
    i, j, k = sequence
    q = quat_mul(quat_about(i, angles[0]), quat_about(j, angles[1]))
    return quat_mul(q, quat_about(k, angles[2]))


def angles_to_matrix(sequence, angles: Float[Array, "3"]) -> Float[Array, "3 3"]:
    i, j, k = sequence
    return axis_rotation(i, angles[0]) @ axis_rotation(j, angles[1]) @ axis_rotation(k, angles[2])


def _parity(i0: int, j0: int, k0: int) -> float:
    return 1.0 if (i0, j0, k0) in ((0, 1, 2), (1, 2, 0), (2, 0, 1)) else -1.0


def matrix_to_angles(sequence, R: Float[Array, "3 3"]) -> Float[Array, "3"]:
    """Principal Cardan angles of a body-to-world matrix.

    Tait-Bryan sequences give a2 in [-pi/2, pi/2]; proper Euler ones a2 in
    [0, pi]. The other branch is `alternative_angles`.
    """
    i, j, k = (s - 1 for s in sequence)
    if k != i:
        eps = _parity(i, j, k)
        a2 = jnp.arcsin(jnp.clip(eps * R[i, k], -1.0, 1.0))
        a1 = jnp.arctan2(-eps * R[j, k], R[k, k])
        a3 = jnp.arctan2(-eps * R[i, j], R[i, i])
    else:
        k = 3 - i - j
        eps = _parity(i, j, k)
        a2 = jnp.arccos(jnp.clip(R[i, i], -1.0, 1.0))
        a1 = jnp.arctan2(R[j, i], -eps * R[k, i])
        a3 = jnp.arctan2(R[i, j], eps * R[i, k])
    return jnp.stack([a1, a2, a3])


def alternative_angles(sequence, angles: Float[Array, "3"]) -> Float[Array, "3"]:
    """The second set of Cardan angles giving the same orientation."""
    a1, a2, a3 = angles
    if sequence[2] != sequence[0]:
        a2 = math.pi - a2
    else:
        a2 = -a2
    return jnp.stack([a1 + math.pi, a2, a3 + math.pi])


def rate_axes(sequence, angles: Float[Array, "3"]) -> Float[Array, "3 3"]:
    """World directions u1, u2, u3 (rows) with w_0 = sum(der_angles[m] * u_m)."""
    i, j, k = sequence
    u1 = unit(i)
    r1 = axis_rotation(i, angles[0])
    u2 = r1 @ unit(j)
    u3 = r1 @ axis_rotation(j, angles[1]) @ unit(k)
    return jnp.stack([u1, u2, u3])


def angles_rates_to_w(sequence, angles, der_angles) -> Float[Array, "3"]:
    """World angular velocity w_0 of Cardan angles and their rates."""
    return jnp.asarray(der_angles) @ rate_axes(sequence, angles)


def w_to_angles_rates(sequence, angles, w_0, tiny: float = 1e-300) -> Float[Array, "3"]:
    """der_angles for the angular velocity w_0 at the given angles.

    u2 is orthogonal to u1 and u3, so der_angles[2] = w_0 . u2 exactly and
    stays finite; der_angles[1] and [3] divide by 1 - (u1 . u3)^2 = cos(a2)^2
    (Tait-Bryan) and grow without bound at gimbal lock, as the spec's
    der_angles do.
    """
    u1, u2, u3 = rate_axes(sequence, angles)
    c13 = jnp.dot(u1, u3)
    p1, p2, p3 = jnp.dot(w_0, u1), jnp.dot(w_0, u2), jnp.dot(w_0, u3)
    den = jnp.maximum(1.0 - c13 * c13, tiny)
    return jnp.stack([(p1 - c13 * p3) / den, p2, (p3 - c13 * p1) / den])


def abs_middle_rate(sequence, R: Float[Array, "3 3"], w_0: Float[Array, "3"]) -> Array:
    """|der(angles[2])| from the orientation alone, the same on both branches.

    The middle rate axis u2 is the unit vector along u1 x u3 (u3 is frame_a's
    axis k), up to the branch's sign. At gimbal lock u1 x u3 vanishes; the
    value then is the limit with a3 = 0, where u2 is frame_a's axis j.
    """
    i, j, k = sequence
    n = jnp.cross(unit(i), R[:, k - 1])
    n2 = jnp.sum(n * n)
    locked = n2 < 1e-24
    safe_n = jnp.where(locked, R[:, j - 1], n / jnp.sqrt(jnp.where(locked, 1.0, n2)))
    return jnp.abs(jnp.dot(w_0, safe_n))

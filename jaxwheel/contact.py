"""Contact geometry and tire force of one SlipWheelJoint, on any road.

Shared by the free wheel (`dynamics`) and wheels mounted on axles (`vehicle`).
Vectors are `V3` triples of scalars (see `_vec`).

Geometry (the spec's equations). With a = e_axis_0 and e_n_0 the road normal at
the contact point (s, w): aux = e_n x a, e_long = aux/|aux|, e_lat = -(e_long x e_n),
and d = e_long x a, the unit vector in the wheel plane pointing down towards the
road. The spec's conditions delta.a = 0, delta.e_long = 0 say delta_0 = lam d, and
pen = radius - lam. On a flat or inclined road e_n is constant and this is
closed form; on a curved road e_n depends on the contact point, which depends on
e_n, so (s, w) is the root of a 2-equation system, solved by Newton's method with
its Jacobian from forward-mode autodiff. The iteration count is fixed (no
data-dependent loop inside the vector field): `NEWTON_ITERATIONS` steps from
(s, w) = (x, z) reach machine precision on roads whose curvature radius is larger
than the wheel's (the residual is returned so tests can check it). Derivatives
(velocities, and accelerations for rigid contact) go through the unrolled
iteration, which converges as fast as the iterates do.

- `elastic_contact`: given the wheel centre r_0, find where the ray r_0 + lam d
  meets the road (lam free; pen = radius - lam).
- `rigid_contact`: pen = 0, so delta_0 = radius d; given x, z and the axis, find
  the contact point and the centre height y it implies.
"""

from typing import NamedTuple

import jax
import jax.numpy as jnp

from ._vec import V3
from .friction import limit_S_triple

NEWTON_ITERATIONS = 4
"""Newton steps of the contact-point solve on a curved road."""


class ContactPoint(NamedTuple):
    """The spec's contact variables at one instant."""

    s: object
    """Road surface parameter 1: x of the contact point [m]."""
    w: object
    """Road surface parameter 2: z of the contact point [m]."""
    r_road_0: V3
    """Contact point on the road [m]."""
    delta_0: V3
    """r_road_0 - frame_a.r_0 [m]."""
    e_n_0: V3
    """Road normal at the contact point."""
    aux: V3
    """e_n_0 x e_axis_0."""
    e_long_0: V3
    """Longitudinal contact direction."""
    e_lat_0: V3
    """Lateral contact direction."""
    d: V3
    """e_long_0 x e_axis_0: unit vector from the wheel centre towards the contact point."""
    lam: object
    """delta_0 . d: distance from the wheel centre to the contact point [m] (pen = radius - lam)."""
    residual: object
    """Size of the contact equations' residual at the returned point [m] (0 when closed form)."""


def contact_axes(e_n: V3, e_axis: V3):
    """(aux, e_long_0, e_lat_0, d, |aux|) from the road normal and the wheel axis."""
    aux = e_n.cross(e_axis)
    norm = jnp.sqrt(jnp.maximum(aux.dot(aux), 1e-12))
    e_long = aux / norm
    e_lat = -e_long.cross(e_n)
    d = e_long.cross(e_axis)
    return aux, e_long, e_lat, d, norm


def _newton2(residual, s, w):
    """Fixed-count Newton iteration on a 2-equation system of two scalars."""
    for _ in range(NEWTON_ITERATIONS):
        f, (j11, j21) = jax.jvp(residual, (s, w), (jnp.ones_like(s), jnp.zeros_like(w)))
        _, (j12, j22) = jax.jvp(residual, (s, w), (jnp.zeros_like(s), jnp.ones_like(w)))
        det = j11 * j22 - j12 * j21
        s = s - (j22 * f[0] - j12 * f[1]) / det
        w = w - (j11 * f[1] - j21 * f[0]) / det
    return s, w


def _point(road, s, w, t, r_0: V3, e_axis: V3, residual) -> ContactPoint:
    p = V3(s, road.height(s, w, t), w)
    e_n = road.normal(s, w, t)
    aux, e_long, e_lat, d, _ = contact_axes(e_n, e_axis)
    delta = p - r_0
    return ContactPoint(s, w, p, delta, e_n, aux, e_long, e_lat, d, delta.dot(d), residual)


def elastic_contact(road, r_0: V3, e_axis: V3, t) -> ContactPoint:
    """Contact point of a wheel centred at r_0 (free height) with axis e_axis on `road` at time t."""

    def ray(s, w):
        # Where the ray r_0 + lam d(s, w) meets the tangent plane at (s, w); at the
        # root the ray's point is the road point itself.
        p = V3(s, road.height(s, w, t), w)
        e_n = road.normal(s, w, t)
        _, _, _, d, _ = contact_axes(e_n, e_axis)
        lam = (p - r_0).dot(e_n) / d.dot(e_n)
        return r_0 + d * lam, p

    def residual(s, w):
        q, p = ray(s, w)
        return (q.x - p.x, q.z - p.z)

    s, w = _newton2(residual, r_0.x, r_0.z)
    q, p = ray(s, w)
    return _point(road, s, w, t, r_0, e_axis, jnp.sqrt((q - p).dot(q - p)))


def rigid_contact(road, x, z, e_axis: V3, t, radius) -> tuple[object, ContactPoint]:
    """(y, contact point) of a wheel of `radius` touching `road` (pen = 0) with centre (x, ., z)."""

    def residual(s, w):
        _, _, _, d, _ = contact_axes(road.normal(s, w, t), e_axis)
        return (x + radius * d.x - s, z + radius * d.z - w)

    s, w = _newton2(residual, x, z)
    _, _, _, d, _ = contact_axes(road.normal(s, w, t), e_axis)
    y = road.height(s, w, t) - radius * d.y
    f = residual(s, w)
    return y, _point(road, s, w, t, V3(x, y, z), e_axis, jnp.sqrt(f[0] ** 2 + f[1] ** 2))


def safe_norm2(a, b):
    """sqrt(a^2 + b^2) with a zero (not NaN) gradient at the origin."""
    sq = a * a + b * b
    nz = sq > 0
    return jnp.where(nz, jnp.sqrt(jnp.where(nz, sq, 1.0)), 0.0)


class TireForce(NamedTuple):
    """The slip law's variables; the force on the wheel is f_wheel_0 = f_n * u."""

    u: V3
    """f_wheel_0 / f_n [-]."""
    vContact_0: V3
    """Velocity of the wheel's material point at the contact [m/s]."""
    v_slip_long: object
    v_slip_lat: object
    v_slip: object
    vAdhesion: object
    vSlide: object
    mu: object
    """f / f_n [-]."""


def tire_force(joint, cp: ContactPoint, v_0: V3, w_0: V3, w_roll, mu_factor=1.0) -> TireForce:
    """The spec's slip kinematics and friction law at a contact point.

    `w_roll` is the rolling rate that sets the slip thresholds (der(angles[2]) for a
    free wheel, the spin about frame_a's z axis on an axle); only |w_roll| enters.
    `mu_factor` scales mu_A and mu_S (a road's local friction).
    """
    v_contact = v_0 + w_0.cross(cp.delta_0)
    v_slip_long = v_contact.dot(cp.e_long_0)
    v_slip_lat = v_contact.dot(cp.e_lat_0)
    v_slip = safe_norm2(v_slip_long, v_slip_lat) + joint.v_small
    rolling = jnp.abs(joint.radius * w_roll)
    vAdhesion = jnp.maximum(joint.vAdhesion_min, joint.sAdhesion * rolling)
    vSlide = jnp.maximum(joint.vSlide_min, joint.sSlide * rolling)
    mu = limit_S_triple(vAdhesion, vSlide, joint.mu_A * mu_factor, joint.mu_S * mu_factor, v_slip)
    u = cp.e_n_0 - (cp.e_lat_0 * v_slip_lat + cp.e_long_0 * v_slip_long) * (mu / v_slip)
    return TireForce(u, v_contact, v_slip_long, v_slip_lat, v_slip, vAdhesion, vSlide, mu)

"""The reduced ODE of a free SlippingWheel on the plane y = 0.

The spec's relations form a DAE: the contact point is defined implicitly by
dot(delta_0, e_axis_0) = 0 and dot(delta_0, e_long_0) = 0, and rigid contact adds
pen = 0 with f_n as its multiplier. On the flat plane all of this has closed
forms, so the solver integrates an ODE:

- contact point: delta_0 = lam * d with d = e_long_0 x e_axis_0 (the unit vector
  in the wheel plane pointing down to the road) and lam = y / cos(camber),
  cos(camber) = |e_n_0 x e_axis_0|; so pen = radius - lam.
- rigid contact: lam = radius, y = radius*cos(camber) and vy its time derivative
  are functions of the orientation. Every contact force is f_n times a vector
  u(positions, velocities) (f_wheel_0 = f_n e_n_0 - f_lat e_lat_0 - f_long e_long_0
  with f = f_n mu), so the accelerations are affine in f_n and the
  acceleration-level constraint ddot(y) = radius * ddot(cos(camber)) is one
  linear equation for f_n: no Newton iteration in the vector field.
- elastic contact: y, vy are states and f_n = max(0, c_z*pen + d_z*der(pen)).

States (one flat float64 array; small-op pytrees are slow on XLA:CPU):
rigid   [x, z, vx, vz, q(4), w_0(3), liftoff]   (liftoff = integral of max(0, -f_n) dt)
elastic [x, y, z, vx, vy, vz, q(4), w_0(3)]
The orientation is a quaternion (see `rotations`), w_0 the world angular velocity.
"""

import jax.numpy as jnp

from ._types import Array, Float
from .friction import limit_S_triple
from .rotations import abs_middle_rate, quat_derivative, quat_to_matrix
from .state import WheelState
from .wheel import SlippingWheel

E_N = jnp.array([0.0, 1.0, 0.0])
"""e_n_0 of the flat road."""
E_S = jnp.array([1.0, 0.0, 0.0])
"""e_s_0 of the flat road (its heading)."""


def state_size(wheel: SlippingWheel) -> int:
    return 13 if wheel.joint.elastic_contact else 12


def pack(wheel: SlippingWheel, state: WheelState) -> Float[Array, " n"]:
    """Flat solver state of one (unbatched) WheelState."""
    r, v = jnp.asarray(state.r_0), jnp.asarray(state.v_0)
    q, w = jnp.asarray(state.q), jnp.asarray(state.w_0)
    if wheel.joint.elastic_contact:
        return jnp.concatenate([r, v, q, w])
    return jnp.concatenate([r[::2], v[::2], q, w, jnp.zeros(1)])


def _safe_norm2(a, b):
    """sqrt(a^2 + b^2) with a zero (not NaN) gradient at the origin."""
    sq = a * a + b * b
    nz = sq > 0
    return jnp.where(nz, jnp.sqrt(jnp.where(nz, sq, 1.0)), 0.0)


def mechanics(wheel: SlippingWheel, s: Float[Array, " n"]) -> dict[str, Array]:
    """Every quantity of the spec at the flat state `s`, plus `deriv` = ds/dt.

    The vector field uses only `deriv`; XLA removes the rest there.
    """
    joint, body = wheel.joint, wheel.body
    radius = joint.radius
    if joint.elastic_contact:
        x, y, z, vx, vy, vz = (s[i] for i in range(6))
        q, w_0 = s[6:10], s[10:13]
    else:
        x, z, vx, vz = (s[i] for i in range(4))
        q, w_0 = s[4:8], s[8:11]
    R = quat_to_matrix(q)
    e_axis = R[:, 2]
    # Contact frame (the spec's aux, e_long_0, e_lat_0); on y = 0, aux = (a_z, 0, -a_x).
    aux = jnp.cross(E_N, e_axis)
    cos_camber = jnp.sqrt(jnp.maximum(aux @ aux, 1e-12))
    e_long = aux / cos_camber
    e_lat = -jnp.cross(e_long, E_N)
    d = jnp.cross(e_long, e_axis)
    a_dot = jnp.cross(w_0, e_axis)
    cos_camber_dot = -e_axis[1] * a_dot[1] / cos_camber
    if joint.elastic_contact:
        lam = y / cos_camber
        pen = radius - lam
        pen_dot = -(vy * cos_camber - y * cos_camber_dot) / cos_camber**2
    else:
        lam = radius
        y, vy = radius * cos_camber, radius * cos_camber_dot
        pen = jnp.zeros_like(radius)
    r_0 = jnp.stack([x, y, z])
    v_0 = jnp.stack([vx, vy, vz])
    delta = lam * d
    r_road = r_0 + delta
    v_contact = v_0 + jnp.cross(w_0, delta)
    v_slip_long = v_contact @ e_long
    v_slip_lat = v_contact @ e_lat
    v_slip = _safe_norm2(v_slip_long, v_slip_lat) + joint.v_small
    # Only |w_roll| enters the slip law, and it is the same on both Cardan
    # branches, so it is well defined from the quaternion.
    w_roll_abs = abs_middle_rate(joint.sequence, R, w_0)
    vAdhesion = jnp.maximum(joint.vAdhesion_min, joint.sAdhesion * jnp.abs(radius * w_roll_abs))
    vSlide = jnp.maximum(joint.vSlide_min, joint.sSlide * jnp.abs(radius * w_roll_abs))
    mu = limit_S_triple(vAdhesion, vSlide, joint.mu_A, joint.mu_S, v_slip)
    # f_wheel_0 = f_n * u: friction opposes the contact-point slip velocity.
    u = E_N - mu * (v_slip_lat * e_lat + v_slip_long * e_long) / v_slip

    m, I_axis, I_long = body.m, body.I_axis, body.I_long
    gvec = wheel.g * wheel.n / jnp.sqrt(wheel.n @ wheel.n)

    def inv_inertia(vec):
        # World inertia I_long*1 + (I_axis - I_long) e_axis e_axis^T, inverted.
        return vec / I_long + (1.0 / I_axis - 1.0 / I_long) * e_axis * (e_axis @ vec)

    w_axis = w_0 @ e_axis
    gyro = (I_axis - I_long) * w_axis * jnp.cross(w_0, e_axis)  # w_0 x (I w_0)
    p = inv_inertia(jnp.cross(delta, u))  # angular acceleration per unit f_n
    w_dot0 = -inv_inertia(gyro)
    if joint.elastic_contact:
        f_n = jnp.maximum(0.0, joint.c_z * pen + joint.d_z * pen_dot)
    else:
        # ddot(y) = f_n u_y/m + g_y must equal radius*ddot(cos_camber), with
        # ddot(cos_camber) = -a_dot_y^2/cos^3 - a_y*ddot(a_y)/cos and
        # ddot(a_y) = w_dot . (e_axis x e_y) + (w_0 x a_dot)_y, w_dot = f_n p + w_dot0.
        k = jnp.cross(e_axis, E_N)
        ratio = radius * e_axis[1] / cos_camber
        alpha = u[1] / m + ratio * (p @ k)
        beta = (
            -gvec[1]
            - radius * a_dot[1] ** 2 / cos_camber**3
            - ratio * (w_dot0 @ k + jnp.cross(w_0, a_dot)[1])
        )
        f_n = beta / alpha
    f_wheel = f_n * u
    acc = f_wheel / m + gvec
    w_dot = f_n * p + w_dot0
    q_dot = quat_derivative(q, w_0)
    if joint.elastic_contact:
        deriv = jnp.concatenate([v_0, acc, q_dot, w_dot])
    else:
        liftoff = jnp.maximum(0.0, -f_n)
        deriv = jnp.concatenate([v_0[::2], acc[::2], q_dot, w_dot, liftoff[None]])

    f = f_n * mu
    v_along = v_0 @ e_long
    denom = jnp.where(jnp.abs(v_along) < joint.v_small, joint.v_small, v_along)
    energy = 0.5 * m * (v_0 @ v_0) + 0.5 * (I_long * (w_0 @ w_0) + (I_axis - I_long) * w_axis**2) - m * (gvec @ r_0)
    return dict(
        deriv=deriv,
        x=x,
        y=y,
        z=z,
        R=R.T,
        r_road_0=r_road,
        f_wheel_0=f_wheel,
        f_n=f_n,
        f_lat=f * v_slip_lat / v_slip,
        f_long=f * v_slip_long / v_slip,
        e_axis_0=e_axis,
        delta_0=delta,
        pen=pen,
        e_n_0=E_N,
        e_lat_0=e_lat,
        e_long_0=e_long,
        e_s_0=E_S,
        s=r_road[0],
        w=r_road[2],
        v_0=v_0,
        w_0=w_0,
        vContact_0=v_contact,
        aux=aux,
        v_slip_long=v_slip_long,
        v_slip_lat=v_slip_lat,
        v_slip=v_slip,
        slip_ratio=v_slip_long / denom,
        f=f,
        vAdhesion=vAdhesion,
        vSlide=vSlide,
        w_axis=w_axis,
        energy=energy,
        flatness=jnp.abs(e_axis @ E_N),
    )


def vector_field(t, s, wheel: SlippingWheel):
    """diffrax vector field: d(state)/dt."""
    return mechanics(wheel, s)["deriv"]

"""The reduced ODE of a free SlippingWheel, on the plane y = 0 or on a road surface.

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

On a road (joint.surface, `wheel.road`) the same structure holds with the contact
point (s, w) from the spec's tangency conditions (`contact`): rigid contact makes y
a function Y(x, z, e_axis, t) whose rate vy and acceleration (affine in the
accelerations, hence in f_n) come from implicit differentiation of the contact
conditions (`contact.rigid_contact_motion`), so f_n is again one linear equation;
elastic contact takes der(pen) the same way (`contact.elastic_lam_rate`). The
flat path (surface = false) is the closed form above, untouched.

States (one flat float64 array; small-op pytrees are slow on XLA:CPU):
rigid   [x, z, vx, vz, q(4), w_0(3), liftoff]   (liftoff = integral of max(0, -f_n) dt)
elastic [x, y, z, vx, vy, vz, q(4), w_0(3)]
followed, only where the joint has a `relaxation` (transient slip), by the contact deflections
[u_long, u_lat] [m] (`jaxwheel.tire.transient`; they start at 0).
The orientation is a quaternion (see `rotations`), w_0 the world angular velocity.
"""

import jax
import jax.numpy as jnp

from ._types import Array, Float
from ._vec import V3, quat_columns, quat_rate
from .contact import (
    ContactPoint,
    elastic_contact,
    elastic_lam_rate,
    rigid_contact_motion,
    tire_force,
    transient_outputs,
)
from .state import WheelState
from .wheel import SlippingWheel

E_N = V3(0.0, 1.0, 0.0)
"""e_n_0 of the flat road."""
E_S = V3(1.0, 0.0, 0.0)
"""e_s_0 of the flat road (its heading)."""
_UNIT = {1: V3(1.0, 0.0, 0.0), 2: V3(0.0, 1.0, 0.0), 3: V3(0.0, 0.0, 1.0)}


def state_size(wheel: SlippingWheel) -> int:
    return mechanical_size(wheel) + (0 if wheel.joint.relaxation is None else 2)


def mechanical_size(wheel: SlippingWheel) -> int:
    """The states before the transient slip's deflections (rigid contact: the liftoff integral is the last)."""
    return 13 if wheel.joint.elastic_contact else 12


def pack(wheel: SlippingWheel, state: WheelState) -> Float[Array, " n"]:
    """Flat solver state of one (unbatched) WheelState."""
    r, v = jnp.asarray(state.r_0), jnp.asarray(state.v_0)
    q, w = jnp.asarray(state.q), jnp.asarray(state.w_0)
    extra = [] if wheel.joint.relaxation is None else [jnp.zeros(2)]
    if wheel.joint.elastic_contact:
        return jnp.concatenate([r, v, q, w, *extra])
    return jnp.concatenate([r[::2], v[::2], q, w, jnp.zeros(1), *extra])


def _abs_middle_rate(sequence, columns, w_0: V3):
    """|der(angles[2])| from the orientation alone (see rotations.abs_middle_rate)."""
    i, j, k = sequence
    n = _UNIT[i].cross(columns[k - 1])
    n2 = n.dot(n)
    locked = n2 < 1e-24
    inv = jax.lax.rsqrt(jnp.where(locked, 1.0, n2))
    fallback = w_0.dot(columns[j - 1])
    return jnp.abs(jnp.where(locked, fallback, w_0.dot(n) * inv))


def _flat_contact_axes(a: V3):
    """contact_axes(E_N, a) written out for the plane y = 0, plus 1/cos(camber).

    With e_n = (0, 1, 0): aux = (a_z, 0, -a_x), |aux| = cos(camber),
    e_lat = -(e_long x e_n) and d = e_long x a = (a_x a_y, -cos^2, a_z a_y)/cos.
    """
    cos2 = jnp.maximum(a.x * a.x + a.z * a.z, 1e-12)
    inv_cos = jax.lax.rsqrt(cos2)
    cos_camber = cos2 * inv_cos
    ex, ez = a.z * inv_cos, -a.x * inv_cos
    zero = jnp.zeros_like(ex)
    aux = V3(a.z, zero, -a.x)
    e_long = V3(ex, zero, ez)
    e_lat = V3(ez, zero, -ex)
    d = V3(-ez * a.y, -cos_camber, ex * a.y)
    return aux, e_long, e_lat, d, cos_camber, inv_cos


def mechanics(wheel: SlippingWheel, s: Float[Array, " n"], t=0.0, *, observe: bool = True) -> dict:
    """Every quantity of the spec at the flat state `s`, plus `deriv` = ds/dt.

    Vectors are `V3` triples of scalars so that the batched right-hand side
    vectorises (see `_vec`). With `observe=False` only `deriv` and `flatness`
    are returned (the vector field).
    """
    joint, body = wheel.joint, wheel.body
    radius = joint.radius
    if joint.elastic_contact:
        x, y, z, vx, vy, vz = (s[i] for i in range(6))
        q, w_0 = s[6:10], V3(s[10], s[11], s[12])
    else:
        x, z, vx, vz = (s[i] for i in range(4))
        q, w_0 = s[4:8], V3(s[8], s[9], s[10])
    columns = quat_columns(q)
    e_axis = columns[2]
    m, I_axis, I_long = body.m, body.I_axis, body.I_long
    n_g = V3.of(wheel.n)
    gvec = n_g * (wheel.g / jnp.sqrt(n_g.dot(n_g)))

    inv_I_long, inv_I_axis = 1.0 / I_long, 1.0 / I_axis
    inv_m = 1.0 / m

    def inv_inertia(vec):
        # World inertia I_long*1 + (I_axis - I_long) e_axis e_axis^T, inverted.
        return vec * inv_I_long + e_axis * ((inv_I_axis - inv_I_long) * e_axis.dot(vec))

    w_axis = w_0.dot(e_axis)
    gyro = w_0.cross(e_axis) * ((I_axis - I_long) * w_axis)  # w_0 x (I w_0)
    tau = wheel.tau(t)
    # The axle torque acts about e_axis_0, an inertia eigenvector: I^-1 (tau e) = e tau / I_axis;
    # the gyroscopic torque is perpendicular to e_axis_0, where I^-1 is 1/I_long.
    w_dot0 = e_axis * (tau * inv_I_axis) - gyro * inv_I_long
    a_dot = w_0.cross(e_axis)
    if joint.surface:
        road = wheel.road
        t = jnp.asarray(t, dtype=x.dtype)
        if joint.elastic_contact:
            r_0, v_0 = V3(x, y, z), V3(vx, vy, vz)
            cp = elastic_contact(road, r_0, e_axis, t)
            lam = cp.lam
            pen = radius - lam
            pen_dot = -elastic_lam_rate(road, cp, r_0, e_axis, t, v_0, a_dot)
        else:
            # pen = 0 makes the centre height a function of x, z, the axis and time:
            # its rate and its acceleration, affine in the accelerations, by implicit
            # differentiation of the contact conditions (`contact.RigidMotion`).
            motion = rigid_contact_motion(road, x, z, vx, vz, e_axis, a_dot, t, radius)
            y, vy, cp = motion.y, motion.vy, motion.cp
            lam = radius
            pen = jnp.zeros_like(radius)
            v_0 = V3(vx, vy, vz)
            r_0 = V3(x, y, z)
        aux, e_long, e_lat, d, e_n = cp.aux, cp.e_long_0, cp.e_lat_0, cp.d, cp.e_n_0
        delta = cp.delta_0
        mu_factor = road.mu_factor(cp.s, cp.w)
        flatness = jnp.abs(e_n.dot(e_axis))
    else:
        # Contact frame (the spec's aux, e_long_0, e_lat_0); on y = 0, aux = (a_z, 0, -a_x).
        aux, e_long, e_lat, d, cos_camber, inv_cos = _flat_contact_axes(e_axis)
        cos_camber_dot = -e_axis.y * a_dot.y * inv_cos
        if joint.elastic_contact:
            lam = y * inv_cos
            pen = radius - lam
            pen_dot = -(vy - lam * cos_camber_dot) * inv_cos
        else:
            lam = radius
            y, vy = radius * cos_camber, radius * cos_camber_dot
            pen = jnp.zeros_like(radius)
        v_0 = V3(vx, vy, vz)
        r_0 = V3(x, y, z)
        delta = d * lam
        cp = ContactPoint(None, None, r_0 + delta, delta, E_N, aux, e_long, e_lat, d, lam, 0.0)
        mu_factor = 1.0
        flatness = jnp.abs(e_axis.y)
    # Only |w_roll| enters the slip law, and it is the same on both Cardan
    # branches, so it is well defined from the quaternion.
    w_roll_abs = _abs_middle_rate(joint.sequence, columns, w_0)
    # elastic contact knows f_n before the tangential force (a load-sensitive law reads it)
    f_n_elastic = jnp.maximum(0.0, joint.c_z * pen + joint.d_z * pen_dot) if joint.elastic_contact else None
    n_mech = mechanical_size(wheel)
    deflection = None if joint.relaxation is None else (s[n_mech], s[n_mech + 1])
    tire = tire_force(
        joint,
        cp,
        v_0,
        w_0,
        w_roll_abs,
        mu_factor,
        f_n=f_n_elastic,
        e_axis=e_axis,
        moments=observe,
        deflection=deflection,
    )
    u, v_contact, mu, v_slip = tire.u, tire.vContact_0, tire.mu, tire.v_slip
    v_slip_long, v_slip_lat = tire.v_slip_long, tire.v_slip_lat
    vAdhesion, vSlide = tire.vAdhesion, tire.vSlide

    p = inv_inertia(delta.cross(u))  # angular acceleration per unit f_n
    if joint.elastic_contact:
        f_n = f_n_elastic
    elif joint.surface:
        # ddot(y) = f_n u_y/m + g_y must equal the constraint's ddot(y) = Y0 + f_n Y1:
        # Y0 with the f_n-free accelerations (gravity; w_dot0, so
        # ddot(e_axis) = w_dot0 x a + w_0 x (w_0 x a)), Y1 per unit f_n (u/m; p x a).
        Y0 = motion.ddot_y(gvec.x, gvec.z, w_dot0.cross(e_axis) + w_0.cross(a_dot))
        Y1 = motion.linear(u.x * inv_m, u.z * inv_m, p.cross(e_axis))
        f_n = (Y0 - gvec.y) / (u.y * inv_m - Y1)
    else:
        # ddot(y) = f_n u_y/m + g_y must equal radius*ddot(cos_camber), with
        # ddot(cos_camber) = -a_dot_y^2/cos^3 - a_y*ddot(a_y)/cos and
        # ddot(a_y) = w_dot . (e_axis x e_y) + (w_0 x a_dot)_y, w_dot = f_n p + w_dot0.
        # k = e_axis x e_n = (-a_z, 0, a_x) on y = 0
        k_dot = lambda v: e_axis.x * v.z - e_axis.z * v.x
        ratio = radius * e_axis.y * inv_cos
        alpha = u.y * inv_m + ratio * k_dot(p)
        beta = -gvec.y - radius * a_dot.y**2 * inv_cos**3 - ratio * (k_dot(w_dot0) + w_0.cross(a_dot).y)
        f_n = beta / alpha
    f_wheel = u * f_n
    acc = f_wheel * inv_m + gvec
    w_dot = p * f_n + w_dot0
    if tire.spin_torque is not None:
        # a law with moments (elastic contact): the rolling resistance about the axis, against the spin,
        # and the aligning moment about the contact normal, both couples on the wheel
        w_dot = w_dot + inv_inertia(e_axis * tire.spin_torque + cp.e_n_0 * tire.Mz)
    q_dot = quat_rate(q, w_0)
    if joint.elastic_contact:
        deriv = (vx, vy, vz, acc.x, acc.y, acc.z, *q_dot, w_dot.x, w_dot.y, w_dot.z)
    else:
        deriv = (vx, vz, acc.x, acc.z, *q_dot, w_dot.x, w_dot.y, w_dot.z, jnp.maximum(0.0, -f_n))
    if deflection is not None:
        deriv = (*deriv, *tire.deflection_rate)
    # the spec's assert |e_n_0 . e_axis_0| < 0.99
    out = dict(deriv=jnp.stack([jnp.asarray(c, dtype=x.dtype) for c in deriv]), flatness=flatness)
    if not observe:
        return out

    r_road = r_0 + delta
    f = f_n * mu
    v_along = v_0.dot(e_long)
    denom = jnp.where(jnp.abs(v_along) < joint.v_small, joint.v_small, v_along)
    energy = 0.5 * m * v_0.dot(v_0) + 0.5 * (I_long * w_0.dot(w_0) + (I_axis - I_long) * w_axis**2) - m * gvec.dot(r_0)
    full = lambda c: jnp.broadcast_to(jnp.asarray(c, dtype=x.dtype), x.shape)
    vec = lambda v: jnp.stack([full(v.x), full(v.y), full(v.z)], axis=-1)
    return dict(
        out,
        x=x,
        y=y,
        z=z,
        R=jnp.stack([vec(c) for c in columns], axis=-2),  # rows of frame_a.R = columns of body->world
        r_road_0=vec(r_road),
        f_wheel_0=vec(f_wheel),
        f_n=f_n,
        f_lat=f * tire.lat / tire.norm,
        f_long=f * tire.long / tire.norm,
        Mx=full(tire.Mx),
        My=full(tire.My),
        Mz=full(tire.Mz),
        e_axis_0=vec(e_axis),
        delta_0=vec(delta),
        pen=pen,
        e_n_0=vec(cp.e_n_0),
        e_lat_0=vec(e_lat),
        e_long_0=vec(e_long),
        e_s_0=vec(wheel.road.heading(cp.s, cp.w, t) if joint.surface else E_S),
        s=r_road.x,
        w=r_road.z,
        v_0=vec(v_0),
        w_0=vec(w_0),
        vContact_0=vec(v_contact),
        aux=vec(aux),
        v_slip_long=v_slip_long,
        v_slip_lat=v_slip_lat,
        v_slip=v_slip,
        slip_ratio=v_slip_long / denom,
        f=f,
        vAdhesion=vAdhesion,
        vSlide=vSlide,
        **transient_outputs(deflection, tire.v_slip_lag, full),
        w_axis=w_axis,
        tau=jnp.broadcast_to(jnp.asarray(tau, dtype=x.dtype), x.shape),
        energy=energy,
    )


def flat_road_flatness(wheel: SlippingWheel, s: Float[Array, " n"]):
    """|e_n_0 . e_axis_0| on the plane y = 0, which is |e_axis_0 y|: from the quaternion alone."""
    w, x, y, z = s[6:10] if wheel.joint.elastic_contact else s[4:8]
    return jnp.abs(2.0 * (y * z - w * x) / (w * w + x * x + y * y + z * z))


def vector_field(t, s, wheel: SlippingWheel):
    """diffrax vector field: d(state)/dt."""
    return mechanics(wheel, s, t, observe=False)["deriv"]

"""A SlipWheelJoint on an axle (`angular_state = false`) with elastic normal contact.

The wheel has no orientation state of its own: frame_a is the frame of the body
the wheel spins on, so its pose (centre r_0, axis e_axis_0 = frame_a z) and twist
(v_0, w_0) come from that body's kinematics. Following the spec's
`angular_state = false` branch,

    w_roll = dot(angular_velocity2(ori(frame_a)), [0, 0, 1]) = w_0 . e_axis_0,

the spin about frame_a's own z axis: no Cardan angles, so no gimbal lock and
none of the dips of a free leaning wheel's der(angles[2]).

Normal contact is the spec's elastic branch, f_n = max(0, c_z pen + d_z der(pen)):
f_n is an explicit function of the state, so every wheel of a vehicle has its own
f_n and no algebraic loop couples them. der(pen) is the exact time derivative of
pen along the motion (the caller differentiates the geometry with `jax.jvp`).
"""

from typing import NamedTuple

import jax.numpy as jnp

from .._vec import V3
from ..contact import ContactPoint, TireForce, contact_axes, elastic_contact, tire_force


def contact_point(road, r_0: V3, e_axis: V3, t) -> ContactPoint:
    """The spec's contact point of a wheel centred at r_0 with axis e_axis on `road` at time t.

    On a plane (`road.planar`: flat, inclined, oscillating, a split-mu plane)
    delta_0 = lam d with lam = (p - r_0).e_n / (d.e_n) for any road point p: closed
    form. Other roads go through `contact.elastic_contact` (Newton on the spec's
    tangency conditions, derivatives by the implicit function theorem).
    """
    if not road.planar:
        return elastic_contact(road, r_0, e_axis, t)
    p = V3(r_0.x, road.height(r_0.x, r_0.z, t), r_0.z)
    e_n = road.normal(r_0.x, r_0.z, t)
    aux, e_long, e_lat, d, _ = contact_axes(e_n, e_axis)
    lam = (p - r_0).dot(e_n) / d.dot(e_n)
    delta = d * lam
    r_road = r_0 + delta
    return ContactPoint(r_road.x, r_road.z, r_road, delta, e_n, aux, e_long, e_lat, d, lam, jnp.zeros_like(lam))


class AxleWheel(NamedTuple):
    """The spec's variables of one wheel on an axle at one instant (vectors world-frame `V3`)."""

    cp: ContactPoint
    """Contact geometry: r_road_0, delta_0, e_n_0, e_long_0, e_lat_0, aux, s, w."""
    tire: TireForce
    """Slip kinematics and friction: vContact_0, v_slip_long, v_slip_lat, v_slip, vAdhesion, vSlide."""
    e_axis_0: V3
    """frame_a z axis: the wheel's spin axis."""
    e_s_0: V3
    """Road heading at the contact point."""
    v_0: V3
    """Velocity of the wheel centre [m/s]."""
    w_0: V3
    """Angular velocity of the wheel [rad/s]."""
    w_roll: object
    """Spin about frame_a z, w_0 . e_axis_0 [rad/s] (the spec's angular_state = false branch)."""
    pen: object
    """Tire penetration radius - lam [m] (> 0 when compressed)."""
    pen_dot: object
    """der(pen) [m/s]."""
    tension: object
    """c_z pen + d_z der(pen) [N]; f_n = max(0, tension), so tension < 0 means the wheel has lifted off."""
    f_n: object
    """Normal contact force on the wheel [N]."""
    f: object
    """Total traction force f_n mu [N]."""
    f_long: object
    """Longitudinal contact force [N]."""
    f_lat: object
    """Lateral contact force [N]."""
    f_wheel_0: V3
    """Force on the wheel at the contact point [N]."""
    torque_0: V3
    """Its moment about the wheel centre, delta_0 x f_wheel_0, plus the law's rolling resistance about e_axis_0
    where the law has moments (`TireForce.spin_torque`) [N*m]."""
    slip_ratio: object
    """v_slip_long / (v_0 . e_long_0), denominator replaced by v_small below v_small [1]."""
    mu_factor: object
    """The road's friction factor at the contact point [1]."""


def axle_wheel(
    joint,
    road,
    cp: ContactPoint,
    pen_dot,
    e_axis: V3,
    v_0: V3,
    w_0: V3,
    t,
    *,
    moments: bool = False,
    deflection=None,
) -> AxleWheel:
    """The spec's relations of an elastic-contact SlipWheelJoint whose frame_a moves with (v_0, w_0).

    **Arguments:**

    - `joint`: the `SlipWheelJoint` (elastic_contact = true, angular_state = false).
    - `road`: the road surface; `cp` its contact point (`contact_point`), `pen_dot` = der(pen).
    - `e_axis`: frame_a z; `v_0`, `w_0`: velocity of the wheel centre and angular velocity of the wheel.
    - `t`: time [s] (for the road heading of a moving road).
    - `moments`: also the slip law's moments (`TireForce.Mx`, ...; for the outputs only).
    - `deflection`: (u_long, u_lat), the transient slip's states where the joint has a `relaxation`.
    """
    w_roll = w_0.dot(e_axis)
    pen = joint.radius - cp.lam
    tension = joint.c_z * pen + joint.d_z * pen_dot
    f_n = jnp.maximum(0.0, tension)
    mu_factor = road.mu_factor(cp.s, cp.w)
    tire = tire_force(
        joint, cp, v_0, w_0, w_roll, mu_factor, f_n=f_n, e_axis=e_axis, moments=moments, deflection=deflection
    )
    f_wheel = tire.u * f_n
    torque = cp.delta_0.cross(f_wheel)
    if tire.spin_torque is not None:  # a law with moments: its rolling resistance turns the spin (Mz: an output)
        torque = torque + e_axis * tire.spin_torque
    f = f_n * tire.mu
    v_along = v_0.dot(cp.e_long_0)
    denom = jnp.where(jnp.abs(v_along) < joint.v_small, joint.v_small, v_along)
    return AxleWheel(
        cp=cp,
        tire=tire,
        e_axis_0=e_axis,
        e_s_0=road.heading(cp.s, cp.w, t),
        v_0=v_0,
        w_0=w_0,
        w_roll=w_roll,
        pen=pen,
        pen_dot=pen_dot,
        tension=tension,
        f_n=f_n,
        f=f,
        f_long=f * tire.long / tire.norm,
        f_lat=f * tire.lat / tire.norm,
        f_wheel_0=f_wheel,
        torque_0=torque,
        slip_ratio=tire.v_slip_long / denom,
        mu_factor=mu_factor,
    )

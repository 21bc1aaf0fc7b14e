"""The reduced ODE of a vehicle model and every wheel's spec variables.

Flat float64 state y = [q (n_q), u (n_u), liftoff (n_wheels)]: generalized
coordinates, generalized speeds (see the model, e.g. `car`), and per wheel the
integral of max(0, -(c_z pen + d_z der(pen))) dt [N*s], which is > 0 once that
wheel has lost contact (f_n = 0), even between output times. Only where the joints have a
`relaxation` (transient slip, `jaxwheel.tire.transient`) the contact deflections follow:
[u_long (n_wheels), u_lat (n_wheels)] [m], starting at 0.

One evaluation of the vector field:

1. q' = N(q) u (the model's `q_dot`).
2. Contact geometry of every wheel from its frame_a pose, and der(pen) from a
   forward-mode derivative of that geometry along (q', 1): exact, and without
   any contact state (the tire deflection is set by the chassis and the
   suspension).
3. Tire forces (`axle.axle_wheel`): elastic f_n = max(0, c_z pen + d_z der(pen))
   and the slip law; explicit, so there is no algebraic loop between wheels.
4. Kane's equations M(q, t) u' = rhs (`kane`), M and the velocity terms formed by
   autodiff of the model's velocity maps, solved by a dense Cholesky factorisation
   (M is symmetric positive definite; n_u x n_u; `jaxwheel.linalg.spd_solve`, compiled into the
   solve loop on XLA:CPU's legacy runtime).
"""

import equinox as eqx
import jax
import jax.numpy as jnp

from .._vec import V3
from ..linalg import spd_solve
from ..contact import transient_outputs
from .axle import axle_wheel, contact_point
from .kane import active_forces, kane, kinetic_energy, motion


def state_size(model) -> int:
    return model.n_q + model.n_u + model.n_wheels + deflection_size(model)


def deflection_size(model) -> int:
    """The transient slip's states: 2 per wheel where the joints have a relaxation, else none."""
    return 0 if model.wheel_joints().relaxation is None else 2 * model.n_wheels


def _deflection(model, y):
    """(u_long, u_lat) of every wheel from the state, None without relaxation."""
    if deflection_size(model) == 0:
        return None
    a, n = model.n_q + model.n_u + model.n_wheels, model.n_wheels
    return y[a : a + n], y[a + n : a + 2 * n]


def _gravity(model, body):
    zero = jnp.zeros_like(body.m)
    return V3(zero, -body.m * model.g, zero)


def _contact_geometry(model, y, t):
    """The prepared model, (q, u, t, q_dot), and each wheel's axle direction, contact point and the contact
    point's rate along the motion (der(pen) = -d(lam)/dt exactly, from one forward-mode pass)."""
    model = model.prepare()
    q, u = y[: model.n_q], y[model.n_q : model.n_q + model.n_u]
    t = jnp.asarray(t, dtype=y.dtype)
    q_dot = model.q_dot(q, u)
    road = model.road

    def geometry(q, t):
        r_0, e_axis = model.wheel_frames(q, t)
        return e_axis, contact_point(road, r_0, e_axis, t)

    (e_axis, cp), (_, d_cp) = jax.jvp(geometry, (q, t), (q_dot, jnp.ones_like(t)))
    return model, (q, u, t, q_dot), (e_axis, cp, d_cp)


def mechanics(model, y, t, *, observe: bool = True) -> dict:
    """`deriv` = dy/dt and `flatness` = max |e_n_0 . e_axis_0|; with `observe`, every output too."""
    model, (q, u, t, q_dot), (e_axis, cp, d_cp) = _contact_geometry(model, y, t)
    n_q, n_u = model.n_q, model.n_u
    road, joint = model.road, model.wheel_joints()
    mot = motion(model.velocities, q, q_dot, u, t)
    (v_c, w_c), (v_w, w_w) = mot.vw
    chassis, wheels = model.bodies(q, t)
    deflection = _deflection(model, y)
    wheel = axle_wheel(joint, road, cp, -d_cp.lam, e_axis, v_w, w_w, t, moments=observe, deflection=deflection)
    zero = V3(*(jnp.zeros_like(t),) * 3)
    forces = (_gravity(model, chassis), _gravity(model, wheels) + wheel.f_wheel_0)
    torques = (zero, wheel.torque_0)
    sensors = model.controller_sensors(q, u, t, v_w, w_w, e_axis, cp)
    Q = model.generalized_forces(q, u, t, sensors)
    M, rhs = kane(mot, (chassis, wheels), forces, torques, Q)
    u_dot = spd_solve(M, rhs)  # M is symmetric positive definite
    liftoff = jnp.maximum(0.0, -wheel.tension)
    rates = [] if deflection is None else list(wheel.tire.deflection_rate)
    deriv = jnp.concatenate([q_dot, u_dot, liftoff, *rates])
    flatness = jnp.max(jnp.abs(wheel.cp.e_n_0.dot(e_axis)))
    out = dict(deriv=deriv, flatness=flatness, rhs=rhs, M=M)
    if not observe:
        return out

    n = model.n_wheels
    per = lambda x: jnp.broadcast_to(jnp.asarray(x, dtype=y.dtype), (n,))
    vec = lambda v: jnp.stack([per(v.x), per(v.y), per(v.z)], axis=-1)
    r_c, r_w = model.body_positions(q, t)
    gravity = model.g * (chassis.m * r_c.y + jnp.sum(wheels.m * r_w.y))
    tire = jnp.sum(0.5 * joint.c_z * jnp.maximum(0.0, wheel.pen) ** 2)
    energy = kinetic_energy(((v_c, w_c), (v_w, w_w)), (chassis, wheels)) + gravity + model.spring_energy(q) + tire
    return dict(
        out,
        **model.observe(q, u, t, sensors),
        liftoff_integral=y[n_q + n_u : n_q + n_u + n],
        u_dot=u_dot,
        accel=model.chassis_acceleration(u_dot),
        energy=energy,
        r_0=vec(r_w),
        e_axis_0=vec(e_axis),
        v_0=vec(v_w),
        w_0=vec(w_w),
        w_roll=per(wheel.w_roll),
        r_road_0=vec(cp.r_road_0),
        delta_0=vec(cp.delta_0),
        e_n_0=vec(cp.e_n_0),
        e_long_0=vec(cp.e_long_0),
        e_lat_0=vec(cp.e_lat_0),
        e_s_0=vec(wheel.e_s_0),
        aux=vec(cp.aux),
        s=per(cp.s),
        w=per(cp.w),
        pen=per(wheel.pen),
        der_pen=per(wheel.pen_dot),
        f_n=per(wheel.f_n),
        f=per(wheel.f),
        f_long=per(wheel.f_long),
        f_lat=per(wheel.f_lat),
        Mx=per(wheel.tire.Mx),
        My=per(wheel.tire.My),
        Mz=per(wheel.tire.Mz),
        f_wheel_0=vec(wheel.f_wheel_0),
        vContact_0=vec(wheel.tire.vContact_0),
        v_slip_long=per(wheel.tire.v_slip_long),
        v_slip_lat=per(wheel.tire.v_slip_lat),
        v_slip=per(wheel.tire.v_slip),
        slip_ratio=per(wheel.slip_ratio),
        vAdhesion=per(wheel.tire.vAdhesion),
        vSlide=per(wheel.tire.vSlide),
        mu_factor=per(wheel.mu_factor),
        **transient_outputs(deflection, wheel.tire.v_slip_lag, per),
    )


def static_forces(model, q, t):
    """Generalized active forces at rest (u = 0): gravity, springs and f_n = max(0, c_z pen) on e_n_0.

    The tire damping and friction carry no load at rest (der(pen) = 0 and zero slip
    velocity; a moving road is taken as standing still at time t).
    """
    model = model.prepare()
    t = jnp.asarray(t, dtype=q.dtype)
    u = jnp.zeros((model.n_u,), dtype=q.dtype)
    joint = model.wheel_joints()
    r_0, e_axis = model.wheel_frames(q, t)
    cp = contact_point(model.road, r_0, e_axis, t)
    f_wheel = cp.e_n_0 * jnp.maximum(0.0, joint.c_z * (joint.radius - cp.lam))
    chassis, wheels = model.bodies(q, t)
    zero = V3(*(jnp.zeros_like(t),) * 3)
    forces = (_gravity(model, chassis), _gravity(model, wheels) + f_wheel)
    torques = (zero, cp.delta_0.cross(f_wheel))
    return active_forces(model.velocities, q, u, t, forces, torques, model.generalized_forces(q, u, t))


def flatness(model, y, t):
    """max |e_n_0 . e_axis_0| over the wheels (the spec's assert is < 0.99), from the geometry alone."""
    model = model.prepare()
    q = y[: model.n_q]
    t = jnp.asarray(t, dtype=y.dtype)
    r_0, e_axis = model.wheel_frames(q, t)
    cp = contact_point(model.road, r_0, e_axis, t)
    return jnp.max(jnp.abs(cp.e_n_0.dot(e_axis)))


@eqx.filter_jit
def _deriv(model, y, t):
    return mechanics(model, y, t, observe=False)["deriv"]


def vector_field(t, y, args):
    """diffrax vector field; args = (model, valid): an invalid model's state is frozen (no NaNs).

    The derivative is a jitted function of its own: diffrax traces the vector field six times
    for one solve (shape inference, the first step, the stages, the adjoint's loops), and each
    Python trace of the car's equations took about half a second; a jitted function is traced
    once and its program reused (also under vmap, jvp and the adjoints' transposes)."""
    model, valid = args
    return jnp.where(valid, _deriv(model, y, t), 0.0)


@eqx.filter_jit
def _stiff_deriv(model, y, t):
    model, (q, u, t, q_dot), (e_axis, cp, d_cp) = _contact_geometry(model, y, t)
    n_q, n_u, n_w = model.n_q, model.n_u, model.n_wheels
    road, joint = model.road, model.wheel_joints()
    _, (v_w, w_w) = model.velocities(q, u, t)
    wheel = axle_wheel(joint, road, cp, -d_cp.lam, e_axis, v_w, w_w, t, deflection=_deflection(model, y))
    sensors = model.controller_sensors(q, u, t, v_w, w_w, e_axis, cp)
    spin_dot = (model.axle_torque(q, u, t, sensors) + e_axis.dot(wheel.torque_0)) / model.spin_inertia()
    rest = jnp.zeros(n_w + deflection_size(model), dtype=y.dtype)  # the liftoff integrals and deflections
    return jnp.concatenate([jnp.zeros(n_q + n_u - n_w, dtype=y.dtype), spin_dot, rest])


def stiff_field(t, y, args):
    """The stiff part of the vector field, for an IMEX solver's implicit term (diffrax.KenCarp*).

    Each wheel's spin rate driven by its axle torque (the regularised brake, -brake tanh(spin_rate /
    brake_w_eps), and the drive) and by the moment of its tire force about the axle, divided by the
    wheel's own I_axis: the fast modes of a locked or rolling-to-rest wheel (the brake's 1/(brake_w_eps
    I_axis) per N m and the slip law's f_n (1.5 mu_A / vAdhesion) r^2 / I_axis, ~8 600/s at rest).
    No Kane's equations and no mass matrix, so its Jacobian (the implicit stages' Newton matrix) is
    cheap. `explicit_field` is the rest, so the two sum to `vector_field` exactly.
    """
    model, valid = args
    return jnp.where(valid, _stiff_deriv(model, y, t), 0.0)


def explicit_field(t, y, args):
    """`vector_field` minus `stiff_field`: the IMEX solver's explicit term."""
    model, valid = args
    return jnp.where(valid, _deriv(model, y, t) - _stiff_deriv(model, y, t), 0.0)

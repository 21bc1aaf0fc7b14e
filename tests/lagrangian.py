"""A second, independent formulation of the rigid-contact wheel, for tests only.

Lagrangian mechanics with jax autodiff in generalised coordinates
q = (x, y, z, b1, b2, b3), where (b1, b2, b3) are Cardan angles of the sequence
[2, 1, 3] (heading, tilt, spin: singular only when the wheel lies flat).
The contact is a Lagrange multiplier: with the contact force f_n * u applied at
the contact point through the Jacobian J_c of its material velocity, and the
acceleration-level constraint phi'' = 0 on the rim's lowest point height, each
evaluation solves one 7x7 linear system for (q'', f_n).

Nothing here uses jaxwheel's dynamics; it shares only the friction curve and the
parameter modules.
"""

import diffrax
import jax
import jax.numpy as jnp

from jaxwheel import limit_S_triple


def _rx(t):
    c, s = jnp.cos(t), jnp.sin(t)
    return jnp.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def _ry(t):
    c, s = jnp.cos(t), jnp.sin(t)
    return jnp.array([[c, 0, s], [0, 1.0, 0], [-s, 0, c]])


def _rz(t):
    c, s = jnp.cos(t), jnp.sin(t)
    return jnp.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def body_to_world(b):
    return _ry(b[0]) @ _rx(b[1]) @ _rz(b[2])


def omega_world(b, b_dot):
    """vee(R' R^T) with R' from forward-mode autodiff."""
    R, R_dot = jax.jvp(body_to_world, (b,), (b_dot,))
    W = R_dot @ R.T
    return jnp.array([W[2, 1], W[0, 2], W[1, 0]])


def _contact_offset(b, radius):
    a = body_to_world(b)[:, 2]
    e_n = jnp.array([0.0, 1.0, 0.0])
    e_long = jnp.cross(e_n, a)
    e_long = e_long / jnp.linalg.norm(e_long)
    return radius * jnp.cross(e_long, a), a, e_long, e_n


def _spin_angle_231(b):
    """The middle angle of the spec's [2, 3, 1] sequence (principal branch)."""
    R = body_to_world(b)
    return jnp.arcsin(R[1, 0])


def make_vector_field(wheel):
    joint, body = wheel.joint, wheel.body
    radius, m = joint.radius, body.m
    I_b = jnp.diag(jnp.array([body.I_long, body.I_long, body.I_axis]))
    gvec = wheel.g * wheel.n / jnp.linalg.norm(wheel.n)

    def lagrangian(q, q_dot):
        R = body_to_world(q[3:])
        w_b = R.T @ omega_world(q[3:], q_dot[3:])
        return 0.5 * m * q_dot[:3] @ q_dot[:3] + 0.5 * w_b @ I_b @ w_b + m * gvec @ q[:3]

    def contact_velocity(q, q_dot):
        delta, *_ = _contact_offset(q[3:], radius)
        return q_dot[:3] + jnp.cross(omega_world(q[3:], q_dot[3:]), delta)

    def phi(q):
        delta, *_ = _contact_offset(q[3:], radius)
        return q[1] + delta[1]

    def rhs(t, state, args):
        q, q_dot = state[:6], state[6:]
        M = jax.hessian(lagrangian, argnums=1)(q, q_dot)
        dL_dq = jax.grad(lagrangian, argnums=0)(q, q_dot)
        mixed = jax.jacfwd(jax.grad(lagrangian, argnums=1), argnums=0)(q, q_dot)
        J_c = jax.jacfwd(contact_velocity, argnums=1)(q, q_dot)
        grad_phi = jax.grad(phi)(q)
        curv = q_dot @ jax.hessian(phi)(q) @ q_dot

        delta, a, e_long, e_n = _contact_offset(q[3:], radius)
        e_lat = -jnp.cross(e_long, e_n)
        v_c = contact_velocity(q, q_dot)
        v_long, v_lat = v_c @ e_long, v_c @ e_lat
        v_slip = jnp.sqrt(v_long**2 + v_lat**2) + joint.v_small
        w_roll = jax.jvp(_spin_angle_231, (q[3:],), (q_dot[3:],))[1]
        vA = jnp.maximum(joint.vAdhesion_min, joint.sAdhesion * jnp.abs(radius * w_roll))
        vS = jnp.maximum(joint.vSlide_min, joint.sSlide * jnp.abs(radius * w_roll))
        mu = limit_S_triple(vA, vS, joint.mu_A, joint.mu_S, v_slip)
        u = e_n - mu * (v_long * e_long + v_lat * e_lat) / v_slip

        A = jnp.zeros((7, 7))
        A = A.at[:6, :6].set(M).at[:6, 6].set(-J_c.T @ u).at[6, :6].set(grad_phi)
        rhs_vec = jnp.concatenate([dL_dq - mixed @ q_dot, -curv[None]])
        sol = jnp.linalg.solve(A, rhs_vec)
        return jnp.concatenate([q_dot, sol[:6]])

    return rhs


def from_jaxwheel_state(state):
    """(q, q_dot) of a jaxwheel WheelState in this formulation's coordinates."""
    from jaxwheel.rotations import matrix_to_angles, quat_to_matrix

    R = quat_to_matrix(jnp.asarray(state.q))
    b = matrix_to_angles((2, 1, 3), R)
    J = jax.jacfwd(lambda bd: omega_world(b, bd))(jnp.zeros(3))
    b_dot = jnp.linalg.solve(J, jnp.asarray(state.w_0))
    return jnp.concatenate([jnp.asarray(state.r_0), b, jnp.asarray(state.v_0), b_dot])


def simulate_lagrangian(wheel, state0, ts, rtol=1e-10, atol=1e-10):
    """States (T, 12) at ts and derived (r_0, e_axis_0, v_0, w_0)."""
    rhs = make_vector_field(wheel)
    y0 = from_jaxwheel_state(state0)
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(rhs),
        diffrax.Tsit5(),
        ts[0],
        ts[-1],
        None,
        y0,
        saveat=diffrax.SaveAt(ts=ts),
        stepsize_controller=diffrax.PIDController(rtol=rtol, atol=atol),
        max_steps=200_000,
    )
    ys = sol.ys
    e_axis = jax.vmap(lambda b: body_to_world(b)[:, 2])(ys[:, 3:6])
    w_0 = jax.vmap(omega_world)(ys[:, 3:6], ys[:, 9:12])
    return dict(r_0=ys[:, :3], e_axis_0=e_axis, v_0=ys[:, 6:9], w_0=w_0)

"""Equations of motion in generalized speeds from the bodies' velocity maps (Kane's method).

A mechanism is described by one function, `velocities(q, u, t)`, that returns the
world-frame linear velocity v_b (of the mass centre) and angular velocity w_b of
every rigid body b. For holonomic joints with prescribed motions (steering) these
are affine in the generalized speeds u:

    v_b = Jv_b(q, t) u + bv_b(q, t),    w_b = Jw_b(q, t) u + bw_b(q, t).

Differentiating along the motion (q' = N(q) u) at fixed u' gives the accelerations

    a_b = Jv_b u' + cv_b,   alpha_b = Jw_b u' + cw_b,   c_b = d/dt[v_b, w_b](q, u, t) at fixed u,

and projecting Newton-Euler onto the partial velocities (Kane's equations, the
principle of virtual power) gives M(q, t) u' = rhs with

    M   = sum_b m_b Jv_b^T Jv_b + Jw_b^T I_b Jw_b
    rhs = Q + sum_b Jv_b^T (F_b - m_b cv_b) + Jw_b^T (T_b - I_b cw_b - w_b x I_b w_b).

Everything is formed by JAX autodiff of `velocities`, in one batched forward-mode
pass (`motion`): J along the n_u unit directions in u (exact, the map is linear in
u) and c along (q', 0, 1) in (q, u, t), with the primal traced once. Constraint
forces of the joints never appear: they do no virtual work. Forces that act
between bodies along a joint coordinate (springs, dampers, axle torques) enter as
generalized forces Q directly.

Bodies come in groups (the chassis; the four wheels), each a `V3` whose
components carry the group's shape: () for one body, (4,) for four wheels. The
sums over bodies are then two dense products over all (body, component) pairs,
which keeps the compiled vector field small.
"""

from typing import NamedTuple
from collections.abc import Callable

import jax
import jax.numpy as jnp

from .._vec import V3


class Body(NamedTuple):
    """Mass properties of one group of rigid bodies at the current configuration."""

    m: object
    """Mass of each body [kg] (shape of the group)."""
    inertia: Callable[[V3], V3]
    """vec -> I vec: each body's world-frame inertia about its mass centre applied to a vector
    [kg*m^2]; must broadcast over a leading axis of generalized speeds."""


def _columns(vecs, n_u):
    """Stack V3 groups with a leading u axis into one (n_u, N) matrix (N = all bodies x 3)."""
    return jnp.concatenate([jnp.reshape(c, (n_u, -1)) for v in vecs for c in v], axis=1)


def _entries(vecs, shapes):
    return jnp.concatenate([jnp.reshape(jnp.broadcast_to(c, s), (-1,)) for v, s in zip(vecs, shapes) for c in v])


def _partial_velocities(velocities, q, u, t):
    """(t as an array, the velocities, their per-body shapes, the partial velocities d(v, w)/du)."""
    t = jnp.asarray(t, dtype=u.dtype)
    vw = velocities(q, u, t)
    shapes = [jnp.shape(v.x + v.y + v.z + w.x + w.y + w.z) for v, w in vw]
    # partial velocities, u axis first so that they broadcast against per-body parameters
    jac = jax.jacfwd(lambda uu: velocities(q, uu, t))(u)
    jac = jax.tree_util.tree_map(lambda a: jnp.moveaxis(jnp.broadcast_to(a, a.shape), -1, 0), jac)
    return t, vw, shapes, jac


class Motion(NamedTuple):
    """The velocity maps at (q, u, t) and their derivatives, from one trace of `velocities`."""

    vw: tuple
    """(v, w) of every body group."""
    shapes: list
    """Each component's per-body shape."""
    jac: tuple
    """Partial velocities d(v, w)/du, u axis first."""
    bias: tuple
    """c = d/dt[v, w](q, u, t) at fixed u, along q' = q_dot."""


def motion(velocities, q, q_dot, u, t) -> Motion:
    """The velocities, the partial velocities (n_u directions in u) and the velocity terms (the
    direction (q_dot, 0, 1) in (q, u, t)) as one batched forward-mode derivative: the primal is traced
    and computed once, where a jacfwd in u and a jvp in (q, t) traced the velocity maps twice more."""
    n_u = u.shape[0]
    t = jnp.asarray(t, dtype=u.dtype)
    eye = jnp.eye(n_u, dtype=u.dtype)
    tq = jnp.concatenate([jnp.zeros((n_u, q.shape[0]), dtype=q.dtype), q_dot[None]])
    tu = jnp.concatenate([eye, jnp.zeros((1, n_u), dtype=u.dtype)])
    tt = jnp.concatenate([jnp.zeros((n_u,), dtype=u.dtype), jnp.ones((1,), dtype=u.dtype)])
    vw, d = jax.vmap(lambda a, b, c: jax.jvp(velocities, (q, u, t), (a, b, c)), out_axes=(None, 0))(tq, tu, tt)
    shapes = [jnp.shape(v.x + v.y + v.z + w.x + w.y + w.z) for v, w in vw]
    d = jax.tree_util.tree_map(lambda a: jnp.broadcast_to(a, (n_u + 1,) + jnp.shape(a)[1:]), d)
    jac = jax.tree_util.tree_map(lambda a: a[:n_u], d)
    bias = jax.tree_util.tree_map(lambda a: a[n_u], d)
    return Motion(vw, shapes, jac, bias)


def kane(mot: Motion, bodies, forces, torques, Q):
    """Mass matrix M and right-hand side rhs of M u' = rhs.

    **Arguments:**

    - `mot`: the velocity maps and their derivatives at (q, u, t) (`motion`).
    - `bodies`: tuple of `Body`, one per group, at configuration q.
    - `forces`, `torques`: applied force at each mass centre and torque on each body (`V3`, world).
    - `Q`: generalized forces applied directly to the speeds, shape (n_u,).

    **Returns:**

    `(M, rhs)`: shapes (n_u, n_u) and (n_u,).
    """
    n_u = Q.shape[0]
    vw, shapes, jac, bias = mot
    Jv = _columns([J for J, _ in jac], n_u)
    Jw = _columns([J for _, J in jac], n_u)
    IJw = _columns([b.inertia(J) for (_, J), b in zip(jac, bodies)], n_u)
    m = _entries([V3(b.m, b.m, b.m) for b in bodies], shapes)
    M = (Jv * m) @ Jv.T + Jw @ IJw.T
    lin = [F - cv * b.m for F, (cv, _), b in zip(forces, bias, bodies)]
    ang = [T - b.inertia(cw) - w.cross(b.inertia(w)) for T, (_, cw), (_, w), b in zip(torques, bias, vw, bodies)]
    rhs = Q + Jv @ _entries(lin, shapes) + Jw @ _entries(ang, shapes)
    return M, rhs


def active_forces(velocities, q, u, t, forces, torques, Q):
    """Generalized active forces Q + sum_b Jv_b^T F_b + Jw_b^T T_b (no inertia terms), shape (n_u,).

    At rest (u = 0, no prescribed motion) they are what must vanish for equilibrium.
    """
    n_u = u.shape[0]
    _, _, shapes, jac = _partial_velocities(velocities, q, u, t)
    Jv = _columns([J for J, _ in jac], n_u)
    Jw = _columns([J for _, J in jac], n_u)
    return Q + Jv @ _entries(list(forces), shapes) + Jw @ _entries(list(torques), shapes)


def kinetic_energy(vw, bodies):
    """Sum of 0.5 m v.v + 0.5 w.I w over all bodies [J]."""
    return sum(jnp.sum(0.5 * b.m * v.dot(v) + 0.5 * w.dot(b.inertia(w))) for (v, w), b in zip(vw, bodies))

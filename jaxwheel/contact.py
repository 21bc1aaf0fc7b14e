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
its Jacobian from forward-mode autodiff (on a plane, `road.planar`, e_n does not
depend on the contact point and both problems are closed form). The iteration
count is fixed (no data-dependent loop inside the vector field): `NEWTON_ITERATIONS` steps from
(s, w) = (x, z) reach machine precision on roads whose curvature radius is larger
than the wheel's (the residual is returned so tests can check it). The iterations
are never differentiated: derivatives of the contact point (any order, forward or
reverse mode) come from the implicit function theorem at the root (`_root2`),
and the rigid wheel's velocity and acceleration terms from `rigid_contact_motion`.

- `elastic_contact`: given the wheel centre r_0, find where the ray r_0 + lam d
  meets the road (lam free; pen = radius - lam).
- `rigid_contact`: pen = 0, so delta_0 = radius d; given x, z and the axis, find
  the contact point and the centre height y it implies.
"""

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp

from ._vec import V3
from .tire.base import AbstractSlipLaw, ContactSlip
from .tire.triple_s import TripleS

ROLLING_MOMENT_SPEED = 0.1
"""The rolling speed |radius w_axis| [m/s] over which the applied rolling resistance moment fades in as
tanh(speed / ROLLING_MOMENT_SPEED): it always opposes the spin, and is continuous through a locked wheel."""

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
    norm2 = jnp.maximum(aux.dot(aux), 1e-12)
    inv = jax.lax.rsqrt(norm2)
    norm = norm2 * inv
    e_long = aux * inv
    e_lat = -e_long.cross(e_n)
    d = e_long.cross(e_axis)
    return aux, e_long, e_lat, d, norm


def _directional(f, primals, tangents):
    """(f(primals), [the derivative of f along each tangent]) in one pass.

    The tangents are batched (vmap over a stacked tangent): the primal is
    computed once and every op works on short vectors, which on XLA:CPU costs
    about what one tangent does (the ops of a scalar vector field are overhead-bound).
    """
    stacked = jax.tree_util.tree_map(lambda *c: jnp.stack([jnp.asarray(x, dtype=float) for x in c]), *tangents)
    out = f(*primals)
    d = jax.vmap(lambda tan: jax.jvp(f, primals, tan)[1])(stacked)
    return out, [jax.tree_util.tree_map(lambda c, i=i: c[i], d) for i in range(len(tangents))]


def _newton_step(residual, params, s, w):
    one, zero = jnp.ones_like(s), jnp.zeros_like(s)
    f, ((j11, j21), (j12, j22)) = _directional(lambda s, w: residual(s, w, params), (s, w), [(one, zero), (zero, one)])
    det = j11 * j22 - j12 * j21
    return s - (j22 * f[0] - j12 * f[1]) / det, w - (j11 * f[1] - j21 * f[0]) / det


@functools.partial(jax.custom_jvp, nondiff_argnums=(0, 1, 2))
def _root2(residual, guess, iterations, params):
    """(s, w) solving residual(s, w, params) = 0, by `iterations` Newton steps from guess(params).

    The iterations run in a loop (one copy of the step in the compiled program)
    and are never differentiated: the derivative is the implicit function
    theorem's, J (s', w') = -d(residual)/d(params) params' at the root.
    """
    s, w = guess(params)
    if iterations == 1:
        return _newton_step(residual, params, s, w)
    return jax.lax.fori_loop(0, iterations, lambda _, sw: _newton_step(residual, params, *sw), (s, w))


@_root2.defjvp
def _root2_jvp(residual, guess, iterations, primals, tangents):
    (params,), (dparams,) = primals, tangents
    s, w = _root2(residual, guess, iterations, params)
    one, zero = jnp.ones_like(s), jnp.zeros_like(s)
    _, ((j11, j21), (j12, j22)) = _directional(lambda s, w: residual(s, w, params), (s, w), [(one, zero), (zero, one)])
    r1, r2 = jax.jvp(lambda p: residual(s, w, p), (params,), (dparams,))[1]
    det = j11 * j22 - j12 * j21
    return (s, w), (-(j22 * r1 - j12 * r2) / det, -(j11 * r2 - j21 * r1) / det)


def _point(road, s, w, t, r_0: V3, e_axis: V3, residual) -> ContactPoint:
    p = V3(s, road.height(s, w, t), w)
    e_n = road.normal(s, w, t)
    aux, e_long, e_lat, d, _ = contact_axes(e_n, e_axis)
    delta = p - r_0
    return ContactPoint(s, w, p, delta, e_n, aux, e_long, e_lat, d, delta.dot(d), residual)


def _ray(s, w, params):
    # Where the ray r_0 + lam d(s, w) meets the tangent plane at (s, w); at the
    # root the ray's point is the road point itself.
    road, r_0, e_axis, t = params
    p = V3(s, road.height(s, w, t), w)
    e_n = road.normal(s, w, t)
    _, _, _, d, _ = contact_axes(e_n, e_axis)
    lam = (p - r_0).dot(e_n) / d.dot(e_n)
    return r_0 + d * lam, p


def _ray_residual(s, w, params):
    q, p = _ray(s, w, params)
    return (q.x - p.x, q.z - p.z)


def elastic_contact(road, r_0: V3, e_axis: V3, t) -> ContactPoint:
    """Contact point of a wheel centred at r_0 (free height) with axis e_axis on `road` at time t."""
    if road.planar:
        # the ray r_0 + lam d meets the plane through the road point below the centre
        p = V3(r_0.x, road.height(r_0.x, r_0.z, t), r_0.z)
        e_n = road.normal(r_0.x, r_0.z, t)
        _, _, _, d, _ = contact_axes(e_n, e_axis)
        q = r_0 + d * ((p - r_0).dot(e_n) / d.dot(e_n))
        return _point(road, q.x, q.z, t, r_0, e_axis, jnp.zeros_like(q.x))
    params = (road, r_0, e_axis, t)
    s, w = _root2(_ray_residual, lambda p: (p[1].x, p[1].z), NEWTON_ITERATIONS, params)
    q, p = _ray(s, w, params)
    return _point(road, s, w, t, r_0, e_axis, jnp.sqrt((q - p).dot(q - p)))


def _rim_residual(s, w, params):
    road, x, z, e_axis, t, radius = params
    _, _, _, d, _ = contact_axes(road.normal(s, w, t), e_axis)
    return (x + radius * d.x - s, z + radius * d.z - w)


def rigid_contact(road, x, z, e_axis: V3, t, radius) -> tuple[object, ContactPoint]:
    """(y, contact point) of a wheel of `radius` touching `road` (pen = 0) with centre (x, ., z)."""
    if road.planar:  # e_n does not depend on the contact point: closed form
        _, _, _, d, _ = contact_axes(road.normal(x, z, t), e_axis)
        s, w = x + radius * d.x, z + radius * d.z
        y = road.height(s, w, t) - radius * d.y
        return y, _point(road, s, w, t, V3(x, y, z), e_axis, jnp.zeros_like(s))
    params = (road, x, z, e_axis, t, radius)
    s, w = _root2(_rim_residual, lambda p: (p[1], p[2]), NEWTON_ITERATIONS, params)
    _, _, _, d, _ = contact_axes(road.normal(s, w, t), e_axis)
    y = road.height(s, w, t) - radius * d.y
    f = _rim_residual(s, w, params)
    return y, _point(road, s, w, t, V3(x, y, z), e_axis, jnp.sqrt(f[0] ** 2 + f[1] ** 2))


def _centre(road, radius):
    """G(s, w, a, t): the centre of a wheel of `radius` and axis a touching `road` at (s, w), time t."""

    def G(s, w, a, t):
        _, _, _, d, _ = contact_axes(road.normal(s, w, t), a)
        return V3(s, road.height(s, w, t), w) - d * radius

    return G


class RigidMotion(NamedTuple):
    """Rigid contact (pen = 0) along the motion: the centre height, its rate and its acceleration.

    The contact point (s, w) is defined implicitly by (x, z) = G_xz(s, w, a, t),
    and y = G_y(s, w, a, t) (`_centre`). Differentiating along the motion
    (the implicit function theorem, not autodiff through the Newton iterations,
    which would nest derivatives of every iteration):

        ddot(y) = curvature + M . (ddot x, ddot z) + L(G_a ddot(a)),

    with J = dG_xz/d(s, w), M = dG_y/d(s, w) J^-1, L(v) = v_y - M . (v_x, v_z) and
    curvature = L(D^2 G[q', q']), q' = (s', w', a', 1) the contact parameters' rates.
    """

    y: object
    """Centre height [m]."""
    vy: object
    """Its rate der(y) [m/s]."""
    cp: "ContactPoint"
    """The contact point."""
    curvature: object
    """The part of ddot(y) quadratic in the velocities (road curvature, the axis turning, road motion) [m/s^2]."""
    M: tuple
    """(dy/dx, dy/dz) at fixed axis and time: the slope the centre moves on [-]."""
    G_a: object
    """a_ddot -> L(G_a a_ddot): ddot(y) per axis acceleration [m/s^2]."""

    def ddot_y(self, acc_x, acc_z, a_ddot):
        """der(vy) for centre accelerations (acc_x, acc_z) [m/s^2] and axis acceleration a_ddot [1/s^2]."""
        return self.curvature + self.linear(acc_x, acc_z, a_ddot)

    def linear(self, acc_x, acc_z, a_ddot):
        """The part of ddot(y) linear in the accelerations."""
        return self.M[0] * acc_x + self.M[1] * acc_z + self.G_a(a_ddot)


def rigid_contact_motion(road, x, z, vx, vz, e_axis: V3, a_dot: V3, t, radius) -> RigidMotion:
    """y, vy, and ddot(y) as an affine function of the accelerations, for rigid contact on `road`."""
    y, cp = rigid_contact(road, x, z, e_axis, t, radius)
    one, zero = jnp.ones_like(x), jnp.zeros_like(x)
    if road.planar:
        # y = Y(x, z, e_axis, t) in closed form: differentiate it directly (a smaller program)
        Y = lambda x_, z_, a, t_: rigid_contact(road, x_, z_, a, t_, radius)[0]
        P, V = (x, z, e_axis, t), (vx, vz, a_dot, jnp.ones_like(t))
        za = V3(zero, zero, zero)
        _, (Yx, Yz, Yax, Yay, Yaz) = _directional(
            Y,
            P,
            [
                (one, zero, za, zero),
                (zero, one, za, zero),
                (zero, zero, V3(one, zero, zero), zero),
                (zero, zero, V3(zero, one, zero), zero),
                (zero, zero, V3(zero, zero, one), zero),
            ],
        )
        vy, curvature = jax.jvp(lambda *p: jax.jvp(Y, p, V)[1], P, V)  # Y', D^2 Y[V, V]
        return RigidMotion(y, vy, cp, curvature, (Yx, Yz), lambda v: Yax * v.x + Yay * v.y + Yaz * v.z)
    G = _centre(road, radius)
    P = (cp.s, cp.w, e_axis, t)
    za = V3(zero, zero, zero)
    # the whole Jacobian of G at once: columns d/ds, d/dw, d/da_x, d/da_y, d/da_z, d/dt
    _, (Gs, Gw, Gax, Gay, Gaz, Gt) = _directional(
        G,
        P,
        [
            (one, zero, za, zero),
            (zero, one, za, zero),
            (zero, zero, V3(one, zero, zero), zero),
            (zero, zero, V3(zero, one, zero), zero),
            (zero, zero, V3(zero, zero, one), zero),
            (zero, zero, za, one),
        ],
    )
    det = Gs.x * Gw.z - Gw.x * Gs.z
    M = ((Gs.y * Gw.z - Gw.y * Gs.z) / det, (Gw.y * Gs.x - Gs.y * Gw.x) / det)
    L = lambda v: v.y - M[0] * v.x - M[1] * v.z
    Ga = lambda v: Gax * v.x + Gay * v.y + Gaz * v.z
    G_at = Ga(a_dot) + Gt
    bx, bz = vx - G_at.x, vz - G_at.z
    s_dot, w_dot = (Gw.z * bx - Gw.x * bz) / det, (Gs.x * bz - Gs.z * bx) / det
    vy = G_at.y + Gs.y * s_dot + Gw.y * w_dot
    Q = (s_dot, w_dot, a_dot, jnp.ones_like(t))
    D2 = jax.jvp(lambda *q: jax.jvp(G, q, Q)[1], P, Q)[1]  # D^2 G[q', q']
    return RigidMotion(y, vy, cp, L(D2), M, lambda a_ddot: L(Ga(a_ddot)))


def elastic_lam_rate(road, cp: "ContactPoint", r_0: V3, e_axis: V3, t, v_0: V3, a_dot: V3):
    """der(lam) at an elastic contact cp (so der(pen) = -der(lam)), by the implicit function theorem.

    The contact solves F = r_0 + lam d(s, w, a, t) - p(s, w, t) = 0 for (s, w, lam);
    along the motion F_s s' + F_w w' + d lam' + F_(r, a, t) (v_0, a', 1) = 0, and
    Cramer's rule gives lam' without the other two rates.
    """

    def F(s, w, r, a, tt):
        _, _, _, d, _ = contact_axes(road.normal(s, w, tt), a)
        return r + d * cp.lam - V3(s, road.height(s, w, tt), w)

    P = (cp.s, cp.w, r_0, e_axis, t)
    one, zero = jnp.ones_like(cp.s), jnp.zeros_like(cp.s)
    zr = V3(zero, zero, zero)
    _, (Fs, Fw, b) = _directional(
        F, P, [(one, zero, zr, zr, zero), (zero, one, zr, zr, zero), (zero, zero, v_0, a_dot, jnp.ones_like(t))]
    )
    n = Fs.cross(Fw)
    return -n.dot(b) / n.dot(cp.d)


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
    long: object
    """The law's direction (`SlipResponse`): f_long = f * long / norm [-]."""
    lat: object
    """f_lat = f * lat / norm [-]."""
    norm: object
    """The direction's length [-]."""
    Mx: object = float("nan")
    """The law's overturning moment at the contact [N*m] (TYDEX/ISO-W; NaN for a law without moments)."""
    My: object = float("nan")
    """The law's rolling resistance moment [N*m] (< 0 rolling forward; NaN for a law without moments)."""
    Mz: object = float("nan")
    """The law's aligning moment about the contact normal [N*m] (NaN for a law without moments)."""
    spin_torque: object = None
    """The law's rolling resistance applied to the wheel: the torque about e_axis_0 [N*m], opposing the spin
    (power spin_torque * (w_0 . e_axis_0) <= 0 for a resistance >= 0); None for a law without moments."""
    deflection_rate: object = None
    """(der(u_long), der(u_lat)) of the transient slip's contact deflections [m/s] (`jaxwheel.tire.transient`);
    None without relaxation."""
    v_slip_lag: object = None
    """(lagged v_slip_long, lagged v_slip_lat) [m/s]: the slip velocities the law sees with relaxation
    (-V u_long / sigma_kappa, -V u_lat / sigma_alpha); None without relaxation."""


def transient_outputs(deflection, lagged, full) -> dict:
    """The transient slip's outputs: the contact deflections u_long, u_lat [m] and the lagged slip velocities
    v_slip_long_lag, v_slip_lat_lag [m/s] the law sees; NaN without relaxation (`full` broadcasts)."""
    if deflection is None:
        nan = full(jnp.nan)
        return dict(u_long=nan, u_lat=nan, v_slip_long_lag=nan, v_slip_lat_lag=nan)
    return dict(
        u_long=full(deflection[0]),
        u_lat=full(deflection[1]),
        v_slip_long_lag=full(lagged[0]),
        v_slip_lat_lag=full(lagged[1]),
    )


def slip_law(joint) -> AbstractSlipLaw:
    """The joint's tangential force law: `joint.law`, or the spec's triple-S law on its own fields."""
    law = getattr(joint, "law", None)
    return TripleS.of_joint(joint) if law is None else law


def tire_force(
    joint,
    cp: ContactPoint,
    v_0: V3,
    w_0: V3,
    w_roll,
    mu_factor=1.0,
    *,
    f_n=None,
    e_axis: V3 | None = None,
    moments: bool = False,
    deflection=None,
) -> TireForce:
    """The spec's slip kinematics at a contact point and the joint's slip law (`jaxwheel.tire`).

    `w_roll` is the rolling rate that sets the slip thresholds (der(angles[2]) for a
    free wheel, the spin about frame_a's z axis on an axle); only |w_roll| enters.
    `mu_factor` scales the law's friction coefficients (a road's local friction).
    `f_n` is the normal force where it is known before the tangential force (elastic
    contact; a load-sensitive law needs it), `e_axis` the wheel axis (for the camber).
    A law with moments (the Magic Formula) gives Mx, My, Mz (NaN for one without) and the rolling
    resistance as a torque about the wheel axis, `spin_torque`: -My sign(v_long), the law's resistance,
    times -tanh(radius (w_0 . e_axis) / ROLLING_MOMENT_SPEED), so that it opposes the spin (the callers
    apply it and, on a free wheel, Mz about e_n_0). `moments` no longer changes anything: the moments
    come wherever the law has them, and XLA drops the ones a caller does not use (Mx in the vector field). `deflection` = (u_long, u_lat) [m], the
    transient slip's states where the joint has a `relaxation`: the law then sees the lagged slip
    velocities, and `TireForce.deflection_rate` gives the states' rates.
    """
    v_contact = v_0 + w_0.cross(cp.delta_0)
    v_slip_long = v_contact.dot(cp.e_long_0)
    v_slip_lat = v_contact.dot(cp.e_lat_0)
    rolling = jnp.abs(joint.radius * w_roll)
    # unused outputs (the triple-S law reads neither) cost nothing: XLA drops them
    camber = 0.0 if e_axis is None else jnp.arcsin(jnp.clip(-e_axis.dot(cp.e_n_0), -1.0, 1.0))
    v_long = v_0.dot(cp.e_long_0)
    relaxation = getattr(joint, "relaxation", None)
    if relaxation is None:
        rate = None
        slip = ContactSlip(v_slip_long, v_slip_lat, rolling, v_long, f_n, camber, mu_factor)
    else:  # the law sees the lagged slip velocities (`jaxwheel.tire.transient`)
        rate, (lag_long, lag_lat) = relaxation.rates(v_slip_long, v_slip_lat, v_long, *deflection)
        slip = ContactSlip(lag_long, lag_lat, rolling, v_long, f_n, camber, mu_factor)
    law = slip_law(joint)
    law_moments = getattr(law, "moments", None) if f_n is not None else None
    if law_moments is not None and hasattr(law, "response_and_moments"):
        r, m = law.response_and_moments(slip)  # one evaluation of the law for its forces and moments
    else:
        r = law.response(slip)
        m = None if law_moments is None else law_moments(slip)
    mu_per_v = r.mu / r.norm
    u = cp.e_n_0 - (cp.e_lat_0 * r.lat + cp.e_long_0 * r.long) * mu_per_v
    # the law's moments: My turns the wheel's spin, Mz acts about the normal (the callers apply them)
    if m is not None:
        Mx, My, Mz = m.Mx, m.My, m.Mz
        # the law's resistance -My sign(v_long) >= 0, against the spin (about e_axis; > 0 rolling forward)
        rolling_fwd = 0.0 if e_axis is None else -joint.radius * w_0.dot(e_axis)
        spin_torque = -My * jnp.sign(v_long) * jnp.tanh(rolling_fwd / ROLLING_MOMENT_SPEED)
    else:
        Mx = My = Mz = jnp.full_like(r.mu, jnp.nan)
        spin_torque = None
    return TireForce(
        u,
        v_contact,
        v_slip_long,
        v_slip_lat,
        r.v_slip,
        r.vAdhesion,
        r.vSlide,
        r.mu,
        r.long,
        r.lat,
        r.norm,
        Mx,
        My,
        Mz,
        spin_torque,
        rate,
        None if relaxation is None else (lag_long, lag_lat),
    )

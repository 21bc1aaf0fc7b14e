"""The wheel's state and its consistent initialisation in the spec's terms."""

import functools

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._types import ArrayLike, Float
from ._validation import CORE_NDIM, field_names, is_concrete
from ._vec import V3
from .contact import elastic_contact, rigid_contact
from .rotations import angles_rates_to_w, angles_to_quat, quat_to_matrix
from ._validation import as_real as _real
from .wheel import SlippingWheel


class WheelState(eqx.Module):
    """Full mechanical state of a free wheel, all vectors resolved in the world frame.

    For rigid contact y and vy are not independent (the solver recomputes them
    from the orientation); `initial_state` makes them consistent.
    """

    r_0: Float[ArrayLike, "*b 3"] = eqx.field(converter=_real)
    """Position of the wheel centre (frame_a origin), [x, y, z] [m]."""
    v_0: Float[ArrayLike, "*b 3"] = eqx.field(converter=_real)
    """Velocity of the wheel centre [m/s]."""
    q: Float[ArrayLike, "*b 4"] = eqx.field(converter=_real)
    """Unit quaternion (w, x, y, z) rotating frame_a vectors into the world frame."""
    w_0: Float[ArrayLike, "*b 3"] = eqx.field(converter=_real)
    """Angular velocity of the wheel [rad/s]."""
    angles: Float[ArrayLike, "*b 3"] = eqx.field(converter=_real)
    """Cardan angles of q in the joint's sequence [rad]: the branch from which the
    reported `angles` continue (they accumulate, e.g. phi_roll past pi)."""


def _contact_height(radius, R):
    """Centre height and its rate factor for a wheel touching y = 0: y = radius*cos(camber).

    cos(camber) = |e_y x e_axis| = sqrt(1 - e_axis_y^2).
    """
    a = R[:, 2]
    return radius * jnp.sqrt(1.0 - a[1] ** 2), a


def _single(radius, x, z, angles, der_angles, vx, vz, *, sequence):
    q = angles_to_quat(sequence, angles)
    R = quat_to_matrix(q)
    w_0 = angles_rates_to_w(sequence, angles, der_angles)
    y_c, a = _contact_height(radius, R)
    a_dot = jnp.cross(w_0, a)
    # d/dt [radius*sqrt(1 - a_y^2)]: the velocity-level no-penetration constraint.
    vy_c = -radius * a[1] * a_dot[1] / jnp.sqrt(1.0 - a[1] ** 2)
    return q, w_0, y_c, vy_c, jnp.abs(a[1])


def _static_pen(c_z, m, g, n, e_n):
    """Tire compression of a wheel at rest on a road with normal e_n: c_z pen = m g (e_n . -n/|n|)."""
    return m * g * jnp.maximum(0.0, -jnp.sum(e_n * n, axis=-1) / jnp.linalg.norm(n, axis=-1)) / c_z


def _road_single(
    road, radius, c_z, m, g, n, x, z, angles, der_angles, vx, vz, y, vy, t0, *, sequence, elastic, y_mode, vy_given
):
    """One wheel on a road: (q, w_0, y, vy, |e_n . e_axis|), y and vy consistent with the contact."""
    q = angles_to_quat(sequence, angles)
    R = quat_to_matrix(q)
    w_0 = angles_rates_to_w(sequence, angles, der_angles)
    a, a_dot = V3.of(R[:, 2]), V3.of(jnp.cross(w_0, R[:, 2]))
    one = jnp.ones_like(t0)
    # the rim (of radius lam) touching the road: the centre height and its rate
    touch = lambda lam: lambda x_, z_, a_, t_: rigid_contact(road, x_, z_, a_, t_, lam)[0]
    y_c, vy_c = jax.jvp(touch(radius), (x, z, a, t0), (vx, vz, a_dot, one))
    _, cp = rigid_contact(road, x, z, a, t0, radius)
    tilt = jnp.abs(cp.e_n_0.dot(a))
    if not elastic:
        return q, w_0, y_c, vy_c, tilt
    if y_mode == "static":
        pen = _static_pen(c_z, m, g, n, cp.e_n_0.array())
        y = touch(radius - pen)(x, z, a, t0)
    elif y_mode == "touch":
        y = y_c
    if vy_given:
        return q, w_0, y, vy, tilt
    # der(pen) = -d(lam)/dt is affine in vy: pick the vy that keeps pen constant (moves with the road)
    lam_rate = lambda vy_: jax.jvp(
        lambda r, a_, t_: elastic_contact(road, r, a_, t_).lam, (V3(x, y, z), a, t0), (V3(vx, vy_, vz), a_dot, one)
    )[1]
    l0 = lam_rate(jnp.zeros_like(y))
    return q, w_0, y, -l0 / (lam_rate(jnp.ones_like(y)) - l0), tilt


def _on_road(wheel, x, z, angles, der_angles, vx, vz, y, vy, t0, y_mode):
    """`_road_single` over the broadcast batch of the state values and the road's and wheel's numbers."""
    params = (wheel.road, wheel.joint.radius, wheel.joint.c_z, wheel.body.m, wheel.g, wheel.n)
    args = (
        x,
        z,
        angles,
        der_angles,
        vx,
        vz,
        0.0 if y is None or isinstance(y, str) else y,
        0.0 if vy is None else vy,
        t0,
    )
    arg_core = (0, 0, 1, 1, 0, 0, 0, 0, 0)
    leaves, treedef = jax.tree_util.tree_flatten(params)
    # core (unbatched) ndim of each value: the road's fields by name; radius, c_z, m, g: 0; n: 1
    cores = [CORE_NDIM.get(name, 0) for name, _ in field_names(wheel.road)] + [0, 0, 0, 0, 1] + list(arg_core)
    values = [jnp.asarray(v, dtype=float) for v in leaves + list(args)]
    batch = np.broadcast_shapes(*(v.shape[: v.ndim - c] for v, c in zip(values, cores)))
    flat = [
        jnp.broadcast_to(v, batch + v.shape[v.ndim - c :]).reshape((-1,) + v.shape[v.ndim - c :])
        for v, c in zip(values, cores)
    ]
    out = _road_batch(
        tuple(flat),
        treedef=treedef,
        sequence=wheel.joint.sequence,
        elastic=wheel.joint.elastic_contact,
        y_mode=y_mode,
        vy_given=vy is not None,
    )
    return tuple(o.reshape(batch + o.shape[1:]) for o in out)


@functools.partial(jax.jit, static_argnames=("treedef", "sequence", "elastic", "y_mode", "vy_given"))
def _road_batch(flat, *, treedef, sequence, elastic, y_mode, vy_given):
    # jitted (compiled once per road type and options): op by op, the contact solve's
    # loops and derivatives take seconds
    n_leaves = treedef.num_leaves

    def one(*vals):
        road, radius, c_z, m, g, n = jax.tree_util.tree_unflatten(treedef, vals[:n_leaves])
        return _road_single(
            road,
            radius,
            c_z,
            m,
            g,
            n,
            *vals[n_leaves:],
            sequence=sequence,
            elastic=elastic,
            y_mode=y_mode,
            vy_given=vy_given,
        )

    return jax.vmap(one)(*flat)


@functools.partial(jax.jit, static_argnames="sequence")
def _flat_states(*args, sequence):
    # One compiled program (cacheable, reused across calls) instead of dozens of eager ops.
    return jnp.vectorize(
        lambda *a: _single(*a, sequence=sequence), signature="(),(),(),(3),(3),(),()->(4),(3),(),(),()"
    )(*args)


def initial_state(
    wheel: SlippingWheel,
    *,
    x: Float[ArrayLike, "*b"] = 0.0,
    z: Float[ArrayLike, "*b"] = 0.0,
    angles: Float[ArrayLike, "*b 3"] = (0.0, 0.0, 0.0),
    der_angles: Float[ArrayLike, "*b 3"] = (0.0, 0.0, 0.0),
    vx: Float[ArrayLike, "*b"] = 0.0,
    vz: Float[ArrayLike, "*b"] = 0.0,
    y: Float[ArrayLike, "*b"] | str | None = None,
    vy: Float[ArrayLike, "*b"] | None = None,
    t0: Float[ArrayLike, ""] = 0.0,
) -> WheelState:
    """A consistent initial state from the spec's variables.

    **Arguments:**

    - `wheel`: the `SlippingWheel` (its joint's `sequence` interprets `angles`).
    - `x`, `z`: centre position in the ground plane [m].
    - `angles`, `der_angles`: Cardan angles [rad] and their rates [rad/s]
      (Multibody.jl's convention: at zero angles der_angles = [0, 25, 0.1]
      spins the wheel at +25 rad/s about world +z).
    - `vx`, `vz`: centre velocity in the ground plane [m/s].
    - `y`, `vy`: centre height [m] and vertical velocity [m/s]. Rigid contact
      fixes both (on y = 0 in closed form, y = radius*cos(camber); on a road from
      the contact solve); giving them is an error unless they agree. Elastic
      contact: default touching (pen = 0); `y = "static"` compresses the tire by
      its static load, c_z pen = m g (e_n_0 . -n). vy defaults to 0 on the flat
      plane and, on a road, to the rate that keeps pen constant (the wheel moves
      with the road surface under it: along a slope, up and down a shaker).
    - `t0`: the start time [s]; a time-varying road is evaluated there.

    Inputs may carry leading batch axes; they broadcast like NumPy.

    **Returns:**

    A `WheelState`.
    """
    if isinstance(y, str) and y != "static":
        raise ValueError(f"initial_state: y = {y!r}: must be a number, None (touching) or 'static'")
    if isinstance(y, str) and not wheel.joint.elastic_contact:
        raise ValueError("initial_state: y = 'static' needs elastic_contact = true (rigid contact fixes y)")
    given = dict(x=x, z=z, angles=angles, der_angles=der_angles, vx=vx, vz=vz, y=y, vy=vy, t0=t0)
    for name, value in given.items():
        if (
            value is not None
            and not isinstance(value, str)
            and is_concrete(value)
            and not np.all(np.isfinite(np.asarray(value, dtype=float)))
        ):
            raise ValueError(f"initial_state: {name} = {np.asarray(value).tolist()}: must be finite")
    radius = wheel.joint.radius
    if wheel.joint.surface:
        y_mode = "static" if isinstance(y, str) else "touch" if y is None else "given"
        q, w_0, y_c, vy_c, tilt = _on_road(wheel, x, z, angles, der_angles, vx, vz, y, vy, t0, y_mode)
    else:
        args = [jnp.asarray(v, dtype=float) for v in (radius, x, z, angles, der_angles, vx, vz)]
        q, w_0, y_c, vy_c, tilt = _flat_states(*args, sequence=wheel.joint.sequence)
        if isinstance(y, str):  # static sag on y = 0: lam = radius - pen along d, y = lam cos(camber)
            n = jnp.asarray(wheel.n, dtype=float)
            pen = _static_pen(wheel.joint.c_z, wheel.body.m, wheel.g, n, jnp.array([0.0, 1.0, 0.0]))
            y_c = y_c * (radius - pen) / radius
    concrete = all(is_concrete(v) for v in (q, tilt))
    if concrete and np.any(np.asarray(tilt) >= 0.99):
        raise ValueError(
            f"initial_state: angles = {np.asarray(angles).tolist()} put the wheel nearly flat "
            f"on the road (|e_n . e_axis| = {np.max(np.asarray(tilt)):.4g} >= 0.99, the spec's "
            "singularity)"
        )
    if wheel.joint.elastic_contact and wheel.joint.surface:
        y_out, vy_out = y_c, vy_c  # the road path already applied the given y, vy
    elif wheel.joint.elastic_contact:
        y_out = y_c if y is None or isinstance(y, str) else jnp.broadcast_to(jnp.asarray(y, dtype=float), y_c.shape)
        vy_out = jnp.zeros_like(vy_c) if vy is None else jnp.broadcast_to(jnp.asarray(vy, dtype=float), vy_c.shape)
    else:
        for name, given, closed in (("y", y, y_c), ("vy", vy, vy_c)):
            if given is None or not (concrete and is_concrete(given)):
                continue
            err = np.max(np.abs(np.asarray(given) - np.asarray(closed)))
            if err > 1e-9 * (1.0 + np.max(np.abs(np.asarray(closed)))):
                raise ValueError(
                    f"initial_state: {name} = {np.asarray(given).tolist()} contradicts the rigid "
                    f"contact constraint, which gives {name} = {np.asarray(closed).tolist()}; "
                    f"omit {name} (rigid contact fixes it) or use elastic_contact = true"
                )
        y_out, vy_out = y_c, vy_c
    shape = y_out.shape
    b = lambda v: jnp.broadcast_to(jnp.asarray(v, dtype=float), shape)
    r_0 = jnp.stack([b(x), y_out, b(z)], axis=-1)
    v_0 = jnp.stack([b(vx), vy_out, b(vz)], axis=-1)
    angles_b = jnp.broadcast_to(jnp.asarray(angles, dtype=float), shape + (3,))
    state = WheelState(r_0=r_0, v_0=v_0, q=q, w_0=w_0, angles=angles_b)
    if all(is_concrete(leaf) for leaf in jax.tree_util.tree_leaves(state)):  # (a traced road traces y, vy)
        state = jax.tree_util.tree_map(np.asarray, state)
    return state

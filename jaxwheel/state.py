"""The wheel's state and its consistent initialisation in the spec's terms."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._types import Array, ArrayLike, Float
from ._validation import is_concrete
from .rotations import angles_rates_to_w, angles_to_quat, quat_to_matrix
from ._validation import as_real as _real
from .wheel import SlippingWheel


class WheelState(eqx.Module):
    """Full mechanical state of a free wheel, all vectors resolved in the world frame.

    For rigid contact y and vy are not independent (the solver recomputes them
    from the orientation); `initial_state` makes them consistent.
    """

    r_0: Float[Array, "*b 3"] = eqx.field(converter=_real)
    """Position of the wheel centre (frame_a origin), [x, y, z] [m]."""
    v_0: Float[Array, "*b 3"] = eqx.field(converter=_real)
    """Velocity of the wheel centre [m/s]."""
    q: Float[Array, "*b 4"] = eqx.field(converter=_real)
    """Unit quaternion (w, x, y, z) rotating frame_a vectors into the world frame."""
    w_0: Float[Array, "*b 3"] = eqx.field(converter=_real)
    """Angular velocity of the wheel [rad/s]."""
    angles: Float[Array, "*b 3"] = eqx.field(converter=_real)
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


def initial_state(
    wheel: SlippingWheel,
    *,
    x: Float[ArrayLike, "*b"] = 0.0,
    z: Float[ArrayLike, "*b"] = 0.0,
    angles: Float[ArrayLike, "*b 3"] = (0.0, 0.0, 0.0),
    der_angles: Float[ArrayLike, "*b 3"] = (0.0, 0.0, 0.0),
    vx: Float[ArrayLike, "*b"] = 0.0,
    vz: Float[ArrayLike, "*b"] = 0.0,
    y: Float[ArrayLike, "*b"] | None = None,
    vy: Float[ArrayLike, "*b"] | None = None,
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
      fixes both in closed form (y = radius*cos(camber)); giving them is an
      error unless they agree. Elastic contact: default touching, vy = 0.

    Inputs may carry leading batch axes; they broadcast like NumPy.

    **Returns:**

    A `WheelState`.
    """
    given = dict(x=x, z=z, angles=angles, der_angles=der_angles, vx=vx, vz=vz, y=y, vy=vy)
    for name, value in given.items():
        if value is not None and is_concrete(value) and not np.all(np.isfinite(np.asarray(value, dtype=float))):
            raise ValueError(f"initial_state: {name} = {np.asarray(value).tolist()}: must be finite")
    radius = wheel.joint.radius
    fn = jnp.vectorize(
        lambda *a: _single(*a, sequence=wheel.joint.sequence),
        signature="(),(),(),(3),(3),(),()->(4),(3),(),(),()",
    )
    args = [jnp.asarray(v, dtype=float) for v in (radius, x, z, angles, der_angles, vx, vz)]
    q, w_0, y_c, vy_c, tilt = fn(*args)
    concrete = all(is_concrete(v) for v in (q, tilt))
    if concrete and np.any(np.asarray(tilt) >= 0.99):
        raise ValueError(
            f"initial_state: angles = {np.asarray(angles).tolist()} put the wheel nearly flat "
            f"on the ground (|e_n . e_axis| = {np.max(np.asarray(tilt)):.4g} >= 0.99, the spec's "
            "singularity)"
        )
    if wheel.joint.elastic_contact:
        y_out = y_c if y is None else jnp.broadcast_to(jnp.asarray(y, dtype=float), y_c.shape)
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
    if concrete:
        state = jax.tree_util.tree_map(np.asarray, state)
    return state

"""The slip-velocity friction curve of the SlipWheelJoint.

`limit_S_triple(x_max, x_sat, y_max, y_sat, x)` is Multibody.jl's
`MultibodyComponents.limit_S_triple`, the smooth variant of Modelica's
`limitByStriple`: an odd curve that rises like a cubic from 0 to the adhesion
peak `y_max` at `x_max`, falls to the sliding plateau `y_sat` at `x_sat` and
stays there. The joint calls it as
`limit_S_triple(vAdhesion, vSlide, mu_A, mu_S, v_slip)`.

Each piece is the S-form `S(x_min, x_max, y_min, y_max, x)`, a cubic step with
zero slope at both ends, so the curve is C1 and its second derivative jumps at
+-x_max and +-x_sat (the reason the spec recommends explicit RK solvers).
"""

import jax.numpy as jnp

from ._types import Array, ArrayLike, Float


def _smooth_step(u: Array) -> Array:
    """s(u) = 1.5 u - 0.5 u^3 on [-1, 1], sign(u) outside."""
    uc = jnp.clip(u, -1.0, 1.0)
    # Clipping u before the cubic keeps the value and the derivative (0 outside)
    # exact without a branch that could produce inf * 0 in the backward pass.
    return 1.5 * uc - 0.5 * uc**3


def limit_S_triple(
    x_max: Float[ArrayLike, "*b"],
    x_sat: Float[ArrayLike, "*b"],
    y_max: Float[ArrayLike, "*b"],
    y_sat: Float[ArrayLike, "*b"],
    x: Float[ArrayLike, "*b"],
) -> Float[Array, "*b"]:
    """The odd adhesion/sliding curve, evaluated at `x`.

    **Arguments:**

    - `x_max`: abscissa of the peak (vAdhesion, m/s), > 0.
    - `x_sat`: abscissa where the plateau starts (vSlide, m/s).
    - `y_max`: peak value (mu_A).
    - `y_sat`: plateau value (mu_S).
    - `x`: the argument (v_slip, m/s), any sign.

    **Returns:**

    The curve value; odd in `x`. For `x_sat < x_max` the falling branch clamps
    to `y_max`; for `x_sat == x_max` (where the reference divides by zero) it
    takes the limit from above, `y_sat`, as IEEE arithmetic in the reference
    does. Gradients stay finite in every branch.
    """
    x_max, x_sat, y_max, y_sat, x = jnp.broadcast_arrays(*(jnp.asarray(v) for v in (x_max, x_sat, y_max, y_sat, x)))
    ax = jnp.abs(x)
    sgn = jnp.where(x < 0, -1.0, 1.0)
    # Adhesion branch |x| <= x_max: S(-x_max, x_max, -y_max, y_max, x).
    xi = jnp.clip(x / x_max, -1.0, 1.0)
    adhesion = y_max * (1.5 * xi - 0.5 * xi**3)
    # Falling branch on |x| > x_max, evaluated on |x| and mirrored (odd curve).
    width = x_sat - x_max
    ok = width > 0
    safe_width = jnp.where(ok, width, 1.0)
    u = (2.0 * ax - x_sat - x_max) / safe_width
    falling = 0.5 * (y_max + y_sat) + 0.5 * (y_sat - y_max) * _smooth_step(u)
    degenerate = jnp.where(width == 0, y_sat, y_max)
    falling = jnp.where(ok, falling, degenerate)
    return jnp.where(ax <= x_max, adhesion, sgn * falling)

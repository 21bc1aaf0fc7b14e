"""The wheel's parameter bounds as one table, readable with no JAX.

`jaxwheel.wheel` checks them on its modules (a `ValueError` outside jit, a status inside);
`jaxwheel.config.schema` checks them on a config's numbers before JAX starts, so a value out
of range is reported at once. A rule's `test(xp, *values)` works with NumPy and jax.numpy alike.
"""

from collections.abc import Callable
from dataclasses import dataclass


@dataclass(frozen=True)
class Bound:
    """One rule: `test(xp, *values)` is true where the fields are admissible."""

    fields: tuple[str, ...]
    test: Callable
    allowed: str


def positive(name: str) -> Bound:
    return Bound((name,), lambda xp, v: v > 0, f"{name} > 0")


def nonnegative(name: str) -> Bound:
    return Bound((name,), lambda xp, v: v >= 0, f"{name} >= 0")


JOINT_BOUNDS = (
    positive("radius"),
    positive("width"),
    positive("c_z"),
    nonnegative("d_z"),
    positive("vAdhesion_min"),
    Bound(
        ("vAdhesion_min", "vSlide_min"),
        lambda xp, a, s: s > a,
        "0 < vAdhesion_min < vSlide_min",
    ),
    nonnegative("sAdhesion"),
    Bound(("sAdhesion", "sSlide"), lambda xp, a, s: s > a, "0 <= sAdhesion < sSlide"),
    nonnegative("mu_A"),
    nonnegative("mu_S"),
    positive("v_small"),
    nonnegative("specular_coefficient"),
    Bound(("color",), lambda xp, c: (c >= 0) & (c <= 1), "0 <= color <= 1 (RGBA)"),
)
"""`SlipWheelJoint`'s bounds."""

BODY_BOUNDS = (
    positive("m"),
    positive("I_axis"),
    positive("I_long"),
    Bound(
        ("I_axis", "I_long"),
        lambda xp, ia, il: ia <= 2 * il,
        "I_axis <= 2 * I_long (a rigid axisymmetric body)",
    ),
)
"""`WheelBody`'s bounds."""

WORLD_BOUNDS = (
    nonnegative("g"),
    Bound(("n",), lambda xp, n: xp.sum(n * n, axis=-1) > 0, "n != 0 (gravity direction)"),
)
"""`SlippingWheel`'s own bounds (gravity)."""

MF_BOUNDS = (
    positive("FNOMIN"),
    positive("VXLOW"),
    positive("LFZO"),
    positive("PCX1"),
    positive("PCY1"),
)
"""`jaxwheel.tire.MagicFormula`'s bounds (every other coefficient must be finite)."""

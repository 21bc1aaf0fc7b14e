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


@dataclass(frozen=True)
class Order:
    """A law's ordering of two of its positive fields, `small * (1 + gap) <= large` (the triple-S law's
    sAdhesion < sSlide): the fits' parametrisation keeps it in every iterate (`jaxwheel.identify.params`)."""

    small: str
    large: str
    gap: float = 1e-3
    """Relative room kept between the two (the model requires small < large strictly) [1]."""

    @property
    def fields(self) -> tuple[str, str]:
        return (self.small, self.large)


@dataclass(frozen=True)
class Ratio:
    """A law's range of one positive field against another, `lo * base <= other <= hi * base` (the triple-S
    law's mu_S against mu_A); a fit may narrow or widen [lo, hi] with its config key `key`."""

    base: str
    other: str
    key: str
    """The fit config's key of the range ([fit] mu_S_ratio = [lo, hi])."""
    default: tuple[float, float] = (0.0, 1.0)

    @property
    def fields(self) -> tuple[str, str]:
        return (self.base, self.other)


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

RELAXATION_BOUNDS = (
    positive("sigma_kappa"),
    positive("sigma_alpha"),
    positive("v_low"),
)
"""`jaxwheel.tire.transient.SlipRelaxation`'s bounds."""

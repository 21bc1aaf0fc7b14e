"""One registry of parameter paths: `joint.mu_A`, `body.m`, `world.g`, `tau.value`, `road.amplitude`, ...

A path names a numeric field of the wheel's parameter modules in config terms: the
config section, a dot, the field (`initial.der_angles[2]` for one component of a
vector initial value, with the spec's 1-based index). The registry is derived from
the modules: every scalar array field of `SlipWheelJoint`, `WheelBody`,
`SlippingWheel`, `ConstantTorque` and the roads of `ROAD_TYPES` is a parameter, its
unit is the `[unit]` its field docstring states, and its bounds are the rules of
the bounds tables (`JOINT_BOUNDS`, ...) that name it. So a new field is sweepable
and fittable, with its unit, as soon as it is declared with a documented unit.
The transient slip's lengths (`SlipRelaxation`, the joint's `relaxation`) are
`tire.relaxation.sigma_kappa`, `tire.relaxation.sigma_alpha` (fittable) and
`tire.relaxation.v_low` (`RELAXATION`): they exist on a wheel whose [tire] has a
`relaxation`, and naming one without it is an error before anything compiles.

Config parsing, sweeps, fits, storage and plots all spell parameters through here.
"""

import ast
import dataclasses
import functools
import inspect
import re
import textwrap

import numpy as np

from .config.toml import suggest as suggest  # one spelling-suggestion rule for configs and paths
from .road import ROAD_TYPES
from .tire import DEFAULT as DEFAULT_LAW, LAWS, law_class
from .tire.transient import SlipRelaxation
from .torque import ConstantTorque
from .wheel import BODY_BOUNDS, JOINT_BOUNDS, WORLD_BOUNDS, SlippingWheel, SlipWheelJoint, WheelBody

RENDER_ONLY = ("width", "specular_coefficient", "color")
"""Joint fields that only change how animations look: sweepable, but not fittable (no
measured signal depends on them)."""

INITIAL: dict[str, tuple[str, str]] = {
    "x": ("m", "centre x in the ground plane"),
    "z": ("m", "centre z in the ground plane"),
    "vx": ("m/s", "centre velocity along x"),
    "vz": ("m/s", "centre velocity along z"),
    "y": ("m", "centre height (elastic contact only)"),
    "vy": ("m/s", "vertical centre velocity (elastic contact only)"),
    **{f"angles[{i}]": ("rad", f"Cardan angle {i}") for i in (1, 2, 3)},
    **{f"der_angles[{i}]": ("rad/s", f"rate of Cardan angle {i}") for i in (1, 2, 3)},
}
"""The `initial_state` keywords a path can name (they are arguments, not module fields), with units."""

RELAXATION = "tire.relaxation."
"""The path prefix of the transient slip's fields (`SlipRelaxation`: `tire.relaxation.sigma_kappa`, ...)."""
RELAXATION_FITTABLE = ("sigma_kappa", "sigma_alpha")
"""The relaxation lengths a fit may identify (`v_low`, the rate's floor at standstill, is only swept)."""

_UNIT = re.compile(r"\[(1|-|[A-Za-z][A-Za-z0-9*/^-]*)\]")


@dataclasses.dataclass(frozen=True)
class Parameter:
    """One parameter path."""

    path: str
    """'joint.mu_A', 'initial.der_angles[2]', ..."""
    unit: str
    """Its unit ('1' for dimensionless)."""
    doc: str
    """The field's docstring (or a short description)."""
    bounds: tuple[str, ...] = ()
    """The admissible ranges (from the bounds tables) that involve it, e.g. '0 <= sAdhesion < sSlide'."""
    fittable: bool = False
    """A parameter of the wheel that `jaxwheel fit` can identify (not an initial value, torque,
    road or render-only field)."""

    @property
    def section(self) -> str:
        return self.path.partition(".")[0]

    @property
    def field(self) -> str:
        return self.path.partition(".")[2]


@functools.cache
def field_docs(cls) -> dict[str, str]:
    """{field name: docstring} of a module class, read from the string under each field declaration."""
    out = {}
    for klass in reversed(cls.__mro__):
        if not dataclasses.is_dataclass(klass) or klass.__module__.startswith("equinox"):
            continue
        try:
            tree = ast.parse(textwrap.dedent(inspect.getsource(klass)))
        except (OSError, TypeError):
            continue
        body = tree.body[0].body  # type: ignore[attr-defined]  # the class definition
        for stmt, nxt in zip(body, body[1:]):
            if (
                isinstance(stmt, ast.AnnAssign)
                and isinstance(stmt.target, ast.Name)
                and isinstance(nxt, ast.Expr)
                and isinstance(nxt.value, ast.Constant)
                and isinstance(nxt.value.value, str)
            ):
                out[stmt.target.id] = " ".join(nxt.value.value.split())
    return out


def field_unit(cls, name: str) -> str | None:
    """The unit a field's docstring gives in brackets ('[m/s]'; '[-]' reads as '1'), or None."""
    m = _UNIT.search(field_docs(cls).get(name, ""))
    if m is None:
        return None
    return "1" if m.group(1) == "-" else m.group(1)


def numeric_fields(cls) -> tuple[str, ...]:
    """Names of the scalar array fields of a module class (not static, not modules, not vectors)."""
    from ._validation import CORE_NDIM

    out = []
    for f in dataclasses.fields(cls):
        if f.metadata.get("static", False) or f.name in CORE_NDIM or f.name in ("color", "n"):
            continue
        if f.default is dataclasses.MISSING and f.default_factory is not dataclasses.MISSING:
            continue  # a nested module (SlippingWheel.joint, SplitMuRoad.base)
        if f.name in ("joint", "body", "tau", "road", "law", "relaxation"):
            continue
        out.append(f.name)
    return tuple(out)


def _bounds_of(name, tables) -> tuple[str, ...]:
    return tuple(b.allowed for t in tables for b in t if name in b.fields)


SECTIONS = {
    "joint": SlipWheelJoint,
    "body": WheelBody,
    "world": SlippingWheel,
    "tau": ConstantTorque,
}
"""The module behind each section of paths (besides `road`, one of `ROAD_TYPES`, and `initial`)."""
_BOUNDS = {"joint": (JOINT_BOUNDS,), "body": (BODY_BOUNDS,), "world": (WORLD_BOUNDS,), "tau": ()}


@functools.cache
def registry() -> dict[str, Parameter]:
    """Every parameter path, in a fixed order: joint, body, world, initial, tau, tire, road."""
    out = {}

    def add(section, cls, name, bounds=(), fittable=False):
        unit = field_unit(cls, name)
        if unit is None:
            raise RuntimeError(f"{cls.__name__}.{name}: its docstring states no [unit]; every parameter needs one")
        out[f"{section}.{name}"] = Parameter(f"{section}.{name}", unit, field_docs(cls).get(name, ""), bounds, fittable)

    for section in ("joint", "body", "world"):
        cls = SECTIONS[section]
        for name in numeric_fields(cls):
            fittable = section in ("joint", "body") and name not in RENDER_ONLY
            add(section, cls, name, _bounds_of(name, _BOUNDS[section]), fittable)
    for key, (unit, doc) in INITIAL.items():
        out[f"initial.{key}"] = Parameter(f"initial.{key}", unit, doc)
    add("tau", ConstantTorque, "value")
    for law in LAWS:  # the slip laws' fields; the spec's triple-S law is the joint's own (joint.mu_A, ...)
        if law != DEFAULT_LAW:
            cls = law_class(law)
            for name in numeric_fields(cls):
                if f"tire.{name}" not in out:
                    add("tire", cls, name, _bounds_of(name, (cls.BOUNDS,)), fittable=True)
    for name in numeric_fields(SlipRelaxation):  # the transient slip (a [tire] relaxation)
        add(
            "tire.relaxation",
            SlipRelaxation,
            name,
            _bounds_of(name, (SlipRelaxation.BOUNDS,)),
            name in RELAXATION_FITTABLE,
        )
    for cls in ROAD_TYPES.values():  # fields of the base config's [road], whichever its type has
        for name in numeric_fields(cls):
            if f"road.{name}" not in out:
                add("road", cls, name)
    return out


def is_relaxation(path: str) -> bool:
    """A path of the transient slip's fields (`tire.relaxation.sigma_kappa`, ...; a car's `front.` and `rear.`
    prefixes too)."""
    return path.removeprefix("front.").removeprefix("rear.").startswith(RELAXATION)


def no_relaxation(path: str) -> str:
    """The error for a relaxation path on a wheel or car without transient slip."""
    return (
        f"{path}: the tires have no transient slip (relaxation lengths) to set; give [tire] relaxation = "
        '"tir" or {sigma_kappa = ..., sigma_alpha = ...} in the base config'
    )


def names(section: str | None = None) -> tuple[str, ...]:
    """Every path (of one section)."""
    return tuple(p for p, v in registry().items() if section is None or v.section == section)


def unit(path: str) -> str:
    return lookup(path).unit


def fittable() -> tuple[str, ...]:
    """The paths a fit may identify."""
    return tuple(p for p, v in registry().items() if v.fittable)


def unknown(name: str, allowed, *, what: str = "parameter", listing: str = "") -> str:
    """An error message for an unknown name: the nearest allowed names, not all of them.

    `listing` says where the full list is (e.g. 'jaxwheel sweep --list-parameters').
    """
    allowed = list(allowed)
    near = suggest(name, allowed)
    msg = f"unknown {what} {name!r}"
    if near:
        msg += "; did you mean " + " or ".join(repr(x) for x in near) + "?"
    if listing:
        msg += f" ({len(allowed)} in all: {listing})"
    elif not near:
        msg += f"; allowed: {', '.join(allowed)}"
    return msg


def lookup(path: str) -> Parameter:
    """The registry entry of a path; ValueError with the nearest names for an unknown one."""
    try:
        return registry()[path]
    except KeyError:
        raise ValueError(unknown(path, registry(), listing="jaxwheel sweep --list-parameters")) from None


_INDEXED = re.compile(r"^(angles|der_angles)\[([123])\]$")


def with_values(wheel: SlippingWheel, values: dict):
    """The wheel with the named module parameters replaced ({path: value}; traced values pass through).

    `initial.*` paths are not module fields: see `initial_values`. `tau.value` needs a
    constant torque and `road.*` a road that has the field (checked by the callers'
    parsers, where the message can name the config).
    """
    import equinox as eqx

    for path, value in values.items():
        section, _, key = path.partition(".")
        if section not in ("joint", "body", "world", "tau", "road", "tire"):
            raise ValueError(f"{path}: not a field of the wheel's modules")
        if path.startswith(RELAXATION):
            if wheel.joint.relaxation is None:
                raise ValueError(no_relaxation(path))
            wheel = eqx.tree_at(lambda w, k=path.removeprefix(RELAXATION): getattr(w.joint.relaxation, k), wheel, value)
            continue
        get = {
            "joint": lambda w, k=key: getattr(w.joint, k),
            "body": lambda w, k=key: getattr(w.body, k),
            "world": lambda w, k=key: getattr(w, k),
            "tau": lambda w, k=key: getattr(w.tau, k),
            "road": lambda w, k=key: getattr(w.road, k),
            "tire": lambda w, k=key: getattr(w.joint.law, k),
        }[section]
        if section == "tire" and wheel.joint.law is None:
            raise ValueError(f"{path}: the joint's law is the triple-S law (its fields are joint.*); set [tire] law")
        wheel = eqx.tree_at(get, wheel, value)
    return wheel


def initial_values(initial: dict, values: dict, n: int | None = None) -> dict:
    """`initial_state` keywords with the `initial.*` paths of `values` applied.

    A component path (`initial.der_angles[2]`) sets one entry of the vector; with `n`,
    the vector is broadcast to (n, 3) first (a batch of cases).
    """
    import jax.numpy as jnp

    initial = dict(initial)
    for path, value in values.items():
        key = path.removeprefix("initial.")
        m = _INDEXED.match(key)
        if m:
            vec, i = m.group(1), int(m.group(2)) - 1
            cur = jnp.asarray(initial.get(vec, (0.0, 0.0, 0.0)), dtype=float)
            if n is not None:
                cur = jnp.broadcast_to(cur, (n, 3))
            initial[vec] = cur.at[..., i].set(value)
        else:
            initial[key] = value
    return initial


def flat_parameters(wheel: SlippingWheel) -> dict:
    """{'joint.mu_A': value, ..., 'tau.type': 'ConstantTorque', 'road.type': ...} of every field, for metadata.

    Large arrays (a height map) are summarised (shape, min, max); the config text kept
    with the results names their file.
    """
    out = {}
    for prefix, module in (("joint", wheel.joint), ("body", wheel.body), ("world", wheel)):
        for f in dataclasses.fields(module):
            v = getattr(module, f.name)
            if f.name in ("joint", "body"):
                continue
            if f.name == "law":
                out.update(_module_parameters(v, "tire"))
            elif f.name == "relaxation":  # the transient slip: tire.relaxation.sigma_kappa, ... (none: no entry)
                out.update(_module_parameters(v, "tire.relaxation"))
            elif f.name == "road":
                out.update(_module_parameters(v, "road"))
            elif f.name == "tau":
                out.update(_module_parameters(v, "tau"))
            else:
                out[f"{prefix}.{f.name}"] = np.asarray(v).tolist() if not isinstance(v, (bool, tuple)) else v
    return out


def _module_parameters(module, prefix: str) -> dict:
    if module is None:
        return {}
    out = {f"{prefix}.type": type(module).__name__}
    for f in dataclasses.fields(module):
        v = getattr(module, f.name)
        if dataclasses.is_dataclass(v):
            out.update(_module_parameters(v, f"{prefix}.{f.name}"))
        elif callable(v):
            out[f"{prefix}.{f.name}"] = repr(v)
        else:
            a = np.asarray(v)
            if a.size > 64:
                out[f"{prefix}.{f.name}"] = f"array of shape {list(a.shape)}, min {a.min():.6g}, max {a.max():.6g}"
            else:
                out[f"{prefix}.{f.name}"] = a.tolist()
    return out

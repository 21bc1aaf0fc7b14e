"""Tire models: the slip-law interface (`base`), its laws, and the TYDEX `.tir` property files (`tir`).

`LAWS` names every law for configs, parameter paths and fits. Adding a law is one file here (a
subclass of `base.AbstractSlipLaw` with documented numeric fields and `response`) and one entry in
`LAWS`. Importing this package imports no JAX (configs read `.tir` files before JAX starts).
"""

import ast
import functools
import importlib
import importlib.util
from pathlib import Path

LAWS = {
    "triple_s": "jaxwheel.tire.triple_s:TripleS",
    "magic_formula": "jaxwheel.tire.magic_formula:MagicFormula",
}
"""Config name -> 'module:class' of each slip law. `triple_s` is the spec's, on the SlipWheelJoint's own
fields (`joint.mu_A`, ...); every other law's fields are the parameter paths `tire.<field>`."""

DEFAULT = "triple_s"


def law_class(name: str):
    """The class of a law by its config name (imports it, and JAX)."""
    if name not in LAWS:
        raise ValueError(f"unknown tire law {name!r}; one of {', '.join(LAWS)}")
    module, _, cls = LAWS[name].partition(":")
    return getattr(importlib.import_module(module), cls)


def law_name(law) -> str:
    """The config name of a law instance (None: the joint's own triple-S law)."""
    if law is None:
        return DEFAULT
    for name, ref in LAWS.items():
        module, _, cls = ref.partition(":")
        if type(law).__module__ == module and type(law).__name__ == cls:
            return name
    raise ValueError(f"{type(law).__name__} is not a registered tire law (jaxwheel.tire.LAWS)")


def _is_static(stmt) -> bool:
    """An `eqx.field(static=True, ...)` declaration (a switch such as MagicFormula.FITTYP, not a number)."""
    value = stmt.value
    return isinstance(value, ast.Call) and any(
        k.arg == "static" and isinstance(k.value, ast.Constant) and k.value.value is True for k in value.keywords
    )


@functools.cache
def _declared(name: str) -> tuple[tuple[str, bool], ...]:
    """(field, static) of a law's class, read from its source file (no import of the law, no JAX)."""
    if name not in LAWS:
        raise ValueError(f"unknown tire law {name!r}; one of {', '.join(LAWS)}")
    module, _, cls = LAWS[name].partition(":")
    spec = importlib.util.find_spec(module)
    if spec is None or spec.origin is None:
        raise ValueError(f"tire law {name!r}: module {module} not found")
    for node in ast.parse(Path(spec.origin).read_text(encoding="utf-8")).body:
        if isinstance(node, ast.ClassDef) and node.name == cls:
            return tuple(
                (stmt.target.id, _is_static(stmt))
                for stmt in node.body
                if isinstance(stmt, ast.AnnAssign)
                and isinstance(stmt.target, ast.Name)
                and "ClassVar" not in ast.unparse(stmt.annotation)
            )
    raise ValueError(f"tire law {name!r}: no class {cls} in {spec.origin}")


def law_fields(name: str) -> tuple[str, ...]:
    """The numeric field names of a law's class, read from its source file (no import of the law, no JAX:
    configs check their [tire] keys with it before JAX starts)."""
    return tuple(f for f, static in _declared(name) if not static)


def law_switches(name: str) -> tuple[str, ...]:
    """The law's static fields (switches such as MagicFormula.FITTYP): config keys, not parameters."""
    return tuple(f for f, static in _declared(name) if static)

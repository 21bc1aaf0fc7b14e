"""Tire models: the slip-law interface (`base`), its laws, and the TYDEX `.tir` property files (`tir`).

`LAWS` names every law for configs, parameter paths and fits. Adding a law is one file here (a
subclass of `base.AbstractSlipLaw` with documented numeric fields and `response`) and one entry in
`LAWS`. Importing this package imports no JAX (configs read `.tir` files before JAX starts).
"""

import importlib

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

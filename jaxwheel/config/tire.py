"""The [tire] section: which slip law, and its coefficients from a `.tir` file and/or inline.

    [tire]
    law = "magic_formula"      # or "triple_s" (the default: the spec's law on the joint's fields)
    tir = "tires/car.tir"      # a TYDEX property file, relative to the config (optional)
    PDX1 = 1.05                # any coefficient inline (overrides the file's)

`check_tire` needs no JAX (it reads the `.tir` file); `tire_law` builds the law module.
In a vehicle config the same keys sit in [tire] beside the joint's fields.
"""

from pathlib import Path

from ..tire import DEFAULT, LAWS
from ..tire import tir as tirfile
from . import toml

LAW_KEYS = ("law", "tir")
"""The [tire] keys that choose the law (the others are its coefficients)."""
COEFFICIENTS = {"magic_formula": tuple(tirfile.SECTIONS)}
"""Each law's inline coefficient keys (the spec's triple-S law has none here: its fields are [joint]'s)."""
KEYS = LAW_KEYS + tuple(k for keys in COEFFICIENTS.values() for k in keys)
"""Every law key of [tire]."""


def law_values(table: dict, where: str, base_dir, section: str = "tire") -> tuple[str, dict]:
    """(law name, {coefficient: float}) of a [tire] table's law keys; ValueError naming the config (and the
    .tir file's line) for an unknown law, a file of another model or a coefficient the law lacks."""
    law = table.get("law", DEFAULT)
    if law not in LAWS:
        raise ValueError(f"{where}: [{section}] law = {law!r}: must be one of {', '.join(map(repr, LAWS))}")
    given = [k for k in table if k in KEYS and k != "law"]
    if law == DEFAULT:
        if given:
            raise ValueError(
                f"{where}: [{section}] {', '.join(given)}: the law is 'triple_s' (the spec's, whose coefficients are "
                "the joint's mu_A, mu_S, ...); a .tir file or Magic Formula coefficients need law = 'magic_formula'"
            )
        return law, {}
    values: dict = {}
    if "tir" in table:
        name = toml.string(where, f"[{section}] tir", table["tir"])
        path = Path(name) if Path(name).is_absolute() else Path(base_dir or ".") / name
        values.update(tirfile.coefficients(tirfile.read_tir(path)))
    for key in given:
        if key == "tir":
            continue
        if key not in COEFFICIENTS[law]:
            raise ValueError(f"{where}: [{section}] {key}: not a coefficient of the law {law!r}")
        values[key] = float(toml.number(where, f"[{section}] {key}", table[key]))
    return law, values


def check_tire(table: dict, where: str, base_dir=None, section: str = "tire") -> None:
    """The law keys of [tire], the .tir file they name and the coefficients' bounds (no JAX)."""
    import numpy as np

    from .. import bounds

    law, values = law_values(table, where, base_dir, section)
    if law == "magic_formula":
        for rule in bounds.MF_BOUNDS:
            if all(f in values for f in rule.fields) and not rule.test(np, *(values[f] for f in rule.fields)):
                shown = ", ".join(f"{f} = {values[f]!r}" for f in rule.fields)
                raise ValueError(f"{where}: [{section}] {shown} violates {rule.allowed}")


def tire_law(table: dict, where: str, base_dir=None, section: str = "tire"):
    """The law module of a [tire] table, or None for the joint's own triple-S law."""
    law, values = law_values(table, where, base_dir, section)
    if law == DEFAULT:
        return None
    from ..tire import law_class

    return law_class(law)(**values)

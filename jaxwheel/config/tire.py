"""The [tire] section: which slip law, and its coefficients from a `.tir` file and/or inline.

    [tire]
    law = "magic_formula"      # or "triple_s" (the default: the spec's law on the joint's fields)
    tir = "tires/car.tir"      # a TYDEX property file, relative to the config (optional)
    PDX1 = 1.05                # any coefficient inline (overrides the file's)
    relaxation = "tir"         # transient slip (optional): the file's PTX*/PTY* lengths, or
                               # relaxation = {sigma_kappa = 0.3, sigma_alpha = 0.5} [m]; false: off

`check_tire` needs no JAX (it reads the `.tir` file); `tire_law` builds the law module.
In a vehicle config the same keys sit in [tire] beside the joint's fields.
"""

import math
from pathlib import Path

from ..tire import DEFAULT, LAWS, law_fields, law_switches
from ..tire import tir as tirfile
from . import toml

LAW_KEYS = ("law", "tir")
"""The [tire] keys that choose the law (the others are its coefficients)."""
COEFFICIENTS = {name: law_fields(name) for name in LAWS if name != DEFAULT}
"""Each law's inline coefficient keys, its fields (the spec's triple-S law has none here: its fields are
[joint]'s)."""
SWITCHES = {name: law_switches(name) for name in LAWS if name != DEFAULT}
"""Each law's inline switch keys, its static fields (the Magic Formula's FITTYP)."""
KEYS = LAW_KEYS + tuple(dict.fromkeys(k for law in COEFFICIENTS for k in COEFFICIENTS[law] + SWITCHES[law]))
"""Every law key of [tire]."""
AXLES = ("front", "rear")
"""A vehicle config's [tire.front] and [tire.rear]: law keys (and `relaxation`) for one axle, replacing
[tire]'s there."""
AXLE_KEYS = KEYS + ("relaxation",)
"""The keys of an axle's table: the law keys and the transient slip's `relaxation`."""


def axle_tables(table: dict) -> tuple[dict, dict]:
    """The law keys of the front and the rear axle: [tire]'s, with [tire.front] / [tire.rear] replacing them."""
    base = {k: v for k, v in table.items() if k in AXLE_KEYS}
    return tuple({**base, **table.get(axle, {})} for axle in AXLES)  # type: ignore[return-value]


def relaxed(table: dict) -> bool:
    """A [tire] table (or an axle's merged one) with transient slip: a `relaxation` that is not false."""
    return table.get("relaxation", False) is not False


def check_axles(table: dict, where: str, base_dir=None) -> None:
    """[tire.front] and [tire.rear] of a vehicle config: tables of law keys, each axle's law checked (no JAX)."""
    for axle in AXLES:
        sub = table.get(axle, {})
        if not isinstance(sub, dict):
            raise ValueError(f"{where}: [tire] {axle} must be a [tire.{axle}] table")
        bad = [k for k in sub if k not in AXLE_KEYS]
        if bad:
            raise ValueError(
                f"{where}: [tire.{axle}] {', '.join(bad)}: an axle's table takes the law keys (law, tir, "
                "coefficients) and relaxation only; the tire's joint fields are [tire]'s"
            )
    if any(axle in table for axle in AXLES):
        laws = [t.get("law", DEFAULT) for t in axle_tables(table)]
        if laws[0] != laws[1]:
            raise ValueError(
                f"{where}: [tire.front] law = {laws[0]!r} and [tire.rear] law = {laws[1]!r}: both axles "
                "take one kind of law (the four corners are one batch)"
            )
    for axle, t in zip(AXLES, axle_tables(table)):
        check_tire(t, where, base_dir, f"tire.{axle}" if axle in table else "tire")
    on = [relaxed(t) for t in axle_tables(table)]
    if on[0] != on[1]:
        has, off = AXLES[on.index(True)], AXLES[on.index(False)]
        raise ValueError(
            f"{where}: the {has} tires have a relaxation (transient slip) and the {off} tires none: the four "
            "corners are one batch (one state vector), so give both axles a relaxation (lengths of their own: "
            "[tire.front] relaxation = ..., [tire.rear] relaxation = ...) or neither"
        )


def law_values(table: dict, where: str, base_dir, section: str = "tire") -> tuple[str, dict]:
    """(law name, {coefficient: float}) of a [tire] table's law keys; ValueError naming the config (and the
    .tir file's line) for an unknown law, a file of another model or a coefficient the law lacks."""
    table = {k: v for k, v in table.items() if k != "relaxation"}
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
        values.update(tirfile.law_coefficients(tirfile.read_tir(path)))
    for key in given:
        if key == "tir":
            continue
        if key not in COEFFICIENTS[law] + SWITCHES[law]:
            raise ValueError(f"{where}: [{section}] {key}: not a coefficient of the law {law!r}")
        values[key] = float(toml.number(where, f"[{section}] {key}", table[key]))
        if key == "FITTYP":
            if values[key] not in tirfile.FITTYP:
                raise ValueError(
                    f"{where}: [{section}] FITTYP = {table[key]!r}: must be one of "
                    + ", ".join(f"{k} ({v})" for k, v in tirfile.FITTYP.items())
                )
            values[key] = int(values[key])
    return law, values


def check_tire(table: dict, where: str, base_dir=None, section: str = "tire") -> None:
    """The law keys of [tire], the .tir file they name and the coefficients' bounds (no JAX)."""
    import numpy as np

    from .. import bounds

    law, values = law_values(table, where, base_dir, section)
    relaxation_values(table, where, base_dir, section)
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


FIT_KEYS = (
    "law",
    "parameters",
    "steps",
    "known_noise",
    "start",
    "starts",
    "bounds",
    "seed",
    "rel_se_max",
    "global_samples",
    "global_best",
    "continuation",
    "continuation_steps",
    "posterior",
    "prior",
    "tolerance",
)
"""The [fit] keys of a fit of a law's coefficients (`jaxwheel.config.fit`: the engine's, Levenberg-Marquardt
the optimiser)."""
RIG_RUN_KEYS = ("name", "kind", "file", "signals", "sigma", "weight")
"""The [[runs]] keys of a rig table (kind = "slip_curve", the default)."""
SERIES_RUN_KEYS = (
    "name",
    "kind",
    "file",
    "signals",
    "weights",
    "sigma",
    "window",
    "t_initial",
    "initial",
    "tau",
    "weight",
)
"""The [[runs]] keys of a wheel's measured time series (kind = "time_series"): a wheel fit's run keys
(`jaxwheel.config.fit.RUN_KEYS`) and `weight`, the run's weight against the other runs."""
WHEEL_SECTIONS = ("joint", "body", "world", "solver")
"""The sections of the fixed wheel, which time-series runs need."""
RIG_SIGNALS = ("f_long", "f_lat", "Mz")


def is_law_fit(raw: dict) -> bool:
    """A fit config whose [fit] names a law other than the spec's: a rig fit of its coefficients."""
    fit = raw.get("fit")
    return isinstance(fit, dict) and fit.get("law", DEFAULT) != DEFAULT


def check_law_fit(raw: dict, where: str, base_dir=None) -> None:
    """The sections of a rig fit ([fit] law = "magic_formula"): the fitted coefficients by name, [tire] (the
    fixed coefficients), [truth], [[runs]] rig tables, [output]; no JAX."""
    fit = raw["fit"]
    law = fit["law"]
    if law not in COEFFICIENTS:
        raise ValueError(
            f"{where}: [fit] law = {law!r}: a rig fit takes law = 'magic_formula' (the spec's triple-S "
            "law is fitted without [fit] law, from [joint])"
        )
    runs = raw.get("runs")
    series = isinstance(runs, list) and any(isinstance(r, dict) and r.get("kind") == "time_series" for r in runs)
    for sec in WHEEL_SECTIONS:
        if sec in raw and not series:
            raise ValueError(
                f"{where}: [{sec}] does not apply to a rig fit of the {law!r} law (its fixed coefficients are "
                "[tire]'s; the wheel's sections are for time-series runs, kind = 'time_series')"
            )
    if series and not raw.get("joint", {}).get("elastic_contact", False):
        raise ValueError(
            f"{where}: time-series runs of a {law!r} fit need [joint] elastic_contact = true (a load-sensitive "
            "slip law needs the normal force from the tire's stiffness)"
        )
    unknown = [k for k in fit if k not in FIT_KEYS]
    if unknown:
        raise ValueError(
            f"{where}: [fit] {', '.join(unknown)}: not used by a rig fit of the {law!r} law; "
            f"its keys: {', '.join(FIT_KEYS)}"
        )
    names = fit.get("parameters")
    if not (isinstance(names, list) and names and all(isinstance(n, str) for n in names)):
        raise ValueError(f"{where}: [fit] parameters: a list of coefficient names, e.g. ['PDX1', 'PKY1']")
    for n in names:
        relax = n.removeprefix("tire.relaxation.")
        if relax in ("sigma_kappa", "sigma_alpha"):  # the transient slip's lengths (time-series runs)
            if not relaxed(raw.get("tire", {})):
                from ..parameters import no_relaxation

                raise ValueError(f"{where}: [fit] parameters: {no_relaxation('tire.relaxation.' + relax)}")
            continue
        if relax == "v_low":
            raise ValueError(
                f"{where}: [fit] parameters: {n}: the floor of the relaxation's rate is swept, not fitted "
                "(the fittable lengths: tire.relaxation.sigma_kappa, tire.relaxation.sigma_alpha)"
            )
        if n not in COEFFICIENTS[law]:
            near = toml.suggest(n, COEFFICIENTS[law])
            hint = f"; did you mean {' or '.join(map(repr, near))}?" if near else ""
            raise ValueError(f"{where}: [fit] parameters: {n!r} is not a coefficient of the {law!r} law{hint}")
    if len(set(names)) != len(names):
        raise ValueError(f"{where}: [fit] parameters: a coefficient is named twice")
    if "steps" in fit:
        toml.integer(where, "[fit] steps", fit["steps"], 1)
    if "known_noise" in fit:
        toml.boolean(where, "[fit] known_noise", fit["known_noise"])
    for sec, table in (("fit.start", fit.get("start", {})), ("truth", raw.get("truth", {}))):
        for key, v in table.items():
            if key not in names:
                raise ValueError(f"{where}: [{sec}] {key}: not a fitted coefficient ({', '.join(names)})")
            toml.number(where, f"[{sec}] {key}", v)
    check_tire({**raw.get("tire", {}), "law": law}, where, base_dir)
    if not (isinstance(runs, list) and runs):
        raise ValueError(
            f"{where}: a fit of the {law!r} law needs [[runs]] tables (rig tables: name, file, signals, sigma; "
            "or measured time series of a wheel: kind = 'time_series')"
        )
    for i, run in enumerate(runs, 1):
        at = f"[[runs]] #{i}"
        if not isinstance(run, dict):
            raise ValueError(f"{where}: {at} must be a table")
        kind = run.get("kind", "slip_curve")
        if kind not in ("slip_curve", "time_series"):
            raise ValueError(
                f"{where}: {at} kind = {kind!r}: a {law!r} fit reads rig tables (kind = 'slip_curve', the "
                "default) and a wheel's measured time series (kind = 'time_series')"
            )
        keys = RIG_RUN_KEYS if kind == "slip_curve" else SERIES_RUN_KEYS
        bad = [k for k in run if k not in keys]
        if bad:
            what = "a rig table" if kind == "slip_curve" else "a time-series run"
            raise ValueError(f"{where}: {at}: unknown key(s) {', '.join(bad)}; {what} takes {', '.join(keys)}")
        if "weight" in run and not (toml.is_number(run["weight"]) and run["weight"] > 0):
            raise ValueError(f"{where}: {at} weight = {run['weight']!r}: must be a number > 0")
        if kind == "time_series":
            continue  # its signals, initial state and torque are checked as a wheel fit's runs, when read
        toml.string(where, f"{at} file", run.get("file"))
        for s in run.get("signals", []):
            if s not in RIG_SIGNALS:
                raise ValueError(f"{where}: {at} signals: {s!r} is not a rig force ({', '.join(RIG_SIGNALS)})")
        for s, v in run.get("sigma", {}).items():
            if s not in RIG_SIGNALS or not (toml.is_number(v) and v > 0):
                raise ValueError(
                    f"{where}: {at} sigma: {s} = {v!r}: a noise level > 0 of f_long or f_lat [N] or of Mz [N m]"
                )


RELAXATION_KEYS = ("sigma_kappa", "sigma_alpha", "v_low")
"""The keys of a [tire] relaxation table (`jaxwheel.tire.transient.SlipRelaxation`'s fields)."""


def relaxation_values(table: dict, where: str, base_dir, section: str = "tire") -> dict | None:
    """The transient slip of a [tire] table, no JAX: None without `relaxation` (or `relaxation = false`); else
    the SlipRelaxation's keyword arguments, from `relaxation = "tir"` (the .tir file's PTX*/PTY* at its nominal
    load) or a table {sigma_kappa, sigma_alpha, v_low} [m, m, m/s] that gives both lengths (v_low is optional).
    ValueError naming the key and its bound."""
    r = table.get("relaxation")
    if r is None or r is False:
        return None
    name = f"[{section}] relaxation"
    if r == "tir":
        if "tir" not in table:
            raise ValueError(f"{where}: {name} = 'tir' takes the lengths of the .tir file, and [{section}] names none")
        path = Path(toml.string(where, f"[{section}] tir", table["tir"]))
        path = path if path.is_absolute() else Path(base_dir or ".") / path
        sk, sa = tirfile.relaxation_lengths(tirfile.read_tir(path))
        return {"sigma_kappa": sk, "sigma_alpha": sa}
    if not isinstance(r, dict):
        raise ValueError(
            f"{where}: {name} = {r!r}: must be 'tir' (the lengths of the .tir file), a table "
            "{sigma_kappa = ..., sigma_alpha = ...} [m] or false (no transient slip)"
        )
    bad = [k for k in r if k not in RELAXATION_KEYS]
    if bad:
        raise ValueError(f"{where}: {name}: unknown key(s) {', '.join(bad)}; it takes {', '.join(RELAXATION_KEYS)}")
    missing = [k for k in ("sigma_kappa", "sigma_alpha") if k not in r]
    if missing:
        raise ValueError(
            f"{where}: {name} = {r!r}: gives no {' and no '.join(missing)}: a table gives both lengths [m] "
            "(or relaxation = 'tir' takes them from the .tir file)"
        )
    out = {}
    for key, v in r.items():
        unit = "m/s" if key == "v_low" else "m"
        if not toml.is_number(v):
            raise ValueError(f"{where}: {name} {key} = {v!r}: must be a number [{unit}]")
        x = float(v)
        if not (math.isfinite(x) and x > 0):
            raise ValueError(
                f"{where}: {name} {key} = {v!r}: must be > 0 [{unit}] and finite (SlipRelaxation's bound {key} > 0)"
            )
        out[key] = x
    return out


def tire_relaxation(table: dict, where: str, base_dir, section: str = "tire"):
    """The `SlipRelaxation` of a [tire] table, or None (the default: no transient slip)."""
    values = relaxation_values(table, where, base_dir, section)
    if values is None:
        return None
    from ..tire.transient import SlipRelaxation

    return SlipRelaxation(**values)

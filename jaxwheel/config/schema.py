"""Every command's config sections, and the checks that need no JAX.

`check(path, command, overrides)` is what each command runs first: it reads the file, applies the
`--set` overrides, tells which command the config is for (a simulation, vehicle, sweep or fit
config) and checks its sections, keys, value types, [road] tables and the wheel's bounds. All of
that is plain Python and NumPy, so a config error comes back before JAX starts (which takes
seconds); building the parameter modules afterwards (`load_config`, ...) checks the rest.

The key lists are the parameter modules' fields written out, so that reading them imports no
JAX; tests/test_config_schema.py keeps each one equal to its module.
"""

import dataclasses
from pathlib import Path
from typing import Any

from .. import bounds
from . import tire as tire_section
from . import toml

# ----------------------------------------------------------------------------- the modules' fields

JOINT = (
    "radius",
    "width",
    "c_z",
    "d_z",
    "vAdhesion_min",
    "vSlide_min",
    "sAdhesion",
    "sSlide",
    "mu_A",
    "mu_S",
    "v_small",
    "color",
    "specular_coefficient",
    "render",
    "surface",
    "elastic_contact",
    "angular_state",
    "sequence",
    "iscut",
)
"""The fields of `SlipWheelJoint`: the [joint] keys."""
JOINT_FLAGS = ("render", "surface", "elastic_contact", "angular_state", "iscut")
"""The boolean [joint] keys."""
BODY = ("m", "I_axis", "I_long")
"""The fields of `WheelBody`: the [body] keys."""
ROAD_KEYS = {
    "flat": ("offset",),
    "incline": ("angle", "azimuth", "offset"),
    "bumps": ("amplitude", "wavelength", "azimuth", "phase"),
    "height_map": ("file", "heights", "x0", "z0", "dx", "dz"),
    "oscillating": ("amplitude", "frequency", "phase", "offset"),
    "split_mu": ("base", "factor_low", "factor_high", "boundary"),
}
"""[road] type -> its keys besides `type` (the road module's fields; a height map's `file` instead of
its array)."""
ROAD_ALIASES = {"inclined": "incline"}
"""Older spellings of road types still accepted (vehicle configs used to say "inclined")."""
SOLVERS = ("tsit5", "unrolled_tsit5", "stiff", "kvaerno5", "auto")
"""[solver] method names (`jaxwheel.solver.SOLVER_NAMES`)."""

# ----------------------------------------------------------------------------- simulation configs

SIMULATION: dict[str, dict[str, Any]] = {
    "joint": {k: None for k in JOINT},
    "body": {k: None for k in BODY},
    "world": {"g": None, "n": None},
    "tau": {"value": None, "times": None, "values": None},
    "road": {},  # keys depend on the road type: `check_road`
    "tire": {k: None for k in tire_section.KEYS + ("relaxation",)},  # the slip law: `jaxwheel.config.tire`
    "initial": {k: None for k in ("x", "z", "angles", "der_angles", "vx", "vz", "y", "vy")},
    "time": {"t0": 0.0, "t1": 3.0, "n_save": 301},
    "solver": {"rtol": 1e-6, "atol": 1e-8, "max_steps": 65536, "method": "tsit5"},
    "output": {"directory": "out", "name": "trajectory", "trajectory": True, "plot": True},
}
"""The sections of a single wheel's config, {key: default} (None: the module's default)."""
TOP_LEVEL = ("description",)
VECTORS = {"sequence": 3, "color": 4, "n": 3, "angles": 3, "der_angles": 3}
"""List-valued simulation keys and their lengths."""
_BOUNDS = {"joint": bounds.JOINT_BOUNDS, "body": bounds.BODY_BOUNDS, "world": bounds.WORLD_BOUNDS}


def check_value(where: str, key: str, value, section: str) -> None:
    """Check the type of one value of a simulation section (ValueError naming file, section, key)."""
    name = f"[{section}] {key}"
    if section == "joint" and key in JOINT_FLAGS or section == "output" and key in ("trajectory", "plot"):
        toml.boolean(where, name, value)
    elif section == "output" and key in ("directory", "name"):
        toml.string(where, name, value)
    elif section == "solver" and key == "method":
        if value not in SOLVERS:
            raise ValueError(f"{where}: [solver] method = {value!r}: must be one of {', '.join(map(repr, SOLVERS))}")
    elif section == "solver" and key == "max_steps" or section == "time" and key == "n_save":
        toml.integer(where, name, value, 2)
    elif section == "initial" and key == "y" and value == "static":
        pass
    elif section == "tau" and key in ("times", "values"):
        if not (isinstance(value, list) and all(toml.is_number(v) for v in value)):
            raise ValueError(f"{where}: [tau] {key} = {value!r}: must be a list of numbers")
    elif key in VECTORS:
        toml.numbers(where, name, value, VECTORS[key])
    else:
        toml.number(where, name, value)


def check_simulation(raw: dict, where: str, base_dir=None) -> None:
    """The sections, keys and value types of a wheel's config (parsed TOML, overrides applied),
    its [road], its [tau], its [tire] (and the .tir file it names, beside the config or in
    `base_dir`), its time span and the bounds of the numbers it gives."""
    toml.check_sections(where, raw, SIMULATION, TOP_LEVEL)
    for name, value in raw.items():
        if name in TOP_LEVEL or name == "road":
            continue
        toml.check_keys(where, name, value, SIMULATION[name])
        if name == "tire":
            tire_section.check_tire(value, where, Path(where).parent if base_dir is None else base_dir)
            continue
        for key, v in value.items():
            check_value(where, key, v, name)
    if "road" in raw:
        check_road(raw["road"], where)
    check_tau(raw.get("tau", {}), where)
    check_time(raw.get("time", {}), where, SIMULATION["time"])
    for section, table in _BOUNDS.items():
        check_bounds(where, section, raw.get(section, {}), table)


def check_tau(table: dict, where: str, section: str = "tau") -> None:
    """[tau] is `value` (a constant axle torque, N*m) or `times` and `values` (a piecewise-linear table)."""
    if set(table) <= {"value"} or set(table) == {"times", "values"}:
        if "times" in table and len(table["times"]) != len(table["values"]):
            raise ValueError(
                f"{where}: [{section}] times and values must have the same length, got "
                f"{len(table['times'])} and {len(table['values'])}"
            )
        return
    raise ValueError(
        f"{where}: [{section}] takes either 'value' (a constant torque, N*m) or both 'times' and "
        f"'values' (a piecewise-linear table), got {sorted(table)}"
    )


def check_time(table: dict, where: str, defaults: dict) -> None:
    t0, t1 = table.get("t0", defaults["t0"]), table.get("t1", defaults["t1"])
    if toml.is_number(t0) and toml.is_number(t1) and not t1 > t0:
        raise ValueError(f"{where}: [time] t1 = {float(t1)} must be > t0 = {float(t0)}")


def check_bounds(where: str, section: str, table: dict, rules) -> None:
    """The rules of `jaxwheel.bounds` whose fields the table gives all of (the others involve a
    module default, and are checked when the module is built): 'X = v violates RULE'."""
    import numpy as np

    for name in dict.fromkeys(f for rule in rules for f in rule.fields):
        if name in table and not np.all(np.isfinite(np.asarray(table[name], dtype=float))):
            raise ValueError(f"{where}: [{section}] {name} = {table[name]!r}: must be finite")
    for rule in rules:
        if not all(f in table for f in rule.fields):
            continue
        values = [np.asarray(table[f], dtype=float) for f in rule.fields]
        if not np.all(rule.test(np, *values)):
            shown = ", ".join(f"{f} = {_fmt(table[f])}" for f in rule.fields)
            raise ValueError(f"{where}: [{section}] {shown} violates {rule.allowed}")


def _fmt(v) -> str:
    return repr(float(v)) if toml.is_number(v) else repr([float(x) for x in v])


def check_road(table, where: str, section: str = "road") -> str:
    """The structure of a [road] table: a known type, that type's keys, numbers (see
    `jaxwheel.config.road`). Returns the type (aliases resolved)."""
    if not isinstance(table, dict):
        raise ValueError(f"{where}: {section} must be a [{section}] table")
    kind = table.get("type")
    kind = ROAD_ALIASES.get(kind, kind)
    if kind not in ROAD_KEYS:
        raise ValueError(
            f"{where}: [{section}] type = {table.get('type')!r}: must be one of {', '.join(map(repr, ROAD_KEYS))}"
        )
    allowed = ROAD_KEYS[kind]
    for key, value in table.items():
        if key == "type":
            continue
        if key not in allowed:
            raise ValueError(
                f"{where}: unknown key {key!r} in [{section}] (type = {kind!r}); allowed: type, {', '.join(allowed)}"
            )
        if key == "base":
            check_road(value, where, f"{section}.base")
        elif key == "file":
            if not isinstance(value, str) or not value:
                raise ValueError(f"{where}: [{section}] file = {value!r}: must be a file name (.npy or .csv)")
        elif key == "heights":
            ok = isinstance(value, list) and all(
                isinstance(row, list) and all(map(toml.is_number, row)) for row in value
            )
            if not ok:
                raise ValueError(f"{where}: [{section}] heights: must be a list of rows of numbers")
            if len({len(r) for r in value}) != 1:
                raise ValueError(f"{where}: [{section}] heights: all rows must have the same length")
        elif not toml.is_number(value):
            raise ValueError(f"{where}: [{section}] {key} = {value!r}: must be a number")
    if kind == "height_map" and ("file" in table) == ("heights" in table):
        raise ValueError(
            f"{where}: [{section}] type = 'height_map' needs exactly one of file = '...' or heights = [[...], ...]"
        )
    return kind


# ----------------------------------------------------------------------------- vehicle configs

TIRE = tuple(
    k for k in JOINT if k not in ("render", "surface", "elastic_contact", "angular_state", "sequence", "iscut", "color")
)
"""The [tire] keys of a vehicle config: every numeric joint field but the colour."""
VEHICLE = {
    "vehicle": (
        "m",
        "inertia",
        "wheelbase",
        "cg_to_front",
        "track_front",
        "track_rear",
        "cg_height",
        "stiffness",
        "damping",
        "steer_ratio",
        "brake_w_eps",
        "g",
        "roll_stiffness",
        "ackermann",
        "bump_clearance",
        "rebound_clearance",
        "stop_stiffness",
        "stop_onset",
    ),
    "quarter_car": ("sprung_mass", "stiffness", "damping", "preload", "speed", "g"),
    "tire": TIRE + tire_section.KEYS + tire_section.AXLES + ("relaxation",),
    "wheel": BODY,
    "road": None,
    "steering": ("value", "times", "values"),
    "drive": ("value", "times", "values", "share"),
    "brake": ("value", "times", "values", "share"),
    "initial": ("x", "z", "heading", "speed"),
    "time": ("t0", "t1", "n_save"),
    "solver": ("rtol", "atol", "max_steps"),
    "output": ("directory", "name", "trajectory", "plot"),
    "controller": ("driver", "yaw", "abs"),
    "experiment": None,
}
"""The sections of a vehicle config and their keys (None: checked elsewhere, or free-form)."""
CONTROLLER_KEYS = {
    "driver": ("path_x", "path_z", "preview", "gain", "max_steer"),
    "yaw": ("gain", "release", "wheelbase", "understeer_gradient", "steer_ratio"),
    "abs": ("slip_target", "sharpness", "authority"),
}
"""Keys of the [controller.*] tables."""
VEHICLE_VECTORS = {"inertia": 3, "stiffness": 2, "damping": 2, "steer_ratio": 2, "roll_stiffness": 2, "share": 4}
"""List-valued keys of [vehicle] (front, rear pairs; the inertia triple) and of [drive], [brake] (share)."""
VECTOR_SECTIONS = ("vehicle", "drive", "brake")


def vehicle_values(where: str, section: str, table: dict) -> dict:
    """The values of one vehicle-config section, type-checked: float64 NumPy scalars and arrays,
    strings, booleans and integers where the key takes them."""
    import numpy as np

    out = {}
    for key, v in table.items():
        name = f"[{section}] {key}"
        if (key in VEHICLE_VECTORS and section in VECTOR_SECTIONS) or key in ("times", "values"):
            n = VEHICLE_VECTORS.get(key) if key in VEHICLE_VECTORS else None
            if not (isinstance(v, list) and (n is None or len(v) == n)):
                raise ValueError(f"{where}: {name} = {v!r}: must be a list of {n or 'some'} numbers")
            out[key] = np.asarray([toml.number(where, name, x) for x in v], dtype=np.float64)
        elif key in ("directory", "name"):
            out[key] = toml.string(where, name, v)
        elif key in ("trajectory", "plot"):
            out[key] = toml.boolean(where, name, v)
        elif key in ("n_save", "max_steps"):
            out[key] = toml.integer(where, name, v, 2)
        else:
            out[key] = np.float64(toml.number(where, name, v))
    return out


def check_vehicle(raw: dict, where: str, sections: dict = VEHICLE, base_dir=None) -> None:
    """The sections, keys, value types, [road], time span and tire bounds of a vehicle config."""
    toml.check_sections(where, raw, sections, TOP_LEVEL)
    for name, value in raw.items():
        if name in TOP_LEVEL:
            continue
        if sections[name] is not None:
            toml.check_keys(where, name, value, sections[name])
        if name == "controller":
            for sub, table in value.items():
                if not isinstance(table, dict):
                    raise ValueError(f"{where}: [controller.{sub}] must be a table, got {table!r}")
                toml.check_keys(where, f"controller.{sub}", table, CONTROLLER_KEYS[sub])
        elif name == "road":
            check_road(value, where)
        elif name == "tire":
            tire_section.check_axles(value, where, Path(where).parent if base_dir is None else base_dir)
            law_keys = tire_section.KEYS + tire_section.AXLES + ("relaxation",)
            vehicle_values(where, name, {k: v for k, v in value.items() if k not in law_keys})
        elif sections[name] is not None:
            vehicle_values(where, name, value)
    if ("vehicle" in raw) == ("quarter_car" in raw):
        raise ValueError(f"{where}: a vehicle config has exactly one of [vehicle] (a four-wheel car) and [quarter_car]")
    check_time(raw.get("time", {}), where, SIMULATION["time"])
    check_bounds(where, "tire", raw.get("tire", {}), bounds.JOINT_BOUNDS)
    check_bounds(where, "wheel", raw.get("wheel", {}), bounds.BODY_BOUNDS)


# ----------------------------------------------------------------------------- sweep and fit configs

SWEEP_KEYS = ("chunk_size", "batch_size", "samples", "seed", "sort", "parameters", "table")
"""The [sweep] keys (`jaxwheel.sweep.spec`)."""
SWEEP_OUTPUT_KEYS = ("directory", "name", "metrics", "trajectories")
"""The [output] keys of a sweep."""
SWEEP_DEFAULTS = {"chunk_size": 1024, "batch_size": 64}
WHEEL_SWEEP_BASE = tuple(k for k in SIMULATION if k != "output")
VEHICLE_SWEEP_BASE = ("vehicle", "tire", "wheel", "road", "steering", "drive", "brake", "initial", "time", "solver")
FIT_SECTIONS = ("fit", "truth", "joint", "body", "world", "solver", "output", "runs", "tire")
"""The sections of a fit config (`jaxwheel.config.fit`; [[runs]] an array of tables)."""
FIT_KEYS = (
    "parameters",
    "optimizer",
    "steps",
    "starts",
    "seed",
    "mu_S_ratio",
    "learning_rate",
    "gradient",
    "known_noise",
    "rel_se_max",
    "start",
    "bounds",
    "global_samples",
    "global_best",
    "continuation",
    "continuation_steps",
    "posterior",
    "prior",
    "law",
    "tolerance",
)
"""The [fit] keys."""
FIT_OUTPUT_KEYS = ("directory", "name", "plot")


def check_sweep(raw: dict, where: str) -> None:
    """The sections and [sweep] options of a sweep, and its base case's sections, keys and types
    (the swept parameters are checked against the registry once the modules are built)."""
    if "quarter_car" in raw:
        raise ValueError(f"{where}: a quarter car cannot be swept (sweeps take a wheel or a four-wheel [vehicle] base)")
    base = VEHICLE_SWEEP_BASE if "vehicle" in raw else WHEEL_SWEEP_BASE
    allowed = ("description",) + base + ("sweep", "output")
    for key in raw:
        if key not in allowed:
            raise ValueError(f"{where}: unknown section or key {key!r}; allowed: {', '.join(allowed)}")
    sweep = raw["sweep"]
    if not isinstance(sweep, dict):
        raise ValueError(f"{where}: sweep must be a [sweep] table")
    toml.check_keys(where, "sweep", sweep, SWEEP_KEYS)
    for key in ("chunk_size", "batch_size", "samples"):
        if key in sweep:
            toml.integer(where, f"[sweep] {key}", sweep[key], 1)
    if not isinstance(raw.get("output", {}), dict):
        raise ValueError(f"{where}: output must be an [output] table")
    toml.check_keys(where, "output", raw.get("output", {}), SWEEP_OUTPUT_KEYS)
    tables = {k: v for k, v in raw.items() if k not in ("sweep", "output")}
    if "vehicle" in raw:
        check_vehicle(tables, where, {k: VEHICLE[k] for k in base})
    else:
        check_simulation(tables, where)


def check_fit(raw: dict, where: str) -> None:
    """The sections of a fit config, the keys and types of its wheel sections and the [fit] and
    [output] keys (the runs and their data are read once the modules are built)."""
    toml.check_sections(where, raw, FIT_SECTIONS, top_level=("description", "runs"))
    if tire_section.is_law_fit(raw):  # [fit] law = "magic_formula": a law fit (`jaxwheel.config.fit`, the same engine)
        tire_section.check_law_fit(raw, where, Path(where).parent)
        for sec in tire_section.WHEEL_SECTIONS:  # the fixed wheel of time-series runs
            for k, v in toml.table(where, sec, raw.get(sec, {}), SIMULATION[sec]).items():
                check_value(where, k, v, sec)
        toml.table(where, "output", raw.get("output", {}), FIT_OUTPUT_KEYS)
        return
    if "tire" in raw:
        raise ValueError(f"{where}: [tire] applies to a fit with [fit] law = 'magic_formula' (a rig fit)")
    runs = raw.get("runs")
    if isinstance(runs, list) and any(isinstance(r, dict) and "vehicle" in r for r in runs):
        for sec in ("joint", "body", "world"):
            if sec in raw:
                raise ValueError(
                    f"{where}: [{sec}] does not apply to a vehicle fit (its runs name vehicle configs, "
                    "which hold the car and its tires)"
                )
    for sec in ("joint", "body", "world", "solver"):
        for k, v in toml.table(where, sec, raw.get(sec, {}), SIMULATION[sec]).items():
            check_value(where, k, v, sec)
    if "fit" in raw:
        toml.table(where, "fit", raw["fit"], FIT_KEYS)
    toml.table(where, "output", raw.get("output", {}), FIT_OUTPUT_KEYS)


# ----------------------------------------------------------------------------- which command

KIND_COMMAND = {"simulation": "simulate", "vehicle": "simulate", "sweep": "sweep", "fit": "fit"}
"""What each kind of config is for."""
COMMAND_KIND = {"simulate": "simulation", "sweep": "sweep", "fit": "fit"}
"""The kind of config each command reads (`simulate` also reads vehicle configs)."""
_MARK = {"sweep": "[sweep] section", "fit": "[fit] section"}


def kind_of(raw: dict) -> str:
    """'fit' (a [fit] section or [[runs]]), 'sweep' ([sweep]), 'vehicle' ([vehicle] or [quarter_car])
    or 'simulation' (a single wheel)."""
    if "fit" in raw or "runs" in raw:
        return "fit"
    if "sweep" in raw:
        return "sweep"
    if "vehicle" in raw or "quarter_car" in raw:
        return "vehicle"
    return "simulation"


@dataclasses.dataclass(frozen=True)
class Checked:
    """A config that passed `check`: its parsed tables (overrides applied) and kind."""

    path: Path
    raw: dict
    """The TOML tables, with the overrides applied."""
    kind: str
    """'simulation', 'vehicle', 'sweep' or 'fit' (`kind_of`)."""


def check(path, command: str, overrides: dict | None = None) -> Checked:
    """Read the config of `command` ('simulate', 'sweep' or 'fit') and check all that needs no JAX.

    A config of another command is an error that names the command to use.
    """
    where = str(path)
    raw = toml.loads(toml.read(path), where)
    kind = kind_of(raw)
    wanted = COMMAND_KIND[command]
    if KIND_COMMAND[kind] != command:
        mark = _MARK.get(wanted) or _MARK[kind]
        has = "has no" if wanted in _MARK else "has a"
        if kind == "fit" and "fit" not in raw:  # a fit config by its [[runs]]
            mark = "[[runs]] table"
        raise ValueError(
            f"{where} is a {kind} config, not a {wanted} config (it {has} {mark}); use jaxwheel {KIND_COMMAND[kind]}"
        )
    if overrides:
        raw = toml.apply_overrides(raw, dict(overrides), "tire.mu_A" if kind == "vehicle" else "joint.mu_A")
    {"simulation": check_simulation, "vehicle": check_vehicle, "sweep": check_sweep, "fit": check_fit}[kind](raw, where)
    return Checked(Path(path), raw, kind)

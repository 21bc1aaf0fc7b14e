"""TOML configuration of a simulation: every field of the parameter modules can be set.

Sections and keys (unknown ones are errors):

    [joint]    any SlipWheelJoint field (radius, mu_A, elastic_contact, sequence, ...)
    [body]     m, I_axis, I_long
    [world]    g, n
    [tau]      value (constant axle torque, N*m)  or  times, values (a piecewise-linear table)
    [road]     type = "flat" | "incline" | "bumps" | "height_map" | "oscillating" | "split_mu",
               and that road's fields (see `ROAD_TYPES`); makes the joint's surface = true
    [initial]  x, z, angles, der_angles, vx, vz, y, vy   (see `initial_state`; y may be "static")
    [time]     t0, t1, n_save    (n_save output points from t0 to t1, inclusive)
    [solver]   rtol, atol, max_steps, method ("tsit5", default; "kvaerno5" for long, slow runs)
    [output]   directory, name, trajectory, plot
"""

import dataclasses
import tomllib
from pathlib import Path
from typing import Any

import diffrax
import numpy as np

from .road import BumpRoad, FlatRoad, HeightMapRoad, InclinedRoad, OscillatingRoad, SplitMuRoad
from .state import initial_state
from .torque import parse_torque
from .wheel import SlippingWheel, SlipWheelJoint, WheelBody

_BOOL = ("render", "surface", "elastic_contact", "angular_state", "iscut")


def _module_keys(cls) -> tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(cls))


SCHEMA: dict[str, dict[str, Any]] = {
    "joint": {k: None for k in _module_keys(SlipWheelJoint)},
    "body": {k: None for k in _module_keys(WheelBody)},
    "world": {"g": None, "n": None},
    "tau": {"value": None, "times": None, "values": None},
    "road": {},  # keys depend on the road type: checked by `parse_road`
    "initial": {k: None for k in ("x", "z", "angles", "der_angles", "vx", "vz", "y", "vy")},
    "time": {"t0": 0.0, "t1": 3.0, "n_save": 301},
    "solver": {"rtol": 1e-6, "atol": 1e-8, "max_steps": 65536, "method": "tsit5"},
    "output": {"directory": "out", "name": "trajectory", "trajectory": True, "plot": True},
}
TOP_LEVEL = ("description",)
SOLVERS = {"tsit5": diffrax.Tsit5, "kvaerno5": diffrax.Kvaerno5}
"""[solver] method names. Tsit5 (explicit) is the default; Kvaerno5 (L-stable ESDIRK)
steps over the slip law's stiffness near rolling and wins on long, slowly varying
runs (8x on a 20 s slow roll), but loses on slip transients (benchmarks/compare.py)."""

ROAD_TYPES = {
    "flat": FlatRoad,
    "incline": InclinedRoad,
    "bumps": BumpRoad,
    "height_map": HeightMapRoad,
    "oscillating": OscillatingRoad,
    "split_mu": SplitMuRoad,
}
"""The [road] types. Keys: the road's fields (angles in rad); height_map takes `file` (.npy
or CSV, relative to the config file) or `heights` (a list of rows) instead of the array,
split_mu a [road.base] table (another road) instead of `base`."""


def road_keys(kind: str) -> tuple[str, ...]:
    """The [road] keys of a road type (besides `type`)."""
    fields = tuple(f.name for f in dataclasses.fields(ROAD_TYPES[kind]))
    if kind == "height_map":
        return ("file", "heights") + tuple(k for k in fields if k != "heights")
    return fields


def parse_road(table: dict, where: str, base_dir: Path, section: str = "road"):
    """A road from a [road] table (see `ROAD_TYPES`)."""
    if not isinstance(table, dict):
        raise ValueError(f"{where}: {section} must be a [{section}] table")
    kind = table.get("type")
    if kind not in ROAD_TYPES:
        raise ValueError(f"{where}: [{section}] type = {kind!r}: must be one of {', '.join(map(repr, ROAD_TYPES))}")
    allowed = road_keys(kind)
    values = {}
    for key, value in table.items():
        if key == "type":
            continue
        if key not in allowed:
            raise ValueError(f"{where}: unknown key {key!r} in [{section}] (type = {kind!r}); allowed: type, {', '.join(allowed)}")
        if key == "base":
            values[key] = parse_road(value, where, base_dir, f"{section}.base")
        elif key == "file":
            if not isinstance(value, str) or not value:
                raise ValueError(f"{where}: [{section}] file = {value!r}: must be a file name (.npy or .csv)")
            values[key] = value
        elif key == "heights":
            ok = isinstance(value, list) and all(
                isinstance(row, list) and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in row) for row in value
            )
            if not ok:
                raise ValueError(f"{where}: [{section}] heights: must be a list of rows of numbers")
            values[key] = np.asarray(value, dtype=float) if len({len(r) for r in value}) == 1 else value
        elif not isinstance(value, (int, float)) or isinstance(value, bool):
            raise ValueError(f"{where}: [{section}] {key} = {value!r}: must be a number")
        else:
            values[key] = float(value)
    if kind == "height_map":
        if ("file" in values) == ("heights" in values):
            raise ValueError(f"{where}: [{section}] type = 'height_map' needs exactly one of file = '...' or heights = [[...], ...]")
        if "heights" in values and not isinstance(values["heights"], np.ndarray):
            raise ValueError(f"{where}: [{section}] heights: all rows must have the same length")
    try:
        if "file" in values:
            path = Path(values.pop("file"))
            return HeightMapRoad.from_file(path if path.is_absolute() else base_dir / path, **values)
        return ROAD_TYPES[kind](**values)
    except ValueError as e:
        raise ValueError(f"{where}: [{section}] {e}") from None


@dataclasses.dataclass(frozen=True)
class SimulationConfig:
    """A parsed, validated simulation config."""

    wheel: SlippingWheel
    initial: dict
    ts: np.ndarray
    rtol: float
    atol: float
    max_steps: int
    output_directory: Path
    output_name: str
    write_trajectory: bool
    write_plot: bool
    source: str
    """The TOML text the config was read from (stored with the results)."""
    description: str = ""
    method: str = "tsit5"
    """The [solver] method: a key of `SOLVERS`."""

    def state0(self):
        return initial_state(self.wheel, **self.initial, t0=float(self.ts[0]))

    def solver(self):
        """The diffrax solver the [solver] method names."""
        return SOLVERS[self.method]()


def _type_check(where: str, key: str, value, section: str):
    if section == "joint" and key in _BOOL or section == "output" and key in ("trajectory", "plot"):
        if not isinstance(value, bool):
            raise ValueError(f"{where}: [{section}] {key} = {value!r}: must be true or false")
        return
    if section == "output" and key in ("directory", "name"):
        if not isinstance(value, str) or not value:
            raise ValueError(f"{where}: [{section}] {key} = {value!r}: must be a non-empty string")
        return
    if section == "solver" and key == "method":
        if value not in SOLVERS:
            raise ValueError(f"{where}: [solver] method = {value!r}: must be one of {', '.join(map(repr, SOLVERS))}")
        return
    if section == "solver" and key == "max_steps" or section == "time" and key == "n_save":
        if not isinstance(value, int) or isinstance(value, bool) or value < 2:
            raise ValueError(f"{where}: [{section}] {key} = {value!r}: must be an integer >= 2")
        return
    if section == "initial" and key == "y" and value == "static":
        return
    if section == "tau" and key in ("times", "values"):
        if not (isinstance(value, list) and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)):
            raise ValueError(f"{where}: [tau] {key} = {value!r}: must be a list of numbers")
        return
    vector = {"sequence": 3, "color": 4, "n": 3, "angles": 3, "der_angles": 3}.get(key)
    if vector:
        ok = isinstance(value, list) and len(value) == vector and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in value
        )
        if not ok:
            raise ValueError(f"{where}: [{section}] {key} = {value!r}: must be a list of {vector} numbers")
        return
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        raise ValueError(f"{where}: [{section}] {key} = {value!r}: must be a number")


def parse_config(
    text: str, where: str = "<config>", overrides: dict | None = None, base_dir: str | Path | None = None
) -> SimulationConfig:
    """Parse TOML text into a `SimulationConfig`; `overrides` maps 'section.key' to values.

    Files the config names (a height map) are read relative to `base_dir` (default: the
    current directory).
    """
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ValueError(f"{where}: not valid TOML: {e}") from None
    for dotted, value in (overrides or {}).items():
        section, _, key = dotted.partition(".")
        if not key:
            raise ValueError(f"override {dotted!r}: must be section.key, e.g. joint.mu_A")
        raw.setdefault(section, {})[key] = value
    for name, value in raw.items():
        if name in TOP_LEVEL:
            continue
        if name not in SCHEMA:
            raise ValueError(f"{where}: unknown section [{name}]; allowed: {', '.join('[' + s + ']' for s in SCHEMA)}")
        if not isinstance(value, dict):
            raise ValueError(f"{where}: {name} must be a [{name}] table")
        if name == "road":
            continue  # checked by parse_road, per road type
        for key, v in value.items():
            if key not in SCHEMA[name]:
                raise ValueError(
                    f"{where}: unknown key {key!r} in [{name}]; allowed: {', '.join(SCHEMA[name])}"
                )
            _type_check(where, key, v, name)
    sec = {name: {**{k: v for k, v in SCHEMA[name].items() if v is not None}, **raw.get(name, {})} for name in SCHEMA}
    road = parse_road(raw["road"], where, Path(base_dir or ".")) if "road" in raw else None
    if road is not None:
        sec["joint"].setdefault("surface", True)  # a [road] is what surface = true rolls on
    try:
        joint = SlipWheelJoint(**sec["joint"])
        body = WheelBody(**sec["body"])
        wheel = SlippingWheel(joint, body, **sec["world"], tau=parse_torque(sec["tau"], where), road=road)
        if sec["time"]["t1"] <= sec["time"]["t0"]:
            raise ValueError(f"[time] t1 = {sec['time']['t1']} must be > t0 = {sec['time']['t0']}")
        cfg = SimulationConfig(
            wheel=wheel,
            initial=sec["initial"],
            ts=np.linspace(sec["time"]["t0"], sec["time"]["t1"], sec["time"]["n_save"]),
            rtol=float(sec["solver"]["rtol"]),
            atol=float(sec["solver"]["atol"]),
            max_steps=int(sec["solver"]["max_steps"]),
            output_directory=Path(sec["output"]["directory"]),
            output_name=sec["output"]["name"],
            write_trajectory=sec["output"]["trajectory"],
            write_plot=sec["output"]["plot"],
            source=text,
            description=str(raw.get("description", "")),
            method=sec["solver"]["method"],
        )
        cfg.state0()  # validates the initial state (consistency, flat wheel) now
    except ValueError as e:
        raise ValueError(f"{where}: {e}") from None
    return cfg


def load_config(path: str | Path, overrides: dict | None = None) -> SimulationConfig:
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as e:
        raise ValueError(f"{path}: cannot read config: {e.strerror}") from None
    return parse_config(text, str(path), overrides, base_dir=path.parent)

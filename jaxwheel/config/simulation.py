"""TOML configuration of a simulation: every field of the parameter modules can be set.

Sections and keys (unknown ones are errors):

    [joint]    any SlipWheelJoint field (radius, mu_A, elastic_contact, sequence, ...)
    [body]     m, I_axis, I_long
    [world]    g, n
    [tau]      value (constant axle torque, N*m)  or  times, values (a piecewise-linear table)
    [road]     type = "flat" | "incline" | "bumps" | "height_map" | "oscillating" | "split_mu",
               and that road's fields (`jaxwheel.config.road`); makes the joint's surface = true
    [initial]  x, z, angles, der_angles, vx, vz, y, vy   (see `initial_state`; y may be "static")
    [time]     t0, t1, n_save    (n_save output points from t0 to t1, inclusive)
    [solver]   rtol, atol, max_steps, method ("tsit5", default; "unrolled_tsit5";
               "stiff"/"kvaerno5" for stiff or long, slow runs; "auto")
    [output]   directory, name, trajectory, plot
"""

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

from ..solver import SOLVER_NAMES
from ..state import initial_state
from ..torque import parse_torque
from ..wheel import SlippingWheel, SlipWheelJoint, WheelBody
from . import toml
from .road import parse_road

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
SOLVERS = SOLVER_NAMES
"""[solver] method names (`jaxwheel.solver.SOLVER_NAMES`): "tsit5" (default, diffrax.Tsit5),
"unrolled_tsit5" (the same steps, stages unrolled: faster for one run only), "stiff" or
"kvaerno5" (L-stable ESDIRK: steps over the slip law's stiffness near rolling, wins on long,
slowly varying runs and light wheels, loses on slip transients; benchmarks/compare.py) and
"auto" (the stiff solver where the stiffness estimate asks for it)."""

@dataclasses.dataclass(frozen=True, kw_only=True)
class RunConfig:
    """What every run config holds: the initial values, time grid, tolerances and outputs."""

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


@dataclasses.dataclass(frozen=True, kw_only=True)
class SimulationConfig(RunConfig):
    """A parsed, validated simulation config."""

    wheel: SlippingWheel
    method: str = "tsit5"
    """The [solver] method: one of `SOLVERS`."""

    def state0(self):
        return initial_state(self.wheel, **self.initial, t0=float(self.ts[0]))

    def solver(self):
        """The `solver=` argument of `simulate` for the [solver] method (a name)."""
        return self.method


def check_value(where: str, key: str, value, section: str) -> None:
    """Check the type of one value of a simulation section (ValueError naming file, section, key)."""
    name = f"[{section}] {key}"
    if section == "joint" and key in _BOOL or section == "output" and key in ("trajectory", "plot"):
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
    elif key in _VECTORS:
        toml.numbers(where, name, value, _VECTORS[key])
    else:
        toml.number(where, name, value)


_VECTORS = {"sequence": 3, "color": 4, "n": 3, "angles": 3, "der_angles": 3}


def parse_config(
    text: str, where: str = "<config>", overrides: dict | None = None, base_dir: str | Path | None = None
) -> SimulationConfig:
    """Parse TOML text into a `SimulationConfig`; `overrides` maps 'section.key' to values.

    Files the config names (a height map) are read relative to `base_dir` (default: the
    current directory).
    """
    raw = toml.apply_overrides(toml.loads(text, where), overrides)
    toml.check_sections(where, raw, SCHEMA, TOP_LEVEL)
    for name, value in raw.items():
        if name in TOP_LEVEL or name == "road":
            continue  # [road] is checked by parse_road, per road type
        toml.check_keys(where, name, value, SCHEMA[name])
        for key, v in value.items():
            check_value(where, key, v, name)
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
    """Read and parse a simulation config file (files it names resolve beside it)."""
    path = Path(path)
    return parse_config(toml.read(path), str(path), overrides, base_dir=path.parent)

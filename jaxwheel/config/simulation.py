"""TOML configuration of a simulation: every field of the parameter modules can be set.

Sections and keys (unknown ones are errors):

    [joint]    any SlipWheelJoint field (radius, mu_A, elastic_contact, sequence, ...)
    [body]     m, I_axis, I_long
    [world]    g, n
    [tau]      value (constant axle torque, N*m)  or  times, values (a piecewise-linear table)
    [tire]     law = "triple_s" (default) | "magic_formula", tir = "file.tir", coefficients (`config.tire`)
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

import numpy as np

from ..solver import SOLVER_NAMES
from ..state import initial_state
from ..torque import parse_torque
from ..wheel import SlippingWheel, SlipWheelJoint, WheelBody
from . import schema, toml
from .road import parse_road
from .tire import tire_law, tire_relaxation

SCHEMA = schema.SIMULATION
"""The sections of a single wheel's config, {key: default} (None: the module's default)."""
TOP_LEVEL = schema.TOP_LEVEL
SOLVERS = SOLVER_NAMES
"""[solver] method names (`jaxwheel.solver.SOLVER_NAMES`): "tsit5" (default, diffrax.Tsit5),
"unrolled_tsit5" (the same steps, stages unrolled: faster for one run only), "stiff" or
"kvaerno5" (L-stable ESDIRK: steps over the slip law's stiffness near rolling, wins on long,
slowly varying runs and light wheels, loses on slip transients; benchmarks/compare.py) and
"auto" (the stiff solver where the stiffness estimate asks for it)."""
check_value = schema.check_value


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


def parse_config(
    text: str, where: str = "<config>", overrides: dict | None = None, base_dir: str | Path | None = None
) -> SimulationConfig:
    """Parse TOML text into a `SimulationConfig`; `overrides` maps 'section.key' to values.

    Files the config names (a height map) are read relative to `base_dir` (default: the
    current directory).
    """
    raw = toml.apply_overrides(toml.loads(text, where), overrides)
    schema.check_simulation(raw, where, Path(base_dir or "."))  # no modules: sections, keys, types, [road], bounds
    sec = {name: {**{k: v for k, v in SCHEMA[name].items() if v is not None}, **raw.get(name, {})} for name in SCHEMA}
    road = parse_road(raw["road"], where, Path(base_dir or ".")) if "road" in raw else None
    if road is not None:
        sec["joint"].setdefault("surface", True)  # a [road] is what surface = true rolls on
    try:
        tire, base = raw.get("tire", {}), Path(base_dir or ".")
        joint = SlipWheelJoint(
            **sec["joint"], law=tire_law(tire, where, base), relaxation=tire_relaxation(tire, where, base)
        )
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

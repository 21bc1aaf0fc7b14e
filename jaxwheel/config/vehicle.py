"""TOML configs of vehicles (a four-wheel car or a quarter car).

A config is a vehicle config when it has a [vehicle] or a [quarter_car] section.
Sections and keys (unknown ones are errors):

    [vehicle]      the car's geometry (`Vehicle.from_geometry`): m, inertia, wheelbase, cg_to_front,
                   track_front, track_rear, cg_height, stiffness, damping (front, rear), steer_ratio
                   (front, rear), brake_w_eps, g; chassis parts: roll_stiffness (front, rear anti-roll
                   bars [N*m/rad]), ackermann (0 parallel .. 1 full), bump_clearance,
                   rebound_clearance, stop_stiffness, stop_onset (the bump and rebound stops)
    [quarter_car]  sprung_mass, stiffness, damping, preload (default: the sprung weight), speed, g
    [tire]         any numeric SlipWheelJoint field (radius, c_z, d_z, mu_A, mu_S, sAdhesion, ...), and the
                   slip law: law, tir, its coefficients, relaxation (`jaxwheel.config.tire`);
                   [tire.front] and [tire.rear]: law keys and relaxation of one axle;
                   elastic_contact = true and angular_state = false are implied
    [wheel]        m (unsprung mass), I_axis, I_long
    [road]         the one [road] parser of `jaxwheel.config.road` (every road type, height_map
                   included); no [road]: the flat road
    [steering]     value = angle, or times = [...], values = [...] (a table) [rad]
    [drive]        value or times/values [N*m] and share = [FL, FR, RL, RR] (factor per wheel)
    [brake]        value or times/values [N*m] and share = [FL, FR, RL, RR]
    [controller.driver]  a path-following driver (`PathDriver`): path_x, path_z (lists [m]), preview,
                   gain, max_steer
    [controller.yaw]     a yaw-rate stability controller (`YawControl`): gain, release, wheelbase
                   (default: the car's), understeer_gradient, steer_ratio (default: the front ratio)
    [controller.abs]     a smooth ABS (`ABS`): slip_target, sharpness, authority
                   (any of the three; applied in this order: driver, yaw, abs; a four-wheel car only)
    [initial]      x, z, heading, speed (`vehicle_initial_state`; a quarter car takes none)
    [time]         t0, t1, n_save
    [solver]       rtol, atol, max_steps
    [output]       directory, name, trajectory, plot
    [experiment]   free-form settings for the scripts in experiments/ (not interpreted here)
"""

import dataclasses
from pathlib import Path

import numpy as np

from ..road import FlatRoad
from ..torque import ConstantTorque, PiecewiseLinearTorque, parse_torque
from ..vehicle.car import Vehicle
from ..vehicle.control import ABS, Chain, PathDriver, YawControl
from ..vehicle.parts import Suspension, vehicle_joint
from .tire import AXLES, KEYS as TIRE_LAW_KEYS, axle_tables, tire_law, tire_relaxation
from ..vehicle.quarter import QuarterCar
from ..vehicle.state import vehicle_initial_state
from ..wheel import WheelBody
from . import schema, toml
from .road import parse_road
from .simulation import RunConfig

TIRE_KEYS = schema.TIRE
SCHEMA = schema.VEHICLE
CONTROLLER_KEYS = schema.CONTROLLER_KEYS
"""Keys of the [controller.*] tables."""
VECTORS = schema.VEHICLE_VECTORS
"""List-valued keys of [vehicle] (front, rear pairs; the inertia triple) and of [drive], [brake] (share)."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class VehicleConfig(RunConfig):
    """A parsed vehicle config."""

    model: Vehicle | QuarterCar
    experiment: dict

    def state0(self):
        return vehicle_initial_state(self.model, **self.initial)


def is_vehicle_config(path) -> bool:
    """True for a config with a [vehicle] or [quarter_car] section (False if it cannot be read)."""
    try:
        raw = toml.loads(Path(path).read_text(), str(path))
    except (OSError, ValueError):
        return False
    return "vehicle" in raw or "quarter_car" in raw


_values = schema.vehicle_values


def _torques(table: dict, where: str, section: str, n: int, default_share):
    table = dict(table)
    share = np.asarray(table.pop("share", default_share), dtype=np.float64)
    base = parse_torque(table, f"{where}: [{section}]") if table else ConstantTorque(np.float64(0.0))
    if isinstance(base, PiecewiseLinearTorque):
        return [PiecewiseLinearTorque(base.times, base.values * share[i]) for i in range(n)]
    return [ConstantTorque(np.asarray(base.value) * share[i]) for i in range(n)]


def _controller(where: str, tables: dict, geometry: dict):
    """The [controller.*] tables as one controller (a `Chain` in the order driver, yaw, abs), or None."""
    out = []
    for name, cls in (("driver", PathDriver), ("yaw", YawControl), ("abs", ABS)):
        if name not in tables:
            continue
        table = tables[name]
        if not isinstance(table, dict):
            raise ValueError(f"{where}: [controller.{name}] must be a table, got {table!r}")
        toml.check_keys(where, f"controller.{name}", table, CONTROLLER_KEYS[name])
        kw = {}
        for key, v in table.items():
            label = f"[controller.{name}] {key}"
            if key in ("path_x", "path_z"):
                kw[key] = np.asarray(toml.numbers(where, label, v, finite=True), dtype=np.float64)
            else:
                kw[key] = np.float64(toml.number(where, label, v))
        if name == "driver" and not {"path_x", "path_z"} <= set(kw):
            raise ValueError(
                f"{where}: [controller.driver] needs path_x and path_z (the path's lateral position z(x), lists of numbers)"
            )
        if name == "yaw":
            kw.setdefault("wheelbase", np.float64(geometry.get("wheelbase", 2.6)))
            kw.setdefault("steer_ratio", np.float64(geometry.get("steer_ratio", (1.0, 0.0))[0]))
        try:
            out.append(cls(**kw))
        except ValueError as e:
            raise ValueError(f"{where}: [controller.{name}]: {e}") from None
    return Chain(tuple(out)) if out else None


def parse_vehicle_config(
    text: str, where: str = "<config>", overrides: dict | None = None, base_dir: str | Path | None = None
) -> VehicleConfig:
    """Parse TOML text into a `VehicleConfig`; `overrides` maps 'section.key' to values.

    Files the config names (a height map) are read relative to `base_dir` (default: the
    current directory).
    """
    raw = toml.apply_overrides(toml.loads(text, where), overrides, "tire.mu_A")
    return vehicle_config_from_tables(raw, where, base_dir, text)


def vehicle_config_from_tables(
    raw: dict, where: str = "<config>", base_dir: str | Path | None = None, text: str = ""
) -> VehicleConfig:
    """A `VehicleConfig` from the parsed TOML tables of a vehicle config (`text`: the source kept with it)."""
    raw = dict(raw)
    description = str(raw.pop("description", ""))
    base = Path(base_dir or ".")
    schema.check_vehicle(raw, where, base_dir=base)  # no modules: sections, keys, types, [road], [tire] law, bounds
    tire = raw.get("tire", {})
    law_keys = TIRE_LAW_KEYS + AXLES + ("relaxation",)
    raw = {**raw, "tire": {k: v for k, v in tire.items() if k not in law_keys}} if "tire" in raw else raw
    sec = {
        name: _values(where, name, raw.get(name, {}))
        for name in SCHEMA
        if name not in ("road", "experiment", "controller")
    }
    time, solver, out = sec["time"], sec["solver"], sec["output"]
    controller = _controller(where, raw.get("controller", {}), sec["vehicle"]) if "vehicle" in raw else None
    try:
        front, rear = (
            vehicle_joint(**sec["tire"], law=tire_law(t, where, base), relaxation=tire_relaxation(t, where, base))
            for t in axle_tables(tire)
        )
        per_axle = any(axle in tire for axle in AXLES)
        joint = front
        wheel = WheelBody(**sec["wheel"]) if sec["wheel"] else None
        road = parse_road(raw["road"], where, Path(base_dir or ".")) if "road" in raw else FlatRoad()
        steering = (
            parse_torque(sec["steering"], f"{where}: [steering]")
            if sec["steering"]
            else ConstantTorque(np.float64(0.0))
        )
        if "vehicle" in raw:
            drive = _torques(sec["drive"], where, "drive", 4, (0.0, 0.0, 1.0, 1.0))
            brake = _torques(sec["brake"], where, "brake", 4, (1.0, 1.0, 1.0, 1.0))
            geometry = dict(sec["vehicle"])
            model = Vehicle.from_geometry(
                joint=(front, rear) if per_axle else joint,
                wheel=wheel,
                drive=drive,
                brake=brake,
                steering=steering,
                road=road,
                controller=controller,
                **{k: (tuple(v) if k in VECTORS else v) for k, v in geometry.items()},
            )
            initial = sec["initial"]
        else:
            for name in ("steering", "brake", "initial", "controller"):
                if raw.get(name):
                    raise ValueError(f"[{name}] does not apply to a quarter car")
            if per_axle:
                raise ValueError("[tire.front] and [tire.rear] do not apply to a quarter car (one wheel)")
            qc = dict(sec["quarter_car"])
            sprung = qc.pop("sprung_mass", np.float64(400.0))
            g = qc.pop("g", np.float64(9.80665))
            speed = qc.pop("speed", np.float64(0.0))
            susp = Suspension(
                stiffness=qc.pop("stiffness", np.float64(25000.0)),
                damping=qc.pop("damping", np.float64(1800.0)),
                preload=qc.pop("preload", sprung * g),
            )
            drive_table = dict(sec["drive"])
            if "share" in drive_table:
                raise ValueError("[drive] share does not apply to a quarter car (one wheel)")
            drive = parse_torque(drive_table, f"{where}: [drive]") if drive_table else ConstantTorque(np.float64(0.0))
            extra = {} if wheel is None else {"wheel": wheel}
            model = QuarterCar(
                sprung_mass=sprung, suspension=susp, joint=joint, drive=drive, speed=speed, road=road, g=g, **extra
            )
            initial = {}
        t0, t1 = float(time.get("t0", 0.0)), float(time.get("t1", 3.0))
        if t1 <= t0:
            raise ValueError(f"[time] t1 = {t1} must be > t0 = {t0}")
        cfg = VehicleConfig(
            model=model,
            initial={**initial, "t0": t0},
            ts=np.linspace(t0, t1, int(time.get("n_save", 301))),
            rtol=float(solver.get("rtol", 1e-6)),
            atol=float(solver.get("atol", 1e-8)),
            max_steps=int(solver.get("max_steps", 262144)),
            output_directory=Path(out.get("directory", "out")),
            output_name=out.get("name", "vehicle"),
            write_trajectory=out.get("trajectory", True),
            write_plot=out.get("plot", True),
            experiment=dict(raw.get("experiment", {})),
            source=text,
            description=description,
        )
    except ValueError as e:
        raise ValueError(f"{where}: {e}") from None
    return cfg


def load_vehicle_config(path, overrides: dict | None = None) -> VehicleConfig:
    """Read and parse a vehicle config file (files it names resolve beside it)."""
    path = Path(path)
    return parse_vehicle_config(toml.read(path), str(path), overrides, base_dir=path.parent)

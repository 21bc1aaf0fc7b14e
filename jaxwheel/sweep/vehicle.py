"""Vehicle sweeps: a four-wheel car's config as the base case, car metrics per case.

The other kind of sweep besides the wheel's: the same spec, store, chunks, resume,
shards and Dask (`runner`), with a different case -> solve -> metrics step.

Parameters are named as the vehicle config spells them (`jaxwheel.config.vehicle`):
`vehicle.m`, `vehicle.stiffness[1]` (front; [2] rear, 1-based like `initial.der_angles[2]`),
`tire.mu_A` (all four tires), `wheel.m`, `road.factor_high`, `brake.value` (a constant
brake), `brake.share[3]`, `steering.value`, `initial.speed`, ... Each case is built as
the config it stands for: the base config's tables with the case's values put in, parsed
by `vehicle_config_from_tables` (so every check of a config applies, and a case is exactly
the car `jaxwheel simulate` would build), its initial state from `vehicle_initial_state`;
the chunk's cars are stacked and solved in lockstep groups of `batch_size`
(`simulate_vehicle_batch` under `jax.lax.map`), and only the metrics leave the jitted solve.
Cases are not reordered by cost (`[sweep] sort` applies to wheel sweeps).
"""

import copy
import functools
import threading

import jax
import jax.numpy as jnp
import numpy as np

from .. import exported, parameters
from ..config.vehicle import SCHEMA, TIRE_KEYS, VECTORS, vehicle_config_from_tables
from ..road import ROAD_TYPES
from ..status import VehicleStatus
from ..vehicle.simulate import simulate_vehicle_batch

WHEELS = ("FL", "FR", "RL", "RR")
V_STOP = 0.1
"""Speed below which the car counts as stopped [m/s] (the regularised brake lets it creep)."""
LOCK_SLIP = 0.9
"""|slip_ratio| above which a wheel counts as locked [1]."""

_VEHICLE_UNITS = {
    "m": "kg",
    "inertia": "kg*m^2",
    "wheelbase": "m",
    "cg_to_front": "m",
    "track_front": "m",
    "track_rear": "m",
    "cg_height": "m",
    "stiffness": "N/m",
    "damping": "N*s/m",
    "steer_ratio": "1",
    "brake_w_eps": "rad/s",
    "g": "m/s^2",
    "roll_stiffness": "N*m/rad",
    "ackermann": "1",
    "bump_clearance": "m",
    "rebound_clearance": "m",
    "stop_stiffness": "N/m",
    "stop_onset": "m",
}
_DEFAULT_VECTORS = {  # Vehicle.from_geometry's defaults and the config's default shares
    ("vehicle", "inertia"): (500.0, 2600.0, 2300.0),
    ("vehicle", "stiffness"): (32000.0, 28000.0),
    ("vehicle", "damping"): (3200.0, 3000.0),
    ("vehicle", "steer_ratio"): (1.0, 0.0),
    ("vehicle", "roll_stiffness"): (0.0, 0.0),
    ("drive", "share"): (0.0, 0.0, 1.0, 1.0),
    ("brake", "share"): (1.0, 1.0, 1.0, 1.0),
}
_INITIAL = {
    "x": ("m", "mass-centre x"),
    "z": ("m", "mass-centre z"),
    "heading": ("rad", "yaw about world +y"),
    "speed": ("m/s", "initial speed, rolling straight ahead"),
}


@functools.cache
def registry() -> dict[str, tuple[str, str]]:
    """{path: (unit, description)} of every vehicle-sweep parameter."""
    out = {}
    wheel_reg = parameters.registry()
    for key in SCHEMA["vehicle"]:
        unit = _VEHICLE_UNITS[key]
        if key in VECTORS:
            labels = ("roll", "yaw", "pitch") if key == "inertia" else ("front", "rear")
            for i, label in enumerate(labels, 1):
                out[f"vehicle.{key}[{i}]"] = (unit, f"[vehicle] {key}, {label}")
        else:
            out[f"vehicle.{key}"] = (unit, f"[vehicle] {key}")
    for key in TIRE_KEYS:
        p = wheel_reg.get(f"joint.{key}")
        if p is not None:
            out[f"tire.{key}"] = (p.unit, f"[tire] {key}, all four tires")
    for path in parameters.names("tire"):  # a slip law's coefficients: the base config's [tire] law must have them
        if parameters.is_relaxation(path):
            out[path] = (
                wheel_reg[path].unit,
                f"[tire] relaxation {path.rpartition('.')[2]}, all four tires (the base config's tires need a relaxation)",
            )
        elif path not in out:
            out[path] = (
                wheel_reg[path].unit,
                f"[tire] {path.partition('.')[2]}, all four tires (a coefficient of the [tire] law)",
            )
    for key in SCHEMA["wheel"]:
        out[f"wheel.{key}"] = (wheel_reg[f"body.{key}"].unit, f"[wheel] {key}, all four wheels")
    for path in parameters.names("road"):
        out[path] = (wheel_reg[path].unit, f"[road] {path.partition('.')[2]} (a field of the base config's road)")
    out["steering.value"] = ("rad", "[steering] value: a constant steering angle")
    for section in ("drive", "brake"):
        out[f"{section}.value"] = ("N*m", f"[{section}] value: a constant {section} torque (times the share)")
        for i, w in enumerate(WHEELS, 1):
            out[f"{section}.share[{i}]"] = ("1", f"[{section}] share of the {w} wheel")
    for key, (unit, doc) in _INITIAL.items():
        out[f"initial.{key}"] = (unit, f"[initial] {key}: {doc}")
    return out


def unit(path: str) -> str:
    return registry()[path][0]


METRICS: dict[str, tuple[str, str, bool]] = {
    "status": (
        "1",
        "jaxwheel VehicleStatus code (" + ", ".join(f"{int(s)} {s.name}" for s in VehicleStatus) + ")",
        False,
    ),
    "t_end": ("s", "time the integration reached", False),
    "num_steps": ("1", "solver steps (accepted and rejected)", False),
    "final_speed": ("m/s", "chassis speed |v| at the last simulated output time", False),
    "distance": (
        "m",
        "path length of the mass centre in the ground plane (x, z) over the simulated output times",
        False,
    ),
    "time_to_stop": ("s", f"first output time with chassis speed < {V_STOP} m/s (NaN: still moving at the end)", False),
    "stopping_distance": (
        "m",
        "path length of the mass centre in the ground plane until time_to_stop (NaN: still moving at the end)",
        False,
    ),
    "final_heading": (
        "rad",
        "chassis heading (yaw about world +y, continuous) at the last simulated output time",
        False,
    ),
    "lateral_offset": (
        "m",
        "mass-centre z at the last minus at the first output time (+: to the right of a car heading +x)",
        False,
    ),
    "peak_yaw_rate": ("rad/s", "max |yaw rate| (chassis axes) over the output times", False),
    "peak_lateral_acceleration": (
        "m/s^2",
        "max |mass-centre acceleration along the chassis z axis| over the output times",
        False,
    ),
    "lock_time": (
        "s",
        f"per wheel: first output time with |slip_ratio| > {LOCK_SLIP} while the car moves faster "
        f"than {V_STOP} m/s (NaN: never locked)",
        True,
    ),
    "liftoff_time": ("s", "per wheel: first output time at which it had lost contact (NaN: never)", True),
    "min_f_n": ("N", "per wheel: min f_n over the output times", True),
}
"""Vehicle metrics: (unit, meaning, per wheel). Per-wheel metrics have a `wheel` dimension (FL, FR, RL, RR)."""

DEFAULT_METRICS = tuple(METRICS)
_OUTPUTS = ("r", "v", "accel", "R", "angles", "omega_body", "slip_ratio", "f_n")


def _path_length(x, z, upto=None):
    d = jnp.hypot(jnp.diff(x, axis=-1), jnp.diff(z, axis=-1))
    if upto is not None:
        idx = jnp.arange(1, x.shape[-1])
        d = jnp.where(idx[None, :] <= upto[:, None], d, 0.0)
    return jnp.nansum(d, axis=-1)


def compute(tr, ts) -> dict:
    """The metrics of `METRICS` for a batched `VehicleTrajectory` (batch, times, ...)."""
    valid = jnp.isfinite(tr.r[..., 0])
    n_valid = jnp.sum(valid, axis=-1)
    none = n_valid == 0
    last = jnp.maximum(n_valid - 1, 0)
    at_last = lambda a: jnp.take_along_axis(a, last[:, None], axis=1)[:, 0]
    nan_if_none = lambda a: jnp.where(none, jnp.nan, a)
    peak = lambda a: jnp.where(none, jnp.nan, jnp.max(jnp.where(valid, a, -jnp.inf), axis=-1))
    x, z = tr.r[..., 0], tr.r[..., 2]
    speed = jnp.linalg.norm(tr.v, axis=-1)
    stopped = valid & (speed < V_STOP)
    stops = jnp.any(stopped, axis=-1)
    i_stop = jnp.argmax(stopped, axis=-1)
    a_lat = jnp.sum(tr.accel * tr.R[..., :, 2], axis=-1)
    moving = (valid & (speed >= V_STOP))[..., None]
    locked = moving & (jnp.abs(tr.slip_ratio) > LOCK_SLIP)
    lock_time = jnp.where(jnp.any(locked, axis=1), ts[jnp.argmax(locked, axis=1)], jnp.nan)
    f_n = jnp.where(valid[..., None], tr.f_n, jnp.inf)
    return dict(
        status=tr.status,
        t_end=tr.t_end,
        num_steps=tr.num_steps,
        final_speed=nan_if_none(at_last(speed)),
        distance=nan_if_none(_path_length(x, z)),
        time_to_stop=jnp.where(stops, ts[i_stop], jnp.nan),
        stopping_distance=jnp.where(stops, _path_length(x, z, i_stop), jnp.nan),
        final_heading=nan_if_none(at_last(tr.angles[..., 0])),
        lateral_offset=nan_if_none(at_last(z) - z[:, 0]),
        peak_yaw_rate=peak(jnp.abs(tr.omega_body[..., 1])),
        peak_lateral_acceleration=peak(jnp.abs(a_lat)),
        lock_time=lock_time,
        liftoff_time=tr.liftoff_time,
        min_f_n=jnp.where(none[:, None], jnp.nan, jnp.min(f_n, axis=1)),
    )


def _solve_impl(models, states, *, ts, rtol, atol, max_steps, batch_size, metric_names):
    n = jax.tree_util.tree_leaves(states)[0].shape[0]

    def group(args):
        tr = simulate_vehicle_batch(*args, ts, rtol=rtol, atol=atol, max_steps=max_steps, outputs=_OUTPUTS)
        m = compute(tr, jnp.asarray(ts))
        return {k: m[k] for k in metric_names}

    if batch_size >= n:
        return group((models, states))
    split = lambda a: a.reshape((n // batch_size, batch_size) + a.shape[1:])
    out = jax.lax.map(group, jax.tree_util.tree_map(split, (models, states)))
    return {k: v.reshape((n,) + v.shape[2:]) for k, v in out.items()}


_SOLVERS: dict = {}
_SOLVERS_LOCK = threading.Lock()


def set_value(tables: dict, path: str, value: float, base_dir=None) -> None:
    """Put one case value into the config tables (in place): 'vehicle.m', 'vehicle.stiffness[1]', ...;
    `base_dir` resolves a [tire] tir file (a relaxation = "tir" whose lengths a case changes)."""
    section, _, key = path.partition(".")
    table = tables.setdefault(section, {})
    if parameters.is_relaxation(path):  # [tire] relaxation = {...}: "tir" becomes the file's lengths
        from ..config.tire import AXLES, axle_tables, relaxation_values

        key = path.rpartition(".")[2]
        if not any(axle in table for axle in AXLES):
            relax = relaxation_values(table, "the sweep's base config", base_dir) or {}
            table["relaxation"] = {**relax, key: value}
            return
        # per-axle tires: all four tires take the value, each axle's other lengths its own (its "tir" its file's)
        for axle, merged in zip(AXLES, axle_tables(table)):
            relax = relaxation_values(merged, "the sweep's base config", base_dir, f"tire.{axle}") or {}
            table[axle] = {**table.get(axle, {}), "relaxation": {**relax, key: value}}
        return
    if key.endswith("]"):
        key, _, i = key[:-1].partition("[")
        vec = list(table.get(key, _DEFAULT_VECTORS[(section, key)]))
        vec[int(i) - 1] = value
        table[key] = vec
    else:
        table[key] = value


def case_config(spec, row):
    """The `VehicleConfig` of one case (row: its values, in `spec.names` order)."""
    tables = copy.deepcopy(spec.base_tables)
    for name, value in zip(spec.names, row):
        set_value(tables, name, float(value), spec.base_dir)
    return vehicle_config_from_tables(tables, spec.where, spec.base_dir)


def batched_inputs(spec, values):
    """The stacked cars and initial states of the cases `values` (n, len(names)), built on the host."""
    cars, states = [], []
    for row in np.asarray(values):
        cfg = case_config(spec, row)
        cars.append(cfg.model)
        states.append(cfg.state0())
    stack = lambda *xs: np.stack([np.asarray(x) for x in xs])
    return jax.tree_util.tree_map(stack, *cars), jax.tree_util.tree_map(stack, *states)


def make_solver(spec, *, batch_size: int | str = "spec"):
    """A function: cases (chunk_size, len(names)) -> dict of the metrics, on the cases' device."""
    bs = spec.batch_size if batch_size == "spec" else batch_size
    cfg = spec.base
    ts = np.asarray(cfg.ts)
    key = (spec.names, ts.tobytes(), cfg.rtol, cfg.atol, cfg.max_steps, bs, spec.metrics)
    with _SOLVERS_LOCK:
        fn = _SOLVERS.get(key)
        if fn is None:
            impl = functools.partial(
                _solve_impl,
                ts=ts,
                rtol=cfg.rtol,
                atol=cfg.atol,
                max_steps=cfg.max_steps,
                batch_size=bs,
                metric_names=spec.metrics,
            )
            fn = _SOLVERS[key] = exported.program(impl, exported.partial_ident(impl))

    def solve(values):
        devices = getattr(values, "devices", lambda: set())()
        models, states = batched_inputs(spec, values)
        if devices:  # where run_groups put this group: each thread keeps its own device busy
            models, states = jax.device_put((models, states), next(iter(devices)))
        return fn(models, states)

    return solve


def check_values(spec_names, cases, where) -> None:
    """Case values no case can take, before anything compiles: a relaxation length (or v_low) that is not
    finite and > 0 (`SlipRelaxation`'s bounds; each case's config would refuse it mid-sweep)."""
    values = np.asarray(cases, dtype=np.float64).reshape(len(cases), -1)
    for j, name in enumerate(spec_names):
        if not parameters.is_relaxation(name):
            continue
        col = values[:, j]
        bad = col[~(np.isfinite(col) & (col > 0))]
        if bad.size:
            key = name.rpartition(".")[2]
            raise ValueError(
                f"{where}: [sweep.parameters] {name} = {float(bad[0])!r}: must be > 0 [{unit(name)}] and finite "
                f"(SlipRelaxation's bound {key} > 0)"
            )


def check_names(spec_names, base_tables, where) -> None:
    """Cases that cannot be built from this base config fail here, before anything compiles."""
    for name in spec_names:
        section, _, key = name.partition(".")
        if section in ("brake", "drive", "steering") and key == "value" and "times" in base_tables.get(section, {}):
            raise ValueError(
                f"{where}: {name} can be swept only with a constant {section} "
                f"([{section}] value = ..., not times/values)"
            )
        if parameters.is_relaxation(name):
            from ..config.tire import axle_tables, relaxed

            if not all(relaxed(t) for t in axle_tables(base_tables.get("tire", {}))):
                raise ValueError(f"{where}: {parameters.no_relaxation(name)}")
            continue
        if section == "tire" and key not in TIRE_KEYS:
            from ..config.tire import COEFFICIENTS

            law = base_tables.get("tire", {}).get("law", "triple_s")
            if key not in COEFFICIENTS.get(law, ()):
                raise ValueError(
                    f"{where}: {name} can be swept only when the base config's [tire] law has it (its law is {law!r})"
                )
        if section == "road":
            road = base_tables.get("road")
            field = key
            kind = (road or {}).get("type", "flat")
            cls = ROAD_TYPES.get(kind)
            fields = set() if cls is None else set(parameters.numeric_fields(cls))
            if road is None or field not in fields:
                have = "no [road]" if road is None else f"a {kind!r} road without {field!r}"
                raise ValueError(
                    f"{where}: {name} can be swept only when the base config's [road] has it (it has {have})"
                )

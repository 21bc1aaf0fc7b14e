"""Self-describing trajectory files: NetCDF (via xarray and h5netcdf) with units and parameters."""

import dataclasses
import datetime
import json
from pathlib import Path

import numpy as np
import xarray as xr

from .status import Status
from .trajectory import Trajectory
from .wheel import SlippingWheel

VARIABLES: dict[str, tuple[str, str]] = {
    "x": ("m", "x-position of the wheel axis"),
    "y": ("m", "y-position of the wheel axis"),
    "z": ("m", "z-position of the wheel axis"),
    "angles": ("rad", "Cardan angles that rotate the world frame into frame_a"),
    "der_angles": ("rad/s", "time derivatives of angles"),
    "phi_roll": ("rad", "wheel rolling angle angles[2]"),
    "w_roll": ("rad/s", "wheel rolling angular velocity der(angles[2])"),
    "w_axis": ("rad/s", "spin about the wheel axis, w_0 . e_axis_0"),
    "R": ("1", "frame_a.R: world to frame_a rotation (Rleaf = Rroot)"),
    "r_road_0": ("m", "contact point on the road"),
    "f_wheel_0": ("N", "force on the wheel at the contact point"),
    "f_n": ("N", "normal contact force"),
    "f_lat": ("N", "lateral contact force"),
    "f_long": ("N", "longitudinal contact force"),
    "e_axis_0": ("1", "unit vector along the wheel axis"),
    "delta_0": ("m", "wheel centre to contact point"),
    "pen": ("m", "tire penetration depth"),
    "e_n_0": ("1", "road normal at the contact point"),
    "e_lat_0": ("1", "lateral unit vector of the contact frame"),
    "e_long_0": ("1", "longitudinal unit vector of the contact frame"),
    "e_s_0": ("1", "road heading"),
    "s": ("m", "road surface parameter 1"),
    "w": ("m", "road surface parameter 2"),
    "v_0": ("m/s", "velocity of the wheel centre"),
    "w_0": ("rad/s", "angular velocity of the wheel"),
    "vContact_0": ("m/s", "velocity of the contact point"),
    "aux": ("1", "auxiliary vector e_n_0 x e_axis_0"),
    "v_slip_long": ("m/s", "longitudinal slip velocity"),
    "v_slip_lat": ("m/s", "lateral slip velocity"),
    "v_slip": ("m/s", "slip velocity magnitude plus v_small"),
    "slip_ratio": ("1", "v_slip_long / (v_0 . e_long_0)"),
    "f": ("N", "total traction force"),
    "vAdhesion": ("m/s", "slip velocity of the adhesion peak"),
    "vSlide": ("m/s", "slip velocity where the sliding plateau starts"),
    "tau": ("N*m", "applied axle torque on the wheel about e_axis_0"),
    "energy": ("J", "kinetic plus potential energy"),
}
PER_RUN = {
    "status": ("1", "jaxwheel Status code"),
    "t_end": ("s", "time the integration reached"),
    "num_steps": ("1", "solver steps"),
    "num_accepted_steps": ("1", "accepted solver steps"),
    "liftoff_impulse": ("N*s", "integral of max(0, -f_n) dt"),
}


def _dims(name: str, ndim_extra: int) -> tuple[str, ...]:
    if name == "R":
        return ("row", "col")
    if name in ("angles", "der_angles"):
        return ("angle",)
    return ("component",) * ndim_extra


def parameters(wheel: SlippingWheel) -> dict:
    """Flat {'joint.mu_A': value, ...} of every field, for metadata."""
    out = {}
    for prefix, module in (("joint", wheel.joint), ("body", wheel.body), ("world", wheel)):
        for f in dataclasses.fields(module):
            v = getattr(module, f.name)
            if f.name in ("joint", "body"):
                continue
            if f.name == "road":
                out.update(road_parameters(v))
                continue
            if f.name == "tau":
                out["tau.type"] = type(v).__name__
                for g in dataclasses.fields(v):
                    value = getattr(v, g.name)
                    out[f"tau.{g.name}"] = repr(value) if callable(value) else np.asarray(value).tolist()
                continue
            out[f"{prefix}.{f.name}"] = np.asarray(v).tolist() if not isinstance(v, (bool, tuple)) else v
    return out


def road_parameters(road, prefix: str = "road") -> dict:
    """{'road.type': 'BumpRoad', 'road.amplitude': ..., ...} (nothing for the flat plane y = 0).

    Large height maps are summarised (shape, min, max); the config text kept with
    the results names their file.
    """
    if road is None:
        return {}
    out = {f"{prefix}.type": type(road).__name__}
    for f in dataclasses.fields(road):
        v = getattr(road, f.name)
        if dataclasses.is_dataclass(v):
            out.update(road_parameters(v, f"{prefix}.{f.name}"))
            continue
        a = np.asarray(v)
        if a.size > 64:
            out[f"{prefix}.{f.name}"] = f"array of shape {list(a.shape)}, min {a.min():.6g}, max {a.max():.6g}"
        else:
            out[f"{prefix}.{f.name}"] = a.tolist()
    return out


def to_dataset(traj: Trajectory, wheel: SlippingWheel, *, config_text: str | None = None) -> xr.Dataset:
    """An xarray Dataset of one unbatched trajectory with units and full metadata."""
    from . import __version__

    data = {}
    for name, (unit, long_name) in VARIABLES.items():
        v = np.asarray(getattr(traj, name))
        dims = ("time",) + _dims(name, v.ndim - 1)
        data[name] = xr.Variable(dims, v, attrs={"units": unit, "long_name": long_name})
    for name, (unit, long_name) in PER_RUN.items():
        data[name] = xr.Variable((), np.asarray(getattr(traj, name)), attrs={"units": unit, "long_name": long_name})
    ds = xr.Dataset(
        data,
        coords={
            "time": ("time", np.asarray(traj.ts), {"units": "s"}),
            "component": ["x", "y", "z"],
            "angle": [1, 2, 3],
            "row": [1, 2, 3],
            "col": [1, 2, 3],
        },
    )
    ds.attrs.update(
        title="jaxwheel SlippingWheel trajectory",
        jaxwheel_version=__version__,
        created=datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        status_message=Status(int(traj.status)).message,
        parameters=json.dumps(parameters(wheel)),
        config=config_text or "",
    )
    return ds


def save_trajectory(path: str | Path, traj: Trajectory, wheel: SlippingWheel, *, config_text: str | None = None) -> Path:
    """Write a NetCDF file (written to a temporary name, then renamed: never half a file)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".partial")
    to_dataset(traj, wheel, config_text=config_text).to_netcdf(tmp, engine="h5netcdf")
    tmp.replace(path)
    return path


def load_trajectory(path: str | Path) -> xr.Dataset:
    """Read a trajectory written by `save_trajectory` (loaded into memory)."""
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        return ds.load()

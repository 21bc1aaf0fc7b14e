"""Self-describing trajectory files: NetCDF (via xarray and h5netcdf) with units and parameters."""

import dataclasses
import datetime
import json
from pathlib import Path

import numpy as np
import xarray as xr

from .status import Status
from .trajectory import PER_RUN, VARIABLES, Trajectory
from .wheel import SlippingWheel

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

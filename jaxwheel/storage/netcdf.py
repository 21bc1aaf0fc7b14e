"""Self-describing trajectory files: NetCDF (via xarray and h5netcdf) with units and parameters.

One wheel (`save_trajectory`, `to_dataset`) and one vehicle (`save_vehicle_trajectory`,
`vehicle_dataset`); both are written to a temporary name and renamed, never half a file.
"""

import datetime
import json
from pathlib import Path

import numpy as np
import xarray as xr

from ..parameters import flat_parameters
from .atomic import atomic_path
from ..status import Status
from ..trajectory import PER_RUN, VARIABLES, Trajectory
from ..wheel import SlippingWheel


def variable_dims(name: str, ndim_extra: int) -> tuple[str, ...]:
    """The trailing dimension names of a Trajectory variable with `ndim_extra` core axes."""
    if name == "R":
        return ("row", "col")
    if name in ("angles", "der_angles"):
        return ("angle",)
    return ("component",) * ndim_extra


def to_dataset(traj: Trajectory, wheel: SlippingWheel, *, config_text: str | None = None) -> xr.Dataset:
    """An xarray Dataset of one unbatched trajectory with units and full metadata."""
    from .. import __version__

    data = {}
    for name, (unit, long_name) in VARIABLES.items():
        v = np.asarray(getattr(traj, name))
        dims = ("time",) + variable_dims(name, v.ndim - 1)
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
        parameters=json.dumps(flat_parameters(wheel)),
        config=config_text or "",
    )
    return ds


def write_netcdf(ds: xr.Dataset, path: str | Path) -> Path:
    """Write a Dataset to NetCDF (to a temporary name, then renamed: never half a file, and no
    temporary left behind when the write or the rename fails)."""
    path = Path(path)
    with atomic_path(path) as tmp:
        ds.to_netcdf(tmp, engine="h5netcdf")
    return path


def save_trajectory(path: str | Path, traj: Trajectory, wheel: SlippingWheel, *, config_text: str | None = None) -> Path:
    """Write one wheel's trajectory as a NetCDF file."""
    return write_netcdf(to_dataset(traj, wheel, config_text=config_text), path)


def load_trajectory(path: str | Path) -> xr.Dataset:
    """Read a trajectory written by `save_trajectory` (loaded into memory)."""
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        return ds.load()


# ----------------------------------------------------------------------------- vehicles

_XYZ = {"r", "v", "accel", "omega", "omega_body", "angles"}


def vehicle_dataset(traj, wheel_names, *, config_text: str | None = None) -> xr.Dataset:
    """An xarray Dataset of one unbatched trajectory: dims time, wheel, and xyz / quat / row, col."""
    from .. import __version__
    from ..vehicle.simulate import OUTPUTS as VEHICLE_OUTPUTS

    data = {}
    for name in VEHICLE_OUTPUTS:
        v = getattr(traj, name)
        if v is None:
            continue
        v = np.asarray(v)
        if name == "quat":
            dims = ("time", "quat")
        elif name == "R":
            dims = ("time", "row", "col")
        elif name in _XYZ:
            dims = ("time", "xyz")
        elif v.ndim == 1:
            dims = ("time",)
        else:
            dims = ("time", "wheel") + (("xyz",) if v.ndim == 3 else ())
        data[name] = xr.Variable(dims, v)
    for name in ("status", "t_end", "num_steps", "num_accepted_steps"):
        data[name] = xr.Variable((), np.asarray(getattr(traj, name)))
    for name in ("liftoff_impulse", "liftoff_time"):
        data[name] = xr.Variable(("wheel",), np.asarray(getattr(traj, name)))
    ds = xr.Dataset(data, coords={"time": np.asarray(traj.ts), "wheel": list(wheel_names)})
    ds.attrs.update(jaxwheel_version=__version__, model="vehicle", status_message=traj.messages(tuple(wheel_names))[0])
    if config_text is not None:
        ds.attrs["config"] = config_text
    return ds


def save_vehicle_trajectory(path, traj, wheel_names, *, config_text=None) -> Path:
    """Write one vehicle's trajectory as a NetCDF file."""
    return write_netcdf(vehicle_dataset(traj, wheel_names, config_text=config_text), path)

"""Self-describing trajectory files: NetCDF (written by netCDF4, read by xarray) with units and parameters.

One wheel (`save_trajectory`, `to_dataset`) and one vehicle (`save_vehicle_trajectory`,
`vehicle_dataset`); both are written to a temporary name and renamed, never half a file.
"""

import datetime
import json
from pathlib import Path
from typing import NamedTuple

import numpy as np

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


class Table(NamedTuple):
    """What a NetCDF file holds, before any xarray: {name: (dims, values, attributes)} of the data
    variables and of the coordinates, and the file's attributes."""

    variables: dict
    coords: dict
    attrs: dict

    def dataset(self):
        """The xarray Dataset of the table."""
        import xarray as xr

        return xr.Dataset(
            {k: xr.Variable(*v) for k, v in self.variables.items()},
            coords={k: xr.Variable(*v) for k, v in self.coords.items()},
            attrs=self.attrs,
        )


def wheel_table(traj: Trajectory, wheel: SlippingWheel, *, config_text: str | None = None) -> Table:
    """The `Table` of one unbatched wheel trajectory with units and full metadata."""
    from .. import __version__

    data = {}
    for name, (unit, long_name) in VARIABLES.items():
        v = np.asarray(getattr(traj, name))
        dims = ("time",) + variable_dims(name, v.ndim - 1)
        data[name] = (dims, v, {"units": unit, "long_name": long_name})
    for name, (unit, long_name) in PER_RUN.items():
        data[name] = ((), np.asarray(getattr(traj, name)), {"units": unit, "long_name": long_name})
    coords = {
        "time": (("time",), np.asarray(traj.ts), {"units": "s"}),
        "component": (("component",), np.array(["x", "y", "z"]), {}),
        "angle": (("angle",), np.array([1, 2, 3]), {}),
        "row": (("row",), np.array([1, 2, 3]), {}),
        "col": (("col",), np.array([1, 2, 3]), {}),
    }
    attrs = dict(
        title="jaxwheel SlippingWheel trajectory",
        jaxwheel_version=__version__,
        created=datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        status_message=Status(int(traj.status)).message,
        parameters=json.dumps(flat_parameters(wheel)),
        config=config_text or "",
    )
    return Table(data, coords, attrs)


def to_dataset(traj: Trajectory, wheel: SlippingWheel, *, config_text: str | None = None):
    """An xarray Dataset of one unbatched trajectory with units and full metadata (`wheel_table`)."""
    return wheel_table(traj, wheel, config_text=config_text).dataset()


def write_netcdf(table, path: str | Path) -> Path:
    """Write a `Table` (or an xarray Dataset) to NetCDF (to a temporary name, then renamed: never
    half a file, and no temporary left behind when the write or the rename fails).

    A table is written by netCDF4 (the netCDF-C library) itself: xarray's writer imports xarray
    (about 1 s) and, to ask for a dask scheduler, dask; h5netcdf spends milliseconds per variable
    looking up its dimension scales through h5py (docs/performance.md)."""
    path = Path(path)
    with atomic_path(path) as tmp:
        if isinstance(table, Table):
            _write_table(table, tmp)
        else:
            table.to_netcdf(tmp, engine="h5netcdf")
    return path


def _write_table(table: Table, path) -> None:
    import netCDF4

    items = {**table.coords, **table.variables}
    sizes: dict[str, int] = {}
    for dims, values, _ in items.values():
        sizes.update(zip(dims, np.shape(values)))
    with netCDF4.Dataset(path, "w", format="NETCDF4") as f:
        for dim, size in sizes.items():
            f.createDimension(dim, size)
        for name, (dims, values, attrs) in items.items():
            values = np.asarray(values)
            if values.dtype.kind == "U":  # text: variable-length strings, as xarray writes them
                var = f.createVariable(name, str, dims)
                var[...] = values.astype(object)
            else:
                if values.dtype == np.bool_:  # NetCDF has no boolean type; xarray reads it back as int8
                    values = values.astype(np.int8)
                var = f.createVariable(name, values.dtype, dims)
                var[...] = values
            var.setncatts(attrs)
        f.setncatts(table.attrs)


def save_trajectory(
    path: str | Path, traj: Trajectory, wheel: SlippingWheel, *, config_text: str | None = None
) -> Path:
    """Write one wheel's trajectory as a NetCDF file."""
    return write_netcdf(wheel_table(traj, wheel, config_text=config_text), path)


def load_trajectory(path: str | Path):
    """Read a trajectory written by `save_trajectory` (loaded into memory): an xarray Dataset."""
    import xarray as xr

    with xr.open_dataset(path, engine="h5netcdf") as ds:
        return ds.load()


# ----------------------------------------------------------------------------- vehicles

_XYZ = {"r", "v", "accel", "omega", "omega_body", "angles"}


def vehicle_table(traj, wheel_names, *, config_text: str | None = None) -> Table:
    """The `Table` of one unbatched vehicle trajectory: dims time, wheel, and xyz / quat / row, col."""
    from .. import __version__
    from ..vehicle.simulate import OUTPUTS as VEHICLE_OUTPUTS

    data: dict[str, tuple] = {}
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
        data[name] = (dims, v, {})
    for name in ("status", "t_end", "num_steps", "num_accepted_steps"):
        data[name] = ((), np.asarray(getattr(traj, name)), {})
    for name in ("liftoff_impulse", "liftoff_time"):
        data[name] = (("wheel",), np.asarray(getattr(traj, name)), {})
    coords: dict[str, tuple] = {
        "time": (("time",), np.asarray(traj.ts), {}),
        "wheel": (("wheel",), np.array(list(wheel_names)), {}),
    }
    attrs = dict(jaxwheel_version=__version__, model="vehicle", status_message=traj.messages(tuple(wheel_names))[0])
    if config_text is not None:
        attrs["config"] = config_text
    return Table(data, coords, attrs)


def vehicle_dataset(traj, wheel_names, *, config_text: str | None = None):
    """An xarray Dataset of one unbatched vehicle trajectory (`vehicle_table`)."""
    return vehicle_table(traj, wheel_names, config_text=config_text).dataset()


def save_vehicle_trajectory(path, traj, wheel_names, *, config_text=None) -> Path:
    """Write one vehicle's trajectory as a NetCDF file."""
    return write_netcdf(vehicle_table(traj, wheel_names, config_text=config_text), path)

"""Opening stored results and picking members of a sweep (xarray only: no matplotlib, no simulator).

A sweep store keeps its cases along one flat `case` dimension, every swept parameter a
coordinate along it (`jaxwheel.sweep.store`). `select_members` picks cases by a swept
parameter's value (nearest) as well as by a dimension's coordinate, so a member or a slice of
the sweep is named the way the sweep TOML names it: `{"joint.mu_S": 0.3}`.
"""

import json
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np


def load_result(
    path: str | Path,
    select: Mapping[str, object] | None = None,
    variables: Sequence[str] | None = None,
    *,
    notes: list | None = None,
):
    """Open a stored trajectory or sweep as an xarray Dataset (loaded into memory).

    `.nc` (and other files) are read as NetCDF with h5netcdf, a `.zarr` folder with
    zarr (if installed). `select` picks members of a sweep (`select_members`: a swept
    parameter or a dimension, nearest value), before anything is read; `variables`
    reads only those (with the coordinates). `notes`, a list, receives one line per
    selection saying which value was used. Errors are `ValueError`s naming the file.
    """
    import xarray as xr

    path = Path(path)
    if not path.exists():
        raise ValueError(f"{path}: no such file")
    try:  # opened lazily: a sweep member is selected before anything is read
        if path.suffix == ".zarr" or (path.is_dir() and ((path / ".zgroup").exists() or (path / "zarr.json").exists())):
            # no dask: selecting members and loading them needs none, and importing it costs a second
            ds = xr.open_zarr(path, consolidated=False, chunks=None)
            if str(ds.attrs.get("format", "")).startswith("jaxwheel-sweep"):
                # a jaxwheel sweep store: open_sweep drops the cases of unfinished chunks
                from ..storage.zarr import open_sweep

                ds.close()
                ds = open_sweep(path, chunks=None)
        elif path.is_dir():
            raise ValueError("a folder that is not a zarr store")
        else:
            ds = xr.open_dataset(path, engine="h5netcdf")
    except ImportError as e:
        raise ValueError(f"{path}: cannot read it: {e}") from None
    except (OSError, ValueError, TypeError) as e:
        raise ValueError(f"{path}: cannot read it as a NetCDF trajectory or sweep ({type(e).__name__}: {e})") from None
    try:
        out = select_members(ds, select, source=str(path), notes=notes) if select else ds
        if variables is not None:
            missing = [v for v in variables if v not in out.data_vars]
            if missing:
                raise ValueError(f"{path}: no variable {missing[0]!r}; variables: {sorted(out.data_vars)}")
            out = out[list(variables)]
        return out.load()
    finally:
        ds.close()


def swept_parameters(data) -> tuple[str, ...]:
    """The swept parameters of a sweep (Dataset or DataArray), in the order of the sweep TOML.

    A jaxwheel store lists them (`swept_parameters` attribute); for other data they are
    the numeric coordinates that are not dimension coordinates (e.g. `joint.mu_A` along `case`).
    Parameters a selection fixed are still listed (as scalar coordinates).
    """
    stored = json.loads(data.attrs.get("swept_parameters") or "[]")
    if stored:
        return tuple(n for n in stored if n in data.coords)
    return tuple(
        str(c)
        for c in data.coords
        if data[c].dims != (c,) and data[c].ndim <= 1 and np.issubdtype(data[c].dtype, np.number)
    )


def run_dimension(data, names: Sequence[str]) -> str | None:
    """The flat dimension the swept parameters `names` lie along (`case`), or None when
    the data is already a grid (one dimension per parameter) or nothing varies along one."""
    dims = {data[n].dims for n in names if data[n].ndim == 1 and data[n].dims != (n,)}
    return next(iter(dims))[0] if len(dims) == 1 else None


def select_members(ds, select: Mapping[str, object], *, source: str = "the data", notes: list | None = None):
    """`ds` reduced by `{name: value}`.

    A dimension with coordinates takes the nearest coordinate value, one without
    a position. A swept parameter along the flat `case` dimension keeps the cases
    whose value of it is the nearest to `value` (a grid sweep keeps a slice of the
    grid); when one case is left it becomes that member (no `case` dimension).
    Unknown names are errors listing the swept parameters and dimensions. `notes`,
    a list, receives one line per selection with the value used.
    """
    names = swept_parameters(ds)
    by_parameter = False
    for key, value in select.items():
        if key in ds.dims:
            if key in ds.indexes:
                try:
                    ds = ds.sel({key: value}, method="nearest")
                except (TypeError, ValueError, KeyError):
                    ds = ds.sel({key: value})
            else:
                ds = ds.isel({key: int(value)})
            if notes is not None and key in ds.coords and ds[key].ndim == 0:
                notes.append(
                    f"{key} = {ds[key].item()}" + ("" if ds[key].item() == value else f" (nearest to {value})")
                )
        elif key in names:
            try:
                v = float(value)
            except (TypeError, ValueError):
                raise ValueError(f"{source}: --select {key}={value!r}: a swept parameter takes a number") from None
            values = np.asarray(ds[key].values, float)
            levels = np.unique(values)
            near = levels[np.argmin(np.abs(levels - v))]
            if values.ndim == 1:
                keep = np.flatnonzero(values == near)
                ds = ds.isel({ds[key].dims[0]: keep})
                by_parameter = True
                got = f": {len(keep)} of {len(values)} cases"
            else:  # already one value (fixed by the sweep or an earlier selection)
                got = " (its only value here)"
            if notes is not None:
                span = f" (nearest to {v:g}; swept over {levels.min():.6g} .. {levels.max():.6g})" if near != v else ""
                notes.append(f"{key} = {near:.6g}{span}{got}")
        else:
            swept = f"swept parameters: {', '.join(names)}; " if names else ""
            raise ValueError(
                f"{source}: cannot select {key}={value}: not a swept parameter or dimension "
                f"({swept}dimensions: {', '.join(map(str, ds.dims))})"
            )
    run = run_dimension(ds, names) if by_parameter else None
    if run is not None and ds.sizes[run] == 1:
        ds = ds.isel({run: 0})  # one member: its trajectory has no case dimension
    return ds

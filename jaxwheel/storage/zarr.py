"""Reading sweep stores: `open_sweep` (masking unfinished chunks) and `to_grid`.

Nothing here imports the simulator: a store can be opened and plotted where only
xarray and zarr are installed. The store's layout is described in `jaxwheel.sweep.store`,
which writes it.
"""

import json
from pathlib import Path

import numpy as np
import xarray as xr

FORMAT = "jaxwheel-sweep-1"
"""The `format` attribute of a sweep store."""


def read_attrs(path: Path) -> dict:
    try:
        import zarr

        return dict(zarr.open_group(str(path), mode="r").attrs)
    except Exception as e:  # noqa: BLE001 - any failure means: not one of our stores
        raise ValueError(f"{path}: not a jaxwheel sweep store ({e})") from None


def completed_chunks(path: Path) -> np.ndarray:
    """Boolean per chunk: written completely."""
    import zarr

    return np.asarray(zarr.open_array(str(path), path="chunk_complete", mode="r")[:]) == 1


def open_sweep(path: str | Path, *, complete_only: bool = True, chunks="auto") -> xr.Dataset:
    """Open a sweep store lazily. With complete_only, cases of unfinished chunks are dropped.
    `chunks` as `xarray.open_zarr`: None reads lazily without dask (a reader that only selects and loads)."""
    path = Path(path)
    read_attrs(path)
    ds = xr.open_zarr(path, consolidated=False, chunks=chunks)
    if complete_only:
        done = completed_chunks(path)
        if not done.all():
            c = int(ds.attrs["chunk_size"])
            keep = np.repeat(done, c)[: ds.sizes["case"]]
            ds = ds.isel(case=np.flatnonzero(keep))
    return ds


def to_grid(ds: xr.Dataset) -> xr.Dataset:
    """A grid sweep with one dimension per swept parameter instead of `case`."""
    axes = [a[0] for a in json.loads(ds.attrs.get("grid_axes", "[]"))]
    if not axes:
        raise ValueError("to_grid: not a pure grid sweep (random or table cases); use the case dimension")
    return ds.drop_vars("case").set_index(case=axes).unstack("case")

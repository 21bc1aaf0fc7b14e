"""The on-disk sweep store: one zarr group (through xarray), written chunk by chunk.

Layout. Cases lie along one flat `case` dimension; every swept parameter is a
coordinate along it (`joint.mu_A`, `initial.vx`, ...), and a grid sweep's axes
are listed in the attrs (`to_grid` reshapes to one dimension per parameter).
A flat dimension keeps chunked writing, resume and sharding the same for grids,
random samples and tables: sweep chunk i is the case range
[i * chunk_size, (i + 1) * chunk_size), which is exactly zarr chunk i of every
variable, so each chunk is an independent region write and concurrent writers
(threads, Dask workers, shards) never touch the same file.

Visibility. The store is created up front with all coordinates and metadata and
no data. A chunk is written as a region, then its flag in `chunk_complete`
(one zarr chunk per flag) is set last: a chunk whose flag is unset counts as
not written (a killed writer leaves at most such a chunk) and is redone on
resume. Readers should use `jaxwheel.storage.zarr.open_sweep`, which masks incomplete chunks.
"""

import json
import os
import shutil
import uuid
import warnings
from pathlib import Path

import numpy as np
import xarray as xr

from .. import parameters
from ..status import VehicleStatus, status_codes
from ..storage.netcdf import variable_dims
from ..storage.zarr import FORMAT, read_attrs
from ..trajectory import VARIABLES
from .spec import SweepSpec

_INT_METRICS = ("status", "num_steps")


def _extra(name: str) -> tuple[int, ...]:
    """Trailing core shape of a Trajectory variable."""
    vectors = {
        "angles",
        "der_angles",
        "r_road_0",
        "f_wheel_0",
        "e_axis_0",
        "delta_0",
        "e_n_0",
        "e_lat_0",
        "e_long_0",
        "e_s_0",
        "v_0",
        "w_0",
        "vContact_0",
        "aux",
    }
    return (3, 3) if name == "R" else (3,) if name in vectors else ()


def bytes_per_case(spec: SweepSpec) -> int:
    """Uncompressed bytes one case takes in the store."""
    n_t = spec.base.ts.size
    traj = sum(n_t * int(np.prod(_extra(v))) for v in spec.trajectories)
    metrics = sum(4 if _per_wheel(spec, m) else 1 for m in spec.metrics)
    return 8 * (metrics + traj + len(spec.names))


def _per_wheel(spec: SweepSpec, metric: str) -> bool:
    """A vehicle metric with one value per wheel (a `wheel` dimension in the store)."""
    info = spec.metric_catalogue[metric]
    return len(info) > 2 and info[2]


def _attrs(spec: SweepSpec) -> dict:
    from .. import __version__

    cfg = spec.base
    return dict(
        title="jaxwheel parameter sweep",
        format=FORMAT,
        jaxwheel_version=__version__,
        description=cfg.description,
        config=spec.source,
        config_file=spec.where,
        fingerprint=spec.fingerprint,
        swept_parameters=json.dumps(list(spec.names)),
        grid_axes=json.dumps([list(a) for a in spec.grid_axes]),
        base_parameters=json.dumps(
            parameters.flat_parameters(cfg.wheel) if spec.kind == "wheel" else _plain(spec.base_tables)
        ),
        sweep_kind=spec.kind,
        base_initial=json.dumps({k: np.asarray(v).tolist() for k, v in cfg.initial.items()}),
        rtol=cfg.rtol,
        atol=cfg.atol,
        max_steps=cfg.max_steps,
        n_cases=spec.n_cases,
        chunk_size=spec.chunk_size,
        n_chunks=spec.n_chunks,
        batch_size=spec.batch_size,
        sorted_by_expected_cost=int(spec.sort and spec.kind == "wheel"),
        status_codes=json.dumps(status_codes(VehicleStatus) if spec.kind == "vehicle" else status_codes()),
    )


def _plain(tables):
    """TOML tables as JSON-able values (NumPy arrays as lists)."""
    if isinstance(tables, dict):
        return {k: _plain(v) for k, v in tables.items()}
    if isinstance(tables, (list, tuple, np.ndarray)):
        return [_plain(v) for v in tables]
    return tables.item() if isinstance(tables, np.generic) else tables


def template(spec: SweepSpec) -> xr.Dataset:
    """The store's layout: coordinates and metadata, data as lazy (never computed) dask arrays."""
    import dask.array as da

    n, c = spec.n_cases, spec.chunk_size
    coords = {
        "case": ("case", np.arange(n, dtype=np.int64), {"long_name": "case number (C order over the grid axes)"}),
        "time": ("time", np.asarray(spec.base.ts), {"units": "s", "long_name": "output time"}),
    }
    for j, name in enumerate(spec.names):
        coords[name] = ("case", spec.cases[:, j], {"units": spec.unit(name), "long_name": f"swept parameter {name}"})
    data = {}
    for name in spec.metrics:
        dtype = np.int32 if name in _INT_METRICS else np.float64
        unit, long_name = spec.metric_catalogue[name][:2]
        if _per_wheel(spec, name):
            data[name] = xr.Variable(
                ("case", "wheel"), da.zeros((n, 4), dtype=dtype, chunks=(c, 4)), {"units": unit, "long_name": long_name}
            )
        else:
            data[name] = xr.Variable(
                ("case",), da.zeros((n,), dtype=dtype, chunks=c), {"units": unit, "long_name": long_name}
            )
    for name in spec.trajectories:
        extra = _extra(name)
        dims = ("case", "time") + variable_dims(name, len(extra))
        shape = (n, spec.base.ts.size) + extra
        unit, long_name = VARIABLES[name]
        data[name] = xr.Variable(
            dims, da.zeros(shape, chunks=(c,) + shape[1:]), {"units": unit, "long_name": long_name}
        )
    data["chunk_complete"] = xr.Variable(
        ("chunk",),
        da.zeros((spec.n_chunks,), dtype=np.int8, chunks=1),
        {"long_name": "1 once every case of the chunk is written (set last)"},
    )
    if any(_per_wheel(spec, m) for m in spec.metrics):
        coords["wheel"] = (
            "wheel",
            np.array(["FL", "FR", "RL", "RR"], dtype=object),
            {"long_name": "front-left, front-right, rear-left, rear-right"},
        )
    if any(_extra(t) for t in spec.trajectories):
        coords.update(component=np.array(["x", "y", "z"], dtype=object), angle=[1, 2, 3], row=[1, 2, 3], col=[1, 2, 3])
    ds = xr.Dataset(data, coords=coords, attrs=_attrs(spec))
    return ds


def _encoding(ds: xr.Dataset) -> dict:
    enc = {}
    for name, v in ds.data_vars.items():
        if np.issubdtype(v.dtype, np.floating):
            enc[name] = {"fill_value": np.nan}
        if name == "chunk_complete":
            enc[name] = {"chunks": (1,)}
    return enc


def check_writable(path: Path, need_bytes: int) -> None:
    """Fail early, with a clear message, when the output cannot be written or will not fit."""
    parent = path.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
        probe = parent / f".jaxwheel-write-test-{uuid.uuid4().hex}"
        probe.write_bytes(b"x")
        probe.unlink()
    except OSError as e:
        raise ValueError(f"output directory {parent}: not writable ({e.strerror})") from None
    free = shutil.disk_usage(parent).free
    if need_bytes > free:
        raise ValueError(
            f"{path}: the sweep needs about {need_bytes / 1e9:.3g} GB (uncompressed) but only "
            f"{free / 1e9:.3g} GB are free at {parent}; keep fewer trajectories, or write elsewhere "
            "(--output-dir)"
        )


def create_store(spec: SweepSpec, path: Path, *, resume: bool = False, overwrite: bool = False) -> Path:
    """Create (or, with resume, reopen and check) the store for `spec` at `path`."""
    path = Path(path)
    if path.exists():
        if resume:
            attrs = read_attrs(path)
            if attrs.get("fingerprint") != spec.fingerprint:
                raise ValueError(
                    f"{path}: --resume: the store was written for a different sweep definition "
                    f"(fingerprint {attrs.get('fingerprint')!r}, this config {spec.fingerprint!r}); "
                    "use --overwrite to start again, or another [output] name"
                )
            return path
        if not overwrite:
            raise ValueError(f"{path}: exists; use --resume to continue it or --overwrite to replace it")
        shutil.rmtree(path)
    check_writable(path, bytes_per_case(spec) * spec.n_cases)
    ds = template(spec)
    tmp = path.with_name(f"{path.name}.creating-{uuid.uuid4().hex[:8]}")
    # Consolidated metadata (the layout in one document) lets `xarray.open_zarr(path)` open the store
    # without its warning that it has none. The layout never changes after this (chunks are written into
    # existing arrays), so it stays true; zarr-python warns that Zarr 3 has no spec for it yet.
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Consolidated metadata is currently not part")
        ds.to_zarr(tmp, mode="w-", compute=False, encoding=_encoding(ds), consolidated=True, zarr_format=3)
    os.replace(tmp, path)  # the store appears complete (layout + coordinates) or not at all
    return path


def write_chunk(spec: SweepSpec, path: Path, i: int, out: dict) -> None:
    """Write chunk i's outputs (NumPy, cut to the chunk's true size) as one region, then flag it."""
    import zarr

    sl = spec.chunk_slice(i)
    group = zarr.open_group(str(path), mode="r+")
    for key, value in out.items():
        name = key.removeprefix("traj/")
        group[name][sl] = value
    group["chunk_complete"][i] = 1  # last: the chunk becomes visible


def copy_chunk(spec: SweepSpec, src: Path, dst: Path, i: int) -> None:
    """Copy chunk i of store `src` into store `dst` (for merging shards)."""
    import zarr

    sl = spec.chunk_slice(i)
    g = zarr.open_group(str(src), mode="r")
    out = {name: g[name][sl] for name in list(spec.metrics) + list(spec.trajectories)}
    write_chunk(spec, dst, i, out)

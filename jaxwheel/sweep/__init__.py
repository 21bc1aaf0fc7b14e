"""Parameter sweeps: chunked, resumable, on every CPU core, on a Dask cluster or as shards.

    spec = load_sweep("configs/sweep_braking.toml")   # validated, nothing compiled
    result = run_sweep(spec)                          # local: every CPU device
    ds = open_sweep(result.store)                     # xarray view of the store

Modules: `spec` (the parsed sweep and its TOML reader),
`metrics` (the catalogue and its computation), `chunk` (solving one chunk),
`store` (writing the zarr store; `jaxwheel.storage.zarr` reads it) and `runner`
(local, Dask and sharded runs, merging).
"""

from typing import TYPE_CHECKING

from .._lazy import attach

if TYPE_CHECKING:
    from ..storage.zarr import open_sweep as open_sweep
    from ..storage.zarr import to_grid as to_grid
    from .metrics import METRICS as METRICS
    from .runner import SweepResult as SweepResult
    from .runner import merge_shards as merge_shards
    from .runner import run_sweep as run_sweep
    from .runner import shard_store_path as shard_store_path
    from .spec import SweepSpec as SweepSpec
    from .spec import load_sweep as load_sweep
    from .spec import parse_sweep as parse_sweep

_API = {
    "spec": ("SweepSpec", "load_sweep", "parse_sweep"),
    ".storage.zarr": ("open_sweep", "to_grid"),
    "metrics": ("METRICS",),
    "runner": ("SweepResult", "merge_shards", "run_sweep", "shard_store_path"),
}
"""module -> its public names, imported on first use: `jaxwheel simulate` takes the metrics module
without xarray, zarr or dask (the store's modules)."""

__getattr__, __dir__, __all__ = attach(__name__, _API)

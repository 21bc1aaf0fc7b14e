"""Results on disk: NetCDF trajectories of a wheel or a vehicle, and zarr sweep stores.

- `netcdf`: `save_trajectory` / `to_dataset` / `load_trajectory` (one wheel),
  `save_vehicle_trajectory` / `vehicle_dataset` (one vehicle).
- `zarr`: `open_sweep`, `to_grid`, `completed_chunks` (readers; `jaxwheel.sweep.store` writes).
"""

from .._lazy import attach

_API = {
    "netcdf": ("load_trajectory", "save_trajectory", "save_vehicle_trajectory", "to_dataset", "vehicle_dataset"),
    "zarr": ("open_sweep", "to_grid"),
}
"""module -> its public names, imported on first use: opening a sweep store imports no simulator."""

__getattr__, __dir__, __all__ = attach(__name__, _API)

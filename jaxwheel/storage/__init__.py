"""Results on disk: NetCDF trajectories of a wheel or a vehicle, and zarr sweep stores.

- `netcdf`: `save_trajectory` / `to_dataset` / `load_trajectory` (one wheel),
  `save_vehicle_trajectory` / `vehicle_dataset` (one vehicle).
- `zarr`: `open_sweep`, `to_grid`, `completed_chunks` (readers; `jaxwheel.sweep.store` writes).
"""

from .netcdf import load_trajectory as load_trajectory
from .netcdf import save_trajectory as save_trajectory
from .netcdf import save_vehicle_trajectory as save_vehicle_trajectory
from .netcdf import to_dataset as to_dataset
from .netcdf import vehicle_dataset as vehicle_dataset
from .zarr import open_sweep as open_sweep
from .zarr import to_grid as to_grid

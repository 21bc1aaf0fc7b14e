"""The one TOML front door: every config section of every command.

- `toml`: reading, --set overrides, unknown-key errors (with the nearest names), number checks.
- `road`: the one [road] parser (every road type, one spelling each).
- `simulation`: a single wheel's config (`load_config`, `SimulationConfig`).
- `vehicle`: a car's or a quarter car's config (`load_vehicle_config`, `VehicleConfig`).
The sweep sections ([sweep], [outputs]) are read by `jaxwheel.sweep.spec` on these helpers (the sweep
depends on config, never the reverse).

- `fit`: a fit config (`load_fit_config`, `FitConfig`; `jaxwheel fit`), on the same helpers.
"""

from .road import parse_road as parse_road
from .road import road_keys as road_keys
from .simulation import SCHEMA as SCHEMA
from .simulation import SOLVERS as SOLVERS
from .simulation import SimulationConfig as SimulationConfig
from .simulation import check_value as check_value
from .simulation import load_config as load_config
from .simulation import parse_config as parse_config
from .vehicle import VehicleConfig as VehicleConfig
from .vehicle import is_vehicle_config as is_vehicle_config
from .vehicle import load_vehicle_config as load_vehicle_config
from .vehicle import parse_vehicle_config as parse_vehicle_config

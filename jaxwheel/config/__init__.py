"""The one TOML front door: every config section of every command.

- `schema`: every command's sections and keys, and the checks that need no JAX (`check`: what
  each command runs first, so that a config error comes back before JAX starts).
- `toml`: reading, --set overrides, unknown-key errors (with the nearest names), number checks.
- `road`: the one [road] parser (every road type, one spelling each).
- `simulation`: a single wheel's config (`load_config`, `SimulationConfig`).
- `vehicle`: a car's or a quarter car's config (`load_vehicle_config`, `VehicleConfig`).
- `fit`: a fit config (`load_fit_config`, `FitConfig`; `jaxwheel fit`), on the same helpers.

The sweep sections ([sweep], [output]) are read by `jaxwheel.sweep.spec` on these helpers (the sweep
depends on config, never the reverse).

The names below are imported on first use, so `jaxwheel.config.schema` and `jaxwheel.config.toml`
can be read without JAX.
"""

from .._lazy import attach

_API = {
    "road": ("parse_road", "road_keys"),
    "simulation": ("SCHEMA", "SOLVERS", "SimulationConfig", "check_value", "load_config", "parse_config"),
    "vehicle": ("VehicleConfig", "is_vehicle_config", "load_vehicle_config", "parse_vehicle_config"),
}

__getattr__, __dir__, __all__ = attach(__name__, _API)

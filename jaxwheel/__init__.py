"""jaxwheel: the SlipWheelJoint of Multibody.jl as a differentiable, jit-compiled reduced ODE.

The public API is the table below: each name and the module it lives in. Names are
imported on first use (PEP 562), so `import jaxwheel` and `jaxwheel --help` import no
JAX; `from jaxwheel import simulate`, `jaxwheel.simulate` and `dir(jaxwheel)` work as
if every name were imported here.
"""

import importlib.metadata

from ._lazy import attach

_API = {
    "compilation_cache": ("use_compilation_cache",),
    "friction": ("limit_S_triple",),
    "road": ("AbstractRoad", "BumpRoad", "FlatRoad", "HeightMapRoad", "InclinedRoad", "OscillatingRoad",
             "SplitMuRoad"),
    "rolling": ("RollingTrajectory", "RollingWheel", "simulate_rolling"),
    "status": ("Status",),
    "trajectory": ("Trajectory",),
    "simulate": ("simulate", "simulate_batch"),
    "solver": ("UnrolledTsit5",),
    "state": ("WheelState", "initial_state"),
    "torque": ("AbstractTorque", "ConstantTorque", "FunctionTorque", "PiecewiseLinearTorque"),
    "vehicle": ("Chassis", "Corner", "QuarterCar", "QuarterCarState", "Suspension", "Vehicle", "VehicleState",
                "VehicleStatus", "VehicleTrajectory", "simulate_vehicle", "simulate_vehicle_batch",
                "vehicle_initial_state", "vehicle_joint"),
    "wheel": ("SlippingWheel", "SlipWheelJoint", "WheelBody"),
    "vehicle.control": ("ABS", "AbstractController", "Chain", "PathDriver", "YawControl"),
}
"""module -> the public names it defines (or, for `vehicle`, re-exports)."""

__getattr__, __dir__, __all__ = attach(__name__, _API)

try:
    __version__ = importlib.metadata.version("jaxwheel")
except importlib.metadata.PackageNotFoundError:  # running from a source tree
    __version__ = "0.0.0+unknown"

"""jaxwheel: the SlipWheelJoint of Multibody.jl as a differentiable, jit-compiled reduced ODE.

The public API is the table below: each name and the module it lives in. Names are
imported on first use (PEP 562), so `import jaxwheel` and `jaxwheel --help` import no
JAX; `from jaxwheel import simulate`, `jaxwheel.simulate` and `dir(jaxwheel)` work as
if every name were imported here.
"""

import importlib
import importlib.metadata
import sys
import types

_API = {
    "friction": ("limit_S_triple",),
    "road": ("AbstractRoad", "BumpRoad", "FlatRoad", "HeightMapRoad", "InclinedRoad", "OscillatingRoad",
             "SplitMuRoad"),
    "rolling": ("RollingTrajectory", "RollingWheel", "simulate_rolling"),
    "status": ("Status",),
    "trajectory": ("Trajectory",),
    "simulate": ("simulate", "simulate_batch"),
    "state": ("WheelState", "initial_state"),
    "torque": ("AbstractTorque", "ConstantTorque", "FunctionTorque", "PiecewiseLinearTorque"),
    "vehicle": ("Chassis", "Corner", "QuarterCar", "QuarterCarState", "Suspension", "Vehicle", "VehicleState",
                "VehicleStatus", "VehicleTrajectory", "simulate_vehicle", "simulate_vehicle_batch",
                "vehicle_initial_state", "vehicle_joint"),
    "wheel": ("SlippingWheel", "SlipWheelJoint", "WheelBody"),
}
"""module -> the public names it defines (or, for `vehicle`, re-exports)."""

_MODULE_OF = {name: module for module, names in _API.items() for name in names}

__all__ = tuple(_MODULE_OF)

try:
    __version__ = importlib.metadata.version("jaxwheel")
except importlib.metadata.PackageNotFoundError:  # running from a source tree
    __version__ = "0.0.0+unknown"


def __getattr__(name):
    module = _MODULE_OF.get(name)
    if module is not None:
        value = getattr(importlib.import_module(f".{module}", __name__), name)
        globals()[name] = value  # the next lookup is a plain attribute
        return value
    if not name.startswith("_"):  # a subpackage used as an attribute: jaxwheel.sweep.load_sweep(...)
        try:
            return importlib.import_module(f".{name}", __name__)
        except ModuleNotFoundError as e:
            if e.name != f"{__name__}.{name}":
                raise
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))


class _Package(types.ModuleType):
    """`jaxwheel.simulate` is the function even after the submodule `jaxwheel/simulate.py` is imported.

    Importing a submodule sets it as an attribute of its package; for a public
    name that a module of the same name defines, that would hide the name.
    """

    def __setattr__(self, name, value):
        if isinstance(value, types.ModuleType) and name in _MODULE_OF:
            return  # the submodule stays in sys.modules; the attribute stays the public name
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package

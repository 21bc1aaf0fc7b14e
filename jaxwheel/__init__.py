"""jaxwheel: the SlipWheelJoint of Multibody.jl as a differentiable, jit-compiled reduced ODE.

The public API is the table below: each name and the module it lives in. Names are
imported on first use (PEP 562), so `import jaxwheel` and `jaxwheel --help` import no
JAX; `from jaxwheel import simulate`, `jaxwheel.simulate` and `dir(jaxwheel)` work as
if every name were imported here. Type checkers and editors see the same names through the
`TYPE_CHECKING` block below (tests/test_api.py keeps it equal to `_API`), and `py.typed` marks
the package as typed.
"""

import importlib.metadata
from typing import TYPE_CHECKING

from ._lazy import attach

_API = {
    "compilation_cache": ("use_compilation_cache",),
    "friction": ("limit_S_triple",),
    "road": ("AbstractRoad", "BumpRoad", "FlatRoad", "HeightMapRoad", "InclinedRoad", "OscillatingRoad", "SplitMuRoad"),
    "rolling": ("RollingTrajectory", "RollingWheel", "simulate_rolling"),
    "runtime": ("cpu_runtime", "use_fast_cpu_runtime"),
    "status": ("Status",),
    "trajectory": ("Trajectory",),
    "simulate": ("simulate", "simulate_batch"),
    "solver": ("UnrolledTsit5",),
    "stages": ("stage",),
    "state": ("WheelState", "initial_state"),
    "torque": ("AbstractTorque", "ConstantTorque", "FunctionTorque", "PiecewiseLinearTorque"),
    "vehicle": (
        "Chassis",
        "Corner",
        "QuarterCar",
        "QuarterCarState",
        "Suspension",
        "Vehicle",
        "VehicleState",
        "VehicleStatus",
        "VehicleTrajectory",
        "simulate_vehicle",
        "simulate_vehicle_batch",
        "vehicle_initial_state",
        "vehicle_joint",
    ),
    "wheel": ("SlippingWheel", "SlipWheelJoint", "WheelBody"),
    "tire.base": ("AbstractSlipLaw", "ContactSlip", "SlipResponse"),
    "tire.magic_formula": ("MagicFormula",),
    "tire.transient": ("SlipRelaxation",),
    "tire.triple_s": ("TripleS",),
    "vehicle.control": ("ABS", "AbstractController", "Chain", "PathDriver", "YawControl"),
}
"""module -> the public names it defines (or, for `vehicle`, re-exports)."""

if TYPE_CHECKING:  # what type checkers and editors see: the same names, imported eagerly
    from .compilation_cache import use_compilation_cache as use_compilation_cache
    from .friction import limit_S_triple as limit_S_triple
    from .road import AbstractRoad as AbstractRoad
    from .road import BumpRoad as BumpRoad
    from .road import FlatRoad as FlatRoad
    from .road import HeightMapRoad as HeightMapRoad
    from .road import InclinedRoad as InclinedRoad
    from .road import OscillatingRoad as OscillatingRoad
    from .road import SplitMuRoad as SplitMuRoad
    from .rolling import RollingTrajectory as RollingTrajectory
    from .rolling import RollingWheel as RollingWheel
    from .rolling import simulate_rolling as simulate_rolling
    from .runtime import cpu_runtime as cpu_runtime
    from .runtime import use_fast_cpu_runtime as use_fast_cpu_runtime
    from .status import Status as Status
    from .trajectory import Trajectory as Trajectory
    from .simulate import simulate as simulate
    from .simulate import simulate_batch as simulate_batch
    from .solver import UnrolledTsit5 as UnrolledTsit5
    from .stages import stage as stage
    from .state import WheelState as WheelState
    from .state import initial_state as initial_state
    from .tire.base import AbstractSlipLaw as AbstractSlipLaw
    from .tire.base import ContactSlip as ContactSlip
    from .tire.base import SlipResponse as SlipResponse
    from .tire.magic_formula import MagicFormula as MagicFormula
    from .tire.transient import SlipRelaxation as SlipRelaxation
    from .tire.triple_s import TripleS as TripleS
    from .torque import AbstractTorque as AbstractTorque
    from .torque import ConstantTorque as ConstantTorque
    from .torque import FunctionTorque as FunctionTorque
    from .torque import PiecewiseLinearTorque as PiecewiseLinearTorque
    from .vehicle import Chassis as Chassis
    from .vehicle import Corner as Corner
    from .vehicle import QuarterCar as QuarterCar
    from .vehicle import QuarterCarState as QuarterCarState
    from .vehicle import Suspension as Suspension
    from .vehicle import Vehicle as Vehicle
    from .vehicle import VehicleState as VehicleState
    from .vehicle import VehicleStatus as VehicleStatus
    from .vehicle import VehicleTrajectory as VehicleTrajectory
    from .vehicle import simulate_vehicle as simulate_vehicle
    from .vehicle import simulate_vehicle_batch as simulate_vehicle_batch
    from .vehicle import vehicle_initial_state as vehicle_initial_state
    from .vehicle import vehicle_joint as vehicle_joint
    from .wheel import SlippingWheel as SlippingWheel
    from .wheel import SlipWheelJoint as SlipWheelJoint
    from .wheel import WheelBody as WheelBody
    from .vehicle.control import ABS as ABS
    from .vehicle.control import AbstractController as AbstractController
    from .vehicle.control import Chain as Chain
    from .vehicle.control import PathDriver as PathDriver
    from .vehicle.control import YawControl as YawControl
else:  # at run time each name is imported on first use
    __getattr__, __dir__, __all__ = attach(__name__, _API)

try:
    __version__ = importlib.metadata.version("jaxwheel")
except importlib.metadata.PackageNotFoundError:  # running from a source tree
    __version__ = "0.0.0+unknown"

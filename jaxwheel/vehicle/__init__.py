"""Vehicles: SlipWheelJoints on axles (angular_state = false) on suspended, free-floating bodies.

Modules, one idea each:

- `axle`: the spec's relations for a wheel on an axle with elastic contact.
- `kane`: equations of motion in generalized speeds from velocity maps, by autodiff.
- `model`: the interface a vehicle model implements (its kinematics).
- `parts`: Chassis, Suspension, Corner parameter modules.
- `car`: the four-wheel `Vehicle`; `quarter`: the `QuarterCar`.
- `dynamics`: the reduced ODE and every wheel's spec variables.
- `control`: controllers (ABS, yaw-rate control, a path-following driver) on the inputs.
- `state`: static-equilibrium initial states.
- `simulate`: `simulate_vehicle`, `VehicleTrajectory`, `VehicleStatus`.
- (TOML configs of vehicles: `jaxwheel.config.vehicle`; files and plots: `jaxwheel.storage`, `jaxwheel.viz`.)
"""

from .car import Vehicle as Vehicle
from .car import VehicleState as VehicleState
from .parts import Chassis as Chassis
from .parts import Corner as Corner
from .parts import Suspension as Suspension
from .parts import vehicle_joint as vehicle_joint
from .quarter import QuarterCar as QuarterCar
from .quarter import QuarterCarState as QuarterCarState
from ..status import VehicleStatus as VehicleStatus
from .simulate import VehicleTrajectory as VehicleTrajectory
from .simulate import simulate_vehicle as simulate_vehicle
from .simulate import simulate_vehicle_batch as simulate_vehicle_batch
from .state import vehicle_initial_state as vehicle_initial_state
from .control import ABS as ABS
from .control import AbstractController as AbstractController
from .control import Chain as Chain
from .control import PathDriver as PathDriver
from .control import YawControl as YawControl

"""The interface every vehicle model implements: its kinematics, in generalized coordinates.

A model is a frozen `eqx.Module` (its parameters) with methods that describe the
mechanism to `jaxwheel.vehicle.dynamics`:

- generalized coordinates q (positions, a quaternion, joint coordinates) and
  speeds u, with q' = `q_dot(q, u)`;
- `velocities(q, u, t)`: linear and angular velocity of every rigid body (affine
  in u; `t` for prescribed motions such as steering);
- `bodies(q, t)`, `body_positions(q, t)`: mass properties and mass centres;
- `wheel_frames(q, t)`: centre and frame_a z axis of every wheel (the wheels
  are the second body group);
- `generalized_forces(q, u, t)`: forces acting along the joint coordinates
  (springs, dampers, drive and brake torques); gravity and the tires are added
  by the dynamics.

The dynamics turns this into the reduced ODE (Kane's method, `kane`) and every
wheel's spec variables (`axle`).
"""

import abc
from typing import ClassVar

import equinox as eqx

from ..road import AbstractRoad


class AbstractVehicle(eqx.Module):
    """Rigid bodies on joints with SlipWheelJoints on axles, on a road, in gravity g along -y."""

    road: eqx.AbstractVar[AbstractRoad]
    g: eqx.AbstractVar[object]

    state_type: ClassVar[type]
    """The state module this model packs (`VehicleState`, `QuarterCarState`)."""
    n_q: ClassVar[int]
    """Number of generalized coordinates."""
    n_u: ClassVar[int]
    """Number of generalized speeds."""
    n_wheels: ClassVar[int]
    """Number of wheels; the wheels are the second body group."""
    wheel_names: ClassVar[tuple[str, ...]]
    """A short name per wheel (for messages)."""

    @abc.abstractmethod
    def wheel_joints(self):
        """The wheels' SlipWheelJoints stacked into one, numeric fields of shape (n_wheels,)."""

    @abc.abstractmethod
    def q_dot(self, q, u):
        """dq/dt as an array of shape (n_q,)."""

    @abc.abstractmethod
    def velocities(self, q, u, t) -> tuple:
        """((v, w) of the sprung body, (v, w) of the wheels): mass-centre velocities and angular
        velocities, world frame; the wheels' components have shape (n_wheels,)."""

    @abc.abstractmethod
    def bodies(self, q, t) -> tuple:
        """A `kane.Body` per body group (sprung body, wheels)."""

    @abc.abstractmethod
    def body_positions(self, q, t) -> tuple:
        """Mass centres of the groups, world frame [m]."""

    @abc.abstractmethod
    def wheel_frames(self, q, t) -> tuple:
        """(r_0, e_axis_0): the wheels' centres (frame_a origins) and frame_a z axes."""

    @abc.abstractmethod
    def generalized_forces(self, q, u, t, sensors=None):
        """Forces along the generalized speeds from springs, dampers and axle torques, shape (n_u,);
        `sensors`: what `controller_sensors` returned (a controller's view of the state), or None."""

    @abc.abstractmethod
    def axle_torque(self, q, u, t, sensors=None):
        """Torque on each wheel about its axle from drive and brake, shape (n_wheels,) [N*m]; the wheels'
        spin rates are the last n_wheels generalized speeds."""

    @abc.abstractmethod
    def spin_inertia(self):
        """Each wheel's moment of inertia about its axle, shape (n_wheels,) [kg*m^2]."""

    def prepare(self) -> "AbstractVehicle":
        """The model as its vector field evaluates it: parameters that every method reads arranged once
        (a `Vehicle` stacks its corners); numerically the same model. Default: itself."""
        return self

    def controller_sensors(self, q, u, t, v_w, w_w, e_axis, cp):
        """What the model's controller sees, built from the vector field's own wheel quantities (wheel
        velocities, axes and contact points), so they are not computed twice; None without a controller."""
        return None

    @abc.abstractmethod
    def spring_energy(self, q):
        """Potential energy stored in the suspension springs [J]."""

    @abc.abstractmethod
    def observe(self, q, u, t, sensors=None) -> dict:
        """Model-specific outputs (chassis pose and twist, joint coordinates, inputs) at one instant."""

    @abc.abstractmethod
    def chassis_acceleration(self, u_dot):
        """World-frame acceleration of the sprung mass centre from u' [m/s^2]."""

    @abc.abstractmethod
    def pack(self, state):
        """(q, u) of a state module as one flat array of size n_q + n_u."""

    @abc.abstractmethod
    def jump_times(self):
        """Breakpoints of the input tables (for the step-size controller), or None."""

    @abc.abstractmethod
    def valid(self):
        """Traceable scalar bool: every parameter bound holds."""

    @abc.abstractmethod
    def check(self) -> None:
        """Raise ValueError for any concrete parameter out of range (every batch element)."""

"""Outcome codes of a solve: one table with readable messages, and the mapping from diffrax's results.

`Status` is the table of the free wheel. `VehicleStatus` extends it (as optimistix's
RESULTS extends lineax's): the same codes, read for a vehicle where they differ, and
every other message taken from `Status`.
"""

import enum

import diffrax
import jax.numpy as jnp

from ._types import Array, Int


class Status(enum.IntEnum):
    """Outcome of one trajectory."""

    success = 0
    """Integrated to the last time."""
    max_steps_reached = 1
    """The solver needed more than max_steps steps; the trajectory ends early."""
    negative_normal_force = 2
    """Rigid contact: f_n < 0 at some time, so the wheel would lift off and the
    model is invalid from then on (the spec's warning). Integrated to the end."""
    wheel_lying_flat = 3
    """|e_n_0 . e_axis_0| reached 0.99, the spec's assert; integration stopped there."""
    invalid_parameters = 4
    """A parameter or initial value is out of range or not finite; nothing integrated."""
    solver_failed = 5
    """Any other failure of the ODE solver."""

    @property
    def message(self) -> str:
        return _MESSAGES[self]

    def __str__(self) -> str:  # print(traj.result) shows Status.success, not the bare code 0
        return f"{type(self).__name__}.{self.name}"


_MESSAGES = {
    Status.success: "success",
    Status.max_steps_reached: "max_steps reached before the final time",
    Status.negative_normal_force: "normal force f_n became negative: the wheel would lift off (model invalid)",
    Status.wheel_lying_flat: "wheel lies nearly on the ground (|e_n . e_axis| >= 0.99); integration stopped",
    Status.invalid_parameters: "invalid parameters or initial state; not integrated",
    Status.solver_failed: "the ODE solver failed",
}


class VehicleStatus(enum.IntEnum):
    """Outcome of one vehicle trajectory: the codes of `Status`, code 2 read as a wheel lifting off."""

    success = Status.success
    """Integrated to the last time, every wheel in contact throughout."""
    max_steps_reached = Status.max_steps_reached
    """The solver needed more than max_steps steps; the trajectory ends early."""
    wheel_lifted_off = Status.negative_normal_force
    """Integrated to the end, but some wheel lost contact (f_n = 0) at some time: see
    `liftoff_time` and `liftoff_impulse` for which wheel and when. Elastic contact
    handles this (the wheel flies and lands again); it is reported because the
    spec's joint is meant for wheels that stay on the road."""
    wheel_lying_flat = Status.wheel_lying_flat
    """|e_n_0 . e_axis_0| reached 0.99 at some wheel (the car rolled over), the spec's assert;
    integration stopped there."""
    invalid_parameters = Status.invalid_parameters
    """A parameter or initial value is out of range or not finite; nothing integrated."""
    solver_failed = Status.solver_failed
    """Any other failure of the ODE solver."""

    @property
    def message(self) -> str:
        return _VEHICLE_MESSAGES.get(self, Status(self).message)

    __str__ = Status.__str__


_VEHICLE_MESSAGES = {
    VehicleStatus.wheel_lifted_off: "a wheel lost contact with the road (f_n = 0)",
    VehicleStatus.wheel_lying_flat: "a wheel lies nearly on the ground (|e_n . e_axis| >= 0.99); integration stopped",
}
"""Where a vehicle's reading of a code differs from the wheel's; the rest is `Status`'s table."""


def status_codes(table=Status) -> dict[str, int]:
    """{name: code} of a status table (stored with results)."""
    return {s.name: int(s) for s in table}


def solve_status(result, *, lying_flat, contact_lost, valid) -> Int[Array, ""]:
    """The status code of one solve from diffrax's `result`, in `Status` numbering
    (which `VehicleStatus` shares: code 2 is its wheel_lifted_off).

    `lying_flat`: the flatness event stopped the solve; `contact_lost`: f_n went
    negative (rigid contact) or a wheel left the road; `valid`: the inputs passed
    the parameter checks.
    """
    ok, out_of_steps = diffrax.RESULTS.successful, diffrax.RESULTS.max_steps_reached
    status = jnp.where(
        result == ok, Status.success, jnp.where(result == out_of_steps, Status.max_steps_reached, Status.solver_failed)
    )
    status = jnp.where((result == diffrax.RESULTS.event_occurred) & lying_flat, Status.wheel_lying_flat, status)
    status = jnp.where((status == Status.success) & contact_lost, Status.negative_normal_force, status)
    return jnp.where(valid, status, Status.invalid_parameters).astype(jnp.int32)

"""Applied axle torque tau(t) about the wheel's spin axis e_axis_0.

Positive tau accelerates the spin about +e_axis_0 (frame_a's +z). With the spec's
signs, an upright wheel rolling toward +x spins about -z, so a drive torque on it
is negative and a brake torque positive. The torque acts on the wheel; its
reaction, -tau about e_axis_0, acts on whatever holds the axle (not modelled for
a free wheel), and the trajectory reports tau at every output time.
"""

import abc
from collections.abc import Callable

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ._types import Array, ArrayLike, Float
from ._validation import as_real as _real, is_concrete


class AbstractTorque(eqx.Module):
    """An axle torque as a function of time [N*m]."""

    @abc.abstractmethod
    def __call__(self, t) -> Float[Array, ""]:
        """The torque at time t [s]."""

    def jump_times(self):
        """Times where the torque has a kink or a jump (given to the step-size controller), or None."""
        return None


class ConstantTorque(AbstractTorque):
    """A constant axle torque."""

    value: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Torque about e_axis_0 [N*m]."""

    def __check_init__(self):
        if is_concrete(self.value) and not np.all(np.isfinite(np.asarray(self.value))):
            raise ValueError(f"ConstantTorque.value = {np.asarray(self.value).tolist()}: must be finite")

    def __call__(self, t):
        return self.value


class PiecewiseLinearTorque(AbstractTorque):
    """A torque table, linear between the points and constant outside them."""

    times: Float[ArrayLike, "*b n"] = eqx.field(converter=_real)
    """Strictly increasing table times [s]."""
    values: Float[ArrayLike, "*b n"] = eqx.field(converter=_real)
    """Torque at the table times [N*m]."""

    def __check_init__(self):
        if not (is_concrete(self.times) and is_concrete(self.values)):
            return
        t, v = np.asarray(self.times), np.asarray(self.values)
        if t.ndim < 1 or t.shape[-1] < 2 or t.shape != v.shape:
            raise ValueError(
                f"PiecewiseLinearTorque: times {t.shape} and values {v.shape} must have the same shape "
                "with at least 2 points"
            )
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(v))):
            raise ValueError("PiecewiseLinearTorque: times and values must be finite")
        if not np.all(np.diff(t, axis=-1) > 0):
            raise ValueError(f"PiecewiseLinearTorque.times = {t.tolist()}: must be strictly increasing")

    def __call__(self, t):
        return jnp.interp(t, self.times, self.values)

    def jump_times(self):
        return self.times


class FunctionTorque(AbstractTorque):
    """tau = fn(t) for any traceable Python function of time.

    The function is static: changing it recompiles, and its closed-over values
    cannot be swept or differentiated (use the other torques for that).
    """

    fn: Callable = eqx.field(static=True)
    """t [s] -> torque [N*m]."""

    def __call__(self, t):
        return jnp.asarray(self.fn(t), dtype=float)


def parse_torque(table: dict, where: str) -> AbstractTorque:
    """A torque from a config's [tau] table: `value = ...` or `times = [...]`, `values = [...]`."""
    keys = set(table)
    if keys <= {"value"}:
        return ConstantTorque(table.get("value", 0.0))
    if keys == {"times", "values"}:
        return PiecewiseLinearTorque(table["times"], table["values"])
    raise ValueError(
        f"{where}: [tau] takes either 'value' (a constant torque, N*m) or both 'times' and "
        f"'values' (a piecewise-linear table), got {sorted(keys)}"
    )

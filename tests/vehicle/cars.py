"""Vehicles shared by the tests of jaxwheel.vehicle: the car, its states and the quarter-car shaker.

Every car test uses one model structure (flat road, constant inputs given as JAX
arrays), so one compiled solver serves them all; the quarter car has its own.
The fixtures are imported by the test modules that use them.
"""

from pathlib import Path

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest

import jaxwheel as jw
from jaxwheel.road import OscillatingRoad


def A(x):
    """A strongly typed float64 JAX array (weakly typed values would retrace the solver)."""
    return jnp.asarray(x, dtype=jnp.float64)


N = 201
CONFIGS = Path(__file__).resolve().parents[1] / "configs"
G = 9.80665
M_S, M_U, L, A_CG = 1400.0, 40.0, 2.6, 1.1  # Vehicle.from_geometry defaults
B_CG = L - A_CG


def C(v):
    return jw.ConstantTorque(A(float(v)))


def make_car(**kw):
    """A car whose inputs are all constant torques holding JAX arrays (one solver structure)."""
    return jw.Vehicle.from_geometry(drive=[C(0) for _ in range(4)], brake=[C(0) for _ in range(4)], steering=C(0), **kw)


def with_inputs(car, drive=(0, 0, 0, 0), steer=0.0):
    return eqx.tree_at(
        lambda c: tuple(k.drive.value for k in c.corners) + (c.steering.value,),
        car,
        tuple(A(float(d)) for d in drive) + (A(float(steer)),),
    )


@pytest.fixture(scope="module")
def car():
    return make_car()


@pytest.fixture(scope="module")
def rest(car):
    return jw.vehicle_initial_state(car)


@pytest.fixture(scope="module")
def rolling(car):
    return jw.vehicle_initial_state(car, speed=10.0)


def static_loads():
    """Closed-form wheel loads: the sprung weight split by the mass centre's position, plus each wheel."""
    front = M_S * G * B_CG / L / 2 + M_U * G
    rear = M_S * G * A_CG / L / 2 + M_U * G
    return np.array([front, front, rear, rear])


def shaker(amplitude, frequency):
    return jw.QuarterCar(road=OscillatingRoad(amplitude=A(amplitude), frequency=A(frequency)))


def linear_response(qc, amplitude, frequency):
    """Complex amplitudes (Z_s, Z_u) of the sprung mass and the wheel centre for road = amplitude sin(w t)."""
    w = 2 * np.pi * frequency
    ms, mu = float(qc.sprung_mass), float(qc.wheel.m)
    k, c = float(qc.suspension.stiffness), float(qc.suspension.damping)
    kt, ct = float(qc.joint.c_z), float(qc.joint.d_z)
    K = np.array(
        [
            [k + 1j * c * w - ms * w * w, -(k + 1j * c * w)],
            [-(k + 1j * c * w), k + 1j * c * w + kt + 1j * ct * w - mu * w * w],
        ]
    )
    zs, zu = np.linalg.solve(K, np.array([0.0, (kt + 1j * ct * w) * amplitude]))
    return zs, zu, w


def steady_state(qc, amplitude, frequency):
    """Static equilibrium plus the linear steady-state motion at t = 0 (so there is no transient)."""
    s0 = jw.vehicle_initial_state(qc)
    zs, zu, w = linear_response(qc, amplitude, frequency)
    return s0, jw.QuarterCarState(
        y=s0.y + zs.imag,
        travel=s0.travel + (zs - zu).imag,
        spin_angle=0.0,
        vy=w * zs.real,
        travel_rate=w * (zs - zu).real,
        spin_rate=0.0,
    )

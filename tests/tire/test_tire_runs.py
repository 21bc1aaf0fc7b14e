"""Wheels and cars with the Magic Formula: the runs differentiate right with respect to its coefficients."""

import jax
import jax.numpy as jnp
import pytest

import jaxwheel as jw
from jaxwheel.tire.magic_formula import MagicFormula

A = lambda v: jnp.asarray(v, dtype=jnp.float64)
C = lambda v: jw.ConstantTorque(A(v))


def wheel_run(pkx1, pky1):
    """A 1 kg elastic wheel braked and skewed at 6 m/s: its final speed along x and z."""
    law = MagicFormula(FNOMIN=A(10.0), PKX1=pkx1, PKY1=pky1)
    wheel = jw.SlippingWheel(joint=jw.SlipWheelJoint(elastic_contact=True, law=law), tau=C(0.4))
    s0 = jw.initial_state(wheel, y="static", der_angles=(0.0, 19.0, 0.0), vx=0.6, vz=-6.0)
    tr = jw.simulate(wheel, s0, jnp.linspace(0.0, 0.2, 3))
    return jnp.stack([tr.v_0[-1, 0], tr.v_0[-1, 2]])


def car_run(pdy1, pky1):
    """A steered car at 15 m/s: yaw rate and chassis lateral velocity after 0.4 s."""
    law = MagicFormula(PDY1=pdy1, PKY1=pky1)
    car = jw.Vehicle.from_geometry(
        joint=jw.vehicle_joint(law=law), drive=[C(0.0)] * 4, brake=[C(0.0)] * 4, steering=C(0.04)
    )
    s0 = jw.vehicle_initial_state(car, speed=15.0)
    tr = jw.simulate_vehicle(car, s0, jnp.linspace(0.0, 0.4, 3))
    return jnp.stack([tr.f_lat[-1, 0], tr.f_lat[-1, 2]])


# the car's reverse-mode solve compiles for about 2.5 minutes: slow
@pytest.mark.parametrize(
    "run, x0",
    [(wheel_run, (20.0, -15.0)), pytest.param(car_run, (0.9, -15.0), marks=pytest.mark.slow)],
    ids=["wheel", "car"],
)
def test_run_gradients_match_finite_differences(run, x0):
    weights = A((1.0, 0.5))
    loss = lambda x: run(x[0], x[1]) @ weights
    f = jax.jit(loss)
    x0 = A(x0)
    g = jax.jit(jax.grad(loss))(x0)
    for i in range(2):
        h = 1e-6 * abs(float(x0[i]))
        e = jnp.zeros(2).at[i].set(h)
        fd = (f(x0 + e) - f(x0 - e)) / (2 * h)
        assert abs(float(g[i] * x0[i])) > 1e-3  # a real sensitivity: > 1 mm/s or 1 N per 100 % change
        assert float(g[i]) == pytest.approx(float(fd), rel=2e-4)

"""The quarter car (jaxwheel.vehicle.quarter) against the linear 2-DOF model: transfer function and lift-off."""

import jax.numpy as jnp
import numpy as np
import pytest

import jaxwheel as jw

from cars import N, linear_response, shaker, steady_state


@pytest.mark.parametrize("frequency", [1.2, 9.0])  # near the body and the wheel-hop resonances
def test_quarter_car_matches_the_linear_transfer_function(frequency):
    amplitude = 1e-3
    qc = shaker(amplitude, frequency)
    s0, s1 = steady_state(qc, amplitude, frequency)
    ts = jnp.linspace(0, 3, N)
    tr = jw.simulate_vehicle(qc, s1, ts, rtol=1e-10, atol=1e-12)
    assert tr.messages() == ["success"] and float(tr.f_n.min()) > 0.5 * float(tr.f_n.max())  # never near lift-off
    zs, zu, w = linear_response(qc, amplitude, frequency)
    t = np.asarray(ts)
    body = float(s0.y) + np.imag(zs * np.exp(1j * w * t))
    wheel = float(s0.y - s0.travel) + np.imag(zu * np.exp(1j * w * t))
    assert np.abs(np.asarray(tr.r[:, 1]) - body).max() < 1e-8 * abs(zs)
    assert np.abs(np.asarray(tr.r_0[:, 0, 1]) - wheel).max() < 1e-8 * abs(zu)
    # and the amplitude ratio is the classic 2-DOF one (body resonance ~1.2 Hz, isolation at 9 Hz)
    assert (abs(zs) / amplitude > 2.0) if frequency < 2 else (abs(zs) / amplitude < 0.15)


def test_quarter_car_liftoff_time_matches_the_linear_prediction():
    amplitude, frequency = 0.03, 9.0
    qc = shaker(amplitude, frequency)
    s0, s1 = steady_state(qc, amplitude, frequency)
    zs, zu, w = linear_response(qc, amplitude, frequency)
    kt, ct = float(qc.joint.c_z), float(qc.joint.d_z)
    pen0 = float(qc.joint.radius) - float(s0.y - s0.travel)
    # tire force of the linear motion: c_z pen + d_z der(pen), pen = pen0 + road - wheel
    t = np.linspace(0, 0.3, 300001)
    z = (amplitude - zu) * np.exp(1j * w * t)
    tension = kt * (pen0 + z.imag) + ct * w * z.real
    t_star = t[np.argmax(tension < 0)]
    ts = jnp.linspace(0, 0.3, N)
    tr = jw.simulate_vehicle(qc, s1, ts, rtol=1e-10, atol=1e-12)
    assert int(tr.status) == jw.VehicleStatus.wheel_lifted_off
    k = int(np.searchsorted(np.asarray(ts), t_star))  # first output time after the lift-off
    assert float(tr.liftoff_time[0]) == float(ts[k])
    assert (
        tr.messages(("wheel",))[0] == f"a wheel lost contact with the road (f_n = 0): wheel at t = {float(ts[k]):.4g} s"
    )

"""Transient slip on a whole car (`simulate_vehicle`, issue 34): a step steer at 20 m/s with the front wheels
turned by 0.02 rad from t = 0 is a step in the front tires' slip angle; with relaxation their lateral force
builds up as the first-order lag of time constant sigma_alpha / V, read from the car's own outputs, and very
short lengths approach the steady-state car.

The car runs on a Magic Formula 5.2 law (cheap to compile), one structure for every relaxed run (the lengths
are values, not structure): one compilation for the module's default tests.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxwheel as jw
from jaxwheel.tire.magic_formula import MagicFormula
from jaxwheel.tire.transient import SlipRelaxation

LAW = MagicFormula(FNOMIN=3500.0)
SPEED, STEER = 20.0, 0.02
TS = jnp.linspace(0.0, 0.06, 31)
LONG = SlipRelaxation(sigma_kappa=0.3, sigma_alpha=0.5)  # sigma_alpha / V = 25 ms
SHORT = (0.02, 0.01)  # sigma / V = 1 and 0.5 ms


def car(relaxation):
    c = lambda v: jw.ConstantTorque(jnp.asarray(v, dtype=jnp.float64))
    joint = jw.vehicle_joint(law=LAW, relaxation=relaxation)
    return jw.Vehicle.from_geometry(joint=joint, drive=[c(0.0)] * 4, brake=[c(0.0)] * 4, steering=c(STEER))


def run(relaxation):
    model = car(relaxation)
    tr = jw.simulate_vehicle(model, jw.vehicle_initial_state(model, speed=SPEED), TS)
    assert tr.messages() == ["success"]
    return tr


@pytest.fixture(scope="module")
def runs():
    """The long lengths and the two short ones (one compiled program: the same structure)."""
    return {"long": run(LONG), **{s: run(SlipRelaxation(sigma_kappa=s, sigma_alpha=s)) for s in SHORT}}


def _steady_forces(tr, slip_long, slip_lat):
    """(f_long, f_lat) of the law at the given slip velocities [m/s], at each wheel's load, camber and speed
    (the car's own outputs): what the joint's law returns for them (f = -F, the TYDEX force on the tire)."""
    V = np.sum(np.asarray(tr.v_0) * np.asarray(tr.e_long_0), axis=-1)
    camber = np.arcsin(np.clip(-np.sum(np.asarray(tr.e_axis_0) * np.asarray(tr.e_n_0), axis=-1), -1, 1))
    kappa, alpha = -np.asarray(slip_long) / V, np.arctan(np.asarray(slip_lat) / V)
    Fx, Fy = jax.jit(lambda m, *a: m.forces(*a))(LAW, kappa, alpha, np.asarray(tr.f_n), camber, 1.0, V)
    return -np.asarray(Fx), -np.asarray(Fy)


def _lag(v_kin, V, sigma, substeps=200):
    """The first-order lag  d(lag)/dt = (V / sigma) (v_kin - lag),  lag(0) = 0, of sampled v_kin(t), V(t)
    (linear between the samples, exact exponential steps on a fine grid)."""
    t = np.asarray(TS)
    fine = np.linspace(t[0], t[-1], (t.size - 1) * substeps + 1)
    vk, Vf = np.interp(fine, t, v_kin), np.interp(fine, t, V)
    out, lag = [0.0], 0.0
    for i in range(1, fine.size):
        dt = fine[i] - fine[i - 1]
        a = np.exp(-0.5 * (Vf[i] + Vf[i - 1]) * dt / sigma)
        lag = a * lag + (1 - a) * 0.5 * (vk[i] + vk[i - 1])
        out.append(lag)
    return np.asarray(out)[::substeps]


def test_the_front_tires_lateral_force_lags_the_steering_step_by_sigma_over_v(runs):
    tr = runs["long"]
    # the step: the front wheels' kinematic slip velocity is -V sin(0.02) at once, the lagged one starts at 0
    v_kin, v_lag = np.asarray(tr.v_slip_lat), np.asarray(tr.v_slip_lat_lag)
    assert v_kin[0, 0] == pytest.approx(-SPEED * np.sin(STEER), rel=1e-3) and v_lag[0, 0] == 0.0
    assert np.all(np.asarray(tr.f_lat)[0] == 0.0) and np.all(np.asarray(tr.u_lat)[0] == 0.0)
    # the lagged slip velocity the law sees is the first-order lag of the kinematic one, time constant sigma / V
    V = np.sum(np.asarray(tr.v_0) * np.asarray(tr.e_long_0), axis=-1)
    for w in (0, 1):  # FL, FR
        want = _lag(v_kin[:, w], V[:, w], float(LONG.sigma_alpha))
        np.testing.assert_allclose(v_lag[:, w], want, rtol=2e-3, atol=1e-5)
    # one time constant after the step the lag has come 63 % of the way (the kinematic slip has moved 6 %)
    k = int(np.argmin(np.abs(np.asarray(TS) - float(LONG.sigma_alpha) / SPEED)))
    assert v_lag[k, 0] / v_kin[0, 0] == pytest.approx(1 - np.exp(-1), abs=0.04)
    # and the outputs agree with each other: lagged velocity = -V u_lat / sigma_alpha, and the force is the
    # law's at the lagged slip (the car's load, camber and speed)
    np.testing.assert_allclose(v_lag, -V * np.asarray(tr.u_lat) / float(LONG.sigma_alpha), rtol=1e-12, atol=1e-15)
    f_long, f_lat = _steady_forces(tr, tr.v_slip_long_lag, tr.v_slip_lat_lag)
    np.testing.assert_allclose(np.asarray(tr.f_lat), f_lat, rtol=1e-9, atol=1e-6)
    np.testing.assert_allclose(np.asarray(tr.f_long), f_long, rtol=1e-9, atol=1e-6)
    assert np.max(np.abs(f_lat[:, :2])) > 500.0  # the front tires corner: several hundred N


def test_short_lengths_approach_the_steady_state_law(runs):
    """With sigma / V of 1 and 0.5 ms the force is the steady law's at the kinematic slip of the moment, the
    gap O(sigma): it halves with the length."""
    gaps = []
    for s in SHORT:
        tr = runs[s]
        _, f_lat = _steady_forces(tr, tr.v_slip_long, tr.v_slip_lat)
        got = np.asarray(tr.f_lat)[5:, :2]  # after 10 ms: 10 and 20 time constants
        gaps.append(np.max(np.abs(got - f_lat[5:, :2])) / np.max(np.abs(f_lat[5:, :2])))
    assert gaps[1] < 0.6 * gaps[0] and gaps[1] < 0.01, gaps


@pytest.mark.slow  # a second car compilation (the structure without relaxation: about 45 s)
def test_short_lengths_approach_the_steady_state_run(runs):
    """Against the car without relaxation (its own run): the front lateral force and the yaw rate converge
    to the steady-state car's as the lengths shrink."""
    off = run(None)
    assert off.u_lat is not None and np.all(np.isnan(np.asarray(off.u_lat)))
    gaps = []
    for s in SHORT:
        tr = runs[s]
        df = np.max(np.abs(np.asarray(tr.f_lat)[5:, :2] - np.asarray(off.f_lat)[5:, :2]))
        gaps.append(df / np.max(np.abs(np.asarray(off.f_lat)[5:, :2])))
    assert gaps[1] < 0.6 * gaps[0] and gaps[1] < 0.01, gaps
    yaw = lambda tr: np.asarray(tr.omega_body)[:, 1]
    assert np.max(np.abs(yaw(runs[SHORT[1]]) - yaw(off))) < 0.6 * np.max(np.abs(yaw(runs[SHORT[0]]) - yaw(off)))
    # the long lengths lag behind it: less lateral force on the front tires at every time of the first time
    # constant (later the steady car has yawed into the turn and its front slip angle has fallen)
    k = int(np.argmin(np.abs(np.asarray(TS) - float(LONG.sigma_alpha) / SPEED)))
    assert np.all(np.abs(np.asarray(runs["long"].f_lat)[1 : k + 1, :2]) < np.abs(np.asarray(off.f_lat)[1 : k + 1, :2]))

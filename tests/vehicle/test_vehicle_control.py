"""Controllers on a car's inputs (jaxwheel.vehicle.control) and the stop-to-standstill solve.

Every controlled run uses one model structure (split-mu road, brake ramps, the chain
driver -> yaw control -> ABS; a controller is switched off by zero gains), so one
compiled `stop` serves them all; the pure time-input car is the second structure.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxwheel as jw
from jaxwheel.config.vehicle import parse_vehicle_config
from jaxwheel.road import SplitMuRoad
from jaxwheel.vehicle.stopping import stop

from pathlib import Path

from cars import G, A

PEDAL = (2000.0, 2000.0, 800.0, 800.0)  # N m at full pedal: enough to lock every wheel on dry road
CONFIGS = Path(__file__).resolve().parents[2] / "configs"
V0 = 20.0
T1 = 4.0


def ramp(level):
    return jw.PiecewiseLinearTorque(A([0.0, 0.2]), A([0.0, level]))


def base_car(pedal=1.0, ice=0.2):
    """The car of configs/car_abs_braking.toml's kind (tire mu_A 0.8, mu_S 0.6: the spec's defaults)."""
    return jw.Vehicle.from_geometry(
        brake=[ramp(pedal * p) for p in PEDAL],
        steering=jw.ConstantTorque(A(0.0)),
        road=SplitMuRoad(factor_low=A(1.0), factor_high=A(ice), boundary=A(0.0)),
    )


def controlled(
    pedal=1.0,
    ice=0.2,
    *,
    abs_=(0.1, 50.0, 0.0),
    yaw=(0.0, 0.0),
    driver=(10.0, 0.0),
    path=((0.0, 20.0, 50.0, 1000.0), (0.0, 0.0, 0.0, 0.0)),
):
    """The controlled structure; abs_ = (slip_target, sharpness, authority), yaw = (gain, release),
    driver = (preview, gain), path = (path_x, path_z)."""
    chain = jw.Chain(
        (
            jw.PathDriver(
                path_x=A(path[0]), path_z=A(path[1]), preview=A(driver[0]), gain=A(driver[1]), max_steer=A(0.3)
            ),
            jw.YawControl(
                gain=A(yaw[0]), release=A(yaw[1]), wheelbase=A(2.6), understeer_gradient=A(0.0), steer_ratio=A(1.0)
            ),
            jw.ABS(slip_target=A(abs_[0]), sharpness=A(abs_[1]), authority=A(abs_[2])),
        )
    )
    return eqx.tree_at(lambda m: m.controller, base_car(pedal, ice), chain, is_leaf=lambda x: x is None)


@pytest.fixture(scope="module")
def start():
    return jw.vehicle_initial_state(base_car(), speed=V0)


def run(car, s0, **kw):
    return stop(car, s0, T1, n_save=81, **kw)


MU_A, MU_S = 0.8, 0.6  # the spec's default tire; adhesion peak at slip 0.04, plateau from 0.12
TARGET = 0.05


@pytest.fixture(scope="module")
def dry(start):
    """Uniform dry road (factor 1 both sides): locked wheels (ABS authority 0), ABS near the adhesion peak,
    and the same locked stop with no controller at all."""
    locked = run(controlled(ice=1.0), start)
    with_abs = run(controlled(ice=1.0, abs_=(TARGET, 100.0, 1.0)), start)
    plain = run(base_car(ice=1.0), start)
    return locked, with_abs, plain


def test_zero_gain_is_the_time_input(dry):
    """Every controller with zero gain (ABS authority 0) reproduces the pure time inputs (a locked-wheel stop)."""
    zero, _, plain = dry
    assert bool(plain.stopped) and bool(zero.stopped)
    np.testing.assert_allclose(float(zero.distance), float(plain.distance), rtol=1e-12)
    np.testing.assert_allclose(float(zero.time), float(plain.time), rtol=1e-12)
    np.testing.assert_allclose(np.asarray(zero.slip_ratio), np.asarray(plain.slip_ratio), rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.asarray(zero.x), np.asarray(plain.x), rtol=1e-12, atol=1e-12)
    assert int(zero.num_steps) == int(plain.num_steps)


def test_locked_wheels_slide_at_mu_S(dry):
    locked = dry[0]
    s = np.asarray(locked.slip_ratio)
    moving = np.asarray(locked.speed) > 3.0
    late = np.asarray(locked.ts) > 0.5
    assert np.all(s[moving & late] > 0.9)  # locked (slip ratio 1, up to the brake's tanh creep)
    # sliding at mu_S from the middle of the ramp: v0 (0.1 s) + v0^2 / (2 mu_S g), within the ramp's slack
    ideal = V0 * 0.1 + V0**2 / (2 * MU_S * G)
    assert abs(float(locked.distance) - ideal) < 0.04 * ideal


def test_abs_holds_slip_and_stops_shorter(dry):
    locked, with_abs, _ = dry
    s = np.asarray(with_abs.slip_ratio)
    window = (np.asarray(with_abs.speed) > 3.0) & (np.asarray(with_abs.ts) > 0.4)
    assert window.sum() > 20
    assert np.all(np.abs(s[window] - TARGET) < 0.04), (s[window].min(axis=0), s[window].max(axis=0))  # every wheel
    # near the adhesion peak mu_A (slip 0.04) instead of the plateau mu_S: the stop is shorter by about
    # mu_S / mu_A, and never shorter than the mu_A bound v0^2 / (2 mu_A g)
    assert float(with_abs.distance) < 0.85 * float(locked.distance)
    assert float(with_abs.distance) > V0**2 / (2 * MU_A * G)


def test_yaw_control_on_split_mu(start):
    """ABS alone still yaws toward the dry side; the yaw controller cuts the yaw-rate error (ref 0)."""
    abs_only = run(controlled(abs_=(0.1, 50.0, 1.0)), start)
    stable = run(controlled(abs_=(0.1, 50.0, 1.0), yaw=(3000.0, 10.0)), start)
    rms = lambda r: float(np.sqrt(np.mean(np.asarray(r.yaw_rate) ** 2)))
    assert rms(stable) < 0.25 * rms(abs_only)
    assert np.max(np.abs(np.asarray(stable.heading))) < 0.25 * np.max(np.abs(np.asarray(abs_only.heading)))
    assert np.max(np.abs(np.asarray(abs_only.heading))) > np.radians(10)
    # the price: the dry side brakes less, so the stop is longer than on dry road, shorter than on ice
    assert V0**2 / (2 * G) < float(stable.distance) < V0**2 / (2 * 0.2 * G)


def test_driver_follows_straight_line():
    """No brakes: the preview driver pulls a car started 1 m off a straight line onto it."""
    s0 = jw.vehicle_initial_state(base_car(), z=1.0, speed=V0)
    line = run(controlled(pedal=0.0, ice=1.0, driver=(10.0, 0.02)), s0)
    z = np.asarray(line.z)
    assert not bool(line.stopped)
    assert abs(z[-1]) < 0.1 and np.max(np.abs(z)) <= 1.0 + 1e-6  # 10x closer after 80 m, never swings wider
    assert np.min(z) > -0.3  # overshoot below 30 %


def test_driver_changes_lane():
    lane = ((0.0, 20.0, 50.0, 1000.0), (0.0, 0.0, -3.5, -3.5))  # 3.5 m to the left over 30 m
    s0 = jw.vehicle_initial_state(base_car(), speed=V0)
    change = run(controlled(pedal=0.0, ice=1.0, driver=(10.0, 0.02), path=lane), s0)
    x, z = np.asarray(change.x), np.asarray(change.z)
    target = np.interp(x, lane[0], lane[1])
    assert x[-1] > 75.0
    # once the path is in the new lane, the car (1.8 m wide) stays inside it (3.5 m): |z - z_path| < 0.85 m
    assert np.max(np.abs(z - target)[x > 50.0]) < 0.85
    assert np.max(np.abs(z - target)) < 1.75  # and never further than half a lane from the path while changing
    assert z[-1] < -3.0


@pytest.mark.slow
def test_gradient_of_stopping_distance_matches_finite_difference(start):
    """d(stopping distance)/d(slip_target, sharpness) through the solve (reverse mode) vs central differences."""

    def distance(p):
        return run(controlled(ice=1.0, abs_=(p[0], p[1], A(1.0))), start).distance

    p = A([TARGET, 100.0])
    g = jax.grad(distance)(p)
    assert np.all(np.isfinite(np.asarray(g)))
    for i, h in ((0, 1e-3), (1, 0.5)):
        e = jnp.zeros(2).at[i].set(h)
        fd = (float(distance(p + e)) - float(distance(p - e))) / (2 * h)
        np.testing.assert_allclose(float(g[i]), fd, rtol=0.05, atol=1e-3 * abs(fd) + 1e-4)


# ------------------------------------------------------------------ bad input, before anything compiles
@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: jw.ABS(slip_target=1.5), "0 < slip_target < 1"),
        (lambda: jw.ABS(authority=-0.1), "0 <= authority <= 1"),
        (lambda: jw.ABS(sharpness=0.0), "sharpness > 0"),
        (lambda: jw.YawControl(gain=-1.0), "gain >= 0"),
        (lambda: jw.PathDriver(path_x=[0.0, 0.0], path_z=[0.0, 1.0]), "strictly increasing"),
        (lambda: jw.PathDriver(path_x=[0.0, 1.0], path_z=[0.0, 1.0], max_steer=0.0), "max_steer > 0"),
        (lambda: jw.Chain((jw.ABS(), "abs")), "tuple of controllers"),
        (lambda: jw.Vehicle.from_geometry(controller="abs"), "Vehicle.controller"),
    ],
)
def test_bad_controllers(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_config_controllers():
    text = (CONFIGS / "car_abs_braking.toml").read_text()
    cfg = parse_vehicle_config(text, "car_abs_braking.toml")
    names = [type(c).__name__ for c in cfg.model.controller.controllers]
    assert names == ["YawControl", "ABS"]
    assert float(cfg.model.controller.controllers[1].slip_target) == 0.1
    assert float(cfg.model.controller.controllers[0].wheelbase) == 2.6  # from [vehicle]
    for bad, match in (
        (
            "[controller.abs]\nslip_target = 1.2\n",
            r"car\.toml: \[controller\.abs\]: ABS: slip_target = 1\.2 violates 0 < slip_target < 1",
        ),
        ("[controller.abs]\ntarget = 0.1\n", r"unknown key 'target' in \[controller\.abs\]"),
        ("[controller.pid]\ngain = 1\n", r"unknown key 'pid' in \[controller\]"),
        ("[controller.driver]\ngain = 0.1\n", r"needs path_x and path_z"),
    ):
        head, tail = text.split("[controller.yaw]", 1)
        with pytest.raises(ValueError, match=match):
            parse_vehicle_config(head + bad + "\n[initial]" + tail.split("[initial]", 1)[1], "car.toml")

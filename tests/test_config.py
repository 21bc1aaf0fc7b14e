from pathlib import Path

import numpy as np
import pytest

import jaxwheel as jw
from jaxwheel.config import load_config, parse_config
from jaxwheel.config.vehicle import load_vehicle_config, parse_vehicle_config

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


def test_default_config_is_the_reference_scenario():
    cfg = load_config("configs/default.toml")
    w = cfg.wheel
    assert (float(w.joint.radius), float(w.body.m), float(w.body.I_axis), float(w.body.I_long)) == (
        0.3,
        2.0,
        0.06,
        0.12,
    )
    assert (float(w.joint.mu_A), float(w.joint.mu_S)) == (0.95, 0.5)
    assert cfg.initial == dict(x=0.2, z=0.2, angles=[0.0, 0.0, 0.0], der_angles=[0.0, 25.0, 0.1])
    assert cfg.ts[0] == 0.0 and cfg.ts[-1] == 3.0


def test_every_parameter_can_be_set():
    cfg = parse_config(
        """
        [joint]
        radius = 0.25
        width = 0.05
        c_z = 1e6
        d_z = 800
        vAdhesion_min = 0.02
        vSlide_min = 0.3
        sAdhesion = 0.05
        sSlide = 0.2
        mu_A = 1.1
        mu_S = 0.9
        v_small = 1e-6
        color = [0.1, 0.2, 0.3, 1.0]
        specular_coefficient = 0.5
        render = false
        elastic_contact = true
        sequence = [3, 1, 2]
        [body]
        m = 3.0
        I_axis = 0.1
        I_long = 0.07
        [world]
        g = 9.81
        n = [0.0, -1.0, 0.0]
        [initial]
        y = 0.24
        vy = 0.0
        """
    )
    j = cfg.wheel.joint
    assert j.elastic_contact and not j.render and j.sequence == (3, 1, 2)
    assert float(j.c_z) == 1e6 and float(j.v_small) == 1e-6
    np.testing.assert_allclose(j.color, [0.1, 0.2, 0.3, 1.0])
    assert float(cfg.wheel.g) == 9.81
    assert float(cfg.state0().r_0[1]) == 0.24


@pytest.mark.parametrize(
    "text, fragment",
    [
        ("[joint]\nmuA = 0.9", "unknown key 'muA' in \\[joint\\]; allowed: radius"),
        ("[wheel]\nm = 1", "unknown section \\[wheel\\]"),
        ("[joint]\nmu_A = 'high'", "mu_A = 'high': must be a number"),
        ("[joint]\nelastic_contact = 1", "elastic_contact = 1: must be true or false"),
        ("[joint]\nsequence = [2, 3]", "must be a list of 3 numbers"),
        ("[joint]\nmu_A = -1.0", "mu_A = -1.0 violates mu_A >= 0"),
        ("[body]\nI_axis = 1.0", "I_axis <= 2 \\* I_long"),
        ("[time]\nt1 = -1.0", "t1 = -1.0 must be > t0"),
        ("[initial]\ny = 0.5", "contradicts the rigid contact constraint"),
        ("[joint\nmu_A = 1", "not valid TOML"),
    ],
)
def test_config_errors_name_the_problem(text, fragment):
    with pytest.raises(ValueError, match=fragment):
        parse_config(text, "test.toml")


def test_overrides():
    cfg = load_config("configs/default.toml", {"joint.mu_A": 1.2, "time.t1": 1.0})
    assert float(cfg.wheel.joint.mu_A) == 1.2 and cfg.ts[-1] == 1.0


def test_torque_section():
    from jaxwheel.torque import ConstantTorque, PiecewiseLinearTorque

    cfg = parse_config("[tau]\nvalue = -0.5\n")
    assert isinstance(cfg.wheel.tau, ConstantTorque) and float(cfg.wheel.tau.value) == -0.5
    cfg = parse_config("[tau]\ntimes = [0.0, 1.0]\nvalues = [0.0, 5.0]\n")
    assert isinstance(cfg.wheel.tau, PiecewiseLinearTorque) and float(cfg.wheel.tau(0.5)) == 2.5
    assert isinstance(parse_config("").wheel.tau, ConstantTorque)
    with pytest.raises(ValueError, match="takes either 'value'"):
        parse_config("[tau]\nvalue = 1.0\ntimes = [0.0, 1.0]\n")
    with pytest.raises(ValueError, match="strictly increasing"):
        parse_config("[tau]\ntimes = [1.0, 0.0]\nvalues = [0.0, 5.0]\n")


def test_solver_method():
    from jaxwheel.config import parse_config

    import diffrax

    from jaxwheel.solver import UnrolledTsit5, named_solver

    assert isinstance(named_solver(parse_config('[solver]\nmethod = "kvaerno5"\n').solver()), diffrax.Kvaerno5)
    assert isinstance(named_solver(parse_config('[solver]\nmethod = "stiff"\n').solver()), diffrax.Kvaerno5)
    assert isinstance(named_solver(parse_config('[solver]\nmethod = "unrolled_tsit5"\n').solver()), UnrolledTsit5)
    assert isinstance(named_solver(parse_config("").solver()), diffrax.Tsit5)
    assert parse_config('[solver]\nmethod = "auto"\n').solver() == "auto"
    with pytest.raises(
        ValueError,
        match=r"\[solver\] method = 'rk4': must be one of 'tsit5', 'unrolled_tsit5', 'stiff', 'kvaerno5', 'auto'",
    ):
        parse_config('[solver]\nmethod = "rk4"\n')


def test_one_road_parser_for_wheel_and_vehicle(tmp_path):
    from jaxwheel.config import parse_road, parse_vehicle_config
    from jaxwheel.road import HeightMapRoad, InclinedRoad

    # one spelling ("incline"); the vehicle configs' old "inclined" is an alias with the same road
    a = parse_road({"type": "incline", "angle": 0.1}, "x.toml")
    b = parse_road({"type": "inclined", "angle": 0.1}, "x.toml")
    assert isinstance(a, InclinedRoad) and isinstance(b, InclinedRoad) and float(a.angle) == float(b.angle) == 0.1
    # vehicle configs read the same [road], height maps included
    cfg = parse_vehicle_config(
        '[quarter_car]\n[road]\ntype = "height_map"\nheights = [[0.0, 0.0], [0.01, 0.01]]\ndx = 1.0\n'
    )
    assert isinstance(cfg.model.road, HeightMapRoad) and float(cfg.model.road.dx) == 1.0
    with pytest.raises(ValueError, match=r"\[road\] type = None: must be one of 'flat', 'incline'"):
        parse_vehicle_config("[quarter_car]\n[road]\namplitude = 0.1\n")
    with pytest.raises(ValueError, match=r"unknown key 'amplitud' in \[road\] \(type = 'bumps'\)"):
        parse_road({"type": "bumps", "amplitud": 0.1}, "x.toml")


def test_unknown_keys_suggest_the_nearest():
    with pytest.raises(ValueError, match=r"unknown key 'muA' in \[joint\]; allowed: .*\(did you mean 'mu_A'"):
        parse_config("[joint]\nmuA = 0.9", "test.toml")


def test_vehicle_config_errors_name_file_and_key(tmp_path):
    with pytest.raises(ValueError, match=r"<config>: unknown key 'stiff' in \[vehicle\]"):
        parse_vehicle_config("[vehicle]\nstiff = 1.0\n")
    with pytest.raises(ValueError, match=r"exactly one of \[vehicle\]"):
        parse_vehicle_config("[tire]\nmu_A = 1.0\n")
    with pytest.raises(ValueError, match=r"\[road\] type = 'ice'"):
        parse_vehicle_config('[vehicle]\n[road]\ntype = "ice"\n')
    with pytest.raises(ValueError, match=r"\[vehicle\] stiffness = 1.0: must be a list of 2 numbers"):
        parse_vehicle_config("[vehicle]\nstiffness = 1.0\n")
    with pytest.raises(ValueError, match=r"<config>: .*ackermann = 1.2 violates 0 <= ackermann <= 1"):
        parse_vehicle_config("[vehicle]\nackermann = 1.2\n")
    with pytest.raises(ValueError, match=r"<config>: .*bump_clearance = -0.1 violates bump_clearance >= 0"):
        parse_vehicle_config("[vehicle]\nbump_clearance = -0.1\n")


def test_vehicle_config_sets_the_chassis_parts():
    default = parse_vehicle_config("[vehicle]\n").model
    assert float(default.ackermann) == 0.0 and np.all(np.asarray(default.anti_roll) == 0)
    assert all(float(c.suspension.stop_stiffness) == 0.0 for c in default.corners)
    car = parse_vehicle_config(
        "[vehicle]\ntrack_front = 1.5\ntrack_rear = 1.6\nroll_stiffness = [45000.0, 25600.0]\n"
        "ackermann = 0.8\nbump_clearance = 0.06\nstop_stiffness = 1e5\n"
    ).model
    np.testing.assert_allclose(np.asarray(car.anti_roll), [45000.0 / 1.5**2, 25600.0 / 1.6**2], rtol=1e-15)  # [N/m]
    assert float(car.ackermann) == 0.8
    assert {float(c.suspension.bump_clearance) for c in car.corners} == {0.06}
    assert {float(c.suspension.stop_stiffness) for c in car.corners} == {1e5}


@pytest.mark.parametrize("name", ["quarter_car_shaker", "car_step_steer", "car_split_mu_braking"])
def test_shipped_vehicle_configs_load(name):
    cfg = load_vehicle_config(CONFIGS / f"{name}.toml")
    assert isinstance(cfg.model, jw.QuarterCar if name.startswith("quarter") else jw.Vehicle)
    assert cfg.ts[0] == 0.0 and cfg.ts[-1] > 1.0

"""Cars on Magic Formula tires: a law per axle, and load sensitivity making the front bar understeer."""

import sys
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest

import jaxwheel as jw
from jaxwheel.tire.magic_formula import MagicFormula, from_tir

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "experiments"))

from car_anti_roll_mf import car, understeer  # noqa: E402


def test_a_law_per_axle():
    front, rear = MagicFormula(PKY1=-16.0), MagicFormula(PKY1=-12.0)
    model = jw.Vehicle.from_geometry(joint=(jw.vehicle_joint(law=front), jw.vehicle_joint(law=rear)))
    np.testing.assert_array_equal(np.asarray(model.wheel_joints().law.PKY1), [-16.0, -16.0, -12.0, -12.0])
    with pytest.raises(ValueError, match=r"the front tires' law \(MagicFormula\) and the rear's \(NoneType\) differ"):
        jw.Vehicle.from_geometry(joint=(jw.vehicle_joint(law=front), jw.vehicle_joint()))


def test_front_roll_stiffness_understeers_in_the_linear_range_with_load_sensitive_tires():
    # 10 m/s, 0.03 rad, a_y 1.1 m/s^2: the spec's tire gives the same yaw rate with the bar at either end
    # (docs/vehicles.md: 3e-5); with MF's falling friction and saturating cornering stiffness the axle
    # with the stiffer bar loses cornering force, so moving the bar forward raises the understeer gradient
    # (experiments/car_anti_roll_mf.py: +0.081 mrad/(m/s^2) from rear to front)
    law = from_tir(ROOT / "configs" / "tires" / "passenger_mf52.tir")
    K = {}
    for name, bars in (("front", (60000.0, 0.0)), ("rear", (0.0, 60000.0))):
        model = car(law, bars, 0.03)
        tr = jw.simulate_vehicle(model, jw.vehicle_initial_state(model, speed=10.0), jnp.linspace(0.0, 3.0, 4))
        assert tr.messages() == ["success"]
        K[name] = understeer(tr, 0.03)[0]
    assert K["front"] - K["rear"] > 5e-5
    assert 0.5e-3 < K["rear"] < K["front"] < 2e-3  # a slightly understeering car either way


def test_vehicle_sweeps_name_the_law_coefficients():
    import tomllib

    from jaxwheel.config.vehicle import vehicle_config_from_tables
    from jaxwheel.sweep import vehicle as sv

    assert sv.registry()["tire.PDY1"][0] == "1" and sv.registry()["tire.FNOMIN"][0] == "N"
    tables = tomllib.loads((ROOT / "configs" / "car_step_steer.toml").read_text())
    with pytest.raises(ValueError, match=r"tire.PDY1 can be swept only when the base config's \[tire\] law has it"):
        sv.check_names(("tire.PDY1",), tables, "car.toml")
    tables["tire"] = {**tables.get("tire", {}), "law": "magic_formula", "tir": "tires/passenger_mf52.tir"}
    sv.check_names(("tire.PDY1", "tire.mu_A"), tables, "car.toml")
    sv.set_value(tables, "tire.PDY1", 0.95)
    cfg = vehicle_config_from_tables(tables, "car.toml", ROOT / "configs")
    assert all(float(c.joint.law.PDY1) == 0.95 for c in cfg.model.corners)

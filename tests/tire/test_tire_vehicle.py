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
    with pytest.raises(ValueError, match=r"the front tires' law has FITTYP = 61 and the rear's FITTYP = 6"):
        jw.Vehicle.from_geometry(joint=(jw.vehicle_joint(law=MagicFormula(FITTYP=61)), jw.vehicle_joint(law=rear)))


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


@pytest.mark.slow  # two 3 s car runs on the full MF 6.1 law (about 2 min at load 9 on 2 cores)
def test_a_car_on_mf61_tires_sweeps_the_rear_pressure_and_understeers_as_its_cornering_stiffness_says():
    """The 6.1 example tire (FITTYP 61) from a car config whose sweep sets tire.INFLPRES; the swept tire goes
    on the rear axle, the nominal one on the front: at +20 % the example's PPY1 < 0 lowers the rear
    cornering stiffness, so the understeer gradient of the steady turn falls (the linear bicycle model:
    K = W_f / C_f - W_r / C_r falls with the rear axle's stiffness C_r)."""
    import tomllib

    import jax

    from jaxwheel.config.vehicle import vehicle_config_from_tables
    from jaxwheel.sweep import vehicle as sv

    tables = tomllib.loads((ROOT / "configs" / "car_step_steer.toml").read_text())
    tables["tire"] = {**tables.get("tire", {}), "law": "magic_formula", "tir": "tires/passenger_mf61.tir"}
    sv.check_names(("tire.INFLPRES", "tire.PKY6", "tire.QDZ1"), tables, "car.toml")
    nominal = from_tir(ROOT / "configs" / "tires" / "passenger_mf61.tir", INFLPRES=220000.0)
    laws = {}
    for p in (220000.0, 264000.0):
        sv.set_value(tables, "tire.INFLPRES", p)
        cfg = vehicle_config_from_tables(tables, "car.toml", ROOT / "configs")
        law = cfg.model.corners[2].joint.law
        assert law.FITTYP == 61 and float(law.INFLPRES) == p and float(law.PKY6) == -0.9
        laws[p] = law
    # the rear tire's cornering stiffness at its static load, per the law itself
    Fz = 3500.0  # about a rear corner's static load
    stiffness = {p: float(jax.grad(lambda a, law=law: law.forces(0.0, a, Fz)[1])(0.0)) for p, law in laws.items()}
    assert stiffness[264000.0] / stiffness[220000.0] < 0.95
    K = {}
    for p, law in laws.items():
        c = lambda v: jw.ConstantTorque(jnp.asarray(v, dtype=jnp.float64))
        model = jw.Vehicle.from_geometry(
            joint=(jw.vehicle_joint(law=nominal), jw.vehicle_joint(law=law)),
            drive=[c(0.0)] * 4,
            brake=[c(0.0)] * 4,
            steering=c(0.03),
            roll_stiffness=(0.0, 0.0),
        )
        tr = jw.simulate_vehicle(model, jw.vehicle_initial_state(model, speed=10.0), jnp.linspace(0.0, 3.0, 4))
        assert tr.messages() == ["success"]
        K[p] = understeer(tr, 0.03)[0]
    assert K[220000.0] - K[264000.0] > 1e-3 and 0 < K[264000.0] < K[220000.0] < 3e-3

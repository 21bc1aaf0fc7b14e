"""The parameter registry: every numeric module field is a path with a unit, sweepable and (if physical) fittable."""

import dataclasses

import numpy as np
import pytest

import jaxwheel as jw
from jaxwheel import parameters as P
from jaxwheel.road import ROAD_TYPES


def _numeric_fields(cls):
    """Scalar numeric fields, found independently of the registry: the defaults that are floats."""
    out = []
    for f in dataclasses.fields(cls):
        if f.metadata.get("static", False):
            continue
        default = f.default if f.default is not dataclasses.MISSING else None
        if isinstance(default, float):
            out.append(f.name)
    return out


@pytest.mark.parametrize(
    "section, cls",
    [("joint", jw.SlipWheelJoint), ("body", jw.WheelBody), ("world", jw.SlippingWheel), ("tau", jw.ConstantTorque)],
)
def test_every_numeric_module_field_is_a_parameter_with_a_unit(section, cls):
    fields = _numeric_fields(cls)
    assert fields
    for name in fields:
        p = P.lookup(f"{section}.{name}")
        assert p.unit and p.doc, p
        assert p.unit == P.field_unit(cls, name)
        if section in ("joint", "body"):
            # every physical joint and body field can be fitted; the animation-only ones are named
            assert p.fittable == (name not in P.RENDER_ONLY), p


def test_every_road_field_is_sweepable():
    for cls in ROAD_TYPES.values():
        for name in _numeric_fields(cls):
            assert P.lookup(f"road.{name}").unit == P.field_unit(cls, name)


def test_units_and_bounds_come_from_the_modules():
    assert P.unit("joint.c_z") == "N/m" and P.unit("body.I_axis") == "kg*m^2" and P.unit("road.frequency") == "Hz"
    assert P.unit("road.factor_low") == "1"  # the docstring's [-]
    assert P.unit("initial.der_angles[2]") == "rad/s"
    assert P.lookup("joint.sAdhesion").bounds == ("sAdhesion >= 0", "0 <= sAdhesion < sSlide")
    assert "I_axis <= 2 * I_long (a rigid axisymmetric body)" in P.lookup("body.I_long").bounds
    assert not P.lookup("initial.vx").fittable and not P.lookup("joint.width").fittable


def test_identify_fits_a_subset_of_the_registry():
    from jaxwheel.identify.params import wheel_fittable

    fittable = set(P.fittable())
    assert all(f"joint.{n}" in fittable or f"body.{n}" in fittable for n in wheel_fittable())


def test_identify_fits_exactly_the_registry():
    """A wheel's fittable parameters are the registry's fittable joint and body paths (its law's tire.* too),
    a car's every prefix with the law's fields: no list of its own."""
    from jaxwheel.identify.params import AXLES, vehicle_fittable, wheel_fittable

    fittable = set(P.fittable())
    joint_body = {p.partition(".")[2] for p in fittable if p.split(".")[0] in ("joint", "body")}
    assert set(wheel_fittable()) == joint_body
    mf = {p.partition(".")[2] for p in fittable if p.startswith("tire.") and not P.is_relaxation(p)}
    assert set(wheel_fittable("magic_formula")) == joint_body | mf and {"PKY1", "PEX1", "PDX1"} <= mf
    assert set(vehicle_fittable("magic_formula")) == {a + n for a in AXLES for n in mf}
    # the transient slip's lengths: a wheel's by their field names, a car's by their paths, where it has them
    relax = {p.rpartition(".")[2] for p in fittable if P.is_relaxation(p)}
    assert relax == {"sigma_kappa", "sigma_alpha"}
    assert set(wheel_fittable("magic_formula", relaxation=True)) == joint_body | mf | relax
    assert set(vehicle_fittable("magic_formula", relaxation=True)) == {
        a + n for a in AXLES for n in mf | {"relaxation." + r for r in relax}
    }


def test_unknown_names_suggest_the_nearest():
    with pytest.raises(ValueError, match=r"unknown parameter 'joint.muS'; did you mean 'joint.mu_S'") as e:
        P.lookup("joint.muS")
    assert "joint.radius" not in str(e.value) and "202 in all" in str(
        e.value
    )  # 43 wheel paths + 156 Magic Formula (tire.*: MF 5.2 and 6.1)
    assert P.suggest("BODY.M", P.names()) == ["body.m"]


def test_with_values_and_initial_values():
    wheel = jw.SlippingWheel(road=jw.BumpRoad(), joint=jw.SlipWheelJoint(surface=True))
    w = P.with_values(
        wheel,
        {"joint.mu_A": np.array([0.5, 0.7]), "body.m": 3.0, "world.g": 1.0, "tau.value": 2.0, "road.amplitude": 0.02},
    )
    np.testing.assert_array_equal(w.joint.mu_A, [0.5, 0.7])
    assert (
        float(w.body.m) == 3.0 and float(w.g) == 1.0 and float(w.tau.value) == 2.0 and float(w.road.amplitude) == 0.02
    )
    init = P.initial_values(
        {"der_angles": (0.0, 25.0, 0.1)}, {"initial.der_angles[3]": np.array([1.0, 2.0]), "initial.vx": 4.0}, n=2
    )
    np.testing.assert_array_equal(init["der_angles"], [[0.0, 25.0, 1.0], [0.0, 25.0, 2.0]])
    assert init["vx"] == 4.0


def test_flat_parameters_names_every_field():
    wheel = jw.SlippingWheel(jw.SlipWheelJoint(mu_A=0.95, surface=True), road=jw.SplitMuRoad(base=jw.BumpRoad()))
    p = P.flat_parameters(wheel)
    assert p["joint.mu_A"] == 0.95 and p["body.m"] == 1.0 and p["world.g"] == 9.80665
    assert p["tau.type"] == "ConstantTorque" and p["road.type"] == "SplitMuRoad" and p["road.base.type"] == "BumpRoad"
    assert p["joint.sequence"] == (2, 3, 1)

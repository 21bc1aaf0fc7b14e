"""Construction checks of the vehicle's parameter modules (jaxwheel.vehicle.parts, car, quarter): one table of bad values."""

import pytest

import jaxwheel as jw


@pytest.mark.parametrize(
    "build, message",
    [
        (lambda: jw.Chassis(m=-1.0), r"Chassis: m = -1.0 violates m > 0"),
        (lambda: jw.Chassis(inertia=(100.0, 100.0, 300.0)), "triangle inequalities"),
        (lambda: jw.Chassis(inertia=(100.0, 100.0)), "3 components"),
        (lambda: jw.Suspension(stiffness=0.0), r"Suspension: stiffness = 0.0 violates stiffness > 0"),
        (lambda: jw.Suspension(damping=-1.0), r"damping >= 0"),
        (lambda: jw.Corner(joint=jw.SlipWheelJoint(angular_state=False)), "rigid contact.*not supported on a vehicle"),
        (lambda: jw.Corner(joint=jw.SlipWheelJoint(elastic_contact=True)), "angular_state = true"),
        (lambda: jw.Corner(joint=jw.vehicle_joint(mu_A=-0.1)), r"mu_A = -0.1 violates mu_A >= 0"),
        (lambda: jw.Corner(axis=(0.0, 0.0, 0.0)), r"axis != 0"),
        (lambda: jw.Corner(brake=jw.ConstantTorque(-5.0)), r"brake >= 0"),
        (lambda: jw.Corner(wheel=jw.WheelBody(m=40.0, I_axis=2.0, I_long=0.6)), r"I_axis <= 2 \* I_long"),
        (lambda: jw.Vehicle(corners=(jw.Corner(),) * 3), "tuple of 4 Corners"),
        (lambda: jw.Vehicle.from_geometry(cg_to_front=3.0), r"0 < cg_to_front < wheelbase"),
        (lambda: jw.Vehicle.from_geometry(brake_w_eps=0.0), r"brake_w_eps = 0.0 violates brake_w_eps > 0"),
        (lambda: jw.QuarterCar(sprung_mass=0.0), r"sprung_mass = 0.0 violates sprung_mass > 0"),
        (lambda: jw.QuarterCar(joint=jw.SlipWheelJoint()), "rigid contact"),
        (lambda: jw.SlippingWheel(jw.vehicle_joint(), jw.WheelBody()), "a free wheel needs its own orientation"),
    ],
)
def test_bad_parameters_are_rejected_at_construction(build, message):
    with pytest.raises(ValueError, match=message):
        build()

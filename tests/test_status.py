"""The one status table (jaxwheel.status): the vehicle's codes extend the wheel's."""

import jaxwheel as jw


def test_vehicle_status_shares_the_wheel_status_numbering():
    # simulate.solve_status maps diffrax results for both; only code 2's meaning differs
    shared = {s.name: s.value for s in jw.Status if s is not jw.Status.negative_normal_force}
    assert {s.name: s.value for s in jw.VehicleStatus if s is not jw.VehicleStatus.wheel_lifted_off} == shared
    assert jw.VehicleStatus.wheel_lifted_off == jw.Status.negative_normal_force == 2

"""Property-based tests: random valid parameters and initial states never crash the solver."""

import numpy as np
from hypothesis import HealthCheck, given, settings, strategies as st

import jaxwheel as jw
from conftest import grid

OBSERVABLES = [
    "x",
    "y",
    "z",
    "angles",
    "der_angles",
    "phi_roll",
    "w_roll",
    "w_axis",
    "R",
    "r_road_0",
    "f_wheel_0",
    "f_n",
    "f_lat",
    "f_long",
    "e_axis_0",
    "delta_0",
    "pen",
    "e_n_0",
    "e_lat_0",
    "e_long_0",
    "e_s_0",
    "s",
    "w",
    "v_0",
    "w_0",
    "vContact_0",
    "aux",
    "v_slip_long",
    "v_slip_lat",
    "v_slip",
    "slip_ratio",
    "f",
    "vAdhesion",
    "vSlide",
    "energy",
]


@st.composite
def cases(draw):
    vA = draw(st.floats(0.01, 0.3))
    sA = draw(st.floats(0.0, 0.2))
    joint = jw.SlipWheelJoint(
        radius=draw(st.floats(0.1, 0.6)),
        vAdhesion_min=vA,
        vSlide_min=vA + draw(st.floats(0.01, 0.5)),
        sAdhesion=sA,
        sSlide=sA + draw(st.floats(0.01, 0.5)),
        mu_A=draw(st.floats(0.0, 1.5)),
        mu_S=draw(st.floats(0.0, 1.5)),
        elastic_contact=draw(st.booleans()),
    )
    I_long = draw(st.floats(0.01, 0.5))
    body = jw.WheelBody(m=draw(st.floats(0.5, 20.0)), I_long=I_long, I_axis=I_long * draw(st.floats(0.1, 2.0)))
    wheel = jw.SlippingWheel(joint, body)
    angles = (draw(st.floats(-3.0, 3.0)), draw(st.floats(-3.0, 3.0)), draw(st.floats(-1.0, 1.0)))
    der_angles = tuple(draw(st.floats(-30.0, 30.0)) for _ in range(3))
    state = jw.initial_state(
        wheel,
        x=draw(st.floats(-5, 5)),
        z=draw(st.floats(-5, 5)),
        angles=angles,
        der_angles=der_angles,
        vx=draw(st.floats(-10.0, 10.0)),
        vz=draw(st.floats(-10.0, 10.0)),
    )
    return wheel, state


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cases())
def test_random_cases_finite_and_named_status(case):
    wheel, state = case
    tr = jw.simulate(wheel, state, grid(0.3))
    status = jw.Status(int(tr.status))  # raises if not a named status
    done = np.asarray(tr.ts) <= float(tr.t_end)
    if status in (jw.Status.success, jw.Status.negative_normal_force):
        assert done.all()
    for name in OBSERVABLES:
        values = np.asarray(getattr(tr, name))[done]
        assert np.all(np.isfinite(values)), (name, status)
    assert np.all(np.isnan(np.asarray(tr.x)[~done]))
    if wheel.joint.elastic_contact:
        assert float(np.min(np.asarray(tr.f_n)[done])) >= 0.0

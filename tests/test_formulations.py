"""Independent formulations of the same physics must agree."""

import jax.numpy as jnp
import numpy as np
import pytest

import jaxwheel as jw
from conftest import grid
from lagrangian import simulate_lagrangian
from test_simulate import tilted_spinning_state


@pytest.mark.parametrize("law", [dict(), dict(mu_A=0.95, mu_S=0.5, sAdhesion=0.08)])
def test_newton_euler_quaternion_matches_lagrangian_cardan(law):
    """Closed-form f_n + quaternion states versus a Lagrange multiplier + Cardan
    [2, 1, 3] coordinates built with jax autodiff, on a tilted precessing wheel
    that slips and regains traction."""
    wheel = jw.SlippingWheel(jw.SlipWheelJoint(**law), jw.WheelBody(m=2.0))
    s0 = tilted_spinning_state(wheel)
    ts = grid(1.5)
    a = jw.simulate(wheel, s0, ts, rtol=1e-10, atol=1e-10)
    b = simulate_lagrangian(wheel, s0, ts, rtol=1e-10, atol=1e-10)
    assert a.status == jw.Status.success
    r_a = jnp.stack([a.x, a.y, a.z], axis=-1)
    np.testing.assert_allclose(r_a, b["r_0"], atol=1e-7)
    np.testing.assert_allclose(a.e_axis_0, b["e_axis_0"], atol=1e-7)
    np.testing.assert_allclose(a.v_0, b["v_0"], atol=1e-6)
    np.testing.assert_allclose(a.w_0, b["w_0"], atol=1e-6)
    # the run really exercises the model: large camber change, slip and re-adhesion
    assert float(jnp.ptp(a.y)) > 0.005
    assert float(jnp.max(a.v_slip)) > 0.2 and float(jnp.min(a.v_slip)) < 0.05


@pytest.fixture(scope="module")
def rigid_and_elastic():
    out = {}
    for c_z in (None, 2.5e5, 2.5e7):
        joint = (
            jw.SlipWheelJoint()
            if c_z is None
            else jw.SlipWheelJoint(elastic_contact=True, c_z=c_z, d_z=2 * np.sqrt(c_z * 2.0))
        )
        wheel = jw.SlippingWheel(joint, jw.WheelBody(m=2.0))
        rigid0 = tilted_spinning_state(jw.SlippingWheel(jw.SlipWheelJoint(), jw.WheelBody(m=2.0)))
        if c_z is None:
            s0 = rigid0
        else:
            # start at the static compression m g / c_z to avoid a drop transient
            pen = 2.0 * 9.80665 / c_z
            scale = (0.3 - pen) / 0.3
            s0 = tilted_spinning_state(wheel)
            s0 = jw.WheelState(
                r_0=np.asarray(s0.r_0).copy() * [1, 0, 1] + [0, float(rigid0.r_0[1]) * scale, 0],
                v_0=np.asarray(s0.v_0) * [1, 0, 1] + [0, float(rigid0.v_0[1]) * scale, 0],
                q=s0.q,
                w_0=s0.w_0,
                angles=s0.angles,
            )
        out[c_z] = jw.simulate(wheel, s0, grid(1.0), rtol=1e-9, atol=1e-9)
    return out


def test_stiff_elastic_contact_approaches_rigid(rigid_and_elastic):
    rigid = rigid_and_elastic[None]
    errs = {}
    for c_z in (2.5e5, 2.5e7):
        tr = rigid_and_elastic[c_z]
        assert tr.status == jw.Status.success
        errs[c_z] = max(
            float(jnp.max(jnp.abs(tr.x - rigid.x))),
            float(jnp.max(jnp.abs(tr.z - rigid.z))),
            float(jnp.max(jnp.abs(tr.e_axis_0 - rigid.e_axis_0))),
        )
        # penetration is the static one, m g / c_z, up to the dynamic load
        assert float(jnp.mean(tr.pen)) == pytest.approx(2 * 9.80665 / c_z, rel=0.3)
    assert errs[2.5e7] < 2e-3
    assert errs[2.5e7] < errs[2.5e5] / 10
    # the normal force of the stiff contact follows the rigid multiplier
    f_rigid, f_el = np.asarray(rigid.f_n), np.asarray(rigid_and_elastic[2.5e7].f_n)
    assert np.max(np.abs(f_el - f_rigid)) < 0.05 * np.max(f_rigid)

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxwheel as jw
from jaxwheel.wheel import wheel_valid

SPEC_DEFAULTS = dict(
    radius=0.3,
    width=0.035,
    c_z=250000,
    d_z=500,
    vAdhesion_min=0.05,
    vSlide_min=0.15,
    sAdhesion=0.04,
    sSlide=0.12,
    mu_A=0.8,
    mu_S=0.6,
    v_small=1e-5,
    specular_coefficient=1.5,
)


def test_spec_defaults():
    j = jw.SlipWheelJoint()
    for name, value in SPEC_DEFAULTS.items():
        assert float(getattr(j, name)) == value, name
        assert np.asarray(getattr(j, name)).dtype == np.float64
    np.testing.assert_array_equal(j.color, [1, 0, 0, 1])
    assert (j.render, j.surface, j.elastic_contact, j.angular_state, j.iscut) == (True, False, False, True, False)
    assert j.sequence == (2, 3, 1)
    b = jw.WheelBody()
    assert (float(b.m), float(b.I_axis), float(b.I_long)) == (1.0, 0.06, 0.12)
    w = jw.SlippingWheel()
    assert float(w.g) == 9.80665
    np.testing.assert_array_equal(w.n, [0, -1, 0])


@pytest.mark.parametrize(
    "kwargs, fragment",
    [
        (dict(radius=0.0), "SlipWheelJoint: radius = 0.0 violates radius > 0"),
        (dict(radius=-0.3), "radius > 0"),
        (dict(c_z=0.0), "c_z > 0"),
        (dict(d_z=-1.0), "d_z >= 0"),
        (dict(v_small=0.0), "v_small > 0"),
        (dict(vAdhesion_min=0.0), "vAdhesion_min > 0"),
        (dict(vAdhesion_min=0.2), "vAdhesion_min = 0.2, vSlide_min = 0.15 violates 0 < vAdhesion_min < vSlide_min"),
        (dict(sAdhesion=-0.01), "sAdhesion >= 0"),
        (dict(sAdhesion=0.12), "0 <= sAdhesion < sSlide"),
        (dict(mu_A=-0.1), "mu_A >= 0"),
        (dict(mu_S=-0.1), "mu_S >= 0"),
        (dict(mu_A=float("nan")), "mu_A = nan: must be finite"),
        (dict(radius=float("inf")), "must be finite"),
        (dict(color=(1, 0, 2, 1)), "color"),
        (dict(sequence=(1, 1, 2)), "sequence"),
    ],
)
def test_joint_bounds(kwargs, fragment):
    with pytest.raises(ValueError, match=fragment):
        jw.SlipWheelJoint(**kwargs)


@pytest.mark.parametrize(
    "kwargs, fragment",
    [
        (dict(m=0.0), "m > 0"),
        (dict(I_axis=-1.0), "I_axis > 0"),
        (dict(I_long=0.0), "I_long > 0"),
        (dict(I_axis=0.3, I_long=0.1), "I_axis = 0.3, I_long = 0.1 violates I_axis <= 2 \\* I_long"),
    ],
)
def test_body_bounds(kwargs, fragment):
    with pytest.raises(ValueError, match=fragment):
        jw.WheelBody(**kwargs)


def test_world_bounds():
    with pytest.raises(ValueError, match="g >= 0"):
        jw.SlippingWheel(g=-1.0)
    with pytest.raises(ValueError, match="n != 0"):
        jw.SlippingWheel(n=(0.0, 0.0, 0.0))


@pytest.mark.parametrize("option, message", [("iscut", "loop")])
def test_out_of_scope_options_rejected(option, message):
    with pytest.raises(ValueError, match=message):
        jw.SlipWheelJoint(**{option: True})


def test_axle_wheel_only_on_vehicles():
    # angular_state = false is a wheel on an axle: fine as a joint, refused in a free SlippingWheel
    joint = jw.SlipWheelJoint(angular_state=False)
    with pytest.raises(ValueError, match="angular_state = false: a free wheel needs its own orientation"):
        jw.SlippingWheel(joint, jw.WheelBody())


def test_batched_values_checked_per_element():
    # Construction accepts a batch with a bad element (the batch solver flags it,
    # see test_simulate), but the single-wheel entry point refuses it before compiling.
    wheel = jw.SlippingWheel(jw.SlipWheelJoint(mu_A=np.array([0.8, -1.0])), jw.WheelBody(m=2.0))
    with pytest.raises(ValueError, match=r"mu_A = \[ 0.8 -1. \] violates mu_A >= 0"):
        jw.simulate(wheel, jw.initial_state(wheel), jnp.linspace(0, 1, 3))


def test_traced_bounds_match_concrete_bounds():
    good = jw.SlippingWheel(jw.SlipWheelJoint(), jw.WheelBody())
    assert bool(jax.jit(wheel_valid)(good))

    for path, value in [
        (lambda w: w.joint.vSlide_min, 0.01),
        (lambda w: w.joint.sSlide, 0.0),
        (lambda w: w.body.I_axis, 1.0),
        (lambda w: w.joint.radius, np.nan),
        (lambda w: w.g, -9.8),
    ]:
        bad = eqx.tree_at(path, good, np.asarray(value))
        assert not bool(jax.jit(wheel_valid)(bad))


def test_require_float64():
    wheel = jw.SlippingWheel()
    s0 = jw.initial_state(wheel)
    try:  # the context manager of jax >= 0.7; jax 0.6 has it in jax.experimental
        from jax import enable_x64
    except ImportError:
        from jax.experimental import enable_x64
    with enable_x64(False):
        with pytest.raises(RuntimeError, match="float64"):
            jw.simulate(wheel, s0, np.linspace(0, 1, 3))

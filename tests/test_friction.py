import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from jaxwheel import limit_S_triple

DEFAULTS = (0.05, 0.15, 0.8, 0.6)


def mu(v, params=DEFAULTS):
    return limit_S_triple(*params, v)


@pytest.mark.parametrize(
    "v, expected",
    [
        (0.0, 0.0),
        (0.025, 0.55),
        (0.05, 0.8),
        (0.075, 0.76875),
        (0.1, 0.7),
        (0.125, 0.63125),
        (0.15, 0.6),
        (0.3, 0.6),
        (50.0, 0.6),
    ],
)
def test_reference_values(v, expected):
    assert float(mu(v)) == pytest.approx(expected, abs=1e-14)
    assert float(mu(-v)) == pytest.approx(-expected, abs=1e-14)


def test_slope_at_zero_is_stiff_damper():
    slope = jax.grad(mu)(0.0)
    assert float(slope) == pytest.approx(1.5 * 0.8 / 0.05, rel=1e-12)


@pytest.mark.parametrize("knot", [0.05, 0.15, -0.05, -0.15])
def test_continuity_and_zero_slope_at_knots(knot):
    eps = 1e-9
    left, right = float(mu(knot - eps)), float(mu(knot + eps))
    assert abs(left - right) < 1e-7
    d = jax.grad(mu)
    assert abs(float(d(knot - 1e-7))) < 1e-4
    assert abs(float(d(knot + 1e-7))) < 1e-4


def test_second_derivative_jumps_at_knots():
    """The spec's warning: the curve is C1 but not C2 at vAdhesion."""
    d2 = jax.grad(jax.grad(mu))
    assert float(d2(0.05 - 1e-9)) < -100.0
    assert float(d2(0.05 + 1e-9)) < -100.0
    # and at the plateau start: curvature positive on the left, zero on the right
    assert float(d2(0.15 - 1e-9)) > 10.0
    assert float(d2(0.15 + 1e-9)) == 0.0


@pytest.mark.parametrize(
    "params, x, expected",
    [
        ((0.1, 0.05, 0.8, 0.6), 0.2, 0.8),  # x_sat < x_max clamps to the peak
        ((0.1, 0.1, 0.8, 0.6), 0.2, 0.6),  # x_sat == x_max: the limit from above (IEEE inf in the reference)
        ((0.1, 0.1, 0.8, 0.6), -0.2, -0.6),
    ],
)
def test_degenerate_thresholds(params, x, expected):
    assert float(limit_S_triple(*params, x)) == pytest.approx(expected)


@pytest.mark.parametrize(
    "params, x",
    [
        (DEFAULTS, 0.0),
        (DEFAULTS, 0.03),
        (DEFAULTS, 0.1),
        (DEFAULTS, 0.5),
        (DEFAULTS, -0.1),
        ((0.1, 0.05, 0.8, 0.6), 0.2),
        ((0.1, 0.1, 0.8, 0.6), 0.2),
        ((0.1, 0.1, 0.8, 0.6), 0.1),
    ],
)
def test_gradients_finite_everywhere(params, x):
    grads = jax.grad(lambda p, x: limit_S_triple(*p, x), argnums=(0, 1))(
        tuple(map(jnp.asarray, params)), jnp.asarray(x)
    )
    flat = jnp.stack(list(grads[0]) + [grads[1]])
    assert bool(jnp.all(jnp.isfinite(flat)))


def test_gradients_match_finite_differences():
    p = jnp.array(DEFAULTS)
    for x in (0.02, 0.08, 0.12):
        g = jax.grad(lambda p: limit_S_triple(*p, x))(p)
        h = 1e-6
        fd = [(limit_S_triple(*(p + h * e), x) - limit_S_triple(*(p - h * e), x)) / (2 * h) for e in jnp.eye(4)]
        np.testing.assert_allclose(g, jnp.array(fd), rtol=1e-6, atol=1e-8)


def test_vectorised_broadcast():
    pos = jnp.linspace(0.01, 0.4, 40)
    v = jnp.concatenate([-pos[::-1], jnp.zeros(1), pos])
    out = mu(v)
    assert out.shape == v.shape
    np.testing.assert_allclose(out, -out[::-1], atol=1e-15)


@settings(max_examples=200, deadline=None)
@given(
    x_max=st.floats(1e-3, 1.0),
    gap=st.floats(1e-3, 1.0),
    y_max=st.floats(0.0, 2.0),
    y_sat=st.floats(0.0, 2.0),
    x=st.floats(-5.0, 5.0),
)
def test_bounded_odd_and_plateau(x_max, gap, y_max, y_sat, x):
    x_sat = x_max + gap
    y = float(limit_S_triple(x_max, x_sat, y_max, y_sat, x))
    assert abs(y) <= max(y_max, y_sat) + 1e-12
    assert y == pytest.approx(-float(limit_S_triple(x_max, x_sat, y_max, y_sat, -x)), abs=1e-14)
    if abs(x) >= x_sat:
        assert abs(y) == pytest.approx(y_sat, abs=1e-12)
    if x != 0:
        assert np.sign(y) in (0.0, np.sign(x))

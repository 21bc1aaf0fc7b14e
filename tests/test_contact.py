"""Contact geometry on roads: closed forms on planes, tangency on curved roads."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxwheel._vec import V3
from jaxwheel.contact import elastic_contact, rigid_contact
from jaxwheel.road import BumpRoad, FlatRoad, InclinedRoad, OscillatingRoad, SplitMuRoad

R = 0.3


def axis(tilt, heading):
    """Wheel axis: world z turned by `heading` about y, then leaned by `tilt` about the rolling direction."""
    a = np.array([np.sin(heading) * np.cos(tilt), np.sin(tilt), np.cos(heading) * np.cos(tilt)])
    return V3(*map(jnp.asarray, a))


def test_normals_and_heading_match_closed_forms():
    th = 0.3
    road = InclinedRoad(angle=th, azimuth=0.4)
    n = road.normal(jnp.asarray(1.0), jnp.asarray(-2.0), 0.0)
    expected = np.array([np.sin(th) * np.cos(0.4), np.cos(th), np.sin(th) * np.sin(0.4)])
    np.testing.assert_allclose(np.array(n), expected, atol=1e-14)
    e_s = road.heading(jnp.asarray(1.0), jnp.asarray(-2.0), 0.0)
    assert abs(V3(*e_s).dot(n)) < 1e-14 and abs(np.linalg.norm(np.array(e_s)) - 1) < 1e-14
    bumps = BumpRoad(amplitude=0.05, wavelength=2.0)
    x = jnp.asarray(0.3)
    hx = 0.05 * 2 * np.pi / 2.0 * np.cos(2 * np.pi * 0.3 / 2.0)
    np.testing.assert_allclose(
        np.array(bumps.normal(x, jnp.asarray(0.0), 0.0)), np.array([-hx, 1, 0]) / np.hypot(hx, 1), atol=1e-14
    )


@pytest.mark.parametrize("tilt,heading", [(0.0, 0.0), (0.2, 0.7), (-0.35, 2.0)])
def test_planes_are_closed_form(tilt, heading):
    a = axis(tilt, heading)
    flat = FlatRoad()
    y, cp = rigid_contact(flat, jnp.asarray(0.4), jnp.asarray(-0.1), a, 0.0, R)
    np.testing.assert_allclose(float(y), R * np.cos(tilt), atol=1e-14)
    assert abs(float(cp.r_road_0.y)) < 1e-14 and float(cp.residual) < 1e-14
    # An inclined plane: the centre sits at `radius * cos(camber)` above it along its normal.
    road = InclinedRoad(angle=np.pi / 4, azimuth=0.3)
    y, cp = rigid_contact(road, jnp.asarray(0.4), jnp.asarray(-0.1), a, 0.0, R)
    r_0 = V3(jnp.asarray(0.4), y, jnp.asarray(-0.1))
    n = cp.e_n_0
    cos_camber = np.linalg.norm(np.array(n.cross(a)))
    height = float((r_0 - cp.r_road_0).dot(n))
    np.testing.assert_allclose(height, R * cos_camber, atol=1e-14)
    ecp = elastic_contact(road, V3(jnp.asarray(0.4), y - 0.01, jnp.asarray(-0.1)), a, 0.0)
    # lowering the centre by 1 cm brings it 1 cm * n_y closer to the plane, i.e. shortens
    # the ray along d by 1 cm * n_y / (-d . n)
    np.testing.assert_allclose(float(ecp.lam), R - 0.01 * float(n.y) / float(-ecp.d.dot(n)), atol=1e-14)


@pytest.mark.parametrize("tilt,heading", [(0.0, 0.0), (0.25, 0.5), (-0.3, -1.2)])
def test_curved_road_contact_is_tangent(tilt, heading):
    """On bumps the returned point lies on the road, delta is along d, and the rim is tangent there."""
    road = BumpRoad(amplitude=0.04, wavelength=1.5, azimuth=0.2)
    a = axis(tilt, heading)
    x, z = jnp.asarray(0.37), jnp.asarray(0.11)
    y, cp = rigid_contact(road, x, z, a, 0.0, R)
    assert float(cp.residual) < 1e-13
    assert abs(float(cp.r_road_0.y - road.height(cp.s, cp.w, 0.0))) < 1e-15
    assert abs(float(cp.delta_0.dot(a))) < 1e-13 and abs(float(cp.delta_0.dot(cp.e_long_0))) < 1e-13
    np.testing.assert_allclose(float(cp.lam), R, atol=1e-13)
    # Brute force: the rim point of lowest height above the road's tangent plane at the
    # contact is the contact itself (rim tangent lies in the tangent plane).
    e1 = cp.d
    e2 = a.cross(e1)
    phis = np.linspace(-0.05, 0.05, 2001)
    pts = [np.array(V3(x, y, z) + e1 * (R * np.cos(p)) + e2 * (R * np.sin(p))) for p in phis]
    gap = [p[1] - float(road.height(jnp.asarray(p[0]), jnp.asarray(p[2]), 0.0)) for p in pts]
    assert min(gap) > -1e-6 and abs(phis[int(np.argmin(gap))]) < 1e-3
    # elastic: centre 5 mm lower gives lam about 5 mm shorter
    ecp = elastic_contact(road, V3(x, y - 0.005, z), a, 0.0)
    assert float(ecp.residual) < 1e-13 and 0.004 < R - float(ecp.lam) < 0.006


def test_moving_road_and_split_mu():
    road = OscillatingRoad(amplitude=0.02, frequency=2.0)
    y, cp = rigid_contact(road, jnp.asarray(0.0), jnp.asarray(0.0), axis(0.0, 0.0), 0.125, R)
    np.testing.assert_allclose(float(y), R + 0.02, atol=1e-14)
    vy = jax.jvp(lambda t: rigid_contact(road, 0.0, 0.0, axis(0.0, 0.0), t, R)[0], (0.05,), (1.0,))[1]
    np.testing.assert_allclose(float(vy), 0.02 * 2 * np.pi * 2.0 * np.cos(2 * np.pi * 2.0 * 0.05), atol=1e-12)
    split = SplitMuRoad(factor_low=1.0, factor_high=0.25, boundary=0.5)
    np.testing.assert_allclose(np.array(split.mu_factor(jnp.zeros(2), jnp.array([0.0, 1.0]))), [1.0, 0.25])
    with pytest.raises(ValueError, match="factor_high"):
        SplitMuRoad(factor_high=-1.0)
    with pytest.raises(ValueError, match="angle"):
        InclinedRoad(angle=2.0)

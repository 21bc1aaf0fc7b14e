"""The fitted parameters (jaxwheel/identify/params.py): the reparametrisation keeps every value feasible
and maps back; the constraints against fixed partners; the errors; the Halton sample."""


import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from jaxwheel import identify as idf
from jaxwheel.identify import synthetic as syn

NAMES = ("mu_A", "mu_S", "sAdhesion", "sSlide")
BASE = syn.reference_wheel(mu_A=0.8, mu_S=0.6, sAdhesion=0.04, sSlide=0.12)
PARAM = idf.Parametrisation(NAMES, idf.base_values(BASE))


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-8, 8), min_size=6, max_size=6), st.floats(0.0, 0.9), st.floats(0.05, 1.0))
def test_reparametrisation_satisfies_constraints_and_round_trips(theta, lo, width):
    """Every theta is a feasible wheel, and the values map back to a theta with the same values
    (the sine is periodic: theta itself comes back only on its principal branch |theta| <= pi/2)."""
    names = ("mu_A", "mu_S", "sAdhesion", "sSlide", "vAdhesion_min", "vSlide_min")
    p = idf.Parametrisation(names, idf.base_values(BASE), (lo, lo + width))
    th = np.asarray(theta)
    v = {k: float(x) for k, x in zip(names, np.asarray(p.physical_vector(jnp.asarray(th))))}
    assert p.constraint_violation(v) == 0.0 and p.feasible(v), p.violation(v)
    assert v["sSlide"] > v["sAdhesion"] > 0 and v["vSlide_min"] > v["vAdhesion_min"] > 0
    back = p.physical_vector(jnp.asarray(p.unconstrained(v)))
    np.testing.assert_allclose(np.asarray(back), [v[k] for k in names], rtol=1e-9)
    principal = np.arcsin(np.sin(th))
    if np.all(np.abs(np.cos(th)) > 1e-3):
        np.testing.assert_allclose(p.unconstrained(v), principal, atol=1e-6)


def test_parametrisation_jacobian_vanishes_only_on_the_faces():
    """The issue-13 failure: the old logit and log-difference coordinates made d p / d theta vanish
    inside the feasible set (a flat slip curve, mu_S -> mu_A, sSlide -> sAdhesion). Now the diagonal
    of d log p / d theta is (log U - log L) cos(theta) / 2: it vanishes only where the unit coordinate
    is 0 or 1, and next to a flat curve it is still a few percent of its peak."""
    p = PARAM
    flat = {"mu_A": 0.9, "mu_S": 0.9 * 0.999, "sAdhesion": 0.05, "sSlide": 0.05 * 1.002}
    th = p.unconstrained(flat)
    G = p.physical_jacobian(th)
    u = p.unit(th)
    assert u[1] > 0.99 and u[3] < 0.01  # next to the faces mu_S = mu_A and sSlide = sAdhesion
    for k, n in enumerate(NAMES):
        L, U = p._limits(n, flat, np)
        expected = flat[n] * (np.log(U) - np.log(L)) * np.cos(th[k]) / 2
        assert G[k, k] == pytest.approx(expected, rel=1e-9)
        # |cos theta| = 2 sqrt(u (1 - u)): 0.036 at u = 3e-4 from a face, where a logit's slope is 1e-3
        # of its peak and shrinks exponentially toward the face (8e-7 in the stalled fits)
        assert abs(np.cos(th[k])) == pytest.approx(2 * np.sqrt(u[k] * (1 - u[k])), rel=1e-9)
        assert abs(np.cos(th[k])) > 0.03


@pytest.mark.parametrize("names", [("sAdhesion",), ("sSlide",), ("mu_S",), ("mu_A",), ("vSlide_min", "m")])
def test_constraints_against_fixed_partners(names):
    p = idf.Parametrisation(names, idf.base_values(BASE), (0.3, 0.9))
    for th in np.linspace(-10, 10, 21):
        v = {k: float(x) for k, x in zip(names, np.asarray(p.physical_vector(jnp.full(len(names), th))))}
        assert p.constraint_violation(v) == 0.0, (names, th, v)


def test_parametrisation_errors():
    with pytest.raises(ValueError, match="cannot fit"):
        idf.Parametrisation(("mu_X",), idf.base_values(BASE))
    p = idf.Parametrisation(("sAdhesion", "sSlide"), idf.base_values(BASE))
    with pytest.raises(ValueError, match="sSlide"):
        p.unconstrained({"sAdhesion": 0.2, "sSlide": 0.1})
    with pytest.raises(ValueError, match=r"sAdhesion = 0.6 is outside its bounds \[0.005, 0.5\]"):
        p.unconstrained({"sAdhesion": 0.6, "sSlide": 0.7})
    with pytest.raises(ValueError, match=r"bounds sSlide = \[0.01, 0.05\] with sAdhesion = 0.04 \(fixed\)|no value"):
        idf.Parametrisation(("sSlide",), {**idf.base_values(BASE), "sAdhesion": 0.06}, bounds={"sSlide": (0.01, 0.05)})
    with pytest.raises(ValueError, match="bounds for 'mu_A', which is not fitted"):
        idf.Parametrisation(("sAdhesion",), idf.base_values(BASE), bounds={"mu_A": (0.5, 1.0)})
    q = idf.Parametrisation(("sAdhesion", "sSlide"), idf.base_values(BASE), bounds={"sAdhesion": (0.01, 0.2)})
    starts = q.sample(64, 0)
    v = q.physical_many(starts)
    assert starts.shape == (64, 2) and np.all(v[:, 1] > v[:, 0]) and np.all((v[:, 0] >= 0.01) & (v[:, 0] <= 0.2))
    # space-filling: every eighth of the unit square's sides holds some points (a random sample of 64
    # leaves one empty with probability ~ 0.3 per axis)
    u = q.unit(starts)
    for k in range(2):
        assert np.all(np.bincount((u[:, k] * 8).astype(int), minlength=8) >= 6)
    # another seed shifts the sample
    assert not np.allclose(q.sample(64, 1), starts)


def test_halton_is_the_radical_inverse():
    """The first Halton points in bases 2 and 3 (unshifted: subtract the seed's shift)."""
    from jaxwheel.identify.params import halton

    shift = np.random.default_rng(0).random(2)
    h = (halton(4, 2, 0) - shift) % 1.0
    np.testing.assert_allclose(h, [[1 / 2, 1 / 3], [1 / 4, 2 / 3], [3 / 4, 1 / 9], [1 / 8, 4 / 9]], atol=1e-12)

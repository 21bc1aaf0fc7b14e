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


# ---------------------------------------------------------------------- the registry and the laws


def _mf_wheel():
    import jaxwheel as jw

    return jw.SlippingWheel(joint=jw.SlipWheelJoint(elastic_contact=True, law=jw.MagicFormula(PHX1=0.002)))


def test_a_box_that_reaches_zero_is_searched_linearly():
    """PKY1 < 0 and PHX1 around 0 (Magic Formula coefficients, from the registry's tire.* paths): their
    boxes are not positive, so p = L + (U - L) u with u = (1 + sin theta) / 2, and d p / d theta =
    (U - L) cos(theta) / 2; PDX1's box is positive: log-scaled. Values map back."""
    base = idf.base_values(_mf_wheel())
    names = ("PKY1", "PHX1", "PDX1")
    p = idf.Parametrisation(names, base, bounds={"PHX1": (-0.01, 0.01)}, law="magic_formula")
    assert p.logarithmic == (False, False, True)
    assert p.box["PKY1"] == (2 * base["PKY1"], base["PKY1"] / 2) and base["PKY1"] < 0  # a factor 2, sign kept
    th = np.array([0.3, -1.1, 0.4])
    v = p.physical_many(th[None])[0]
    u = (1 + np.sin(th)) / 2
    for k, n in enumerate(names[:2]):
        lo, hi = p.box[n]
        assert v[k] == pytest.approx(lo + (hi - lo) * u[k], rel=1e-12)
        assert p.physical_jacobian(th)[k, k] == pytest.approx((hi - lo) * np.cos(th[k]) / 2, rel=1e-9)
    lo, hi = p.box["PDX1"]
    assert v[2] == pytest.approx(np.exp(np.log(lo) + (np.log(hi) - np.log(lo)) * u[2]), rel=1e-12)
    np.testing.assert_allclose(p.unconstrained(dict(zip(names, v))), th, atol=1e-9)
    assert p.violation({"PKY1": 1.0, "PHX1": 0.0, "PDX1": 1.0}) == "PKY1 = 1 is outside its bounds [-30, -7.5]"


def test_boxes_stay_in_the_registrys_range():
    """A [fit.bounds] box outside the registry's admissible range of the field is an error naming the
    rule (FNOMIN > 0, d_z >= 0, mu_A >= 0); a default box is clipped to it (d_z = 0: [0, 1], linear)."""
    mf = idf.base_values(_mf_wheel())
    with pytest.raises(ValueError, match=r"bounds FNOMIN = \[-1, 5000\]: -1 breaks FNOMIN > 0"):
        idf.Parametrisation(("FNOMIN",), mf, bounds={"FNOMIN": (-1.0, 5000.0)}, law="magic_formula")
    with pytest.raises(ValueError, match=r"bounds mu_A = \[-0.5, 1\]: -0.5 breaks mu_A >= 0"):
        idf.Parametrisation(("mu_A",), idf.base_values(BASE), bounds={"mu_A": (-0.5, 1.0)})
    zero = {**idf.base_values(BASE), "d_z": 0.0}
    p = idf.Parametrisation(("d_z",), zero)
    assert p.box["d_z"] == (0.0, 1.0) and p.logarithmic == (False,)
    with pytest.raises(ValueError, match="cannot fit"):
        idf.Parametrisation(("PDX1",), idf.base_values(BASE))  # a triple-S wheel has no Magic Formula


def test_the_constraints_are_the_laws():
    """The triple-S constraints are `TripleS.CONSTRAINTS` (the engine has none of its own): a wheel of
    another law with no constraints of its own keeps the triple-S ones on the joint fields only."""
    from jaxwheel.bounds import Order, Ratio
    from jaxwheel.identify.params import law_constraints
    from jaxwheel.tire.magic_formula import MagicFormula
    from jaxwheel.tire.triple_s import TripleS

    assert law_constraints("triple_s") == TripleS.CONSTRAINTS
    assert {type(c) for c in TripleS.CONSTRAINTS} == {Order, Ratio} and MagicFormula.CONSTRAINTS == ()
    assert law_constraints("magic_formula") == TripleS.CONSTRAINTS
    p = idf.Parametrisation(("PDX1", "PKX1"), idf.base_values(_mf_wheel()), law="magic_formula")
    th = p.sample(32, 0)
    assert np.all(np.isfinite(p.physical_many(th)))
    q = idf.Parametrisation(("sAdhesion", "sSlide"), idf.base_values(BASE))
    assert (
        q.violation({"sAdhesion": 0.08, "sSlide": 0.07}) == "sAdhesion = 0.08, sSlide = 0.07 break sAdhesion < sSlide"
    )


def test_a_cars_magic_formula_paths_set_the_axles_law():
    """front.tire.PKY1 and rear.tire.PDX1 of a car on Magic Formula tires set the law of the front and
    the rear corners (and nothing else); base_values reads them back."""
    import jax.numpy as jnp

    import jaxwheel as jw
    from jaxwheel.identify.params import apply, vehicle_fittable

    c = lambda v: jw.ConstantTorque(jnp.asarray(v, dtype=float))
    car = jw.Vehicle.from_geometry(
        joint=jw.vehicle_joint(law=jw.MagicFormula()), drive=[c(0.0)] * 4, brake=[c(0.0)] * 4, steering=c(0.0)
    )
    assert {"front.tire.PKY1", "rear.tire.PDX1", "tire.PEX1"} <= set(vehicle_fittable("magic_formula"))
    out = apply(car, {"front.tire.PKY1": -11.0, "rear.tire.PDX1": 1.2})
    rear = float(car.corners[2].joint.law.PKY1)
    assert [float(k.joint.law.PKY1) for k in out.corners] == [-11.0, -11.0, rear, rear] and rear != -11.0
    assert [float(k.joint.law.PDX1) for k in out.corners][2:] == [1.2, 1.2]
    base = idf.base_values(out)
    assert base["front.tire.PKY1"] == -11.0 and base["rear.tire.PDX1"] == 1.2 and "tire.mu_A" not in base
    with pytest.raises(ValueError, match="cannot set 'front.tire.mu_A' on a vehicle"):
        apply(car, {"front.tire.mu_A": 1.0})

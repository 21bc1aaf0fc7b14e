"""The slip-law interface: the spec's triple-S law through it gives the results of the code before it, bitwise."""

import jax
import numpy as np
import pytest

from golden import GOLDEN, cases, run

pytestmark = pytest.mark.skipif(
    not jax.__version__.startswith("0.6.2"),
    reason="the golden arrays were written on the pinned stack (jax 0.6.2); another XLA may round differently",
)


@pytest.mark.parametrize("name", ["rigid", "elastic", "car"])
def test_triple_s_through_the_interface_is_bitwise_unchanged(name):
    golden = np.load(GOLDEN)
    got = run(*cases()[name])
    keys = sorted(k.partition("|")[2] for k in golden if k.startswith(name + "|"))
    # the outputs added since are the slip law's moments (issue 34), which the triple-S law does not have
    added = {".Mx", ".My", ".Mz"}
    assert sorted(set(got) - added) == keys and added <= set(got)
    for key in added:
        assert np.all(np.isnan(got[key])), key
    for key in keys:
        want = golden[f"{name}|{key}"]
        np.testing.assert_array_equal(got[key], want, err_msg=f"{name}: {key}", strict=True)


def test_the_registry_names_every_law_field_with_its_unit():
    import jaxwheel as jw
    from jaxwheel import parameters as P
    from jaxwheel.tire.magic_formula import MagicFormula

    assert P.lookup("tire.FNOMIN").unit == "N" and P.lookup("tire.VXLOW").unit == "m/s"
    assert P.lookup("tire.PDX3").unit == "rad^-2" and P.lookup("tire.PKY1").unit == "1"
    assert P.lookup("tire.PDX1").fittable and "FNOMIN > 0" in P.lookup("tire.FNOMIN").bounds[0]
    assert len(P.names("tire")) == len(P.numeric_fields(MagicFormula)) == 156  # MF 5.2: 71; MF 6.1 adds 85
    wheel = jw.SlippingWheel(joint=jw.SlipWheelJoint(elastic_contact=True, law=MagicFormula()))
    w = P.with_values(wheel, {"tire.PDX1": np.array([0.9, 1.1]), "joint.c_z": 2e5})
    np.testing.assert_array_equal(w.joint.law.PDX1, [0.9, 1.1])
    assert P.flat_parameters(wheel)["tire.type"] == "MagicFormula"
    with pytest.raises(ValueError, match="the joint's law is the triple-S law"):
        P.with_values(jw.SlippingWheel(), {"tire.PDX1": 1.0})

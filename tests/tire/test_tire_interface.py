"""The slip-law interface: the spec's triple-S law through it gives the results of the code before it, bitwise."""

from typing import ClassVar

import jax
import numpy as np
import pytest

import jaxwheel.dynamics
import jaxwheel.vehicle.axle
from jaxwheel.tire.base import AbstractSlipLaw
from golden import GOLDEN, cases, direct_tire_force, run

TIGHT = dict(rtol=1e-9, atol=1e-11)
"""Tolerances 1000 times tighter than `simulate`'s defaults (rtol 1e-6, atol 1e-8), the golden runs'."""


class DirectPath(AbstractSlipLaw):
    """Stands in `joint.law` on the direct path, whose tire force never asks a law. Its type keys the
    compiled programs apart from the interface's, so that path is traced anew, never served from the
    interface's cached programs."""

    load_linear: ClassVar[bool] = True

    def response(self, slip):
        raise AssertionError("the direct path went through the slip-law interface")


@pytest.fixture(scope="module")
def interface_runs():
    """{name: outputs} of every case through the interface, in this process."""
    return {name: run(*case) for name, case in cases().items()}


@pytest.mark.parametrize("name", ["rigid", "elastic", "car"])
def test_triple_s_through_the_interface_is_bitwise_the_direct_path(name, interface_runs, monkeypatch):
    # Both paths in this process, so on any CPU: the same XLA code for the same arithmetic.
    traced = []

    def counted(*args, **kwargs):
        traced.append(1)
        return direct_tire_force(*args, **kwargs)

    monkeypatch.setattr(jaxwheel.dynamics, "tire_force", counted)  # the free wheel
    monkeypatch.setattr(jaxwheel.vehicle.axle, "tire_force", counted)  # the vehicles' axles
    direct = run(*cases(law=DirectPath())[name])
    assert traced, "the direct path was not traced (a cached program of the interface served it)"
    got = interface_runs[name]
    assert sorted(got) == sorted(direct) and len(got) > 30
    for key in got:
        np.testing.assert_array_equal(got[key], direct[key], err_msg=f"{name}: {key}", strict=True)


@pytest.mark.skipif(
    not jax.__version__.startswith("0.6.2"),
    reason="the golden arrays were written on the pinned stack (jax 0.6.2); another diffrax may step differently",
)
@pytest.mark.parametrize("name", ["rigid", "elastic", "car"])
def test_the_golden_runs_of_the_code_before_the_interface_hold_within_the_solvers_error(name, interface_runs):
    """The stored arrays (the code before the interface, on an AVX-512 machine) against this machine's run.

    Another instruction set rounds each step differently in the last bits; the step-size controller may
    then accept or reject a step differently, after which the two runs are two solutions, each within the
    solver's error of the exact one. So they agree within the sum of those errors: per array, twice this
    run's own error (against a solve 1000 times tighter, in this process), plus round-off (64 ulp of the
    array's largest value). Where the instruction set is the golden's, they agree bitwise."""
    golden = np.load(GOLDEN)
    got = interface_runs[name]
    keys = sorted(k.partition("|")[2] for k in golden if k.startswith(name + "|"))
    # the outputs added since are the slip law's moments and the transient slip's deflections and lagged slip
    # velocities (issue 34), which the triple-S law without relaxation does not have: NaN
    added = {".Mx", ".My", ".Mz", ".u_long", ".u_lat", ".v_slip_long_lag", ".v_slip_lat_lag"}
    assert sorted(set(got) - added) == keys and added <= set(got)
    for key in added:
        assert np.all(np.isnan(got[key])), key
    kind, model, state0, ts = cases()[name]
    fine = run(kind, model, state0, ts, **TIGHT)
    for key in keys:
        want = golden[f"{name}|{key}"]
        assert want.shape == got[key].shape and want.dtype == got[key].dtype, key
        np.testing.assert_array_equal(np.isnan(got[key]), np.isnan(want), err_msg=f"{name}: {key}")
        scale = np.nanmax(np.abs(want), initial=0.0)
        own = np.nanmax(np.abs(got[key] - fine[key]), initial=0.0)
        diff = np.nanmax(np.abs(got[key] - want), initial=0.0)
        assert diff <= 2 * own + 64 * np.finfo(float).eps * scale, (name, key, diff, own, scale)


def test_the_registry_names_every_law_field_with_its_unit():
    import jaxwheel as jw
    from jaxwheel import parameters as P
    from jaxwheel.tire.magic_formula import MagicFormula

    assert P.lookup("tire.FNOMIN").unit == "N" and P.lookup("tire.VXLOW").unit == "m/s"
    assert P.lookup("tire.PDX3").unit == "rad^-2" and P.lookup("tire.PKY1").unit == "1"
    assert P.lookup("tire.PDX1").fittable and "FNOMIN > 0" in P.lookup("tire.FNOMIN").bounds[0]
    law_paths = [p for p in P.names("tire") if not P.is_relaxation(p)]  # and tire.relaxation.*, the joint's
    assert len(law_paths) == len(P.numeric_fields(MagicFormula)) == 156  # MF 5.2: 71; MF 6.1 adds 85
    wheel = jw.SlippingWheel(joint=jw.SlipWheelJoint(elastic_contact=True, law=MagicFormula()))
    w = P.with_values(wheel, {"tire.PDX1": np.array([0.9, 1.1]), "joint.c_z": 2e5})
    np.testing.assert_array_equal(w.joint.law.PDX1, [0.9, 1.1])
    assert P.flat_parameters(wheel)["tire.type"] == "MagicFormula"
    with pytest.raises(ValueError, match="the joint's law is the triple-S law"):
        P.with_values(jw.SlippingWheel(), {"tire.PDX1": 1.0})

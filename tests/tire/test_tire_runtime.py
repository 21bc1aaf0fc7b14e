"""A wheel on Magic Formula tires runs the same on XLA:CPU's legacy runtime as on the default one.

`jaxwheel simulate` and `jaxwheel sweep` solve wheels on the legacy runtime (`cli.common.choose_runtime`),
which has been wrong before. The same MF run (an elastic wheel braked and skewed) is solved in this
process and in a subprocess on the other runtime; the trajectories must agree to the solver's tolerance.
Runs in the default suite and in `.ci/legacy_tests` (this process on the legacy runtime)."""

import sys
from pathlib import Path

import numpy as np
import pytest

from jaxwheel.runtime import cpu_runtime, legacy_supported

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from runtimes import on_the_other_runtime  # noqa: E402


def run_numbers() -> dict:
    """The run's outputs (JSON-able): speeds, forces and spin along the trajectory."""
    import jax.numpy as jnp

    import jaxwheel as jw

    law = jw.MagicFormula(FNOMIN=12.0, PKY1=-14.0)
    wheel = jw.SlippingWheel(joint=jw.SlipWheelJoint(elastic_contact=True, law=law), tau=jw.ConstantTorque(0.5))
    s0 = jw.initial_state(wheel, y="static", der_angles=(0.0, 19.0, 0.0), vx=0.8, vz=-6.0)
    tr = jw.simulate(wheel, s0, jnp.linspace(0.0, 0.5, 11))
    return {
        "v_0": np.asarray(tr.v_0).tolist(),
        "f_long": np.asarray(tr.f_long).tolist(),
        "f_lat": np.asarray(tr.f_lat).tolist(),
        "w_roll": np.asarray(tr.w_roll).tolist(),
        "status": tr.messages(),
        "runtime": cpu_runtime(),
    }


@pytest.fixture(scope="module")
def both():
    here = run_numbers()
    return here, on_the_other_runtime(__file__, "run_numbers", here["runtime"])


@pytest.mark.skipif(not legacy_supported(), reason="this jaxlib has no legacy runtime")
def test_magic_formula_wheel_same_on_both_runtimes(both):
    a, b = both
    assert a["status"] == b["status"] == ["success"]
    for key, scale in (("v_0", 6.0), ("f_long", 12.0), ("f_lat", 12.0), ("w_roll", 20.0)):
        x, y = np.asarray(a[key]), np.asarray(b[key])
        # the adaptive steps round differently on the two runtimes: agreement to the tolerance (rtol 1e-6)
        assert np.max(np.abs(x - y)) < 1e-5 * scale, key
    assert np.ptp(np.asarray(a["f_lat"])) > 0.5  # the run does slide sideways and brake

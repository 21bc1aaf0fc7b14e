"""A wheel fit gives the same result on XLA:CPU's legacy runtime as on the default one.

`jaxwheel fit` runs wheel fits on the legacy runtime (`jaxwheel.cli.common.choose_runtime`), which
has been wrong before (jaxlib 0.6.2's one-column triangular solves, which optimistix's LM makes;
`jaxwheel.runtime.apply_legacy_fixes`). The same fit (the four synthetic manoeuvres with 1 % noise,
LM from two starts 30 % off, the per-element engine) runs in this process and in a subprocess on the
other runtime; the fitted values, standard errors, residuals and Jacobian must agree far inside
the standard errors. Runs in the default suite (this process on the default runtime) and in
`.ci/legacy_tests` (this process on the legacy runtime)."""

import sys
from pathlib import Path

import numpy as np
import pytest

from jaxwheel.runtime import cpu_runtime, legacy_supported

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from runtimes import on_the_other_runtime  # noqa: E402

NAMES = ("mu_A", "mu_S", "sAdhesion", "sSlide")


def fit_numbers() -> dict:
    """The fit's numbers (JSON-able): fitted values, standard errors, final loss, residuals, Jacobian."""
    from jaxwheel import identify as idf
    from jaxwheel.identify import synthetic as syn

    truth = {k: syn.TRUTH[k] for k in NAMES}
    base = syn.reference_wheel(mu_A=0.8, mu_S=0.6, sAdhesion=0.04, sSlide=0.12)
    param = idf.Parametrisation(NAMES, idf.base_values(base))
    problem = idf.Problem.build(base, syn.generate(noise=0.01, duration=1.0, n_samples=26, seed=5), param)
    starts = np.stack([param.unconstrained({k: truth[k] * f for k in NAMES}) for f in (1.3, 0.7)])
    res = idf.fit(problem, starts, steps=40)
    return {
        "fitted": [res.fitted[k] for k in NAMES],
        "se": res.uncertainty.se.tolist(),
        "loss": res.loss,
        "residuals": res.residuals.tolist(),
        "jacobian": res.jacobian.tolist(),
        "runtime": cpu_runtime(),
    }


@pytest.fixture(scope="module")
def both():
    here = fit_numbers()
    return here, on_the_other_runtime(__file__, "fit_numbers", here["runtime"])


@pytest.mark.skipif(not legacy_supported(), reason="this jaxlib has no legacy runtime")
def test_wheel_fit_same_on_both_runtimes(both):
    a, b = both
    se = np.asarray(a["se"])
    fa, fb = np.asarray(a["fitted"]), np.asarray(b["fitted"])
    # both recover the truth (1 % noise: within 4 standard errors) ...
    from jaxwheel.identify import synthetic as syn

    true = np.array([syn.TRUTH[k] for k in NAMES])
    assert np.all(np.abs(fa - true) < 4 * se), (fa, true, se)
    # ... and agree with each other far inside the standard errors. Not bitwise: the two compiled
    # programs round differently and the adaptive solver turns that into slightly different steps
    # (measured: 0.06 standard errors at most, the size of the difference between two programs on
    # one runtime; the wrong triangular solve of jaxlib 0.6.2 had moved LM's steps by O(1))
    assert np.all(np.abs(fa - fb) < 0.2 * se), (fa - fb, se)
    ra, rb = np.asarray(a["residuals"]), np.asarray(b["residuals"])
    Ja, Jb = np.asarray(a["jacobian"]), np.asarray(b["jacobian"])
    # measured: standard errors 7e-4, loss 5e-5, residuals 6e-3 and Jacobian 4e-4 of their largest
    np.testing.assert_allclose(a["se"], b["se"], rtol=3e-3)
    np.testing.assert_allclose(a["loss"], b["loss"], rtol=3e-4)
    assert np.max(np.abs(ra - rb)) < 2e-2 * np.max(np.abs(ra))
    assert np.max(np.abs(Ja - Jb)) < 2e-3 * np.max(np.abs(Ja))

"""XLA:CPU's runtime: the opt-in, the one-time note, and what the command line takes.

Each case runs in a fresh process: XLA reads its flags once, when JAX's backend starts.
"""

import os
import subprocess
import sys

import pytest

import jaxwheel as jw
from jaxwheel.runtime import LEGACY_FLAG, legacy_supported

SOLVE = """
import jax
jax.config.update("jax_enable_x64", True)
import numpy as np
import jaxwheel as jw
{before}
wheel = jw.SlippingWheel()
for vx in (1.0, 2.0):  # two solves: the note comes once
    jw.simulate(wheel, jw.initial_state(wheel, vx=vx), np.linspace(0.0, 0.1, 11))
print("runtime", jw.cpu_runtime())
"""


def python(code, xla_flags=None):
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    if xla_flags is not None:
        env["XLA_FLAGS"] = xla_flags
    return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)


def test_the_suite_runs_on_the_runtime_it_was_asked_for():
    legacy = os.environ.get("JAXWHEEL_TEST_RUNTIME") == "legacy" and legacy_supported()
    assert jw.cpu_runtime() == ("legacy" if legacy else "thunk")


@pytest.mark.skipif(not legacy_supported(), reason="this jaxlib has no legacy CPU runtime")
def test_vehicles_solve_on_the_legacy_runtime_after_its_self_check():
    """A quarter car from Python on the fast runtime: no refusal any more (tests/vehicle/test_vehicle_runtimes.py
    compares the runtimes), and the first solve ran the known-answer check."""
    code = (
        "import jax\njax.config.update('jax_enable_x64', True)\nimport numpy as np, jaxwheel as jw\n"
        "from jaxwheel import selfcheck\njw.use_fast_cpu_runtime()\ncar = jw.QuarterCar()\n"
        "tr = jw.simulate_vehicle(car, jw.vehicle_initial_state(car), np.linspace(0, 0.1, 5))\n"
        "print(jw.cpu_runtime(), int(tr.status), selfcheck._self_checked)"
    )
    done = python(code)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["legacy", "0", "True"]


def test_a_solve_on_the_thunk_runtime_notes_it_once_and_names_the_opt_in():
    done = python(SOLVE.format(before=""))
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().endswith("runtime thunk")
    notes = [line for line in done.stderr.splitlines() if "RuntimeNote" in line]
    assert len(notes) == 1, done.stderr
    if legacy_supported():
        assert "call jaxwheel.use_fast_cpu_runtime() before the first JAX computation" in notes[0]
        assert LEGACY_FLAG in notes[0]
    else:
        assert "has no faster runtime" in notes[0]


@pytest.mark.skipif(not legacy_supported(), reason="this jaxlib has no legacy CPU runtime")
def test_the_opt_in_before_the_first_computation_takes_the_legacy_runtime_silently():
    done = python(SOLVE.format(before="print('took', jw.use_fast_cpu_runtime())"))
    assert done.returncode == 0, done.stderr
    assert "took legacy" in done.stdout and done.stdout.strip().endswith("runtime legacy")
    assert "RuntimeNote" not in done.stderr


@pytest.mark.skipif(not legacy_supported(), reason="this jaxlib has no legacy CPU runtime")
def test_the_opt_in_after_jax_started_is_a_clear_error():
    done = python("import jax, jax.numpy as jnp, jaxwheel as jw\njnp.ones(2)\njw.use_fast_cpu_runtime()")
    assert done.returncode == 1
    assert "RuntimeError: jaxwheel.use_fast_cpu_runtime(): JAX has already started its CPU backend" in done.stderr


def test_a_runtime_named_in_the_users_xla_flags_wins():
    code = "import os, jaxwheel as jw\nprint(jw.use_fast_cpu_runtime(), os.environ['XLA_FLAGS'])"
    done = python(code, xla_flags="--xla_cpu_use_thunk_runtime=true")
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["thunk", "--xla_cpu_use_thunk_runtime=true"]


def test_importing_jaxwheel_sets_no_flag():
    done = python("import os, jaxwheel\njaxwheel.simulate\nprint(repr(os.environ.get('XLA_FLAGS')))")
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "None"


@pytest.mark.parametrize("left_side", [True, False])
@pytest.mark.parametrize("columns", [None, 1, 3])
def test_triangular_solves_are_right_on_the_runtime_in_use(left_side, columns):
    """Every variant of a triangular solve against NumPy, compiled on this process's runtime.
    jaxlib 0.6.2's legacy runtime got the one-column ones wrong (errors up to 1.4) until
    `jaxwheel.runtime.apply_legacy_fixes`, which the suite applies as the command line does."""
    import itertools

    import jax
    import jax.numpy as jnp
    import numpy as np

    rng = np.random.default_rng(0)
    m = rng.standard_normal((5, 5)) + 5 * np.eye(5)
    for lower, trans, unit in itertools.product([True, False], [0, 1], [False, True]):
        t = np.tril(m) if lower else np.triu(m)
        if unit:
            np.fill_diagonal(t, 1.0)
        op = t.T if trans else t
        if columns is None:  # a vector: scipy's interface (left side only)
            if not left_side:
                continue
            b = rng.standard_normal(5)
            got = jax.jit(
                lambda t, b: jax.scipy.linalg.solve_triangular(t, b, lower=lower, trans=trans, unit_diagonal=unit)
            )(t, b)
            want = np.linalg.solve(op, b)
        else:
            b = rng.standard_normal((5, columns) if left_side else (columns, 5))
            solve = lambda t, b: jax.lax.linalg.triangular_solve(
                t, b, left_side=left_side, lower=lower, transpose_a=bool(trans), unit_diagonal=unit
            )
            got = jax.jit(solve)(jnp.asarray(t), jnp.asarray(b))
            want = np.linalg.solve(op, b) if left_side else np.linalg.solve(op.T, b.T).T
        np.testing.assert_allclose(np.asarray(got), want, rtol=0, atol=1e-12, err_msg=f"{lower=} {trans=} {unit=}")


def test_known_answers_are_right_on_the_runtime_in_use():
    """The self-check's computations (one program) on this process's runtime: each within 1e-10 of its
    closed form or NumPy's answer (they are exact to a few ulps; Tsit5's 100 steps to 2e-13)."""
    from jaxwheel.selfcheck import SELF_CHECK_TOLERANCE, known_answer_errors

    errors = known_answer_errors()
    assert set(errors) == {
        "triangular_solve",
        "lapack_cholesky",
        "lapack_lu",
        "jaxwheel_cholesky",
        "jaxwheel_lu",
        "tsit5",
    }
    assert all(e <= SELF_CHECK_TOLERANCE for e in errors.values()), errors


def test_a_wrong_known_answer_stops_the_first_solve(monkeypatch):
    """A runtime that got a known answer wrong: the check raises once, naming the computation and the way
    out; a second call does not run it again."""
    import pytest

    from jaxwheel import selfcheck as runtime

    monkeypatch.setattr(runtime, "_self_checked", False)
    monkeypatch.setattr(runtime, "cpu_runtime", lambda: "legacy")  # as on the legacy runtime, whichever this is
    monkeypatch.setattr(runtime, "apply_legacy_fixes", lambda: None)  # (not patching this process's JAX)
    monkeypatch.setattr(runtime, "known_answer_errors", lambda: {"lapack_lu": 0.0, "triangular_solve": 0.7})
    with pytest.raises(
        RuntimeError,
        match=r"wrong answers in this process: triangular_solve \(error 0.7\)\. "
        r"Run on the default runtime: set XLA_FLAGS=--xla_cpu_use_thunk_runtime=true",
    ):
        runtime.self_check()
    runtime.self_check()  # once per process

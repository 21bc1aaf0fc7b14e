import os

from jaxwheel.runtime import use_fast_cpu_runtime

# The suite runs on XLA's default CPU runtime, the one that solves vehicles right. With
# JAXWHEEL_TEST_RUNTIME=legacy it runs on the fast legacy runtime instead (set before JAX starts;
# .ci/run does so for the wheel tests of .ci/legacy_tests; jaxlib >= 0.7.2 has no such runtime).
if os.environ.get("JAXWHEEL_TEST_RUNTIME") == "legacy":
    use_fast_cpu_runtime()

import jax  # noqa: E402

from jaxwheel.runtime import apply_legacy_fixes, cpu_runtime  # noqa: E402

if cpu_runtime() == "legacy":
    apply_legacy_fixes()

# In-process CLI tests must not write the user's compilation cache (the subprocess tests of
# tests/test_cli_compile.py give the command its own cache directory).
os.environ.setdefault("JAXWHEEL_COMPILATION_CACHE", "off")
# The tests are an entry point: float64 is switched on here, never by importing jaxwheel.
jax.config.update("jax_enable_x64", True)
# Two XLA CPU devices, for the multi-device sweep tests (must precede any JAX computation).
jax.config.update("jax_num_cpu_devices", 2)

import jax.numpy as jnp  # noqa: E402
import pytest  # noqa: E402

import jaxwheel as jw  # noqa: E402

N_SAVE = 201
"""Every simulation in the suite saves N_SAVE points, so one compiled solver per
structural configuration serves all tests (ts values are traced, not static)."""


def grid(t1: float, t0: float = 0.0):
    return jnp.linspace(t0, t1, N_SAVE)


@pytest.fixture(scope="session")
def reference_wheel():
    """The reference's body: radius 0.3, m 2, I_axis 0.06, I_long 0.12."""
    return jw.SlippingWheel(jw.SlipWheelJoint(), jw.WheelBody(m=2.0, I_axis=0.06, I_long=0.12))


@pytest.fixture(scope="session", autouse=True)
def shared_compilation_cache(tmp_path_factory):
    """One compilation-cache directory for the commands of the whole test run (tests/cli_run.py's
    `cli_env`), under pytest's temporary directory, never the user's: a structure that one test's
    command compiled and exported, the next test's command loads without tracing or compiling it."""
    from cli_run import SHARED_CACHE

    path = tmp_path_factory.mktemp("compilation-cache")
    os.environ[SHARED_CACHE] = str(path)
    yield path
    os.environ.pop(SHARED_CACHE, None)

"""Running the real `jaxwheel` command in a subprocess, the way a user runs it (shared by the CLI tests)."""

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


SHARED_CACHE = "JAXWHEEL_TEST_SHARED_CACHE"
"""The environment variable (set by conftest.py for the whole test run) naming the compilation-cache
directory that the commands of every test share, under pytest's temporary directory."""


def cli_env(cache_home: Path, shared: bool = True) -> dict[str, str]:
    """The user's environment with a private cache home (XDG_CACHE_HOME) and no test-only overrides.

    `shared`: the commands' compiled and exported programs go to the test run's shared compilation
    cache (`SHARED_CACHE`), so a structure that one test compiled loads in the next; False: to the
    user's default directory under `cache_home` (for tests of a fresh cache)."""
    e = {k: v for k, v in os.environ.items() if k not in ("EQX_ON_ERROR", "JAXWHEEL_COMPILATION_CACHE", SHARED_CACHE)}
    e["XDG_CACHE_HOME"] = str(cache_home)
    e["PYTHONPATH"] = str(ROOT)
    if shared and os.environ.get(SHARED_CACHE):
        e["JAXWHEEL_COMPILATION_CACHE"] = os.environ[SHARED_CACHE]
    return e


def jaxwheel(env, *args, cwd=ROOT, timeout=600):
    """`jaxwheel ARGS...` as a subprocess: its CompletedProcess with text stdout and stderr."""
    return subprocess.run(
        [sys.executable, "-m", "jaxwheel", *map(str, args)],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )

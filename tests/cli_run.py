"""Running the real `jaxwheel` command in a subprocess, the way a user runs it (shared by the CLI tests)."""

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def cli_env(cache_home: Path) -> dict[str, str]:
    """The user's environment with a private cache directory (XDG_CACHE_HOME) and no test-only overrides."""
    e = {k: v for k, v in os.environ.items() if k not in ("EQX_ON_ERROR", "JAXWHEEL_COMPILATION_CACHE")}
    e["XDG_CACHE_HOME"] = str(cache_home)
    e["PYTHONPATH"] = str(ROOT)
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

"""The command line as a user runs it, in fresh processes: the persistent compilation
cache (on by default) and one XLA CPU device per core for sweeps."""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from jaxwheel.runtime import legacy_supported

from conftest import N_SAVE

ROOT = Path(__file__).resolve().parents[1]
CONFIG = f"""
description = "cache test: a short sliding launch"
[body]
m = 2.0
[initial]
vx = 2.0
[time]
t1 = 0.2
n_save = {N_SAVE}
[output]
plot = false
"""
SWEEP = (
    CONFIG.replace("[output]\nplot = false\n", "")
    + """
[output]
name = "s"
metrics = ["distance"]
[sweep]
chunk_size = 4
batch_size = 2
[sweep.parameters]
"joint.mu_A" = {values = [0.8, 1.0]}
"initial.vx" = {values = [1.0, 2.0, 3.0, 4.0]}
"""
)


def run(args, cwd, env):
    return subprocess.run(
        [sys.executable, "-m", "jaxwheel.cli", *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=600
    )


@pytest.fixture
def env(tmp_path):
    # a user with an empty cache directory; nothing set for equinox, JAX or XLA
    e = {k: v for k, v in os.environ.items() if k not in ("EQX_ON_ERROR", "JAXWHEEL_COMPILATION_CACHE", "XLA_FLAGS")}
    e["XDG_CACHE_HOME"] = str(tmp_path / "xdg")
    return e


def cache_counts(stdout):
    m = re.search(r"compile cache\s+(\d+) program\(s\) loaded from the cache, (\d+) compiled and stored", stdout)
    assert m, stdout
    return int(m.group(1)), int(m.group(2))


def test_second_process_loads_the_solver_from_the_default_cache(tmp_path, env):
    cfg = tmp_path / "launch.toml"
    cfg.write_text(CONFIG)
    first = run(["simulate", str(cfg), "--output-dir", str(tmp_path / "out")], tmp_path, env)
    assert first.returncode == 0, first.stderr
    hits, stored = cache_counts(first.stdout)
    assert hits == 0 and stored >= 2  # the solve and the observables at least
    assert "note" not in first.stderr  # no warning that the cache cannot store the programs
    # the command took XLA:CPU's fast runtime by itself, where this jaxlib has it
    runtime = "legacy" if legacy_supported() else "thunk"
    assert re.search(rf"runtime\s+jax \S+, XLA:CPU {runtime} runtime", first.stdout), first.stdout
    assert any((tmp_path / "xdg" / "jaxwheel" / "xla").iterdir())  # the user cache directory
    second = run(["simulate", str(cfg), "--output-dir", str(tmp_path / "out")], tmp_path, env)
    assert second.returncode == 0, second.stderr
    hits2, stored2 = cache_counts(second.stdout)
    # none recompiled: every program the second run needs is loaded (the solve and the observables at
    # least). It needs fewer than the first compiled: it traces nothing, so the small programs that
    # tracing itself ran are not run again; the exported solve and observables are loaded instead.
    assert hits2 >= 2 and stored2 == 0
    exported = re.search(r"(\d+) exported program\(s\) loaded, (\d+) traced", second.stdout)
    assert exported and int(exported.group(1)) >= 2 and exported.group(2) == "0", second.stdout
    x1 = re.search(r"final centre\s+x = (\S+) m", first.stdout).group(1)
    assert x1 == re.search(r"final centre\s+x = (\S+) m", second.stdout).group(1)


def test_no_compilation_cache_writes_nothing(tmp_path, env):
    cfg = tmp_path / "launch.toml"
    cfg.write_text(CONFIG)
    # and a runtime named in the user's XLA_FLAGS wins over the command's choice
    res = run(
        ["simulate", str(cfg), "--output-dir", str(tmp_path / "out"), "--no-compilation-cache"],
        tmp_path,
        dict(env, XLA_FLAGS="--xla_cpu_use_thunk_runtime=true"),
    )
    assert res.returncode == 0, res.stderr
    assert "compile cache" not in res.stdout
    assert re.search(r"runtime\s+jax \S+, XLA:CPU thunk runtime", res.stdout), res.stdout
    assert not (tmp_path / "xdg" / "jaxwheel").exists()


def test_sweep_runs_one_device_per_core(tmp_path, env):
    """Importing jaxwheel initialises no JAX backend, so the sweep can split the host into
    one XLA CPU device per core (it used to be stuck on 1)."""
    cfg = tmp_path / "sweep.toml"
    cfg.write_text(SWEEP)
    res = run(
        ["sweep", str(cfg), "--output-dir", str(tmp_path / "out"), "--no-progress", "--no-compilation-cache"],
        tmp_path,
        env,
    )
    assert res.returncode == 0, res.stderr
    cores = len(os.sched_getaffinity(0))
    assert f"running on      {cores} CPU device(s)" in res.stdout, res.stdout
    assert "already initialised" not in res.stdout
    res = run(
        [
            "sweep",
            str(cfg),
            "--output-dir",
            str(tmp_path / "out2"),
            "--no-progress",
            "--no-compilation-cache",
            "--devices",
            "2",
        ],
        tmp_path,
        env,
    )
    assert res.returncode == 0, res.stderr
    assert "running on      2 CPU device(s)" in res.stdout and "status          success 8" in res.stdout, res.stdout

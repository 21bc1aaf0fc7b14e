"""jaxwheel.use_compilation_cache: a Python program's second run loads the compiled solver, and
(jaxwheel.exported) loads the exported solve and observables so that it traces nothing; a changed
static field traces again; a corrupt entry is reported once, deleted and rebuilt. Every process here
has its own cache directory under pytest's tmp_path, never the user's."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from jaxwheel.exported import SUFFIX

ROOT = Path(__file__).resolve().parents[1]

SCRIPT = """
import json, os, sys
import jax
jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp
import jaxwheel as jw
where = jw.use_compilation_cache(*sys.argv[1:])
wheel = jw.SlippingWheel(jw.SlipWheelJoint(), jw.WheelBody())
traj = jw.simulate(wheel, jw.initial_state(wheel, der_angles=(0, 5, 0)), jnp.linspace(0, 0.1, 11))
from jaxwheel import compilation_cache
print(json.dumps({"where": where and str(where), "eqx": os.environ.get("EQX_ON_ERROR"), **compilation_cache.STATS}))
"""

EXPORTED = """
import json, os, sys
cache, elastic, compare = sys.argv[1], sys.argv[2] == "elastic", sys.argv[3] == "compare"
if compare:  # before equinox is imported: the plain jit's program is the one the cache stores
    os.environ["EQX_ON_ERROR"] = "nan"
import jax
jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp
import numpy as np
import jaxwheel as jw
out = {}
use = lambda: jw.use_compilation_cache() if cache == "default" else jw.use_compilation_cache(cache)
if not compare:
    out["where"] = str(use())
import importlib
import equinox as eqx
from jaxwheel import compilation_cache, exported

simulate = importlib.import_module("jaxwheel.simulate")
wheel = jw.SlippingWheel(jw.SlipWheelJoint(elastic_contact=elastic), jw.WheelBody())
state0 = jw.initial_state(wheel, der_angles=(0, 5, 0), vx=1.0)
ts = jnp.linspace(0, 0.1, 11)
if compare:  # the plain jit's result first (the cache still off), in this process
    plain = jw.simulate(wheel, state0, ts)
    out["plain_traces"] = eqx.debug.get_num_traces(simulate.batched_solve)
    out["where"] = str(use())
traj = jw.simulate(wheel, state0, ts)
if compare:
    out["same_as_plain"] = all(
        np.array_equal(np.asarray(getattr(plain, k)), np.asarray(getattr(traj, k)), equal_nan=True)
        for k in ("x", "y", "z", "v_0", "w_0", "R", "f_n", "energy", "num_steps", "status")
    )
out.update(x=np.asarray(traj.x).tolist(), f_n=np.asarray(traj.f_n).tolist(), status=int(traj.status),
           eqx=os.environ.get("EQX_ON_ERROR"), traces=eqx.debug.get_num_traces(simulate.batched_solve),
           **exported.STATS, **compilation_cache.STATS)
print(json.dumps(out))
"""


def environment(tmp_path: Path) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("EQX_ON_ERROR", "JAXWHEEL_COMPILATION_CACHE")}
    env.update(XDG_CACHE_HOME=str(tmp_path / "xdg"), PYTHONPATH=str(ROOT))
    return env


def run(tmp_path, *args):
    p = subprocess.run(
        [sys.executable, "-c", SCRIPT, *args],
        cwd=tmp_path,
        env=environment(tmp_path),
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout.splitlines()[-1])


def run_exported(cache: Path, elastic: bool = False, compare: bool = False):
    """EXPORTED in a fresh process whose cache directory is the default one, `cache` (XDG_CACHE_HOME
    = tmp/xdg): its figures and its stderr."""
    top = cache.parents[2]
    assert cache == top / "xdg" / "jaxwheel" / "xla"
    args = ["default", "elastic" if elastic else "rigid", "compare" if compare else "-"]
    p = subprocess.run(
        [sys.executable, "-c", EXPORTED, *args],
        cwd=top,
        env=environment(top),
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout.splitlines()[-1]), p.stderr


def entries(cache: Path) -> dict[str, int]:
    return {p.name: p.stat().st_size for p in (cache / "exported").glob(f"*{SUFFIX}")}


@pytest.fixture(scope="module")
def cold(tmp_path_factory):
    """The first process on an empty cache directory: its figures and the entries it stored."""
    cache = tmp_path_factory.mktemp("exported") / "xdg" / "jaxwheel" / "xla"
    first, _ = run_exported(cache)
    first["entries"] = entries(cache)
    return cache, first


def test_off_turns_it_off(tmp_path):
    out = run(tmp_path, "off")
    assert out == {"where": None, "eqx": None, "hits": 0, "misses": 0}
    assert not (tmp_path / "xdg").exists()


def test_a_cold_process_exports_the_solve_and_the_observables(cold):
    cache, first = cold
    # the default directory (the user's, here under tmp_path), and EQX_ON_ERROR set by use_compilation_cache
    assert first["where"] == str(cache) and first["eqx"] == "nan"
    assert first["misses"] >= 2 and first["hits"] == 0  # compiled and stored: the solve and the observables at least
    assert first["traces"] == 1 and first["stored"] == 2 and first["loaded"] == 0 and first["corrupt"] == 0
    assert len(first["entries"]) == 2
    assert first["status"] == 0 and len(first["x"]) == 11


def test_a_second_process_traces_nothing(cold):
    cache, first = cold
    second, stderr = run_exported(cache)
    assert second["traces"] == 0 and second["traced"] == 0 and second["loaded"] == 2, second
    # nothing compiled: XLA's cache supplied the executables. The second run needs fewer programs than
    # the first compiled: it traces nothing, so the small programs that tracing ran are not run again.
    assert second["misses"] == 0 and second["hits"] >= 2
    assert second["x"] == first["x"] and second["f_n"] == first["f_n"]  # the same program on the same machine
    assert "note" not in stderr


def test_a_changed_static_field_traces_again(cold):
    cache, first = cold
    before = entries(cache)
    elastic, _ = run_exported(cache, elastic=True)
    assert elastic["traces"] == 1 and elastic["stored"] == 2 and elastic["loaded"] == 0, elastic
    assert set(before) < set(entries(cache)) and len(entries(cache)) == len(before) + 2
    # the elastic contact is another model: its own result, not the rigid one's from the cache
    assert elastic["f_n"] != first["f_n"]


def test_a_corrupt_entry_is_reported_once_deleted_and_rebuilt(cold):
    cache, first = cold
    for name, size in entries(cache).items():  # every entry cut in half: the rigid wheel's among them
        path = cache / "exported" / name
        path.write_bytes(path.read_bytes()[: size // 2])
    # this process solves with the plain jit first (cache off), then through the cache
    again, stderr = run_exported(cache, compare=True)
    assert stderr.count("is unreadable") == 1, stderr  # one line for the process, however many entries
    assert again["corrupt"] == 2 and again["stored"] == 2, again
    assert again["plain_traces"] == 1 and again["traces"] == 1  # exporting reused the plain jit's trace
    assert again["same_as_plain"]  # the exported program gives bitwise the plain jit's result in one process
    assert again["x"] == first["x"] and again["f_n"] == first["f_n"]
    rebuilt = entries(cache)
    for name, size in first["entries"].items():  # written whole again (the same program, give or take metadata)
        assert rebuilt[name] > 0.9 * size
    healed, stderr = run_exported(cache)
    assert healed["traces"] == 0 and healed["loaded"] == 2 and healed["corrupt"] == 0 and "unreadable" not in stderr

"""jaxwheel.exported: a second process loads the exported solve and traces nothing; a changed static
field traces again; a corrupt entry is reported once, deleted and rebuilt. Every process here has its
own cache directory under pytest's tmp_path, never the user's."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from jaxwheel.exported import SUFFIX

ROOT = Path(__file__).resolve().parents[1]

SCRIPT = """
import json, os, sys
os.environ["EQX_ON_ERROR"] = "nan"  # before equinox is imported: the plain run's program is the same one
import jax
jax.config.update("jax_enable_x64", True)
import equinox as eqx
import importlib
import jax.numpy as jnp
import numpy as np
import jaxwheel as jw
from jaxwheel import compilation_cache, exported

simulate = importlib.import_module("jaxwheel.simulate")
cache, elastic, compare = sys.argv[1], sys.argv[2] == "elastic", sys.argv[3] == "compare"
wheel = jw.SlippingWheel(jw.SlipWheelJoint(elastic_contact=elastic), jw.WheelBody())
state0 = jw.initial_state(wheel, der_angles=(0, 5, 0), vx=1.0)
ts = jnp.linspace(0, 0.1, 11)
out = {}
if compare:  # the plain jit's result first (the cache still off), in this process
    plain = jw.simulate(wheel, state0, ts)
    out["plain_traces"] = eqx.debug.get_num_traces(simulate.batched_solve)
jw.use_compilation_cache(cache)
traj = jw.simulate(wheel, state0, ts)
if compare:
    out["same_as_plain"] = all(
        np.array_equal(np.asarray(getattr(plain, k)), np.asarray(getattr(traj, k)), equal_nan=True)
        for k in ("x", "y", "z", "v_0", "w_0", "R", "f_n", "energy", "num_steps", "status")
    )
out.update(x=np.asarray(traj.x).tolist(), f_n=np.asarray(traj.f_n).tolist(), status=int(traj.status),
           traces=eqx.debug.get_num_traces(simulate.batched_solve), **exported.STATS, **compilation_cache.STATS)
print(json.dumps(out))
"""


def run(cache: Path, elastic: bool = False, compare: bool = False):
    env = {k: v for k, v in os.environ.items() if k not in ("JAXWHEEL_COMPILATION_CACHE", "EQX_ON_ERROR")}
    env.update(PYTHONPATH=str(ROOT), XDG_CACHE_HOME=str(cache.parent / "xdg"))
    args = [str(cache), "elastic" if elastic else "rigid", "compare" if compare else "-"]
    p = subprocess.run([sys.executable, "-c", SCRIPT, *args], env=env, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout.splitlines()[-1]), p.stderr


def entries(cache: Path) -> dict[str, int]:
    return {p.name: p.stat().st_size for p in (cache / "exported").glob(f"*{SUFFIX}")}


@pytest.fixture(scope="module")
def cold(tmp_path_factory):
    cache = tmp_path_factory.mktemp("exported") / "cache"
    first, _ = run(cache, compare=True)
    first["entries"] = entries(cache)
    return cache, first


def test_a_cold_process_exports_the_solve_with_the_plain_jit_result(cold):
    cache, first = cold
    # the cache-off run traced the solve once; exporting it reused that trace
    assert first["plain_traces"] == 1 and first["traces"] == 1
    assert first["same_as_plain"]  # the exported program gives bitwise the plain jit's result here
    assert first["stored"] == 2 and first["loaded"] == 0 and first["corrupt"] == 0  # the solve and the observables
    assert len(first["entries"]) == 2
    assert first["status"] == 0 and np.all(np.isfinite(first["x"]))
    assert not (cache.parent / "xdg").exists()  # nothing in the user's cache directory


def test_a_second_process_traces_nothing(cold):
    cache, first = cold
    second, stderr = run(cache)
    assert second["traces"] == 0 and second["traced"] == 0 and second["loaded"] == 2, second
    assert second["misses"] == 0 and second["hits"] >= 1  # XLA's cache supplied the executables
    assert second["x"] == first["x"] and second["f_n"] == first["f_n"]  # the same program on the same machine
    assert "note" not in stderr


def test_a_changed_static_field_traces_again(cold):
    cache, first = cold
    before = entries(cache)
    elastic, _ = run(cache, elastic=True)
    assert elastic["traces"] == 1 and elastic["stored"] == 2 and elastic["loaded"] == 0, elastic
    assert set(before) < set(entries(cache)) and len(entries(cache)) == len(before) + 2
    # the elastic contact is another model: its own result, not the rigid one's from the cache
    assert elastic["f_n"] != first["f_n"]


def test_a_corrupt_entry_is_reported_once_deleted_and_rebuilt(cold):
    cache, first = cold
    sizes = entries(cache)
    for name, size in sizes.items():  # every entry of the store cut in half: the rigid wheel's among them
        path = cache / "exported" / name
        path.write_bytes(path.read_bytes()[: size // 2])
    again, stderr = run(cache)
    assert stderr.count("is unreadable") == 1, stderr  # one line for the process, however many entries
    assert again["corrupt"] == 2 and again["traces"] == 1 and again["stored"] == 2, again
    assert again["x"] == first["x"] and again["f_n"] == first["f_n"]
    rebuilt = entries(cache)
    for name, size in first["entries"].items():  # written whole again (the same program, give or take its metadata)
        assert rebuilt[name] > 0.9 * size
    healed, stderr = run(cache)
    assert healed["traces"] == 0 and healed["loaded"] == 2 and healed["corrupt"] == 0 and "unreadable" not in stderr

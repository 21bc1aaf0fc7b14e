"""jaxwheel.use_compilation_cache: a Python program's second run loads the compiled solver."""

import json
import os
import subprocess
import sys
from pathlib import Path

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


def run(tmp_path, *args):
    env = {k: v for k, v in os.environ.items() if k not in ("EQX_ON_ERROR", "JAXWHEEL_COMPILATION_CACHE")}
    env.update(XDG_CACHE_HOME=str(tmp_path / "xdg"), PYTHONPATH=str(ROOT))
    p = subprocess.run([sys.executable, "-c", SCRIPT, *args], cwd=tmp_path, env=env, capture_output=True, text=True,
                       timeout=600)
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout.splitlines()[-1])


def test_a_second_process_loads_what_the_first_compiled(tmp_path):
    first = run(tmp_path)
    assert first["where"] == str(tmp_path / "xdg" / "jaxwheel" / "xla") and first["eqx"] == "nan"
    assert first["misses"] >= 1 and first["hits"] == 0
    second = run(tmp_path)
    assert second["hits"] == first["misses"] and second["misses"] == 0, (first, second)


def test_off_turns_it_off(tmp_path):
    out = run(tmp_path, "off")
    assert out == {"where": None, "eqx": None, "hits": 0, "misses": 0}
    assert not (tmp_path / "xdg").exists()

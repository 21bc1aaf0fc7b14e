"""Running a test module's function in a subprocess on the other XLA:CPU runtime (legacy or thunk)."""

import json
import os
import subprocess
import sys
from pathlib import Path

from jaxwheel.runtime import LEGACY_FLAG


def on_the_other_runtime(module_file: str, function: str, here: str) -> dict:
    """`function()` of the test module at `module_file` (it returns a JSON-able dict with a "runtime" key), in a
    fresh process on the runtime other than `here` (this process's, `jaxwheel.cpu_runtime()`)."""
    env = dict(os.environ)
    other = "thunk" if here == "legacy" else "legacy"
    flags = env.get("XLA_FLAGS", "").replace(LEGACY_FLAG, "")
    env["XLA_FLAGS"] = flags + (" " + LEGACY_FLAG if other == "legacy" else " --xla_cpu_use_thunk_runtime=true")
    env.pop("JAXWHEEL_TEST_RUNTIME", None)
    path = Path(module_file)
    code = (
        "import jax, json, sys; jax.config.update('jax_enable_x64', True)\n"
        "from jaxwheel.runtime import apply_legacy_fixes, cpu_runtime\n"
        "cpu_runtime() == 'legacy' and apply_legacy_fixes()\n"
        f"sys.path.insert(0, {str(path.parent)!r})\n"
        f"from {path.stem} import {function}\n"
        f"print(json.dumps({function}()))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    there = json.loads(out.stdout.strip().splitlines()[-1])
    assert there["runtime"] == other, (there["runtime"], out.stderr[-2000:])
    return there

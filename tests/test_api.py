"""The public API (jaxwheel/__init__.py): every listed name imports, lazily, and importing touches no JAX state."""

import os
import subprocess
import sys

import pytest

import jaxwheel as jw


def test_every_public_name_imports_and_is_listed():
    assert len(set(jw.__all__)) == len(jw.__all__)
    assert set(jw.__all__) <= set(dir(jw))
    for name in jw.__all__:
        value = getattr(jw, name)
        assert not isinstance(value, type(sys)), name  # never the submodule of the same name
        assert getattr(value, "__name__", name) == name
    from jaxwheel import SlipWheelJoint, simulate  # noqa: F401
    import jaxwheel.simulate  # noqa: F401  (the submodule of the same name does not hide the function)

    assert callable(jw.simulate) and jw.simulate.__module__ == "jaxwheel.simulate"
    with pytest.raises(AttributeError, match="no attribute 'not_a_name'"):
        jw.not_a_name


IMPORT = """
import importlib, sys
import jaxwheel
assert "jax" not in sys.modules  # names are imported on first use
for name in jaxwheel.__all__:
    getattr(jaxwheel, name)
for module in ("config", "sweep", "storage", "parameters", "batching", "viz", "cli", "identify"):
    importlib.import_module("jaxwheel." + module)
import jax
from jax._src import xla_bridge
assert not xla_bridge.backends_are_initialized(), "importing jaxwheel started a JAX backend"
assert not jax.config.jax_enable_x64, "importing jaxwheel flipped jax_enable_x64"
"""


def test_importing_jaxwheel_starts_no_backend_and_sets_no_config():
    # The CLI sets devices and float64 before JAX starts: that only works if imports leave JAX alone.
    env = {k: v for k, v in os.environ.items() if k != "JAX_ENABLE_X64"}
    done = subprocess.run([sys.executable, "-c", IMPORT], capture_output=True, text=True, env=env)
    assert done.returncode == 0, done.stderr


def test_the_type_checking_block_lists_exactly_the_lazy_api():
    """What type checkers see (`if TYPE_CHECKING:` imports `from .module import name as name`) is
    what `_API` imports lazily at run time: the same names from the same modules."""
    import ast
    from pathlib import Path

    tree = ast.parse(Path(jw.__file__).read_text())
    block = next(n for n in tree.body if isinstance(n, ast.If) and getattr(n.test, "id", "") == "TYPE_CHECKING")
    seen = {}
    for node in block.body:
        assert isinstance(node, ast.ImportFrom) and node.level == 1, ast.dump(node)
        for alias in node.names:
            assert alias.asname == alias.name, f"{alias.name} must be re-exported as itself (as {alias.name})"
            seen.setdefault(node.module, []).append(alias.name)
    assert {m: sorted(n) for m, n in seen.items()} == {m: sorted(n) for m, n in jw._API.items()}
    assert (Path(jw.__file__).parent / "py.typed").exists()

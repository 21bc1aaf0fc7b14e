"""What a newcomer met on a fresh clone (issue 33), run the way they ran it: the real `jaxwheel` command,
or a Python script, in a subprocess.

- a note is never shown where its advice cannot be followed, a warning is one line (never Python's
  source line, never inside a stage line), and a user's XLA_FLAGS that conflicts with a command is a
  one-line error, exit 2;
- the stage lines' compile counts add up to the summary's;
- a script run from the folder that holds the clone imports the package, not the clone's folder;
- one spelling ([output], plot) and `--set` in every config-reading command, the old spellings read
  with one warning line; a store opens with `xarray.open_zarr(path)` without a warning;
- a fit that stops short says so and prints the command to try;
- `jw.stage` prints what a Python program waits on, as the command does.
"""

import os
import re
import subprocess
import sys
import time
import warnings

import numpy as np
import pytest

from cli_run import ROOT, cli_env, jaxwheel
from jaxwheel.runtime import LEGACY_FLAG, LEGACY_REFUSED, legacy_supported

SHORT = ["--set", "time.t1=0.2", "--set", "time.n_save=21"]


@pytest.fixture(scope="module")
def env(tmp_path_factory):
    e = cli_env(tmp_path_factory.mktemp("xdg"))
    e.pop("XLA_FLAGS", None)
    return e


def python(code, env, cwd=ROOT):
    return subprocess.run([sys.executable, "-c", code], cwd=cwd, env=env, capture_output=True, text=True, timeout=600)


# ----------------------------------------------------------------------------- 1 and 2: notes, warnings, counts


# A vehicle run shows no note and no warning source line, and the stage lines' compile counts add up
# to the summary's: tests/test_cli_first_use.py asserts both on the runs it makes anyway.


def test_a_warning_in_a_stage_is_one_line_after_it_and_library_notices_are_not_shown(env):
    code = (
        "import warnings\nfrom jaxwheel.cli import common\nwith common.console_warnings():\n"
        "    stages = common.Stages()\n    with stages('working'):\n"
        "        warnings.warn('a thing\\n  the user should know', UserWarning)\n"
        "        warnings.warn('an API notice for developers', FutureWarning)\n"
        "        warnings.warn('old API', DeprecationWarning)\n"
    )
    p = python(code, env)
    assert p.returncode == 0, p.stderr
    lines = p.stderr.splitlines()
    assert len(lines) == 2, p.stderr
    assert re.fullmatch(r"jaxwheel: working \.\.\. \d+\.\d s", lines[0]), p.stderr
    assert lines[1] == "jaxwheel: warning: UserWarning: a thing the user should know"


@pytest.mark.skipif(
    "vehicle" not in LEGACY_REFUSED or not legacy_supported(), reason="vehicles run on the legacy runtime: no conflict"
)
def test_xla_flags_selecting_a_runtime_the_vehicle_refuses_is_a_one_line_error(env):
    t = time.perf_counter()
    p = jaxwheel({**env, "XLA_FLAGS": LEGACY_FLAG}, "simulate", "configs/car_step_steer.toml")
    assert (p.returncode, p.stdout) == (2, "")
    assert len(p.stderr.splitlines()) == 1, p.stderr
    assert p.stderr.startswith(f"jaxwheel: error: XLA_FLAGS ({LEGACY_FLAG}) selects XLA:CPU's legacy runtime")
    assert time.perf_counter() - t < 5.0  # before JAX starts


def test_xla_flags_with_another_device_count_than_devices_is_a_one_line_error(env, tmp_path):
    p = jaxwheel(
        {**env, "XLA_FLAGS": "--xla_force_host_platform_device_count=3"},
        "sweep",
        "configs/sweep_small.toml",
        "--devices",
        "2",
        "--output-dir",
        tmp_path,
    )
    assert (p.returncode, p.stdout) == (2, "")
    assert p.stderr == (
        "jaxwheel: error: --devices 2 conflicts with XLA_FLAGS "
        "--xla_force_host_platform_device_count=3; give one of them\n"
    )


@pytest.mark.skipif(not legacy_supported(), reason="this jaxlib has no legacy runtime")
def test_a_python_solve_on_a_runtime_the_user_named_gets_no_note(env):
    code = (
        "import jax\njax.config.update('jax_enable_x64', True)\nimport numpy as np, jaxwheel as jw\n"
        "w = jw.SlippingWheel()\njw.simulate(w, jw.initial_state(w, vx=1.0), np.linspace(0, 0.05, 3))\n"
    )
    p = python(code, {**env, "XLA_FLAGS": "--xla_cpu_use_thunk_runtime=true"})
    assert p.returncode == 0, p.stderr
    # the opt-in would not override the user's flag: no advice (without a flag the note comes:
    # tests/test_runtime.py, and the script of the last test below)
    assert "RuntimeNote" not in p.stderr


# ----------------------------------------------------------------------------- 3: the clone's folder


def test_a_script_beside_the_clone_imports_the_package(tmp_path):
    """The newcomer ran Python from the folder holding the clone (named like the package)."""
    (tmp_path / "jaxwheel").symlink_to(ROOT)
    e = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    p = python("import jaxwheel as jw\nprint(jw.__file__)\nprint(jw.simulate.__module__)", e, cwd=tmp_path)
    # an install made before pyproject.toml's package-dir (a finder after Python's own search) fails
    # here: `pip install -e .` again
    assert p.returncode == 0, p.stderr
    assert p.stdout.split() == [str(ROOT / "jaxwheel" / "__init__.py"), "jaxwheel.simulate"], p.stdout


# ----------------------------------------------------------------------------- 4 and 6: one spelling, --set, zarr

OLD_SWEEP = """
[time]
t1 = 0.1
n_save = 5
[outputs]
name = "old"
metrics = ["distance"]
[sweep]
chunk_size = 2
batch_size = 2
[sweep.parameters]
"initial.vx" = {values = [1.0, 2.0]}
"""


def test_a_sweep_in_the_old_spelling_runs_with_one_warning_and_takes_set(env, tmp_path):
    cfg = tmp_path / "old_sweep.toml"
    cfg.write_text(OLD_SWEEP)
    p = jaxwheel(
        env,
        "sweep",
        cfg,
        "--output-dir",
        tmp_path,
        "--no-progress",
        "--set",
        "output.name=new",
        "--set",
        "sweep.chunk_size=1",
        "--set",
        "sweep.batch_size=1",
    )
    assert p.returncode == 0, p.stderr
    warned = [line for line in p.stderr.splitlines() if "warning" in line]
    assert warned == [
        f"jaxwheel: warning: {cfg}: [outputs] is now spelt [output] (the same in every command); "
        "[outputs] is read as [output] until the next release"
    ], p.stderr
    assert "2 cases in 2 chunks of 1" in p.stdout
    assert '  overrides       output.name = "new", sweep.chunk_size = 1, sweep.batch_size = 1' in p.stdout
    store = tmp_path / "new.zarr"
    assert store.is_dir() and not (tmp_path / "old.zarr").exists()
    # the store opens as docs/sweeps.md shows it, without a warning (consolidated metadata)
    import xarray as xr

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ds = xr.open_zarr(store)
        assert ds.attrs["config"].rstrip().endswith("# sweep.batch_size = 1")
        assert np.all(np.asarray(ds["distance"]) > 0)


def test_every_config_reading_command_takes_set_and_spells_the_shared_keys_alike():
    from jaxwheel.cli.main import build_parser
    from jaxwheel.config import schema, toml
    from jaxwheel.config import fit as fit_config

    sub = build_parser()._subparsers._group_actions[0].choices
    reads_config = {name for name, p in sub.items() if any(a.dest == "config" for a in p._actions)}
    assert reads_config == {"simulate", "sweep", "fit"}
    for name in reads_config:
        assert "--set" in sub[name]._option_string_actions, name
    # the sections and keys of every command's config: no two commands spell one thing two ways
    schemas = {
        "simulate": {k: set(v or ()) for k, v in schema.SIMULATION.items()},
        "simulate (vehicle)": {k: set(v or ()) for k, v in schema.VEHICLE.items()},
        "sweep": {"sweep": set(schema.SWEEP_KEYS), "output": set(schema.SWEEP_OUTPUT_KEYS)},
        "fit": {"fit": set(schema.FIT_KEYS), "output": set(schema.FIT_OUTPUT_KEYS)},
        "fit (its loader)": {"output": set(fit_config.OUTPUT_KEYS)},
        "fit (a rig fit)": {"output": set(schema.FIT_OUTPUT_KEYS)},
    }

    def variants(n):  # a plural and a singular of one word
        return {n + "s", n.removesuffix("s")} - {n}

    for a, sa in schemas.items():
        for b, sb in schemas.items():
            if a == b:
                continue
            for sec in sa:  # a section of one command spelt otherwise in another
                assert not {v for v in variants(sec) if v in sb and sec not in sb}, (a, b, sec)
            for sec in set(sa) & set(sb):  # a key of a shared section spelt otherwise in another
                for key in sa[sec]:
                    assert not {v for v in variants(key) if v in sb[sec] and key not in sb[sec]}, (a, b, sec, key)
    for sch in schemas.values():  # every command writes to [output] directory / name
        assert {"directory", "name"} <= sch["output"]
    figures = {name: "plot" in sch["output"] for name, sch in schemas.items()}
    assert figures == {
        "simulate": True,
        "simulate (vehicle)": True,
        "sweep": False,
        "fit": True,
        "fit (its loader)": True,
        "fit (a rig fit)": True,
    }
    # the old spellings are read as the new ones
    with pytest.warns(toml.ConfigDeprecation, match=r"old.toml: \[outputs\] is now spelt \[output\]"):
        assert toml.respell({"outputs": {"name": "x"}}, "old.toml") == {"output": {"name": "x"}}
    with pytest.warns(toml.ConfigDeprecation, match=r"\[output\] plots is now spelt \[output\] plot"):
        assert toml.respell({"output": {"plots": False}}, "old.toml") == {"output": {"plot": False}}


# ----------------------------------------------------------------------------- 5: a fit that stops short


def test_a_fit_that_stops_short_says_so_and_prints_the_command_to_try(env, tmp_path):
    p = jaxwheel(env, "fit", "configs/fit_mf_rig.toml", "--output-dir", tmp_path, "--set", "fit.steps=1", "--no-plot")
    assert p.returncode == 0, p.stderr  # docs/cli.md: a fit exits 0 converged or not; its summary says which
    lines = p.stdout.splitlines()
    assert any(s.startswith("  overrides       fit.steps = 1") for s in lines), p.stdout
    i = next(k for k, s in enumerate(lines) if s.startswith("  WARNING: not converged: the best start used all 1 "))
    assert lines[i + 1] == "  try             jaxwheel fit configs/fit_mf_rig.toml --set fit.steps=2"
    assert (tmp_path / "fit_mf_rig.tir").exists() and (tmp_path / "fit_mf_rig.json").exists()


# ----------------------------------------------------------------------------- 7 and 9: the Python side


def test_the_public_tir_reader_and_the_stage_lines_of_a_script(env):
    code = (
        "import jax\njax.config.update('jax_enable_x64', True)\nimport numpy as np, jaxwheel as jw\n"
        "tire = jw.MagicFormula.from_tir('configs/tires/passenger_mf52.tir', LMUX=0.8)\n"
        "from jaxwheel.tire import tir\n"
        "print(float(tire.LMUX), float(tire.PDX1) == tir.coefficients(tir.read_tir('configs/tires/passenger_mf52.tir'))['PDX1'])\n"
        "w = jw.SlippingWheel()\ns0 = jw.initial_state(w, vx=1.0)\n"
        "for what in ('one wheel', 'again'):\n"
        "    with jw.stage(what):\n        jw.simulate(w, s0, np.linspace(0, 0.05, 3))\n"
    )
    p = python(code, {**env, "JAXWHEEL_COMPILATION_CACHE": "off"})
    assert p.returncode == 0, p.stderr
    assert p.stdout.split() == ["0.8", "True"]
    lines = [s for s in p.stderr.splitlines() if s.startswith("jaxwheel: ")]
    assert re.fullmatch(r"jaxwheel: one wheel \.\.\. \d+\.\d s \([1-9]\d* program\(s\) compiled\)", lines[0]), p.stderr
    assert re.fullmatch(r"jaxwheel: again \.\.\. \d+\.\d s \(nothing compiled\)", lines[1]), p.stderr
    # the runtime note of the first solve (this script did not opt in) follows the line, not inside it
    note = p.stderr.splitlines()[1]
    assert "RuntimeNote" in note and "faster" in note, p.stderr

"""Every command behaves (issue 16), run the way a user runs it: the real command in a subprocess.

Outputs are checked before any work, Ctrl-C leaves with status 130 and one line (a sweep's summary
is what its store holds, and the store resumes), the phases are reported on stderr, and the
messages say what they mean. The runs are tiny (t1, n_save through --set) and share one
compilation cache directory, so a program compiled by one test is loaded by the next.
"""

import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from cli_run import ROOT, cli_env, jaxwheel

SHORT = ["--set", "time.t1=0.3", "--set", "time.n_save=31"]


@pytest.fixture(scope="module")
def env(tmp_path_factory):
    return cli_env(tmp_path_factory.mktemp("xdg"))


@pytest.fixture(scope="module")
def simulated(env, tmp_path_factory):
    """One short run of the default config with an override: its outputs, stdout and stderr."""
    out = tmp_path_factory.mktemp("sim")
    p = jaxwheel(env, "simulate", "configs/default.toml", "--output-dir", out, *SHORT, "--set", "joint.mu_A=1.1")
    assert p.returncode == 0, p.stderr
    return out, p


# ----------------------------------------------------------------------------- outputs first


@pytest.fixture(scope="module")
def a_file(tmp_path_factory):
    f = tmp_path_factory.mktemp("f") / "a_file"
    f.write_text("not a directory")
    return f


NO_DIR = "/proc/jaxwheel_x"
"""An output directory that cannot be created, even by root."""

COMMANDS = {  # the inputs do not exist: the outputs must be refused before an input is read
    "simulate": ["simulate", "configs/default.toml", "--output-dir", "{dir}"],
    "simulate car": ["simulate", "configs/car_step_steer.toml", "--output-dir", "{dir}"],
    "fit": ["fit", "configs/fit_example.toml", "--output-dir", "{dir}"],
    "sweep": ["sweep", "configs/sweep_braking.toml", "--output-dir", "{dir}"],
    "render": ["render", "no_such_result.nc", "-o", "{dir}/w.mp4"],
    "plot": ["plot", "no_such_result.nc", "-o", "{dir}/a.png"],
}


@pytest.mark.parametrize("command", list(COMMANDS))
def test_unwritable_outputs_are_refused_before_any_work(command, env, a_file):
    args = COMMANDS[command]
    name = Path(args[-1]).name
    if name == "{dir}":  # an output directory
        expected = {
            NO_DIR: f"cannot write to {NO_DIR}: cannot create the directory {NO_DIR} (No such file or directory)",
            a_file: f"cannot write to {a_file}: it is an existing file, not a directory",
        }
    else:  # an output file in that directory
        expected = {
            NO_DIR: f"cannot write {NO_DIR}/{name}: cannot create the directory {NO_DIR} (No such file or directory)",
            a_file: f"cannot write {a_file}/{name}: {a_file} is a file, not a directory",
        }
    for out, message in expected.items():
        t = time.perf_counter()
        p = jaxwheel(env, *[a.format(dir=out) for a in args])
        took = time.perf_counter() - t
        assert p.returncode == 2, (p.stdout, p.stderr)
        assert p.stderr == f"jaxwheel: error: {message}\n" and p.stdout == ""
        assert not Path(NO_DIR).exists()
        assert took < 20, took  # JAX was never started (generous: the test machine is shared)


def test_output_directory_from_the_config_is_checked_before_compiling(env):
    p = jaxwheel(env, "simulate", "configs/default.toml", "--set", f'output.directory="{NO_DIR}"', "--quiet")
    assert p.returncode == 2 and p.stdout == "", p.stderr
    assert p.stderr == (
        f"jaxwheel: error: cannot write to {NO_DIR}: cannot create the directory {NO_DIR} (No such file or directory)\n"
    )


def test_unsupported_render_format_is_refused_before_reading(env, tmp_path):
    p = jaxwheel(env, "render", ROOT / "no_such_result.nc", "-o", tmp_path / "x.avi")
    assert p.returncode == 2
    assert p.stderr == (
        f"jaxwheel: error: {tmp_path / 'x.avi'}: output must end in .mp4, .gif, .png (one frame) "
        "or .html (interactive)\n"
    )


# ----------------------------------------------------------------------------- stage lines and messages


def test_simulate_reports_its_phases_on_stderr_and_its_overrides(simulated):
    out, p = simulated
    stages = p.stderr.splitlines()
    assert [s.split(" ")[1] for s in stages] == [
        "starting",
        "loaded",
        "compiling",
        "summarising",
        "writing",
        "plotting",
    ], stages
    for s in stages:  # each phase with its time (and, after compiling, what the compilation cache did)
        took = re.search(r" (\d+\.\d) s( \(.+\))?$", s)
        assert s.startswith("jaxwheel: ") and took and float(took.group(1)) >= 0, s
    assert f"writing {out / 'default.nc'} ..." in p.stderr and f"plotting {out / 'default.png'} ..." in p.stderr
    lines = p.stdout.splitlines()
    assert lines[0] == "jaxwheel simulate configs/default.toml"
    # the overrides under the config's description
    assert lines[2] == (
        "  overrides       time.t1 = 0.3, time.n_save = 31, joint.mu_A = 1.1 "
        "(the description above is the config's, without them)"
    )
    # what the two spin rates are, under them
    i = next(k for k, s in enumerate(lines) if s.startswith("  final speed"))
    assert "w_roll = der(angles[2])" in lines[i + 1] and "w_axis = w_0 . e_axis_0" in lines[i + 1]
    assert sorted(f.name for f in out.iterdir()) == ["default.nc", "default.png"]  # no temporaries left


def test_quiet_hides_the_stage_lines(env, tmp_path):
    p = jaxwheel(env, "simulate", "configs/default.toml", "--output-dir", tmp_path, *SHORT, "--no-plot", "--quiet")
    assert p.returncode == 0 and p.stderr == "", p.stderr
    assert "status          success" in p.stdout and "overrides       time.t1 = 0.3" in p.stdout


def test_bad_sweep_axis_names_its_value_once(env, tmp_path):
    cfg = tmp_path / "s.toml"
    cfg.write_text(
        (ROOT / "configs/sweep_braking.toml").read_text().replace("linspace = [0.4, 1.2, 9]", "linspace = [0.3, 0.5]")
    )
    p = jaxwheel(env, "sweep", cfg, "--output-dir", tmp_path)
    assert p.returncode == 2
    assert p.stderr == (
        f'jaxwheel: error: {cfg}: [sweep.parameters] "joint.mu_A": linspace = [0.3, 0.5]: must be a list of 3 numbers\n'
    )


def test_fit_run_with_a_missing_signal_names_the_run_once(env, tmp_path):
    cfg = tmp_path / "fit.toml"
    text = (ROOT / "configs/fit_example.toml").read_text()
    cfg.write_text(
        text.replace('file = "fit_example_data/', f'file = "{ROOT}/configs/fit_example_data/').replace(
            'signals = ["', 'signals = ["no_such_signal", "', 1
        )
    )
    p = jaxwheel(env, "fit", cfg, "--output-dir", tmp_path)
    assert p.returncode == 2, p.stderr
    err = p.stderr.removeprefix("jaxwheel: error: ")
    assert err.startswith(f"{cfg}: run '") and err.count("run '") == 1, err
    assert "signals ['no_such_signal'] are not in the data" in err


# ----------------------------------------------------------------------------- Ctrl-C


AS_FROM_A_TERMINAL = """
import runpy, signal, sys
signal.signal(signal.SIGINT, signal.default_int_handler)
sys.argv = ["jaxwheel", *sys.argv[1:]]
runpy.run_module("jaxwheel", run_name="__main__")
"""
"""`python -m jaxwheel ...` with Ctrl-C as in a terminal: a test run started in the background of a
non-interactive shell inherits SIGINT ignored, which Python then keeps ignoring."""


def interrupt(env, args, ready, *, delay=0.0, stream="stderr", cwd=ROOT):
    """Start the command, wait until `ready` appears on `stream` (and `delay` more seconds), then
    Ctrl-C it; (return code, stdout, stderr)."""
    p = subprocess.Popen(
        [sys.executable, "-c", AS_FROM_A_TERMINAL, *map(str, args)],
        cwd=cwd,
        env=env,
        text=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    pipe = p.stderr if stream == "stderr" else p.stdout
    seen = ""
    while ready not in seen:
        ch = pipe.read(1)
        assert ch, f"ended before {ready!r}: {seen}"
        seen += ch
    time.sleep(delay)
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=300)
    if stream == "stderr":
        err = seen + err
    else:
        out = seen + out
    return p.returncode, out, err


def assert_one_interrupt_line(err):
    lines = err.splitlines()
    assert lines[-1] == "jaxwheel: interrupted" and "Traceback" not in err and "terminate" not in err, err
    # before it only the stage lines (one may be cut short by the interruption)
    assert all(s.startswith("jaxwheel: ") and "error" not in s for s in lines[:-1]), err


def test_ctrl_c_while_simulate_compiles(env, tmp_path):
    rc, out, err = interrupt(
        env,
        [
            "simulate",
            "configs/default.toml",
            "--output-dir",
            tmp_path,
            *SHORT,
            "--set",
            "body.m=3.0",
            "--no-compilation-cache",
        ],
        "compiling and solving",
        delay=1.0,
    )
    assert rc == 130, err
    assert_one_interrupt_line(err)
    assert out == "" and list(tmp_path.iterdir()) == []  # nothing written, no temporaries


def test_ctrl_c_while_fit_runs(env, tmp_path):
    rc, out, err = interrupt(
        env,
        ["fit", "configs/fit_example.toml", "--output-dir", tmp_path, "--no-progress", "--no-compilation-cache"],
        "global phase",
        delay=1.0,
        stream="stdout",
    )
    assert rc == 130, err
    assert_one_interrupt_line(err)
    assert list(tmp_path.iterdir()) == []


SWEEP = """
[body]
m = 2.0
[time]
t1 = 0.2
n_save = 11
[output]
name = "s"
metrics = ["distance", "final_speed"]
trajectories = ["x"]
[sweep]
chunk_size = 2
batch_size = 2
[sweep.parameters]
"joint.mu_A" = {linspace = [0.6, 1.2, 4]}
"initial.vx" = {linspace = [0.5, 3.0, 12]}
"""


def store_counts(store):
    import zarr

    g = zarr.open_group(str(store), mode="r")
    done = np.asarray(g["chunk_complete"][:]) == 1
    status = np.asarray(g["status"][:]).reshape(len(done), -1)
    return int(done.sum()), int((status[done] == 0).sum())


def test_ctrl_c_sweep_while_compiling_then_while_running_then_resume(env, tmp_path):
    """Interrupted while its first chunk compiles (this used to abort with SIGABRT or SIGSEGV: the
    interpreter finalised while XLA's compile threads still ran), then while chunks are being solved
    and written: status 130, one line, a summary that is what the store holds, and --resume completes."""
    cfg = tmp_path / "s.toml"
    cfg.write_text(SWEEP)
    args = ["sweep", cfg, "--output-dir", tmp_path, "--devices", "2", "--quiet"]
    store = tmp_path / "s.zarr"
    # the progress bar appears as the first chunk starts compiling
    rc, out, err = interrupt(env, args, "| 0/24", delay=1.5)
    assert rc == 130, err
    assert err.splitlines()[-1] == "jaxwheel: interrupted" and "Traceback" not in err and "terminate" not in err
    assert f"{store} (INTERRUPTED: 0/24 chunks)" in out and store_counts(store) == (0, 0)

    # then after some chunks are done (the progress bar counts them)
    rc, out, err = interrupt(env, args + ["--resume"], "| 3/24", delay=0.05)
    assert rc == 130, err
    assert err.splitlines()[-1] == "jaxwheel: interrupted" and "Traceback" not in err
    n_done, n_success = store_counts(store)
    assert 3 <= n_done < 24
    assert f"(INTERRUPTED: {n_done}/24 chunks)" in out, out
    assert f"computed        {2 * n_done} cases" in out and f"status          success {n_success}" in out, out

    p = jaxwheel(env, *args, "--resume", "--no-progress")
    assert p.returncode == 0, p.stderr
    assert "(complete: 24/24 chunks)" in p.stdout and f"computed        {48 - 2 * n_done} cases" in p.stdout
    assert store_counts(store) == (24, 48)

    # rendering the store without --select says how to pick a member
    p = jaxwheel(env, "render", store, "-o", tmp_path / "w.png")
    assert p.returncode == 2
    head = f"jaxwheel: error: {store}: holds 48 trajectories (dimensions case = 48); render one member: --select case=0"
    assert p.stderr.startswith(head), p.stderr
    # by value too, where --select takes a swept parameter
    assert p.stderr.removeprefix(head) in (
        "\n",
        ", or by its swept parameters (joint.mu_A, initial.vx; nearest "
        "value), e.g. --select joint.mu_A=0.6 --select initial.vx=0.5\n",
    ), p.stderr


SWALLOWED = """
import signal, sys, time
signal.signal(signal.SIGINT, signal.default_int_handler)
from jaxwheel.cli.main import _redeliver_interrupt
sys.unraisablehook = _redeliver_interrupt  # what the command line installs

class Collected:
    def __del__(self):  # Python ignores exceptions here, as in JAX's garbage-collector callback
        raise KeyboardInterrupt

try:
    Collected()
    time.sleep(30)
    print("lost")
except KeyboardInterrupt:
    print("delivered")
"""


def test_ctrl_c_landing_where_python_ignores_exceptions_is_delivered_again(env):
    # Ctrl-C once landed in JAX's gc callback: "Exception ignored ... KeyboardInterrupt", and the fit ran on
    t = time.perf_counter()
    p = subprocess.run([sys.executable, "-c", SWALLOWED], env=env, capture_output=True, text=True, timeout=60)
    assert p.stdout == "delivered\n" and p.stderr == "", (p.stdout, p.stderr)
    assert time.perf_counter() - t < 20  # it woke the 30 s sleep, as a Ctrl-C does

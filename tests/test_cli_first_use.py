"""What a new user meets (issue 23), run the way a user runs it: the real command in a subprocess.

Config errors come back at once (with no JAX: under a second), a command given another command's
config names the one to use, every command prints its stage lines, named as what they are, and
paths are printed normalised. The runs are tiny and share one compilation cache directory.
"""

import re
import subprocess
import sys
import time

import pytest

from cli_run import ROOT, cli_env, jaxwheel

from jaxwheel.runtime import legacy_supported

SHORT = ["--set", "time.t1=0.3", "--set", "time.n_save=31"]


@pytest.fixture(scope="module")
def env(tmp_path_factory):
    return cli_env(tmp_path_factory.mktemp("xdg"))


# ----------------------------------------------------------------------------- config errors at once

CONFIG_ERRORS = {
    "a typo in the config name": (
        ["simulate", "configs/defualt.toml"],
        "configs/defualt.toml: cannot read config: No such file or directory (did you mean configs/default.toml?)",
    ),
    "fit given a simulation config": (
        ["fit", "configs/default.toml"],
        "configs/default.toml is a simulation config, not a fit config (it has no [fit] section); "
        "use jaxwheel simulate",
    ),
    "simulate given a sweep config": (
        ["simulate", "configs/sweep_braking.toml"],
        "configs/sweep_braking.toml is a sweep config, not a simulation config (it has a [sweep] section); "
        "use jaxwheel sweep",
    ),
    "simulate given a fit config": (
        ["simulate", "configs/fit_example.toml"],
        "configs/fit_example.toml is a fit config, not a simulation config (it has a [fit] section); use jaxwheel fit",
    ),
    "sweep given a vehicle config": (
        ["sweep", "configs/car_step_steer.toml"],
        "configs/car_step_steer.toml is a vehicle config, not a sweep config (it has no [sweep] section); "
        "use jaxwheel simulate",
    ),
    "fit given a sweep config": (
        ["fit", "configs/sweep_small.toml"],
        "configs/sweep_small.toml is a sweep config, not a fit config (it has no [fit] section); use jaxwheel sweep",
    ),
    "a bound broken by --set": (
        ["simulate", "configs/default.toml", "--set", "joint.mu_A=-1"],
        "configs/default.toml: [joint] mu_A = -1.0 violates mu_A >= 0",
    ),
    "two fields' bound": (
        ["simulate", "configs/default.toml", "--set", "joint.sAdhesion=0.5", "--set", "joint.sSlide=0.2"],
        "configs/default.toml: [joint] sAdhesion = 0.5, sSlide = 0.2 violates 0 <= sAdhesion < sSlide",
    ),
    "an unknown key": (
        ["simulate", "configs/default.toml", "--set", "joint.mu_Z=1"],
        "configs/default.toml: unknown key 'mu_Z' in [joint]; allowed: radius, width, c_z, d_z, vAdhesion_min, "
        "vSlide_min, sAdhesion, sSlide, mu_A, mu_S, v_small, color, specular_coefficient, render, surface, "
        "elastic_contact, angular_state, sequence, iscut (did you mean 'mu_S' or 'mu_A'?)",
    ),
    "a vehicle value of the wrong type": (
        ["simulate", "configs/car_step_steer.toml", "--set", "tire.mu_A=high"],
        "configs/car_step_steer.toml: [tire] mu_A = 'high': must be a number",
    ),
    "a [tau] of both kinds": (
        ["simulate", "configs/default.toml", "--set", "tau.value=1.0", "--set", "tau.times=[0.0, 1.0]"],
        "configs/default.toml: [tau] takes either 'value' (a constant torque, N*m) or both 'times' and "
        "'values' (a piecewise-linear table), got ['times', 'value']",
    ),
    "a batch size that does not divide the chunk": (
        ["sweep", "configs/sweep_small.toml", "--chunk-size", "40", "--batch-size", "15"],
        "--batch-size 15: must divide --chunk-size 40 (a chunk is a whole number of batches)",
    ),
    "plot of a missing file": (["plot", "out/no_such_result.nc"], "out/no_such_result.nc: no such file"),
    "plot of a config": (
        ["plot", "configs/default.toml"],
        "configs/default.toml is a simulation config, not a result: jaxwheel plot reads a trajectory (.nc) or a "
        "sweep store (.zarr); run jaxwheel simulate configs/default.toml to write one",
    ),
    "render of a fit config": (
        ["render", "configs/fit_example.toml", "-o", "/tmp/jaxwheel_never_written.mp4"],
        "configs/fit_example.toml is a fit config, not a result: jaxwheel render reads a trajectory (.nc) or a "
        "sweep store (.zarr); jaxwheel fit configs/fit_example.toml writes its own figures",
    ),
}


@pytest.mark.parametrize("case", list(CONFIG_ERRORS))
def test_a_config_error_is_one_line_at_once(case, env):
    args, message = CONFIG_ERRORS[case]
    t = time.perf_counter()
    p = jaxwheel(env, *args)
    took = time.perf_counter() - t
    assert (p.returncode, p.stdout, p.stderr) == (2, "", f"jaxwheel: error: {message}\n")
    assert took < 1.0, f"{case}: {took:.2f} s"


NO_JAX = """
import sys
from jaxwheel.cli import main
assert main(sys.argv[1:]) == 2
print(sorted({m.split(".")[0] for m in sys.modules} & {"jax", "jaxlib", "equinox", "diffrax", "matplotlib", "xarray"}))
"""


@pytest.mark.parametrize(
    "case",
    [
        "fit given a simulation config",
        "a bound broken by --set",
        "an unknown key",
        "a vehicle value of the wrong type",
        "a batch size that does not divide the chunk",
        "plot of a missing file",
    ],
)
def test_a_config_error_is_found_before_jax_is_imported(case, env):
    args, _ = CONFIG_ERRORS[case]
    p = subprocess.run([sys.executable, "-c", NO_JAX, *args], cwd=ROOT, env=env, capture_output=True, text=True)
    assert p.returncode == 0 and p.stdout == "[]\n", (p.stdout, p.stderr)


@pytest.mark.parametrize("command", ["simulate", "sweep", "fit"])
def test_help_points_to_the_command_line_page(command, env):
    p = jaxwheel(env, command, "--help")
    assert p.returncode == 0 and "docs/cli.md" in p.stdout and (ROOT / "docs" / "cli.md").is_file()
    assert "jaxwheel/config/" not in p.stdout  # not to a source file
    if command == "simulate":  # [tau], the way to drive or brake a single wheel, is named
        assert "[tau] (the axle torque that drives or brakes" in " ".join(p.stdout.split())


# ----------------------------------------------------------------------------- stage lines, paths


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    """A short run into an output directory given as a/./b/../c, with a fresh compilation cache of its
    own: its outputs, the process and that environment."""
    top = tmp_path_factory.mktemp("sim")
    fresh = cli_env(tmp_path_factory.mktemp("xdg-fresh"), shared=False)
    p = jaxwheel(fresh, "simulate", "configs/default.toml", "--output-dir", f"{top}/a/./b/../c", *SHORT)
    assert p.returncode == 0, p.stderr
    return top / "a" / "c", p, fresh


def stage_names(stderr):
    return [line.removeprefix("jaxwheel: ").split(" ...")[0].split(":")[0] for line in stderr.splitlines()]


def stage_counts(stderr):
    """The compile counts of every stage line, summed: (loaded from the cache, compiled and stored)."""
    hits = misses = 0
    for m in re.finditer(r"(\d+) program\(s\) loaded from the cache, (\d+) compiled and stored\)", stderr):
        hits, misses = hits + int(m.group(1)), misses + int(m.group(2))
    return hits, misses


def summary_counts(stdout):
    m = re.search(r"compile cache\s+(\d+) program\(s\) loaded from the cache, (\d+) compiled and stored", stdout)
    assert m, stdout
    return int(m.group(1)), int(m.group(2))


def test_simulate_names_its_stages_as_what_they_are(simulated):
    out, p, env = simulated
    names = stage_names(p.stderr)
    assert names == [
        "starting JAX",
        "loaded configs/default.toml",
        "compiling and solving",
        "summarising",
        f"writing {out / 'default.nc'}",
        f"plotting {out / 'default.png'}",
    ], p.stderr
    solve = p.stderr.splitlines()[2]  # the first run compiles (a fresh cache)
    assert solve.startswith("jaxwheel: compiling and solving ... ")
    assert re.search(r" \(0 program\(s\) loaded from the cache, [1-9]\d* compiled and stored\)$", solve), solve
    # normalised output paths
    assert f"  wrote           {out / 'default.nc'}\n" in p.stdout and "/./" not in p.stdout + p.stderr

    # the stage lines' counts add up to the summary's (issue 33: they disagreed)
    assert stage_counts(p.stderr) == summary_counts(p.stdout), p.stderr + p.stdout

    # the same run again: its programs come from the cache, and the line says so
    p = jaxwheel(env, "simulate", "configs/default.toml", "--output-dir", out, *SHORT, "--no-plot")
    assert stage_counts(p.stderr) == summary_counts(p.stdout), p.stderr + p.stdout
    solve = p.stderr.splitlines()[2]
    assert p.returncode == 0 and re.search(
        r" \([1-9]\d* program\(s\) loaded from the cache, 0 compiled and stored\)$", solve
    ), solve


def test_plot_prints_its_stage_lines(simulated, env):
    out, _, _ = simulated
    p = jaxwheel(env, "plot", out / "default.nc", "-o", out / "." / "again.png")
    assert p.returncode == 0, p.stderr
    assert stage_names(p.stderr) == [f"read {out / 'default.nc'}", f"plotting {out / 'again.png'}"], p.stderr
    assert p.stdout == f"wrote {out / 'again.png'}\n"


def test_render_says_the_window_was_clipped(simulated, env):
    out, _, _ = simulated
    p = jaxwheel(env, "render", out / "default.nc", "-o", out / "frame.png", "--t0", "-1", "--t1", "99")
    assert p.returncode == 0, p.stderr
    lines = p.stdout.splitlines()
    assert lines[:2] == [
        "  note: --t0 -1 is before the trajectory's start: rendered from t = 0 s",
        "  note: --t1 99 is past the trajectory's end: rendered up to t = 0.3 s",
    ], p.stdout
    p = jaxwheel(env, "render", out / "default.nc", "-o", out / "view.html", "--t1", "1")
    assert p.returncode == 0 and p.stdout.startswith("  note: --t0 and --t1 do not apply to .html"), p.stdout


def test_the_vehicle_summary_has_the_compile_cache_line(env, tmp_path):
    p = jaxwheel(
        env,
        "simulate",
        "configs/quarter_car_shaker.toml",
        "--output-dir",
        tmp_path,
        "--set",
        "time.t1=0.2",
        "--set",
        "time.n_save=11",
        "--no-plot",
    )
    assert p.returncode == 0, p.stderr
    lines = p.stdout.splitlines()
    i = next(k for k, s in enumerate(lines) if s.startswith("  simulated"))
    assert lines[i + 1].startswith("  compile cache   "), p.stdout
    assert stage_counts(p.stderr) == summary_counts(p.stdout), p.stderr + p.stdout
    # the command takes the fast runtime for a vehicle too (issue 29), where this jaxlib has it, and says so
    runtime = "legacy" if legacy_supported() else "thunk"
    assert re.search(rf"runtime\s+jax \S+, XLA:CPU {runtime} runtime", p.stdout), p.stdout
    # it picks the runtime by itself: no note whose advice it cannot take,
    # and no warning's source line; every stderr line is a whole stage line (issue 33)
    assert "RuntimeNote" not in p.stderr and "use_fast_cpu_runtime" not in p.stderr
    assert "warnings.warn" not in p.stderr and "sys.exit(main())" not in p.stderr
    for line in p.stderr.splitlines():
        assert re.fullmatch(r"jaxwheel: .+(: \d+\.\d s|\.\.\. \d+\.\d s)( \(.*\))?", line), line


def test_the_first_sweep_runs_with_a_chunk_size_its_batch_size_does_not_divide(env, tmp_path):
    # configs/sweep_small.toml: 50 cases; batch_size 25 does not divide 40, so batches of 20
    p = jaxwheel(
        env, "sweep", "configs/sweep_small.toml", "--output-dir", tmp_path, "--chunk-size", "40", "--no-progress"
    )
    assert p.returncode == 0, p.stderr
    assert "50 cases in 2 chunks of 40" in p.stdout
    assert (
        "  note            batches of 20 cases: [sweep] batch_size = 25 does not divide --chunk-size 40 "
        "(give --batch-size to choose)"
    ) in p.stdout.splitlines()
    assert "status          success 50" in p.stdout
    assert f"  store           {tmp_path / 'sweep_small.zarr'} (complete: 2/2 chunks)" in p.stdout.splitlines()
    assert stage_names(p.stderr)[:2] == ["starting JAX", "loaded configs/sweep_small.toml"], p.stderr
    # the store exists now: without --resume or --overwrite that is an error, found before JAX starts
    t = time.perf_counter()
    p = jaxwheel(env, "sweep", "configs/sweep_small.toml", "--output-dir", tmp_path)
    assert (p.returncode, p.stdout) == (2, "")
    # one line and no stage line: JAX never started (the wall-clock bound is generous, for a loaded machine)
    store = tmp_path / "sweep_small.zarr"
    assert p.stderr == f"jaxwheel: error: {store}: exists; use --resume to continue it or --overwrite to replace it\n"
    assert time.perf_counter() - t < 5.0
    assert p.stderr == (
        f"jaxwheel: error: {tmp_path / 'sweep_small.zarr'}: exists; use --resume to continue it "
        "or --overwrite to replace it\n"
    )

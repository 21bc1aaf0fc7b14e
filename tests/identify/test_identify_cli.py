"""`jaxwheel fit` as a user runs it: the real command in a subprocess.

The fits here are slip-curve tables (closed-form residuals, no ODE), so a whole command takes
seconds; the time-series path is the same code after `Problem.build` (tests/identify/).
Config errors must come before any compilation: those commands fail within the import time.
"""

import json
import subprocess
import time
import sys
from pathlib import Path

import numpy as np
import pytest

from jaxwheel.identify import synthetic as syn
from jaxwheel.identify.curves import write_slip_curve

ROOT = Path(__file__).resolve().parents[2]

CONFIG = """
description = "slip-curve fit for the CLI tests"
[fit]
parameters = ["mu_A", "mu_S", "sAdhesion", "sSlide"]
steps = {steps}
global_samples = 64
global_best = {best}
{starts}
[fit.start]
{start}
[fit.bounds]
mu_A = [0.5, 1.5]
mu_S = [0.3, 1.2]
sAdhesion = [0.02, 0.1]
sSlide = [0.06, 0.3]
[truth]
mu_A = 0.9
mu_S = 0.6
sAdhesion = 0.05
sSlide = 0.15
[joint]
radius = 0.3
vAdhesion_min = 0.05
vSlide_min = 0.15
[output]
directory = "results"
name = "rig_fit"
plot = {plots}
[[runs]]
kind = "slip_curve"
name = "rig"
file = "data/rig.csv"
sigma = {{ f_long = 0.05 }}
"""

GOOD_START = "mu_A = 1.2\nmu_S = 0.5\nsAdhesion = 0.03\nsSlide = 0.25"


def _setup(tmp_path, *, steps=40, best=3, starts="", start=GOOD_START, plots="true"):
    t = syn.slip_curve_table((1.0, 3.0), noise=0.0)
    write_slip_curve(tmp_path / "cfg" / "data" / "rig.csv", t.v_slip_long, t.w_roll, t.f_n, t.values)
    cfg = tmp_path / "cfg" / "fit.toml"
    cfg.write_text(CONFIG.format(steps=steps, best=best, starts=starts, start=start, plots=plots))
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    return cfg, elsewhere


def _run(cfg, cwd, *extra):
    return subprocess.run(
        [sys.executable, "-m", "jaxwheel.cli", "fit", str(cfg), "--no-progress", *extra],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=600,
        env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin", "JAX_PLATFORMS": "cpu", "HOME": str(cwd)},
    )


def test_fit_command_writes_every_start_and_resolves_outputs_against_the_working_directory(tmp_path):
    cfg, elsewhere = _setup(tmp_path, starts="starts = [{mu_A = 0.6, mu_S = 0.55, sAdhesion = 0.09, sSlide = 0.1}]")
    p = _run(cfg, elsewhere)
    assert p.returncode == 0, p.stderr
    out = p.stdout
    # progress lines before the slow parts, the summary with compile and run times
    assert "global phase: the loss at 64 points" in out and "local fits: lm from 5 start(s)" in out
    assert "drawing 2 figure(s) in the background" in out
    assert "starts reached it" in out and "time: " in out and "compile" in out and "run" in out
    # outputs in the working directory (directory = "results" is relative to it, as for every
    # command), none beside the config (whose data file is read relative to it)
    res_dir = elsewhere / "results"
    assert (res_dir / "rig_fit.json").exists()
    # the figures come from a background process, after the command ended
    for _ in range(600):
        if (res_dir / "rig_fit_loss.png").exists():
            break
        time.sleep(0.1)
    assert (res_dir / "rig_fit_rig.png").exists() and (res_dir / "rig_fit_loss.png").exists()
    assert not list(res_dir.glob(".*.pkl"))  # the background job's file is gone
    assert not (tmp_path / "cfg" / "results").exists()
    assert "  wrote results/rig_fit.json\n" in out
    r = json.loads((res_dir / "rig_fit.json").read_text())
    assert r["starts"] == 5 and len(r["every_start"]) == 5
    origins = [s["origin"] for s in r["every_start"]]
    assert origins[:2] == ["guess", "start 1"] and all(o.startswith("sample ") for o in origins[2:])
    guess = r["every_start"][0]
    assert guess["initial"] == pytest.approx({"mu_A": 1.2, "mu_S": 0.5, "sAdhesion": 0.03, "sSlide": 0.25}, rel=1e-3)
    assert r["every_start"][1]["initial"] == pytest.approx(
        {"mu_A": 0.6, "mu_S": 0.55, "sAdhesion": 0.09, "sSlide": 0.1}, rel=1e-3
    )
    for s in r["every_start"]:
        assert set(s) >= {"initial", "fitted", "loss", "iterations", "agrees_with_best"}
        assert s["iterations"] >= 1 and np.isfinite(s["loss"])
    # noise-free table: the best recovers the truth
    for n, v in {"mu_A": 0.9, "mu_S": 0.6, "sAdhesion": 0.05, "sSlide": 0.15}.items():
        assert r["parameters"][n]["fitted"] == pytest.approx(v, rel=1e-6)
    assert r["compile_time_s"] >= 0 and r["run_time_s"] > 0
    assert r["wall_time_s"] == pytest.approx(r["compile_time_s"] + r["run_time_s"])
    assert r["global_phase"]["samples"] == 64 and len(r["global_phase"]["best_losses"]) == 3
    assert f"{r['starts_agreeing']} of 5 starts reached it" in out
    # --output-dir overrides, relative to the working directory as command-line paths are; --wait
    # draws the figures before the command ends
    p = _run(cfg, elsewhere, "--output-dir", "mine", "--wait")
    assert p.returncode == 0, p.stderr
    assert "writing the JSON result and 2 figure(s)" in p.stdout and "outputs written in" in p.stdout
    mine = elsewhere / "mine"
    assert {f.name for f in mine.iterdir()} == {"rig_fit.json", "rig_fit_rig.png", "rig_fit_loss.png"}


def test_fit_stage_lines_come_in_order_and_an_early_end_completes_the_bar(tmp_path):
    # stdout and stderr into one pipe, as a terminal shows them
    cfg, elsewhere = _setup(tmp_path, plots="false")
    p = subprocess.run(
        [sys.executable, "-m", "jaxwheel.cli", "fit", str(cfg)],
        cwd=elsewhere,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        timeout=600,
        env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin", "JAX_PLATFORMS": "cpu", "HOME": str(elsewhere)},
    )
    assert p.returncode == 0, p.stdout
    lines = p.stdout.splitlines()  # (text mode: each of the bar's redraws, after a \r, is a line of its own)
    at = {
        key: next(i for i, line in enumerate(lines) if line.startswith(key))
        for key in (
            "jaxwheel: starting JAX: ",
            "jaxwheel: loaded ",
            "  global phase: ",
            "jaxwheel: global phase: ",
            "  local fits: ",
            "jaxwheel: local fits: ",
        )
    }
    assert list(at.values()) == sorted(at.values()), lines  # each stage's line when it starts or ends, in order
    # LM converged before its 40 iterations: the bar completes and says so
    bar = [line for line in lines if line.startswith("fit: ")][-1]  # as it was left
    n = int(bar.split("converged after ")[1].split()[0])
    assert (
        n < 40
        and f" {n}/{n} " in bar
        and "100%" in bar
        and bar.endswith(f"converged after {n} iterations (at most 40)]")
    ), bar


def test_fit_command_warns_when_only_one_start_reaches_the_best(tmp_path):
    # one iteration from two different starts: they cannot agree yet
    cfg, elsewhere = _setup(
        tmp_path,
        steps=1,
        best=0,
        plots="false",
        starts="starts = [{mu_A = 0.6, mu_S = 0.55, sAdhesion = 0.09, sSlide = 0.1}]",
    )
    p = _run(cfg, elsewhere)
    assert p.returncode == 0, p.stderr
    assert "1 of 2 starts reached it" in p.stdout
    assert "WARNING: only one start reached the best loss" in p.stdout


BAD_STARTS = [
    (
        "mu_A = 0.7\nmu_S = 0.8\nsAdhesion = 0.05\nsSlide = 0.15",
        "",
        r"\[fit.start\] mu_S = 0.8, mu_A = 0.7 break 0.2 mu_A <= mu_S <= 1 mu_A \(mu_S_ratio\)",
    ),
    (
        "mu_A = 0.9\nmu_S = 0.6\nsAdhesion = 0.05\nsSlide = 0.04",
        "",
        r"\[fit.start\] sSlide = 0.04 is outside its bounds \[0.06, 0.3\]",
    ),
    (
        "mu_A = 0.9\nmu_S = 0.6\nsAdhesion = 0.08\nsSlide = 0.07",
        "",
        r"\[fit.start\] sAdhesion = 0.08, sSlide = 0.07 break sAdhesion < sSlide",
    ),
    (
        GOOD_START,
        "starts = [{mu_A = 2.0, mu_S = 0.6, sAdhesion = 0.05, sSlide = 0.15}]",
        r"\[fit\] starts #1: mu_A = 2 is outside its bounds \[0.5, 1.5\]",
    ),
    (GOOD_START, "starts = [{mu_A = 0.9, mu_S = 0.6}]", r"\[fit\] starts #1 lacks sAdhesion, sSlide"),
    (GOOD_START, "starts = 4", r"\[fit\] starts = 4: must be a list of tables"),
]


@pytest.mark.parametrize("case", [0, 5])
def test_fit_command_rejects_infeasible_starts_before_compiling(tmp_path, case):
    """The command: exit status 2, the message names the file and the broken constraint, and nothing
    was solved (the other cases of BAD_STARTS go through the same parser, below)."""
    import re

    start, starts, match = BAD_STARTS[case]
    cfg, elsewhere = _setup(tmp_path, start=start, starts=starts)
    p = _run(cfg, elsewhere)
    assert p.returncode == 2
    assert re.search(match, p.stderr), p.stderr
    assert str(cfg) in p.stderr
    assert "global phase" not in p.stdout  # nothing was compiled or solved


@pytest.mark.parametrize("start, starts, match", BAD_STARTS)
def test_fit_config_names_the_broken_constraint(tmp_path, start, starts, match):
    from jaxwheel.config.fit import load_fit_config

    cfg, _ = _setup(tmp_path, start=start, starts=starts)
    with pytest.raises(ValueError, match=match) as e:
        load_fit_config(cfg)
    assert str(e.value).startswith(f"{cfg}: ")

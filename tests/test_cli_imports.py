"""Which heavy modules each subcommand imports, read from the real command's own import log
(`python -X importtime -m jaxwheel ...`, every module the process imported, its threads' too):
`simulate --no-plot` none of matplotlib, arviz, blackjax, dask, zarr (nor xarray: h5netcdf writes
the trajectory), a fit no posterior sampler, a sweep no plotting or sampling stack. The commands share
the test run's compilation cache (tests/cli_run.py)."""

import subprocess
import sys

import pytest

from cli_run import ROOT, cli_env

HEAVY = {"matplotlib", "arviz", "blackjax", "dask", "zarr", "xarray"}
SHORT = ["--set", "time.t1=0.3", "--set", "time.n_save=31"]

FIT = """
[fit]
parameters = ["mu_A", "mu_S"]
steps = 2
[fit.start]
mu_A = 1.1
mu_S = 0.5
[joint]
radius = 0.3
vAdhesion_min = 0.05
vSlide_min = 0.15
[output]
plots = false
[[runs]]
kind = "slip_curve"
name = "rig"
file = "rig.csv"
sigma = { f_long = 0.05 }
"""


@pytest.fixture(scope="module")
def env(tmp_path_factory):
    return cli_env(tmp_path_factory.mktemp("xdg"))


def heavy_imports(env, cwd, *args) -> set[str]:
    """The heavy top-level packages that `jaxwheel ARGS...` imported (it must succeed)."""
    p = subprocess.run(
        [sys.executable, "-X", "importtime", "-m", "jaxwheel", *map(str, args)],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert p.returncode == 0, p.stderr[-3000:]
    names = {
        line.rsplit("|", 1)[1].strip().split(".")[0]
        for line in p.stderr.splitlines()
        if line.startswith("import time:") and "|" in line
    }
    assert "jax" in names  # the log is complete: the solver's own stack is in it
    return names & HEAVY


def test_simulate_without_a_plot_imports_none(env, tmp_path):
    assert (
        heavy_imports(
            env, ROOT, "simulate", "configs/default.toml", "--output-dir", tmp_path, *SHORT, "--no-plot", "--quiet"
        )
        == set()
    )
    assert (tmp_path / "default.nc").stat().st_size > 0


def test_simulate_with_its_plot_imports_no_store_or_sampler(env, tmp_path):
    # the figure is drawn from an xarray Dataset (and xarray's Dataset imports dask where it is installed)
    heavy = heavy_imports(env, ROOT, "simulate", "configs/default.toml", "--output-dir", tmp_path, *SHORT, "--quiet")
    assert "matplotlib" in heavy and not heavy & {"arviz", "blackjax", "zarr"}, heavy


def test_a_fit_imports_no_posterior_sampler(env, tmp_path):
    from jaxwheel.identify import synthetic as syn
    from jaxwheel.identify.curves import write_slip_curve

    t = syn.slip_curve_table((1.0, 3.0), noise=0.0)
    write_slip_curve(tmp_path / "rig.csv", t.v_slip_long, t.w_roll, t.f_n, t.values)
    (tmp_path / "fit.toml").write_text(FIT)
    heavy = heavy_imports(env, tmp_path, "fit", "fit.toml", "--output-dir", tmp_path / "out", "--no-progress")
    assert not heavy & {"arviz", "blackjax", "matplotlib", "dask", "zarr"}, heavy


def test_a_sweep_imports_its_store_and_no_plotting_or_sampling(env, tmp_path):
    heavy = heavy_imports(
        env, ROOT, "sweep", "configs/sweep_small.toml", "--output-dir", tmp_path, "--no-progress", "--quiet"
    )
    assert "zarr" in heavy and not heavy & {"matplotlib", "arviz", "blackjax"}, heavy

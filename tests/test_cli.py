import numpy as np
import pytest

import jaxwheel as jw
from jaxwheel.cli import main
from jaxwheel.storage.netcdf import load_trajectory


def test_simulate_writes_selfdescribing_trajectory_and_plot(tmp_path, capsys):
    # A short version of the main job (same config, 1 s) through the real entry point.
    rc = main(
        [
            "simulate",
            "configs/default.toml",
            "--output-dir",
            str(tmp_path),
            "--set",
            "time.t1=1.0",
            "--set",
            "time.n_save=201",
        ]
    )
    out = capsys.readouterr().out
    assert rc == 0, out
    assert "status          success" in out and "rolling from" in out
    ds = load_trajectory(tmp_path / "default.nc")
    assert ds.sizes["time"] == 201
    assert ds["f_n"].attrs["units"] == "N" and ds["v_0"].dims == ("time", "component")
    assert int(ds["status"]) == 0
    assert "mu_A = 0.95" in ds.attrs["config"]
    assert '"joint.mu_A": 0.95' in ds.attrs["parameters"]
    # the file holds the same numbers as a direct simulation
    cfg = jw.config.load_config("configs/default.toml", {"time.t1": 1.0, "time.n_save": 201})
    tr = jw.simulate(cfg.wheel, cfg.state0(), cfg.ts)
    np.testing.assert_allclose(ds["x"].values, tr.x, rtol=1e-12)
    png = (tmp_path / "default.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20000


def test_plot_command(tmp_path, capsys):
    main(
        [
            "simulate",
            "configs/default.toml",
            "--output-dir",
            str(tmp_path),
            "--no-plot",
            "--set",
            "time.t1=1.0",
            "--set",
            "time.n_save=201",
        ]
    )
    assert not (tmp_path / "default.png").exists()
    assert main(["plot", str(tmp_path / "default.nc"), "-o", str(tmp_path / "p.png")]) == 0
    assert (tmp_path / "p.png").stat().st_size > 20000


def test_bad_config_is_a_clear_error(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[joint]\nradius = -0.3\n")
    assert main(["simulate", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "radius = -0.3 violates radius > 0" in err and "Traceback" not in err


def test_help_explains_the_config(capsys):
    with pytest.raises(SystemExit):
        main(["simulate", "--help"])
    assert "[initial]" in capsys.readouterr().out


HELP = """
import runpy, sys
sys.argv = ["jaxwheel", *sys.argv[1:]]
try:
    runpy.run_module("jaxwheel.cli", run_name="__main__")  # what `python -m jaxwheel.cli ...` runs
except SystemExit as e:
    code = e.code
heavy = sorted({m.split(".")[0] for m in sys.modules} & {"jax", "jaxlib", "diffrax", "equinox", "xarray"})
assert code == 0 and not heavy, (code, heavy)
"""


@pytest.mark.parametrize("command", [[], ["simulate"], ["plot"], ["render"], ["sweep"], ["fit"]])
def test_help_imports_no_jax(command):
    # `jaxwheel --help` answers at once: building the parser imports none of the simulator
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-m", "jaxwheel.cli", *command, "--help"], capture_output=True, text=True)
    assert done.returncode == 0 and "usage: jaxwheel" in done.stdout, done.stderr
    done = subprocess.run([sys.executable, "-c", HELP, *command, "--help"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr

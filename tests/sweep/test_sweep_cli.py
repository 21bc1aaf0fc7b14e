"""`jaxwheel sweep` (jaxwheel.cli.sweep): a run, resume and errors; the parameter list."""

import xarray as xr

from jaxwheel.cli import main
from jaxwheel.sweep import open_sweep

from sweeps import GRID, full_run, grid_spec  # noqa: F401  (fixtures)


def test_cli_sweep_resume_and_errors(tmp_path, capsys, full_run):
    cfg = tmp_path / "grid.toml"
    cfg.write_text(GRID)
    rc = main(["sweep", str(cfg), "--output-dir", str(tmp_path), "--no-progress", "--devices", "2"])
    out = capsys.readouterr().out
    assert rc == 0, out
    assert "18 cases in 3 chunks" in out and "status          success 18" in out and "sims/s" in out
    assert f"{tmp_path / 't.zarr'} (complete: 3/3 chunks)" in out
    ds = open_sweep(tmp_path / "t.zarr").load()
    xr.testing.assert_identical(ds.drop_attrs(), full_run[1].drop_attrs())
    assert ds.attrs["config_file"] == str(cfg)
    assert main(["sweep", str(cfg), "--output-dir", str(tmp_path), "--no-progress"]) == 2
    assert "exists; use --resume" in capsys.readouterr().err
    assert main(["sweep", str(cfg), "--output-dir", str(tmp_path), "--no-progress", "--resume"]) == 0
    assert "complete: 3/3" in capsys.readouterr().out
    cfg.write_text(GRID.replace('"joint.mu_S"', '"joint.muS"'))
    # (no cache: in-process, equinox is already imported and setup_jax notes that the cache cannot store)
    assert main(["sweep", str(cfg), "--no-compilation-cache"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"jaxwheel: error: {cfg}: [sweep.parameters]: unknown parameter 'joint.muS'; did you mean 'joint.mu_S'")
    assert "joint.radius" not in err and "--list-parameters" in err
    assert main(["sweep", str(cfg), "--shard", "2/2"]) == 2
    assert "--shard '2/2'" in capsys.readouterr().err


def test_list_parameters(capsys):
    assert main(["sweep", "--list-parameters"]) == 0
    out = capsys.readouterr().out
    assert "joint.mu_A" in out and "[kg*m^2]" in out and "0 <= sAdhesion < sSlide" in out

"""The sweep store (jaxwheel.sweep.store): coordinates, units and metadata; checks before any work."""

import json
import shutil

import numpy as np
import pytest

import jaxwheel as jw
from jaxwheel.parameters import unit
from jaxwheel.sweep import run_sweep, to_grid
from jaxwheel.sweep.metrics import METRICS

from sweeps import GRID, NAMES, full_run, grid_spec  # noqa: F401  (fixtures)


def test_store_coordinates_and_metadata_are_complete(grid_spec, full_run):
    result, ds = full_run
    assert result.complete and result.status_counts == {"success": 18}
    assert ds.sizes["case"] == 18 and ds.x.dims == ("case", "time") and ds.v_0.dims == ("case", "time", "component")
    for name in NAMES:
        assert ds[name].dims == ("case",) and ds[name].attrs["units"] == unit(name)
    np.testing.assert_array_equal(np.stack([ds[n].values for n in NAMES], 1), grid_spec.cases)
    np.testing.assert_array_equal(ds.time, grid_spec.base.ts)
    for name, (metric_unit, _) in METRICS.items():
        assert ds[name].attrs["units"] == metric_unit
    assert ds.f_long.attrs["units"] == "N" and ds.time.attrs["units"] == "s"
    assert ds.attrs["jaxwheel_version"] == jw.__version__
    assert ds.attrs["config"] == GRID and ds.attrs["fingerprint"] == grid_spec.fingerprint
    assert json.loads(ds.attrs["swept_parameters"]) == list(NAMES)
    assert json.loads(ds.attrs["base_parameters"])["body.m"] == 2.0
    assert json.loads(ds.attrs["status_codes"])["wheel_lying_flat"] == 3
    assert ds.chunk_complete.values.tolist() == [1, 1, 1]
    grid = to_grid(ds)
    assert dict(grid.sizes)["joint.mu_A"] == 3 and grid.final_speed.dims == NAMES
    assert float(grid.final_speed.sel({"joint.mu_A": 0.8, "joint.mu_S": 0.3, "initial.vx": 2.0}).squeeze()) == float(
        ds.final_speed.sel(
            case=int(
                np.flatnonzero(
                    (grid_spec.cases[:, 0] == 0.8) & (grid_spec.cases[:, 1] == 0.3) & (grid_spec.cases[:, 2] == 2.0)
                )[0]
            )
        )
    )


def test_unwritable_or_full_output_fails_before_any_work(grid_spec, tmp_path, monkeypatch):
    (tmp_path / "file").write_text("")
    with pytest.raises(ValueError, match="not writable"):
        run_sweep(grid_spec, store=tmp_path / "file" / "s.zarr")
    import jaxwheel.sweep.store as st

    monkeypatch.setattr(st.shutil, "disk_usage", lambda p: shutil._ntuple_diskusage(10**6, 10**6 - 100, 100))
    with pytest.raises(ValueError, match=r"needs about .* GB \(uncompressed\) but only"):
        run_sweep(grid_spec, store=tmp_path / "s.zarr")
    assert not (tmp_path / "s.zarr").exists()

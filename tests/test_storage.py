"""Results on disk (jaxwheel.storage): NetCDF round trips of a wheel and a vehicle, and light zarr readers."""

import json
import os
import subprocess
import sys

import jax.numpy as jnp
import numpy as np

import jaxwheel as jw
from jaxwheel.parameters import flat_parameters
from jaxwheel.road import OscillatingRoad
from jaxwheel.storage.netcdf import load_trajectory, save_trajectory, save_vehicle_trajectory
from jaxwheel.trajectory import PER_RUN, VARIABLES

from conftest import grid


def test_wheel_trajectory_round_trip(reference_wheel, tmp_path):
    s0 = jw.initial_state(reference_wheel, vx=2.0)
    tr = jw.simulate(reference_wheel, s0, grid(0.5))
    path = save_trajectory(tmp_path / "sub" / "w.nc", tr, reference_wheel, config_text="[joint]\nmu_A = 0.95\n")
    assert sorted(p.name for p in path.parent.iterdir()) == ["w.nc"]  # written whole, then renamed
    ds = load_trajectory(path)
    np.testing.assert_array_equal(ds["time"].values, np.asarray(tr.ts))
    for name, (unit, _) in {**VARIABLES, **PER_RUN}.items():
        np.testing.assert_array_equal(ds[name].values, np.asarray(getattr(tr, name)), err_msg=name)
        assert ds[name].attrs["units"] == unit, name
    assert ds["v_0"].dims == ("time", "component") and ds["R"].dims == ("time", "row", "col")
    assert ds.attrs["status_message"] == jw.Status(int(tr.status)).message
    assert json.loads(ds.attrs["parameters"]) == json.loads(json.dumps(flat_parameters(reference_wheel)))
    assert ds.attrs["config"] == "[joint]\nmu_A = 0.95\n" and ds.attrs["jaxwheel_version"] == jw.__version__


def test_vehicle_trajectory_round_trip(tmp_path):
    # the quarter car's shaker structure of tests/vehicle (its compiled solver is reused)
    qc = jw.QuarterCar(road=OscillatingRoad(amplitude=jnp.asarray(5e-3), frequency=jnp.asarray(3.0)))
    tr = jw.simulate_vehicle(qc, jw.vehicle_initial_state(qc), jnp.linspace(0, 1, 201), rtol=1e-10, atol=1e-12)
    names = qc.wheel_names
    ds = load_trajectory(save_vehicle_trajectory(tmp_path / "q.nc", tr, names, config_text="[quarter_car]\n"))
    assert ds["wheel"].values.tolist() == list(names) and ds.sizes["time"] == 201
    for name in ("r", "f_n", "travel", "status", "num_steps", "liftoff_time"):
        np.testing.assert_array_equal(ds[name].values, np.asarray(getattr(tr, name)), err_msg=name)
    assert ds["r"].dims == ("time", "xyz") and ds["f_n"].dims == ("time", "wheel")
    assert ds.attrs["status_message"] == tr.messages(tuple(names))[0] and ds.attrs["config"] == "[quarter_car]\n"


LIGHT = """
import sys
import jaxwheel.storage.zarr
from jaxwheel.storage import open_sweep, to_grid
heavy = sorted(m for m in sys.modules if m.split(".")[0] in ("jax", "jaxlib", "diffrax", "equinox")
               or m in ("jaxwheel.simulate", "jaxwheel.sweep"))
assert not heavy, heavy
"""


def test_zarr_readers_import_no_simulator():
    # opening and plotting a sweep store works where only xarray and zarr are installed
    env = {k: v for k, v in os.environ.items() if k != "JAX_ENABLE_X64"}
    done = subprocess.run([sys.executable, "-c", LIGHT], capture_output=True, text=True, env=env)
    assert done.returncode == 0, done.stderr

"""Sweeps: definitions, per-case results, store layout, resume, shards, devices, Dask, CLI.

Every sweep that runs shares one structure (the four swept names below, the
same time grid, chunk and batch size, outputs), so the whole module compiles
the chunk solver once per device.
"""

import json
import shutil

import jax
import numpy as np
import pytest
import xarray as xr

import jaxwheel as jw
from jaxwheel.cli import main
from jaxwheel.sweep import merge_shards, open_sweep, run_sweep, shard_store_path, to_grid
from jaxwheel.sweep.chunk import solve_chunk
from jaxwheel.sweep.spec import parse_sweep
from jaxwheel.parameters import names as names_all
from jaxwheel.parameters import unit
from jaxwheel.sweep.metrics import METRICS
from jaxwheel.storage.zarr import completed_chunks
from jaxwheel.sweep.store import write_chunk

from conftest import N_SAVE

BASE = f"""
description = "test sweep"
[joint]
sAdhesion = 0.04
[body]
m = 2.0
[initial]
x = 0.5
[time]
t1 = 0.6
n_save = {N_SAVE}
[solver]
max_steps = 3000
[outputs]
directory = "out"
name = "t"
metrics = "all"
trajectories = ["x", "f_long", "v_0"]
"""
NAMES = ("joint.mu_A", "joint.mu_S", "initial.vx", "initial.angles[3]")
GRID = BASE + """
[sweep]
chunk_size = 8
batch_size = 4
[sweep.parameters]
"joint.mu_A" = {linspace = [0.5, 1.1, 3]}
"joint.mu_S" = {values = [0.3, 0.6]}
"initial.vx" = {geomspace = [1.0, 4.0, 3]}
"initial.angles[3]" = {values = [0.0]}
"""


def table_sweep(rows):
    cols = {n: [float(r[j]) for r in rows] for j, n in enumerate(NAMES)}
    body = "\n".join(f'"{n}" = {json.dumps(v)}' for n, v in cols.items())
    return BASE + "\n[sweep]\nchunk_size = 8\nbatch_size = 4\n[sweep.table]\n" + body + "\n"


@pytest.fixture(scope="module")
def grid_spec():
    return parse_sweep(GRID, "grid.toml")


@pytest.fixture(scope="module")
def full_run(grid_spec, tmp_path_factory):
    """The reference: the grid sweep in one process on one device."""
    store = tmp_path_factory.mktemp("full") / "full.zarr"
    result = run_sweep(grid_spec, store=store, devices=jax.devices()[:1])
    return result, open_sweep(store).load()


# ---------------------------------------------------------------- definitions


def test_grid_is_the_outer_product_in_c_order(grid_spec):
    assert grid_spec.names == NAMES
    assert grid_spec.n_cases == 18 and grid_spec.n_chunks == 3
    assert grid_spec.grid_axes == (("joint.mu_A", 3), ("joint.mu_S", 2), ("initial.vx", 3), ("initial.angles[3]", 1))
    c = grid_spec.cases
    np.testing.assert_allclose(c[:4, 2], [1.0, 2.0, 4.0, 1.0])  # last axis fastest
    np.testing.assert_allclose(np.unique(c[:, 0]), [0.5, 0.8, 1.1])
    assert grid_spec.chunk_slice(2) == slice(16, 18)


def test_axis_kinds_random_and_tables(tmp_path):
    spec = parse_sweep(BASE.replace('metrics = "all"', 'metrics = ["final_speed"]') + """
[sweep]
samples = 5
seed = 7
[sweep.parameters]
"joint.mu_A" = {logspace = [-1, 0, 2]}
"joint.mu_S" = {arange = [0.1, 0.35, 0.1]}
"initial.vx" = {uniform = [1.0, 2.0]}
"body.m" = {loguniform = [1.0, 4.0]}
""")
    assert spec.n_cases == 2 * 3 * 5 and spec.grid_axes == ()
    assert spec.metrics == ("status", "final_speed")  # status is always kept
    np.testing.assert_allclose(np.unique(spec.cases[:, 0]), [0.1, 1.0])
    np.testing.assert_allclose(np.unique(spec.cases[:, 1]), [0.1, 0.2, 0.3])
    again = parse_sweep(spec.source)
    np.testing.assert_array_equal(spec.cases, again.cases)  # the seed fixes the samples
    assert np.all((spec.cases[:, 2] >= 1) & (spec.cases[:, 2] <= 2))
    assert spec.fingerprint == again.fingerprint
    assert parse_sweep(spec.source.replace("seed = 7", "seed = 8")).fingerprint != spec.fingerprint

    (tmp_path / "cases.csv").write_text("joint.mu_A,initial.vx\n0.5,1\n0.9,3\n")
    (tmp_path / "s.toml").write_text(BASE + '[sweep]\n[sweep.table]\nfile = "cases.csv"\n')
    spec = jw.sweep.load_sweep(tmp_path / "s.toml")
    assert spec.names == ("joint.mu_A", "initial.vx")
    np.testing.assert_array_equal(spec.cases, [[0.5, 1.0], [0.9, 3.0]])


@pytest.mark.parametrize(
    "edit, message",
    [
        (("[sweep]", "[sweep]\nchunks = 4"), "unknown key 'chunks' in [sweep]; allowed: chunk_size"),
        (('"joint.mu_S" = {values', '"joint.mu_Q" = {values'), "unknown parameter 'joint.mu_Q'; did you mean 'joint.mu_S' or 'joint.mu_A'"),
        (('"joint.mu_S" = {values', '"joint.sequence" = {values'), "unknown parameter 'joint.sequence'"),
        (("[0.5, 1.1, 3]", "[0.5, 1.1, 0]"), "number of points 0 must be an integer >= 1"),
        (("geomspace = [1.0, 4.0, 3]", "geomspace = [0.0, 4.0, 3]"), "geomspace needs start > 0"),
        (("geomspace = [1.0, 4.0, 3]", "uniform = [4.0, 1.0]"), "needs low < high"),
        (("geomspace = [1.0, 4.0, 3]", "uniform = [1.0, 4.0]"), "samples = N is needed"),
        (("geomspace = [1.0, 4.0, 3]", "between = [1.0, 4.0]"), "must be one of {values = [...]}"),
        (('metrics = "all"', 'metrics = ["top_speed"]'), "unknown name 'top_speed'; allowed: status"),
        (('["x", "f_long", "v_0"]', '["xx"]'), "[outputs] trajectories: unknown name 'xx'"),
        (("[joint]", "[joint]\nmu = 1.0"), "unknown key 'mu' in [joint]; allowed: radius"),
        (("[outputs]", "[output]\n[outputs]"), "unknown section or key 'output' (a sweep writes [outputs]"),
        (("batch_size = 4", "batch_size = 3"), "chunk_size = 8 must be a multiple of batch_size = 3"),
    ],
)
def test_bad_definitions_name_file_key_and_allowed_values(edit, message):
    with pytest.raises(ValueError) as e:
        parse_sweep(GRID.replace(*edit), "configs/bad.toml")
    assert str(e.value).startswith("configs/bad.toml: ") and message in str(e.value), str(e.value)


def test_every_sweepable_parameter_applies(grid_spec):
    from jaxwheel.sweep.chunk import batched_inputs

    # initial.y, initial.vy: elastic contact only; road.*: fields of a base road, which this base wheel lacks
    names = tuple(n for n in names_all() if n not in ("initial.y", "initial.vy") and not n.startswith("road."))
    values = np.full((2, len(names)), 0.25)
    values[:, names.index("joint.vSlide_min")] = 0.5
    wheel, s0 = batched_inputs(names, grid_spec.base.wheel, {}, jax.numpy.asarray(values))
    assert float(wheel.joint.mu_A[0]) == 0.25 and float(wheel.body.I_long[1]) == 0.25 and float(wheel.g[0]) == 0.25
    np.testing.assert_allclose(s0.angles, 0.25)
    np.testing.assert_allclose(s0.r_0[:, [0, 2]], 0.25)


# ---------------------------------------------------------------- results


def test_each_case_equals_an_unbatched_simulation(grid_spec, full_run):
    _, ds = full_run
    cfg = grid_spec.base
    for k in (0, 7, 13, 17):  # cases from different chunks and lockstep groups (ordered by cost)
        mu_A, mu_S, vx, tilt = grid_spec.cases[k]
        wheel = jw.SlippingWheel(jw.SlipWheelJoint(mu_A=mu_A, mu_S=mu_S, sAdhesion=0.04), jw.WheelBody(m=2.0))
        tr = jw.simulate(wheel, jw.initial_state(wheel, x=0.5, vx=vx, angles=[0, 0, tilt]), cfg.ts,
                         rtol=cfg.rtol, atol=cfg.atol, max_steps=cfg.max_steps)
        case = ds.sel(case=k)
        assert float(case["joint.mu_A"]) == mu_A and float(case["initial.vx"]) == vx
        assert int(case.status) == int(tr.status) == 0
        np.testing.assert_allclose(case.x, tr.x, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(case.v_0, tr.v_0, rtol=1e-9, atol=1e-10)
        np.testing.assert_allclose(case.f_long, tr.f_long, rtol=1e-7, atol=1e-6)
        # the metrics, recomputed in NumPy from the single run
        ts, vs, va = np.asarray(tr.ts), np.asarray(tr.v_slip), np.asarray(tr.vAdhesion)
        not_rolling = np.flatnonzero(vs >= va)
        i_roll = not_rolling[-1] + 1 if not_rolling.size else 0
        assert float(case.time_to_rolling) == pytest.approx(ts[i_roll])
        dist = np.hypot(np.diff(tr.x), np.diff(tr.z))
        assert float(case.braking_distance) == pytest.approx(dist[:i_roll].sum(), rel=1e-9)
        assert float(case.distance) == pytest.approx(dist.sum(), rel=1e-9)
        assert float(case.final_speed) == pytest.approx(np.linalg.norm(tr.v_0[-1]), rel=1e-9)
        assert float(case.peak_f_long) == pytest.approx(np.max(np.abs(tr.f_long)), rel=1e-7)
        assert float(case.max_slip_ratio) == pytest.approx(np.max(np.abs(tr.slip_ratio)), rel=1e-7)
        assert float(case.energy_dissipated) == pytest.approx(float(tr.energy[0] - tr.energy[-1]), rel=1e-7, abs=1e-9)
        assert int(case.num_steps) == int(tr.num_steps)


def test_launched_disc_physics(full_run):
    # A disc launched sliding without spin ends rolling at 0.75 v0 (docs/model.md), here k = 3.
    _, ds = full_run
    rolled = ds.where(ds.time_to_rolling < 0.5, drop=True)
    assert rolled.sizes["case"] >= 8
    np.testing.assert_allclose(rolled.final_speed, 0.75 * rolled["initial.vx"], rtol=1e-4)


def test_invalid_and_failing_cases_do_not_spoil_the_others(tmp_path):
    rows = [
        (0.8, 0.6, 2.0, 0.0),  # fine
        (-1.0, 0.6, 2.0, 0.0),  # invalid: mu_A < 0
        (0.8, 0.6, 0.0, 1.4),  # tipped 80 degrees, at rest: falls flat
        (1e4, 0.6, 2.0, 0.0),  # absurdly stiff slip law: max_steps
        (0.8, 0.6, 3.0, 0.0),  # fine
        (0.8, 0.6, 2.0, 0.0),  # same as the first
    ]
    spec = parse_sweep(table_sweep(rows))
    result = run_sweep(spec, store=tmp_path / "bad.zarr", devices=jax.devices()[:1])
    ds = open_sweep(result.store).load()
    S = jw.Status
    assert ds.status.values.tolist() == [S.success, S.invalid_parameters, S.wheel_lying_flat, S.max_steps_reached,
                                         S.success, S.success]
    assert result.status_counts == {"success": 3, "wheel_lying_flat": 1, "max_steps_reached": 1, "invalid_parameters": 1}
    assert np.all(np.isnan(ds.x.sel(case=1))) and np.isnan(ds.final_speed[1])
    assert float(ds.t_end[2]) < 0.6 and float(ds.t_end[3]) < 0.6
    xr.testing.assert_identical(ds.sel(case=0).drop_vars("case"), ds.sel(case=5).drop_vars("case"))
    for k in (0, 4):  # the good cases are what a sweep of only good cases gives
        assert np.all(np.isfinite(ds.x.sel(case=k))) and 0.74 < ds.final_speed[k] / ds["initial.vx"][k] < 0.76


# ---------------------------------------------------------------- store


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
    assert float(grid.final_speed.sel({"joint.mu_A": 0.8, "joint.mu_S": 0.3, "initial.vx": 2.0}).squeeze()) == \
        float(ds.final_speed.sel(case=int(np.flatnonzero((grid_spec.cases[:, 0] == 0.8) & (grid_spec.cases[:, 1] == 0.3) & (grid_spec.cases[:, 2] == 2.0))[0])))


def test_resume_after_interruption_gives_an_identical_store(grid_spec, full_run, tmp_path):
    store = tmp_path / "r.zarr"
    first = run_sweep(grid_spec, store=store, devices=jax.devices()[:1], _interrupt_after=1)
    assert first.interrupted and not first.complete and completed_chunks(store).tolist() == [True, False, False]
    # a process killed while writing chunk 1: data half there, flag never set
    junk = {k: np.full_like(v, 7) for k, v in solve_chunk(grid_spec, 1).items()}
    write_chunk(grid_spec, store, 1, junk)
    import zarr

    zarr.open_group(str(store), mode="r+")["chunk_complete"][1] = 0
    assert open_sweep(store).sizes["case"] == 8  # readers see only complete chunks
    with pytest.raises(ValueError, match="exists; use --resume"):
        run_sweep(grid_spec, store=store)
    with pytest.raises(ValueError, match="different sweep definition"):
        run_sweep(parse_sweep(GRID.replace("t1 = 0.6", "t1 = 0.5")), store=store, resume=True)
    second = run_sweep(grid_spec, store=store, resume=True, devices=jax.devices()[:1])
    assert second.complete and second.computed_cases == 10
    xr.testing.assert_identical(open_sweep(store).load(), full_run[1])


def test_two_shards_merged_equal_one_run(grid_spec, full_run, tmp_path):
    store = tmp_path / "m.zarr"
    run_sweep(grid_spec, store=store, shard=(0, 2), devices=jax.devices()[:1])
    with pytest.raises(ValueError, match=r"shard store .*shard-1-of-2.zarr does not exist"):
        merge_shards(grid_spec, 2, store=store)
    run_sweep(grid_spec, store=store, shard=(1, 2), devices=jax.devices()[:1])
    assert completed_chunks(shard_store_path(store, 0, 2)).tolist() == [True, False, True]
    merged = merge_shards(grid_spec, 2, store=store, clean_shards=True)
    assert merged.complete
    assert "merged          3 chunks from 2 shard stores" in merged.summary() and "removed         2 shard" in merged.summary()
    assert not shard_store_path(store, 0, 2).exists() and not shard_store_path(store, 1, 2).exists()
    xr.testing.assert_identical(open_sweep(store).load(), full_run[1])


def test_two_devices_equal_one(grid_spec, full_run, tmp_path):
    assert len(jax.devices()) == 2  # conftest splits the host into two XLA CPU devices
    result = run_sweep(grid_spec, store=tmp_path / "d.zarr")
    xr.testing.assert_identical(open_sweep(result.store).load(), full_run[1])


def test_dask_in_process_client_equals_one_run(grid_spec, full_run, tmp_path):
    # The code path of --scheduler (tasks that compute and write their own chunks) with
    # an in-process cluster; the two-process cluster test below is marked slow.
    distributed = pytest.importorskip("distributed")
    with distributed.Client(processes=False, n_workers=1, threads_per_worker=2, dashboard_address=None) as client:
        result = run_sweep(grid_spec, store=tmp_path / "k.zarr", scheduler=client)
    assert result.complete
    xr.testing.assert_identical(open_sweep(result.store).load(), full_run[1])


@pytest.mark.slow
def test_dask_local_cluster_of_two_processes_equals_one_run(grid_spec, full_run, tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        result = run_sweep(grid_spec, store=tmp_path / "c.zarr", scheduler=cluster.scheduler_address)
    assert result.complete
    xr.testing.assert_identical(open_sweep(result.store).load(), full_run[1])


def test_unwritable_or_full_output_fails_before_any_work(grid_spec, tmp_path, monkeypatch):
    (tmp_path / "file").write_text("")
    with pytest.raises(ValueError, match="not writable"):
        run_sweep(grid_spec, store=tmp_path / "file" / "s.zarr")
    import jaxwheel.sweep.store as st

    monkeypatch.setattr(st.shutil, "disk_usage", lambda p: shutil._ntuple_diskusage(10**6, 10**6 - 100, 100))
    with pytest.raises(ValueError, match=r"needs about .* GB \(uncompressed\) but only"):
        run_sweep(grid_spec, store=tmp_path / "s.zarr")
    assert not (tmp_path / "s.zarr").exists()


# ---------------------------------------------------------------- command line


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
    assert main(["sweep", str(cfg)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"jaxwheel: error: {cfg}: [sweep.parameters]: unknown parameter 'joint.muS'; did you mean 'joint.mu_S'")
    assert "joint.radius" not in err and "--list-parameters" in err
    assert main(["sweep", str(cfg), "--shard", "2/2"]) == 2
    assert "--shard '2/2'" in capsys.readouterr().err


@pytest.mark.slow
def test_resume_after_sigkill_of_the_cli(grid_spec, full_run, tmp_path):
    """A real kill: `jaxwheel sweep` in a subprocess, SIGKILLed once a chunk is on disk."""
    import signal
    import subprocess
    import sys
    import time

    cfg = tmp_path / "grid.toml"
    cfg.write_text(GRID)
    store = tmp_path / "t.zarr"
    proc = subprocess.Popen([sys.executable, "-m", "jaxwheel.cli", "sweep", str(cfg), "--output-dir", str(tmp_path),
                             "--no-progress", "--devices", "1"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.time() + 240
        while time.time() < deadline and proc.poll() is None:
            if store.exists() and completed_chunks(store).any():
                break
            time.sleep(0.05)
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait()
    done = completed_chunks(store)
    assert done.any()
    result = run_sweep(grid_spec, store=store, resume=True, devices=jax.devices()[:1])
    assert result.complete
    xr.testing.assert_identical(open_sweep(store).load().drop_attrs(), full_run[1].drop_attrs())


def test_a_failing_chunk_is_a_jaxwheel_error_naming_it_and_the_store_resumes(grid_spec, full_run, tmp_path, monkeypatch,
                                                                              capsys):
    import jaxwheel.sweep.runner as runner

    real = runner.solve_chunk

    def flaky(spec, i, device=None):
        if i == 1:
            raise FileNotFoundError("worker cannot see the store")
        return real(spec, i, device)

    monkeypatch.setattr(runner, "solve_chunk", flaky)
    with pytest.raises(ValueError, match=r"chunk 1 failed: FileNotFoundError: worker cannot see the store.*--resume"):
        run_sweep(grid_spec, store=tmp_path / "f.zarr", devices=jax.devices()[:1])
    monkeypatch.setattr(runner, "solve_chunk", real)
    result = run_sweep(grid_spec, store=tmp_path / "f.zarr", resume=True, devices=jax.devices()[:1])
    assert result.complete
    xr.testing.assert_identical(open_sweep(result.store).load().drop_attrs(), full_run[1].drop_attrs())
    again = run_sweep(grid_spec, store=tmp_path / "f.zarr", resume=True, devices=jax.devices()[:1])
    assert "nothing: the store was already complete" in again.summary()


def test_relative_store_paths_are_resolved_before_work_is_sent(grid_spec, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    result = run_sweep(grid_spec, store="rel/s.zarr", devices=jax.devices()[:1])
    assert result.store.is_absolute() and result.store == tmp_path / "rel" / "s.zarr"


def test_list_parameters(capsys):
    assert main(["sweep", "--list-parameters"]) == 0
    out = capsys.readouterr().out
    assert "joint.mu_A" in out and "[kg*m^2]" in out and "0 <= sAdhesion < sSlide" in out

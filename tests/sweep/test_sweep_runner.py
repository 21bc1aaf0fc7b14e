"""Running sweeps (jaxwheel.sweep.runner): resume, shards, devices, Dask, failing chunks, paths."""

import jax
import numpy as np
import pytest
import xarray as xr

from jaxwheel.storage.zarr import completed_chunks
from jaxwheel.sweep import merge_shards, open_sweep, run_sweep, shard_store_path
from jaxwheel.sweep.chunk import solve_chunk
from jaxwheel.sweep.spec import parse_sweep
from jaxwheel.sweep.store import write_chunk

from sweeps import GRID, full_run, grid_spec  # noqa: F401  (fixtures)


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
    assert (
        "merged          3 chunks from 2 shard stores" in merged.summary()
        and "removed         2 shard" in merged.summary()
    )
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
    with distributed.LocalCluster(
        n_workers=2, processes=True, threads_per_worker=1, host="127.0.0.1", dashboard_address=None
    ) as cluster:
        result = run_sweep(grid_spec, store=tmp_path / "c.zarr", scheduler=cluster.scheduler_address)
    assert result.complete
    xr.testing.assert_identical(open_sweep(result.store).load(), full_run[1])


@pytest.mark.slow
def test_resume_after_sigkill_of_the_cli(grid_spec, full_run, tmp_path):
    """A real kill: `jaxwheel sweep` in a subprocess, SIGKILLed once a chunk is on disk."""
    import signal
    import subprocess
    import sys
    import time

    from jaxwheel.runtime import runtime_env

    cfg = tmp_path / "grid.toml"
    cfg.write_text(GRID)
    store = tmp_path / "t.zarr"
    # on this process's runtime (named in its XLA_FLAGS, which the command keeps): the chunks it writes are
    # bitwise those this process writes when it resumes
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "jaxwheel.cli",
            "sweep",
            str(cfg),
            "--output-dir",
            str(tmp_path),
            "--no-progress",
            "--devices",
            "1",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env=runtime_env(),
    )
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


def test_a_failing_chunk_is_a_jaxwheel_error_naming_it_and_the_store_resumes(
    grid_spec, full_run, tmp_path, monkeypatch, capsys
):
    import jaxwheel.sweep.runner as runner

    real = runner.write_chunk

    def flaky(spec, store, i, out):
        if i == 1:
            raise FileNotFoundError("worker cannot see the store")
        return real(spec, store, i, out)

    monkeypatch.setattr(runner, "write_chunk", flaky)
    with pytest.raises(ValueError, match=r"chunk 1 failed: FileNotFoundError: worker cannot see the store.*--resume"):
        run_sweep(grid_spec, store=tmp_path / "f.zarr", devices=jax.devices()[:1])
    monkeypatch.setattr(runner, "write_chunk", real)
    result = run_sweep(grid_spec, store=tmp_path / "f.zarr", resume=True, devices=jax.devices()[:1])
    assert result.complete
    xr.testing.assert_identical(open_sweep(result.store).load().drop_attrs(), full_run[1].drop_attrs())
    again = run_sweep(grid_spec, store=tmp_path / "f.zarr", resume=True, devices=jax.devices()[:1])
    assert "nothing: the store was already complete" in again.summary()


def test_a_failing_solve_names_its_chunk(grid_spec, tmp_path, monkeypatch):
    import jaxwheel.sweep.runner as runner

    real = runner.make_chunk_solver

    def make(spec):
        solve, calls = real(spec), []

        def flaky(values):
            calls.append(1)
            if len(calls) == 2:  # one device: chunk 0, then chunk 1
                raise RuntimeError("solver broke")
            return solve(values)

        return flaky

    monkeypatch.setattr(runner, "make_chunk_solver", make)
    with pytest.raises(ValueError, match=r"chunk 1 failed: RuntimeError: solver broke"):
        run_sweep(grid_spec, store=tmp_path / "g.zarr", devices=jax.devices()[:1])
    assert completed_chunks(tmp_path / "g.zarr").tolist() == [True, False, False]


def test_relative_store_paths_are_resolved_before_work_is_sent(grid_spec, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    result = run_sweep(grid_spec, store="rel/s.zarr", devices=jax.devices()[:1])
    assert result.store.is_absolute() and result.store == tmp_path / "rel" / "s.zarr"

"""`jaxwheel sweep` (jaxwheel.cli.sweep): a run, resume and errors; the parameter list."""

import pytest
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
    assert err.startswith(
        f"jaxwheel: error: {cfg}: [sweep.parameters]: unknown parameter 'joint.muS'; did you mean 'joint.mu_S'"
    )
    assert "joint.radius" not in err and "--list-parameters" in err
    assert main(["sweep", str(cfg), "--shard", "2/2"]) == 2
    assert "--shard '2/2'" in capsys.readouterr().err


def test_list_parameters(capsys):
    assert main(["sweep", "--list-parameters"]) == 0
    out = capsys.readouterr().out
    assert "joint.mu_A" in out and "[kg*m^2]" in out and "0 <= sAdhesion < sSlide" in out


def _dask_command(*args):
    """`dask ARGS...` as a user types it (the console script beside this Python)."""
    import shutil
    import sys
    from pathlib import Path

    script = Path(sys.executable).with_name("dask")
    return [str(script) if script.exists() else shutil.which("dask") or "dask", *args]


@pytest.mark.slow  # three processes compile the chunk solver: the local run, a worker, and the refusal's driver
def test_a_loopback_cluster_started_as_the_docs_say_gives_the_local_runs_store_bitwise(tmp_path):
    """docs/sweeps.md: `dask scheduler`, `dask worker ADDRESS --preload jaxwheel.cluster`, then `jaxwheel sweep
    --scheduler ADDRESS` (loopback only); a worker whose JAX started on another runtime is refused."""
    import json
    import subprocess
    import time

    distributed = pytest.importorskip("distributed")
    from cli_run import cli_env, jaxwheel

    from jaxwheel.cluster import RuntimePlugin, describe
    from jaxwheel.runtime import legacy_supported
    from jaxwheel.storage.zarr import completed_chunks

    cfg = tmp_path / "grid.toml"
    cfg.write_text(GRID)
    env = cli_env(tmp_path / "cache")
    env.pop("XLA_FLAGS", None)
    local = jaxwheel(env, "sweep", cfg, "--output-dir", tmp_path / "local", "--no-progress")
    assert local.returncode == 0, local.stderr
    here = "legacy" if legacy_supported() else "thunk"  # the command's runtime for a wheel sweep
    sfile = tmp_path / "scheduler.json"
    procs = [
        subprocess.Popen(
            _dask_command(
                "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard", "--scheduler-file", str(sfile)
            ),
            env=env,
            cwd=tmp_path,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
    ]
    try:
        deadline = time.time() + 120
        while not sfile.exists() and time.time() < deadline:
            time.sleep(0.2)
        address = json.loads(sfile.read_text())["address"]
        worker = ("worker", address, "--nworkers", "1", "--nthreads", "1", "--host", "127.0.0.1", "--no-dashboard")
        procs.append(
            subprocess.Popen(
                _dask_command(*worker, "--preload", "jaxwheel.cluster"),
                env=env,
                cwd=tmp_path,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
        )
        with distributed.Client(address, timeout=120) as client:
            client.wait_for_workers(1, timeout=120)
            remote = jaxwheel(
                env, "sweep", cfg, "--scheduler", address, "--output-dir", tmp_path / "dask", "--no-progress"
            )
            assert remote.returncode == 0, remote.stderr
            assert f"1 Dask worker(s) on the XLA:CPU {here} runtime, as here" in remote.stderr
            xr.testing.assert_identical(
                open_sweep(tmp_path / "dask" / "t.zarr").load(), open_sweep(tmp_path / "local" / "t.zarr").load()
            )
            if not legacy_supported():
                return
            # a worker started without the preload that ran JAX before the next sweep (the sweep's plugin, which
            # would have given a new worker the sweep's runtime, taken off first): on the default runtime, refused
            client.unregister_worker_plugin(RuntimePlugin.name)
            procs.append(
                subprocess.Popen(
                    _dask_command(*worker), env=env, cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
                )
            )
            client.wait_for_workers(2, timeout=120)
            started = client.run(describe)
            assert sorted(d["runtime"] for d in started.values()) == ["legacy", "thunk"]
            refused = jaxwheel(
                env, "sweep", cfg, "--scheduler", address, "--output-dir", tmp_path / "dask2", "--no-progress"
            )
            assert refused.returncode == 2, refused.stderr
            other = next(a for a, d in started.items() if d["runtime"] == "thunk")
            line = refused.stderr.splitlines()[-1]  # one line, after the stage lines
            assert line.startswith(f"jaxwheel: error: Dask worker {other} computes on runtime thunk (here legacy)"), (
                line
            )
            assert (
                "its chunks would differ from this process's at round-off; restart the workers as `dask worker "
                "ADDRESS --preload jaxwheel.cluster`" in line
            ), line
            assert not completed_chunks(tmp_path / "dask2" / "t.zarr").any()  # nothing submitted, nothing written
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            p.wait(timeout=60)

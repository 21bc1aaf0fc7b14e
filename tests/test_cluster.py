"""Dask workers on the sweep process's runtime (jaxwheel.cluster): what is compared, the refusal and its fix,
the plugin, and `runtime.use_runtime` / `runtime.runtime_env`, which the plugin and the figure process use.
The loopback cluster started as docs/sweeps.md says is tests/sweep/test_sweep_cli.py's (slow)."""

import os
import subprocess
import sys

import pytest

from jaxwheel.runtime import LEGACY_FLAG, THUNK_FLAG, cpu_runtime, legacy_supported

distributed = pytest.importorskip("distributed")

from jaxwheel.cluster import RuntimePlugin, WorkerMismatch, check_workers, describe, mismatch  # noqa: E402


def test_a_worker_is_described_by_its_runtime_engine_backend_and_versions():
    import jax

    from jaxwheel.simulate import default_engine

    d = describe()
    assert d == dict(
        runtime=cpu_runtime(),
        engine=default_engine(),
        backend="cpu",
        jax=jax.__version__,
        jaxlib=d["jaxlib"],
        jaxwheel=d["jaxwheel"],
    )
    assert mismatch(d, d, "worker") is None


def test_a_worker_on_another_runtime_or_version_is_refused_naming_the_fix():
    here = describe()
    other = "thunk" if here["runtime"] == "legacy" else "legacy"
    with distributed.Client(processes=False, n_workers=1, threads_per_worker=1, dashboard_address=None) as client:
        assert check_workers(client, here) == 1  # in-process: the same process
        (address,) = client.scheduler_info()["workers"]
        with pytest.raises(WorkerMismatch) as e:
            check_workers(client, dict(here, runtime=other))
        assert str(e.value) == (
            f"Dask worker {address} computes on runtime {here['runtime']} (here {other}): its chunks would differ "
            "from this process's at round-off; restart the workers as `dask worker ADDRESS --preload "
            "jaxwheel.cluster` (a worker that ran JAX before the sweep keeps the runtime it started on)"
        )
        with pytest.raises(
            WorkerMismatch,
            match=r"computes on engine \w+ \(here lockstep\), jax \S+ \(here 0\.0\.1\): "
            r".*; install the same versions on the workers as here$",
        ):
            check_workers(client, dict(here, jax="0.0.1", engine="lockstep"))
        # the plugin leaves a worker whose JAX runs already as it is (nothing to take back)
        client.register_plugin(RuntimePlugin(other))
        assert cpu_runtime() == here["runtime"]
        assert check_workers(client, here) == 1


def python(code, xla_flags=None):
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    if xla_flags is not None:
        env["XLA_FLAGS"] = xla_flags
    return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)


@pytest.mark.skipif(not legacy_supported(), reason="this jaxlib has no legacy CPU runtime")
@pytest.mark.parametrize(
    "want, flags",
    [("legacy", THUNK_FLAG + " --xla_force_host_platform_device_count=1"), ("thunk", LEGACY_FLAG), ("legacy", None)],
)
def test_use_runtime_takes_the_requested_runtime_over_the_flags_until_jax_starts(want, flags):
    # (a worker's own XLA_FLAGS, or the preload's choice, yield to the sweep process's runtime)
    code = (
        "import os\nfrom jaxwheel.runtime import use_runtime, runtime_env\n"
        f"print(use_runtime({want!r}), os.environ['XLA_FLAGS'])\n"
        "import jax.numpy as jnp\njnp.ones(1)\n"
        f"other = 'thunk' if {want!r} == 'legacy' else 'legacy'\n"
        "print(use_runtime(other), runtime_env({'XLA_FLAGS': '--xla_cpu_use_thunk_runtime=0'})['XLA_FLAGS'])\n"
    )
    done = python(code, flags)
    assert done.returncode == 0, done.stderr
    first, second = done.stdout.splitlines()
    keep = "--xla_force_host_platform_device_count=1 " if flags and "device_count" in flags else ""
    assert first == f"{want} {keep}{LEGACY_FLAG if want == 'legacy' else THUNK_FLAG}"
    # after JAX started nothing changes; a child's environment names this process's runtime
    assert second == f"{want} {LEGACY_FLAG if want == 'legacy' else THUNK_FLAG}"


def test_use_runtime_names_its_choices():
    from jaxwheel.runtime import use_runtime

    with pytest.raises(ValueError, match="runtime = 'fast': must be 'legacy' or 'thunk'"):
        use_runtime("fast")


def test_the_figure_process_refuses_another_runtime_than_the_fits_and_says_so_in_its_log(tmp_path):
    # `jaxwheel fit`'s background figures start with the fitting process's runtime in their environment
    # (runtime_env) and its name as an argument; a process on another runtime draws nothing and writes why
    import pickle
    import types

    from jaxwheel.viz.fit import draw_job

    job = tmp_path / "job.pkl"
    job.write_bytes(pickle.dumps((types.SimpleNamespace(output_name="f"), None, None, tmp_path, None, None)))
    other = "thunk" if cpu_runtime() == "legacy" else "legacy"
    with pytest.raises(
        ValueError,
        match=f"this process computes on XLA:CPU's {cpu_runtime()} runtime, the fit on "
        f"{other}; start it with the environment jaxwheel.runtime.runtime_env",
    ):
        draw_job(job, other)
    assert not job.exists() and "runtime_env() gives" in (tmp_path / "f_figures.log").read_text()

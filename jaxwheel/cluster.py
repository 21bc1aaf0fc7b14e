"""Dask workers that compute a sweep's chunks bit for bit as the sweep's own process would.

    dask worker tcp://head:8786 --preload jaxwheel.cluster

XLA reads its flags once, when JAX starts its backend in a process, and the XLA:CPU runtime it picks
(`jaxwheel.runtime`) changes the last bits of every solve. A worker must therefore take the sweep's
runtime before its first JAX computation. Two doors do it, one rule (`runtime.use_runtime`):

- `--preload jaxwheel.cluster`: `dask_setup` runs in each worker process as it starts, before any
  task, and takes the runtime the `jaxwheel` command takes for a wheel sweep (the fast legacy runtime
  where jaxlib has it; `use_fast_cpu_runtime`, so a runtime named in the worker's `XLA_FLAGS` wins);
- `RuntimePlugin`, which `run_sweep` registers on the cluster before it submits a chunk: in every
  worker, and every one that joins later, it takes the sweep process's runtime, if JAX has not
  started there yet (a worker started without the preload gets it too).

Then `run_sweep` asks every worker what decides its bits (`describe`, through `Client.run`) and each
chunk task asks its own worker again: any difference from the sweep's process is a `WorkerMismatch`
naming the fix, before that worker writes a chunk. This module imports `distributed` (the `cluster`
extra); importing it sets nothing.
"""

import os

from distributed import WorkerPlugin

from .runtime import use_fast_cpu_runtime, use_runtime

PRELOAD = "dask worker ADDRESS --preload jaxwheel.cluster"
"""How a worker is started so that it computes as the `jaxwheel` command does (docs/sweeps.md)."""


class WorkerMismatch(ValueError):
    """A Dask worker would compute a sweep's chunks differently from the sweep's own process."""


def describe() -> dict:
    """What decides the bits this process computes (it starts JAX): the XLA:CPU runtime, the batch
    engine (`simulate.default_engine`), the backend, and the versions of jax, jaxlib and jaxwheel."""
    import jax
    import jaxlib

    from . import __version__
    from .runtime import cpu_runtime
    from .simulate import default_engine

    return dict(
        runtime=cpu_runtime(),
        engine=default_engine(),
        backend=jax.default_backend(),
        jax=jax.__version__,
        jaxlib=jaxlib.__version__,
        jaxwheel=__version__,
    )


def mismatch(found: dict, here: dict, where: str) -> str | None:
    """One line naming what differs between `found` (a worker's `describe`) and `here`, and the fix; or None."""
    diff = [f"{k} {found.get(k)} (here {v})" for k, v in here.items() if found.get(k) != v]
    if not diff:
        return None
    keys = {k for k, v in here.items() if found.get(k) != v}
    if keys & {"jax", "jaxlib", "jaxwheel"}:
        fix = "install the same versions on the workers as here"
    elif "backend" in keys:
        fix = "run the workers on this process's JAX backend (JAX_PLATFORMS)"
    else:  # the runtime, and the engine that follows it
        fix = (
            f"restart the workers as `{PRELOAD}` (a worker that ran JAX before the sweep keeps the runtime "
            "it started on)"
        )
    return f"{where} computes on {', '.join(diff)}: its chunks would differ from this process's at round-off; {fix}"


def check_workers(client, here: dict) -> int:
    """`WorkerMismatch` unless every worker of `client` computes as `here` (this process's `describe`);
    returns the number of workers."""
    found = client.run(describe)
    bad = {addr: d for addr, d in sorted(found.items()) if mismatch(d, here, "") is not None}
    if bad:
        addr, d = next(iter(bad.items()))
        more = f" (and {len(bad) - 1} more of {len(found)})" if len(bad) > 1 else ""
        raise WorkerMismatch(mismatch(d, here, f"Dask worker {addr}{more}"))
    return len(found)


def check_this_worker(here: dict) -> None:
    """In a chunk task: `WorkerMismatch` unless this worker computes as `here` (a worker that joined late)."""
    line = mismatch(describe(), here, f"Dask worker (pid {os.getpid()})")
    if line is not None:
        raise WorkerMismatch(line)


class RuntimePlugin(WorkerPlugin):
    """Takes `runtime` ("legacy" or "thunk") in every worker, before JAX starts there (`use_runtime`)."""

    name = "jaxwheel-runtime"

    def __init__(self, runtime: str):
        self.runtime = runtime

    def setup(self, worker) -> None:
        use_runtime(self.runtime)  # in a worker whose JAX runs already it changes nothing: describe says so


def dask_setup(worker) -> None:
    """`dask worker ... --preload jaxwheel.cluster`: the fast CPU runtime, as the `jaxwheel` command takes it."""
    use_fast_cpu_runtime()

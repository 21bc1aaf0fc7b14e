"""Running sweeps: chunked, resumable, on every CPU core, on a Dask cluster or as shards.

    spec = load_sweep("configs/sweep_braking.toml")   # validated, nothing compiled
    result = run_sweep(spec)                          # local: one thread per XLA device
    ds = open_sweep(result.store)                     # xarray view of the store

Work is split into chunks of `chunk_size` consecutive cases (see `store`
for the layout and `chunk` for how one chunk is solved). Chunks are
independent tasks:

- locally, the chunks are the lockstep groups of `batching.run_groups`: one
  Python thread per XLA CPU device takes the next chunk, puts its cases on a
  device and calls the one jitted solver (JAX releases the GIL while XLA
  runs). Split the host into devices before JAX starts:
  `jax.config.update("jax_num_cpu_devices", os.cpu_count())` (the CLI does
  this; see `--devices`).
- with a Dask scheduler, each chunk is a task; workers compute and write their
  own chunks of the same store (it must be on a file system they all see), on
  this process's XLA:CPU runtime (`jaxwheel.cluster`: checked before any chunk).
- with `shard=(i, n)`, this process does chunks i, i + n, ... into its own
  shard store; `merge_shards` assembles the final store.

Every path skips chunks already flagged complete, so an interrupted sweep
resumes where it stopped and ends with the same store as an uninterrupted one.
"""

import dataclasses
import os
import sys
import threading
import time
from collections import Counter
from pathlib import Path

import numpy as np

from ..batching import run_groups
from ..status import Status, VehicleStatus
from ..storage.zarr import completed_chunks, open_sweep
from .chunk import make_chunk_solver, solve_chunk
from .spec import SweepSpec
from .store import copy_chunk, create_store, write_chunk


@dataclasses.dataclass
class SweepResult:
    """What a `run_sweep` call did."""

    store: Path
    n_cases: int
    """Cases in this store (the whole sweep, or one shard's share of chunks)."""
    n_chunks_done: int
    n_chunks: int
    computed_cases: int
    """Cases solved by this call (resumed chunks excluded)."""
    wall_s: float
    status_counts: dict
    """{status name: count} over every complete chunk of the store."""
    interrupted: bool = False
    merged: tuple[int, int] | None = None
    """(chunks, shards) for a `merge_shards` result."""
    cleaned: tuple[Path, ...] = ()
    """Shard stores removed after merging."""

    @property
    def complete(self) -> bool:
        return self.n_chunks_done == self.n_chunks

    @property
    def sims_per_s(self) -> float:
        return self.computed_cases / self.wall_s if self.wall_s > 0 else float("nan")

    def summary(self) -> str:
        counts = ", ".join(f"{k} {v}" for k, v in self.status_counts.items()) or "none"
        state = "complete" if self.complete else ("INTERRUPTED" if self.interrupted else "incomplete")
        lines = [f"  store           {self.store} ({state}: {self.n_chunks_done}/{self.n_chunks} chunks)"]
        if self.merged is not None:
            lines.append(
                f"  merged          {self.merged[0]} chunks from {self.merged[1]} shard stores in {self.wall_s:.1f} s"
            )
            if self.cleaned:
                lines.append(f"  removed         {len(self.cleaned)} shard stores")
            else:
                lines.append("  shard stores    kept; remove them with --merge N --clean-shards")
        elif self.computed_cases == 0 and self.complete:
            lines.append("  computed        nothing: the store was already complete")
        else:
            lines.append(
                f"  computed        {self.computed_cases} cases in {self.wall_s:.1f} s "
                f"({self.sims_per_s:.3g} sims/s, compilation included)"
            )
        lines.append(f"  status          {counts}")
        if not self.complete:
            lines.append("  resume with     --resume (completed chunks are kept)")
        return "\n".join(lines)


def shard_store_path(store: Path, i: int, n: int) -> Path:
    store = Path(store)
    return store.with_name(f"{store.stem}.shard-{i}-of-{n}{store.suffix}")


def _chunks_of(spec: SweepSpec, shard):
    if shard is None:
        return list(range(spec.n_chunks))
    i, n = shard
    if not (isinstance(i, int) and isinstance(n, int) and 0 <= i < n):
        raise ValueError(f"shard = {i}/{n}: needs 0 <= i < n")
    # interleaved: neighbouring chunks (similar cost in a grid) go to different shards
    return list(range(i, spec.n_chunks, n))


def _status_counts(store: Path, chunks) -> dict:
    import zarr

    done = completed_chunks(store)
    g = zarr.open_group(str(store), mode="r")
    c = int(g.attrs["chunk_size"])
    counts: Counter = Counter()
    for i in chunks:
        if done[i]:
            counts.update(np.asarray(g["status"][i * c : (i + 1) * c]).tolist())
    table = VehicleStatus if g.attrs.get("sweep_kind") == "vehicle" else Status
    return {table(k).name: v for k, v in sorted(counts.items())}


class _Progress:
    """A progress bar over chunks with sims/s and an ETA (tqdm), or nothing."""

    def __init__(self, enabled, total, initial, cases_per_chunk):
        self.bar = None
        self.t0 = time.perf_counter()
        self.cases = 0
        if enabled:
            from tqdm import tqdm

            self.bar = tqdm(
                total=total,
                initial=initial,
                unit="chunk",
                file=sys.stderr,
                dynamic_ncols=True,
                desc="sweep",
                smoothing=0.1,
            )

    def update(self, n_cases):
        self.cases += n_cases
        if self.bar is not None:
            rate = self.cases / max(time.perf_counter() - self.t0, 1e-9)
            self.bar.set_postfix_str(f"{rate:.3g} sims/s", refresh=False)
            self.bar.update(1)

    def close(self):
        if self.bar is not None:
            self.bar.close()


def _run_local(spec, store, todo, devices, progress, interrupt_after):
    """The chunks `todo` as the lockstep groups of `batching.run_groups`, one thread per device.

    Each chunk is written (then flagged complete) by the thread that solved it, as
    soon as it is solved. Ctrl-C in the main thread stops the queue; a chunk still
    running when it stops is not written.
    """
    sizes = [spec.chunk_slice(i).stop - spec.chunk_slice(i).start for i in todo]
    # todo is ascending and only the sweep's last chunk is short, so group k is chunk todo[k]
    cases = np.concatenate([spec.cases[spec.chunk_slice(i)] for i in todo])
    chunk_of = np.repeat(np.asarray(todo), sizes)  # travels with the cases: a failing solve names its chunk
    solver = make_chunk_solver(spec)
    stop = threading.Event()
    lock = threading.Lock()
    writing = threading.Condition()  # guards stop and the count of chunks being written
    active = [0]
    done = [0]

    def solve(values, chunk):
        try:
            return solver(values)
        except Exception as e:
            raise ChunkFailed(int(chunk[0]), e) from e

    def write(k, idx, out):
        i, n = todo[k], sizes[k]
        with writing:
            if stop.is_set():
                return
            active[0] += 1
        try:
            write_chunk(spec, store, i, {key: v[:n] for key, v in out.items()})
        except Exception as e:
            raise ChunkFailed(i, e) from e
        finally:
            with writing:
                active[0] -= 1
                writing.notify_all()
        with lock:
            done[0] += 1
            count = done[0]
            progress.update(n)
        if interrupt_after is not None and count >= interrupt_after:
            raise KeyboardInterrupt  # a simulated Ctrl-C, for tests

    try:
        run_groups(
            solve,
            (cases, chunk_of),
            len(cases),
            None,
            group_size=spec.chunk_size,
            workers=len(devices),
            devices=devices,
            on_group=write,
        )
    finally:
        # No chunk starts being written after this, and the ones being written are finished
        # before the caller reads the store: its summary is then what the store holds.
        # (Chunks still solving in the pool are dropped when they end; XLA cannot be stopped.)
        with writing:
            stop.set()
            writing.wait_for(lambda: active[0] == 0)
    return done[0]


class ChunkFailed(ValueError):
    """A chunk's solve or write failed (on a thread or a Dask worker); the store stays resumable."""

    def __init__(self, i, err):
        super().__init__(
            f"chunk {i} failed: {type(err).__name__}: {err} (the chunks already written are kept; "
            "fix the cause and rerun with --resume)"
        )
        self.chunk = i


def _dask_task(spec, store, i, here):
    import jax

    from ..cluster import check_this_worker

    jax.config.update("jax_enable_x64", True)
    check_this_worker(here)  # before its chunk is solved: a worker that joined after the check
    out = solve_chunk(spec, i)
    write_chunk(spec, Path(store), i, out)
    return i, len(out["status"])


def _run_dask(spec, store, todo, scheduler, progress, interrupt_after):
    from distributed import Client, as_completed

    own = isinstance(scheduler, str)
    client = Client(scheduler) if own else scheduler
    futures = []
    try:
        from ..cluster import RuntimePlugin, check_workers, describe

        # The workers compute as this process does, or nothing is submitted: this process's runtime in
        # every worker whose JAX has not started yet, then every worker asked what it computes on.
        here = describe()
        client.register_plugin(RuntimePlugin(here["runtime"]))
        n_workers = check_workers(client, here)
        print(
            f"  workers         {n_workers} Dask worker(s) on the XLA:CPU {here['runtime']} runtime, as here; "
            "the first chunk on each compiles the solver",
            file=sys.stderr,
            flush=True,
        )
        spec_f = client.scatter(spec, broadcast=True)
        futures = {
            client.submit(
                _dask_task, spec_f, str(store), i, here, pure=False, key=f"jaxwheel-chunk-{spec.fingerprint}-{i}"
            ): i
            for i in todo
        }
        done = 0
        for fut in as_completed(list(futures)):
            try:
                _, n = fut.result()
            except Exception as e:  # noqa: BLE001 - reported as a jaxwheel error naming the chunk
                raise ChunkFailed(futures[fut], e) from e
            done += 1
            progress.update(n)
            if interrupt_after is not None and done >= interrupt_after:
                raise KeyboardInterrupt
        return done
    finally:
        for f in futures:
            f.cancel()
        if own:
            client.close()


def run_sweep(
    spec: SweepSpec,
    *,
    store: str | Path | None = None,
    resume: bool = False,
    overwrite: bool = False,
    devices=None,
    scheduler=None,
    shard: tuple[int, int] | None = None,
    progress: bool = False,
    _interrupt_after: int | None = None,
) -> SweepResult:
    """Run (or resume) a sweep and write its store.

    **Arguments:**

    - `spec`: from `load_sweep` / `parse_sweep`.
    - `store`: store path; default `[output] directory/name.zarr`.
    - `resume`: continue an existing store of the same sweep (completed chunks
      are kept); `overwrite`: replace an existing store. Neither: an existing
      store is an error.
    - `devices`: JAX devices for the local run (default: every CPU device).
    - `scheduler`: a Dask scheduler address ('tcp://host:8786') or a
      `distributed.Client`; chunks become tasks on its workers.
    - `shard`: (i, n): do only chunks i, i + n, ... into a shard store
      (`shard_store_path`); combine with `merge_shards`.
    - `progress`: show a progress bar on stderr.

    **Returns:**

    A `SweepResult`. Ctrl-C stops after reporting (`interrupted = True`); the
    chunks already written stay valid for `resume`.
    """
    # absolute before any work is sent: Dask workers may run in another directory
    store = (Path(store) if store is not None else spec.store_path).resolve()
    chunks = _chunks_of(spec, shard)
    if shard is not None:
        store = shard_store_path(store, *shard)
    t0 = time.perf_counter()
    create_store(spec, store, resume=resume, overwrite=overwrite)  # checks happen before any compilation
    done = completed_chunks(store)
    todo = [i for i in chunks if not done[i]]
    n_todo_cases = sum(spec.chunk_slice(i).stop - spec.chunk_slice(i).start for i in todo)
    bar = _Progress(progress, len(chunks), len(chunks) - len(todo), spec.chunk_size)
    interrupted = False
    try:
        if todo:
            if scheduler is not None:
                _run_dask(spec, store, todo, scheduler, bar, _interrupt_after)
            else:
                if devices is None:
                    import jax

                    devices = jax.devices("cpu")
                _run_local(spec, store, todo, list(devices), bar, _interrupt_after)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        bar.close()
    wall = time.perf_counter() - t0
    done = completed_chunks(store)
    n_done = int(sum(done[i] for i in chunks))
    computed = n_todo_cases - sum(spec.chunk_slice(i).stop - spec.chunk_slice(i).start for i in todo if not done[i])
    n_cases = sum(spec.chunk_slice(i).stop - spec.chunk_slice(i).start for i in chunks)
    return SweepResult(store, n_cases, n_done, len(chunks), computed, wall, _status_counts(store, chunks), interrupted)


def merge_shards(
    spec: SweepSpec,
    n_shards: int,
    *,
    store: str | Path | None = None,
    resume: bool = False,
    overwrite: bool = False,
    progress: bool = False,
    clean_shards: bool = False,
) -> SweepResult:
    """Assemble the shard stores 0..n_shards-1 of `spec` into one store, chunk by chunk.

    The result is the store a single-process run writes. Every chunk must be
    complete in its shard; otherwise a ValueError names the shards to rerun.
    With `clean_shards`, the shard stores are removed once the merged store is complete.
    """
    store = Path(store) if store is not None else spec.store_path
    if not (isinstance(n_shards, int) and n_shards >= 1):
        raise ValueError(f"merge: number of shards {n_shards!r} must be an integer >= 1")
    t0 = time.perf_counter()
    owners = {}
    missing = []
    for s in range(n_shards):
        path = shard_store_path(store, s, n_shards)
        if not path.exists():
            raise ValueError(f"merge: shard store {path} does not exist (run --shard {s}/{n_shards} first)")
        open_sweep(path, complete_only=False)  # a jaxwheel store?
        create_store(spec, path, resume=True)  # same sweep definition? (raises otherwise)
        done = completed_chunks(path)
        for i in _chunks_of(spec, (s, n_shards)):
            if done[i]:
                owners[i] = path
            else:
                missing.append((s, i))
    if missing:
        shards = sorted({s for s, _ in missing})
        raise ValueError(
            f"merge: {len(missing)} chunk(s) are not complete in shard(s) {shards}; rerun "
            + ", ".join(f"--shard {s}/{n_shards} --resume" for s in shards)
        )
    create_store(spec, store, resume=resume, overwrite=overwrite)
    done = completed_chunks(store)
    todo = [i for i in range(spec.n_chunks) if not done[i]]
    bar = _Progress(progress, spec.n_chunks, spec.n_chunks - len(todo), spec.chunk_size)
    for i in todo:
        copy_chunk(spec, owners[i], store, i)
        bar.update(0)
    bar.close()
    cleaned = []
    if clean_shards and completed_chunks(store).all():
        import shutil

        for s in range(n_shards):
            path = shard_store_path(store, s, n_shards)
            shutil.rmtree(path)
            cleaned.append(path)
    return SweepResult(
        store,
        spec.n_cases,
        spec.n_chunks,
        spec.n_chunks,
        0,
        time.perf_counter() - t0,
        _status_counts(store, range(spec.n_chunks)),
        merged=(len(todo), n_shards),
        cleaned=tuple(cleaned),
    )


def default_num_devices() -> int:
    return os.cpu_count() or 1

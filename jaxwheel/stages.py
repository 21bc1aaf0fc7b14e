"""Stage lines for a Python program: what it waits on and for how long, as the `jaxwheel` command prints them.

A first solve spends most of its time compiling (seconds to a minute), which looks like a hang unless
it is said. `stage` wraps a part of a script:

    with jw.stage("one wheel"):
        traj = jw.simulate(wheel, state0, ts)

prints `jaxwheel: one wheel ...` on stderr as the part begins and, when it ends,
` 12.3 s (3 program(s) compiled)`, or `(3 program(s) loaded from the cache)` when
`jw.use_compilation_cache()` had them, or `(nothing compiled)`. Nothing here imports JAX before a
stage begins.
"""

import contextlib
import sys
import time
import warnings
from collections.abc import Iterator

from . import compilation_cache

COMPILE_EVENT = "/jax/core/compile/backend_compile_duration"
"""The jax.monitoring event JAX records for every program it compiles or loads from its cache."""

PROGRAMS = {"count": 0}
"""Programs compiled or loaded from the cache in this process since the first stage began."""

_listening = False


def _count(event: str, duration: float, **kwargs) -> None:
    if event == COMPILE_EVENT:
        PROGRAMS["count"] += 1


def _listen() -> None:
    global _listening
    if not _listening:
        import jax

        jax.monitoring.register_event_duration_secs_listener(_count)
        _listening = True


def compiled_note(programs: int, loaded: int) -> str:
    """What a stage compiled: '3 program(s) compiled', '1 program(s) compiled, 2 loaded from the cache',
    '3 program(s) loaded from the cache' or 'nothing compiled'."""
    compiled = programs - loaded
    if programs == 0:
        return "nothing compiled"
    if compiled == 0:
        return f"{loaded} program(s) loaded from the cache"
    return f"{compiled} program(s) compiled" + (f", {loaded} loaded from the cache" if loaded else "")


@contextlib.contextmanager
def stage(what: str, *, file=None) -> Iterator[None]:
    """Print `jaxwheel: WHAT ...` (stderr, or `file`) as the block begins and its time and what it
    compiled (`compiled_note`) when it ends; warnings raised in the block follow the line. An error in
    the block ends the line and goes on."""
    out = sys.stderr if file is None else file
    _listen()
    programs, loaded = PROGRAMS["count"], compilation_cache.STATS["hits"]
    print(f"jaxwheel: {what} ...", end="", file=out, flush=True)
    t = time.perf_counter()
    # warnings raised in the block are shown after its line, not in the middle of it (the filters apply)
    caught: list = []
    try:
        with warnings.catch_warnings(record=True) as caught:
            yield
    except BaseException:
        print(file=out, flush=True)
        _show(caught)
        raise
    note = compiled_note(PROGRAMS["count"] - programs, compilation_cache.STATS["hits"] - loaded)
    print(f" {time.perf_counter() - t:.1f} s ({note})", file=out, flush=True)
    _show(caught)


def _show(caught) -> None:
    for w in caught:
        warnings.showwarning(w.message, w.category, w.filename, w.lineno, w.file, w.line)

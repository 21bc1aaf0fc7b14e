"""JAX's persistent compilation cache for jaxwheel's programs: one call for a Python program, the
same that every `jaxwheel` command makes.

Compiling a solve takes seconds to minutes (the README's Python example compiles three programs).
With the cache, a later process that solves a problem of the same structure loads the compiled
programs from disk instead. Nothing here runs on import: a program opts in with
`jaxwheel.use_compilation_cache()` before its first solve.
"""

import os
import sys
from pathlib import Path

ENV = "JAXWHEEL_COMPILATION_CACHE"
"""The environment variable naming the cache directory ("off" turns the cache off)."""

STATS = {"hits": 0, "misses": 0}
"""Persistent compilation cache hits and misses of this process (jax.monitoring events), counted
once `use_compilation_cache` has turned the cache on."""

_listening = False
_directory: Path | None = None


def active_directory() -> Path | None:
    """The cache directory that `use_compilation_cache` turned on in this process, or None."""
    return _directory


def default_directory() -> Path:
    """The user cache directory for compiled programs: $XDG_CACHE_HOME/jaxwheel/xla (or ~/.cache/...)."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "jaxwheel" / "xla"


def checks_cacheable() -> bool:
    """Whether equinox's runtime checks compile to something the cache can store: they are host
    callbacks, which JAX never caches, unless EQX_ON_ERROR is "nan" or "off"."""
    return os.environ.get("EQX_ON_ERROR") in ("nan", "off")


def use_compilation_cache(directory: str | Path | None = None) -> Path | None:
    """Keep this process's compiled programs in `directory`, and load them from there next time.

    **Arguments:**

    - `directory`: where; default the environment variable `JAXWHEEL_COMPILATION_CACHE`, else
      `default_directory()` (`~/.cache/jaxwheel/xla`). "off" (or "none", "") turns the cache off.

    Call it before the first solve. Every compiled program is stored.
    Equinox's runtime checks are host callbacks, which JAX cannot store: when equinox is not
    imported yet and `EQX_ON_ERROR` is unset, this sets `EQX_ON_ERROR=nan` (jaxwheel checks
    concrete inputs before it compiles, so no check fires on them; a failing check in your own
    equinox code then gives NaNs instead of an error). Otherwise a note on stderr says that
    such programs are compiled every time.

    **Returns:** the cache directory, or None when the cache is off or the directory cannot be
    created (a note on stderr says why).
    """
    global _directory, _listening
    directory = directory if directory is not None else os.environ.get(ENV) or default_directory()
    if str(directory).lower() in ("off", "none", ""):
        _directory = None
        return None
    if "equinox" not in sys.modules:
        os.environ.setdefault("EQX_ON_ERROR", "nan")
    if not checks_cacheable():
        print(
            "jaxwheel: note: equinox was imported with EQX_ON_ERROR=raise, so compiled programs "
            "hold host callbacks and the compilation cache cannot store them",
            file=sys.stderr,
        )
    try:
        os.makedirs(directory, exist_ok=True)
    except OSError as e:
        print(
            f"jaxwheel: note: compilation cache {directory} not usable ({e.strerror}); compiling without it",
            file=sys.stderr,
        )
        _directory = None
        return None
    import jax

    jax.config.update("jax_compilation_cache_dir", str(directory))
    # Every program, however quick to compile: many compile in about 0.2 s (the threshold once set here),
    # so whether one was stored depended on the machine's load, and a cached run recompiled it;
    # loading a small program from the cache is faster than compiling it.
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    if not _listening:
        jax.monitoring.register_event_listener(_count)
        _listening = True
    _directory = Path(directory)
    return _directory


def _count(event, **kwargs):
    if event == "/jax/compilation_cache/cache_hits":
        STATS["hits"] += 1
    elif event == "/jax/compilation_cache/cache_misses":
        STATS["misses"] += 1

"""Helpers every subcommand shares: `--set`-style assignments and setting JAX up in an entry point."""

import os
import sys
import tomllib


def parse_assignments(items, flag: str, form: str) -> dict:
    """{key: value} from repeated `flag KEY=VALUE` options; values are read as TOML, else kept as text."""
    out = {}
    for item in items or ():
        key, sep, value = item.partition("=")
        if not sep:
            raise ValueError(f"{flag} {item!r}: expected {form}")
        try:
            out[key.strip()] = tomllib.loads(f"v = {value}")["v"]
        except tomllib.TOMLDecodeError:
            out[key.strip()] = value
    return out


EQX_CHECKS_CACHEABLE = True
"""False when equinox was imported (with its runtime checks as host callbacks) before `main` ran."""

CACHE_STATS = {"hits": 0, "misses": 0}
"""Persistent compilation cache hits and misses of this process (jax.monitoring events)."""


def default_cache_dir():
    """The user cache directory for compiled programs: $XDG_CACHE_HOME/jaxwheel/xla (or ~/.cache/...)."""
    from pathlib import Path

    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "jaxwheel" / "xla"


def add_cache_options(parser) -> None:
    """--compilation-cache DIR / --no-compilation-cache for a subcommand that compiles."""
    parser.add_argument("--compilation-cache", metavar="DIR",
                        help="JAX persistent compilation cache directory (default: env JAXWHEEL_COMPILATION_CACHE, "
                             f"else {default_cache_dir()}); a later run with the same structure skips XLA compilation")
    parser.add_argument("--no-compilation-cache", action="store_true", help="do not read or write the compilation cache")


def setup_jax(cache_dir, enabled: bool = True):
    """float64 on, and the persistent compilation cache (the entry point, never the library).

    The cache holds only executables without host callbacks; equinox's runtime
    checks are host callbacks unless EQX_ON_ERROR is "nan" or "off", which `main`
    sets before equinox is imported (inputs are validated before anything compiles).
    """
    import jax

    jax.config.update("jax_enable_x64", True)
    cache_dir = cache_dir or os.environ.get("JAXWHEEL_COMPILATION_CACHE") or default_cache_dir()
    if not enabled or str(cache_dir).lower() in ("off", "none", ""):
        return
    if not EQX_CHECKS_CACHEABLE:
        print("jaxwheel: note: equinox was imported with EQX_ON_ERROR=raise, so compiled programs "
              "hold host callbacks and the compilation cache cannot store them", file=sys.stderr)
    try:
        os.makedirs(cache_dir, exist_ok=True)
    except OSError as e:
        print(f"jaxwheel: note: compilation cache {cache_dir} not usable ({e.strerror}); compiling without it",
              file=sys.stderr)
        return
    jax.config.update("jax_compilation_cache_dir", str(cache_dir))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.2)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)

    def count(event, **kwargs):
        if event == "/jax/compilation_cache/cache_hits":
            CACHE_STATS["hits"] += 1
        elif event == "/jax/compilation_cache/cache_misses":
            CACHE_STATS["misses"] += 1

    jax.monitoring.register_event_listener(count)


def cache_line() -> str | None:
    """The summary line on the compilation cache, or None when it is off."""
    hits, misses = CACHE_STATS["hits"], CACHE_STATS["misses"]
    if hits == misses == 0:
        return None
    return f"  compile cache   {hits} program(s) loaded from the cache, {misses} compiled and stored"

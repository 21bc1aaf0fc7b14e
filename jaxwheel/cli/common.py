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


def setup_jax(cache_dir):
    """float64 on, and the persistent compilation cache when asked (the entry point, never the library)."""
    import jax

    jax.config.update("jax_enable_x64", True)
    cache_dir = cache_dir or os.environ.get("JAXWHEEL_COMPILATION_CACHE")
    if cache_dir and os.environ.get("EQX_ON_ERROR") not in ("nan", "off"):
        # equinox's runtime checks are host callbacks, and JAX never caches an
        # executable that holds one; jaxwheel validates inputs before compiling.
        print("jaxwheel: note: the compilation cache only takes effect with EQX_ON_ERROR=nan set "
              "in the environment", file=sys.stderr)
    if cache_dir:
        jax.config.update("jax_compilation_cache_dir", str(cache_dir))
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
        jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)

"""Helpers every subcommand shares: `--set`-style assignments, checking outputs before any work,
stage lines on stderr, and setting JAX up in an entry point."""

import contextlib
import importlib
import os
import sys
import tempfile
import time
import tomllib
import types
from pathlib import Path

from .. import compilation_cache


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
"""False when equinox was imported (with its runtime checks as host callbacks) before `main` ran
(`use_compilation_cache` reads the same from EQX_ON_ERROR and says so)."""

CACHE_STATS = compilation_cache.STATS
"""Persistent compilation cache hits and misses of this process (jax.monitoring events)."""
default_cache_dir = compilation_cache.default_directory


def add_cache_options(parser) -> None:
    """--compilation-cache DIR / --no-compilation-cache for a subcommand that compiles."""
    parser.add_argument(
        "--compilation-cache",
        metavar="DIR",
        help="JAX persistent compilation cache directory (default: env JAXWHEEL_COMPILATION_CACHE, "
        f"else {default_cache_dir()}); a later run with the same structure skips XLA compilation",
    )
    parser.add_argument(
        "--no-compilation-cache", action="store_true", help="do not read or write the compilation cache"
    )


def setup_jax(cache_dir, enabled: bool = True):
    """float64 on, and the persistent compilation cache (the entry point, never the library):
    `jaxwheel.use_compilation_cache`, the call a Python program makes."""
    import jax

    jax.config.update("jax_enable_x64", True)
    from ..runtime import apply_legacy_fixes, cpu_runtime

    if cpu_runtime() == "legacy":
        apply_legacy_fixes()
    if enabled:
        compilation_cache.use_compilation_cache(cache_dir)


def choose_runtime() -> None:
    """Before JAX starts: every subcommand's work runs on XLA:CPU's fast legacy runtime where the
    installed jaxlib has it, unless the user's XLA_FLAGS names a runtime. Vehicles solve the same there
    (tests/vehicle/test_vehicle_runtimes.py: the same steps and trajectories to round-off), wheel fits
    too (tests/identify/test_identify_runtime.py)."""
    from ..runtime import use_fast_cpu_runtime

    try:
        use_fast_cpu_runtime()
    except RuntimeError:  # called from Python after JAX started: keep the caller's runtime
        pass


def prefetch(*modules: str) -> None:
    """Import `modules` on a background thread, for a stage that comes later.

    The writers' imports (xarray for NetCDF, matplotlib for figures) take seconds; started
    once JAX is up, they overlap the compilation, during which XLA releases the GIL. A module
    that fails to import here is imported again, and its error reported, where it is used.
    """
    import threading

    def work():
        for module in modules:
            try:
                importlib.import_module(module)
            except Exception:  # noqa: S110 - reported by the import where the module is used
                pass

    threading.Thread(target=work, name="jaxwheel-prefetch", daemon=True).start()


def runtime_line() -> str:
    """The summary line naming the JAX version and XLA:CPU runtime the command ran on."""
    import jax

    from ..runtime import cpu_runtime

    if jax.default_backend() != "cpu":
        return f"  runtime         jax {jax.__version__} on {jax.default_backend()}"
    return f"  runtime         jax {jax.__version__}, XLA:CPU {cpu_runtime()} runtime"


def start_jax(args, stages, *modules: str) -> None:
    """JAX with float64 and the compilation cache, and the simulator's `modules` imported: the stage
    line `starting JAX: 3.1 s` (importing JAX, equinox and diffrax), printed with the loading line."""
    with stages.before_loading("starting JAX"):
        setup_jax(args.compilation_cache, not args.no_compilation_cache)
        for module in modules:
            importlib.import_module(module)


def cache_note() -> str:
    """What the compilation cache did so far, for the end of a compiling stage's line ('' when it is off):
    whether the programs were compiled or loaded."""
    hits, misses = CACHE_STATS["hits"], CACHE_STATS["misses"]
    if hits == misses == 0:
        return ""
    if misses == 0:
        return f"nothing compiled: {hits} compiled program(s) loaded from the cache"
    return f"{misses} program(s) compiled and stored in the cache" + (f", {hits} loaded from it" if hits else "")


def normal(path) -> Path:
    """`path` as it is printed and used: normalised (`out/x.nc`, not `configs/../out/./x.nc`), still
    relative when it was given relative (to the working directory)."""
    return Path(os.path.normpath(path))


def cache_line() -> str | None:
    """The summary line on the compilation cache, or None when it is off."""
    hits, misses = CACHE_STATS["hits"], CACHE_STATS["misses"]
    if hits == misses == 0:
        return None
    return f"  compile cache   {hits} program(s) loaded from the cache, {misses} compiled and stored"


# ----------------------------------------------------------------------------- outputs


def check_outputs(files=(), dirs=()) -> None:
    """Raise a ValueError naming the first output that cannot be written, and why.

    Called as soon as a command knows its output paths, before it loads data or compiles
    anything, so a bad `--output-dir` or `-o` fails at once instead of after the work.
    `files` are output files, `dirs` output directories (a directory that does not exist
    yet must be creatable). The test is the real thing: create the missing directories
    and a probe file in the deepest one, then remove what was created (as root,
    permission bits say nothing about /proc or a read-only mount).
    """
    for d in map(Path, dirs):
        _check_dir(d, f"cannot write to {d}")
    for f in map(Path, files):
        if f.is_dir():
            raise ValueError(f"cannot write {f}: it is a directory")
        _check_dir(f.parent, f"cannot write {f}", own=False)


def _check_dir(d: Path, what: str, own: bool = True) -> None:
    d = Path(os.path.abspath(d))
    missing = []
    top = d
    while not top.exists() and top != top.parent:
        missing.append(top)
        top = top.parent
    if not top.is_dir():
        why = "it is an existing file, not a directory" if own and top == d else f"{top} is a file, not a directory"
        raise ValueError(f"{what}: {why}")
    made = []
    try:
        for m in reversed(missing):
            try:
                m.mkdir()
            except OSError as e:
                raise ValueError(f"{what}: cannot create the directory {m} ({e.strerror})") from None
            made.append(m)
        try:
            fd, probe = tempfile.mkstemp(dir=d, prefix=".jaxwheel-probe-")
        except OSError as e:
            raise ValueError(f"{what}: cannot create files in {d} ({e.strerror})") from None
        os.close(fd)
        os.unlink(probe)
    finally:
        for m in reversed(made):
            with contextlib.suppress(OSError):
                m.rmdir()


def check_result(path, command: str) -> None:
    """The input of `plot` or `render` exists and is not a config, checked before the plotting stack
    is imported (a ValueError saying what to run instead)."""
    path = Path(path)
    if not path.exists():
        raise ValueError(f"{path}: no such file")
    if path.suffix == ".toml":
        from ..config import schema, toml

        kind = schema.kind_of(toml.loads(toml.read(path), str(path)))
        writer = schema.KIND_COMMAND[kind]
        then = (
            f"jaxwheel {writer} {path} writes its own figures"
            if kind == "fit"
            else f"run jaxwheel {writer} {path} to write one"
        )
        raise ValueError(
            f"{path} is a {kind} config, not a result: jaxwheel {command} reads a trajectory (.nc) "
            f"or a sweep store (.zarr); {then}"
        )


# ----------------------------------------------------------------------------- stage lines


T_START = time.perf_counter()
"""When the command line started (this module is imported as the process starts)."""


class Stages:
    """What a command is doing and how long each phase took, as lines on stderr
    (stdout keeps the summary): `with stages("solving"): ...` prints
    `jaxwheel: solving ... 3.2 s`, the start as the phase begins, the time when it ends.

    A phase with its own output inside (a progress bar) passes `inner=True`: its start
    and its end then get lines of their own. What the phase turned out to be can be added to
    its end line: `with stages("compiling and solving") as stage: ...; stage.note = "..."`
    prints `... 3.2 s (NOTE)`. `quiet` prints nothing.
    """

    def __init__(self, quiet: bool = False):
        self.quiet = quiet
        self.since = T_START
        """Where the next `done` phase began: the command's start, or the last `mark`."""
        self.pending: list[str] = []
        """Lines of `before_loading` phases, printed by the next `done`."""

    @contextlib.contextmanager
    def before_loading(self, what: str):
        """A phase before loading (starting JAX) whose line is printed with the loading line, by the
        next `done`: until the input has loaded, an error stays the only line a bad input prints."""
        t = time.perf_counter()
        yield
        self.pending.append(f"{what}: {time.perf_counter() - t:.1f} s")
        self.mark()

    def mark(self) -> None:
        """The next `done` phase begins now (e.g. loading, after JAX has started)."""
        self.since = time.perf_counter()

    def say(self, text: str) -> None:
        if not self.quiet:
            print(f"jaxwheel: {text}", file=sys.stderr, flush=True)

    def done(self, what: str, since: float | None = None) -> None:
        """The line of a phase that ended now and began at `since` (perf_counter; default: the last
        `mark`), printed at its end only: loading, whose errors must stay the only line a bad input prints."""
        for line in self.pending:
            self.say(line)
        self.pending.clear()
        self.say(f"{what}: {time.perf_counter() - (self.since if since is None else since):.1f} s")

    @contextlib.contextmanager
    def __call__(self, what: str, inner: bool = False):
        stage = types.SimpleNamespace(note="")
        if self.quiet:
            yield stage
            return
        print(f"jaxwheel: {what} ...", end="\n" if inner else "", file=sys.stderr, flush=True)
        t = time.perf_counter()
        try:
            yield stage
        except BaseException:
            if not inner:  # the error or interruption line starts on a line of its own
                print(file=sys.stderr, flush=True)
            raise
        took = f"{time.perf_counter() - t:.1f} s" + (f" ({stage.note})" if stage.note else "")
        print(f"jaxwheel: {what}: {took}" if inner else f" {took}", file=sys.stderr, flush=True)


def add_quiet_option(parser) -> None:
    parser.add_argument(
        "-q",
        "--quiet",
        action="store_true",
        help="no stage lines on stderr (what runs and how long it took); the summary is unchanged",
    )

"""Helpers every subcommand shares: `--set`-style assignments, checking outputs before any work,
stage lines on stderr, the one door for Python warnings, and setting JAX up in an entry point."""

import contextlib
import importlib
import os
import re
import sys
import tempfile
import time
import tomllib
import types
import warnings
from pathlib import Path

from .. import compilation_cache, runtime
from ..config import toml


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


def add_set_option(parser) -> None:
    """--set SECTION.KEY=VALUE, for every subcommand that reads a config."""
    parser.add_argument(
        "--set",
        action="append",
        metavar="SECTION.KEY=VALUE",
        help="override a config value (repeatable; the value is read as TOML)",
    )


def overrides_of(args) -> dict:
    """The --set options as {section.key: value}."""
    return parse_assignments(args.set, "--set", "section.key=value")


def description_lines(description: str, overrides: dict) -> list[str]:
    """The config's description and, under it, the `--set` overrides that change what it describes."""
    lines = [f"  {description}"] if description else []
    if overrides:
        lines.append(
            "  overrides       "
            + ", ".join(f"{k} = {toml.dumps_value(v)}" for k, v in overrides.items())
            + (" (the description above is the config's, without them)" if description else "")
        )
    return lines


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


def choose_runtime(kind: str) -> None:
    """Before JAX starts: the command's work (`kind`: "simulation", "vehicle", "sweep", "wheel_fit",
    "vehicle_fit", "rig_fit") runs on XLA:CPU's fast legacy runtime where the installed jaxlib has it,
    unless the user's XLA_FLAGS names a runtime. Work that refuses the legacy runtime
    (`jaxwheel.runtime.LEGACY_REFUSED`, empty now) would stay on the default one. Vehicles solve the same
    there (tests/vehicle/test_vehicle_runtimes.py), wheel fits too (tests/identify/test_identify_runtime.py)."""
    check_xla_flags(kind)
    if kind not in runtime.LEGACY_REFUSED:
        try:
            runtime.use_fast_cpu_runtime()
        except RuntimeError:  # called from Python after JAX started: keep the caller's runtime
            pass


_DEVICES_RE = re.compile(r"--xla_force_host_platform_device_count=(\S*)")


def xla_device_count() -> int | None:
    """The CPU device count the user's XLA_FLAGS asks for (--xla_force_host_platform_device_count), or None."""
    found = _DEVICES_RE.findall(os.environ.get("XLA_FLAGS", ""))
    if not found:
        return None
    try:
        return int(found[-1])
    except ValueError:
        raise ValueError(f"XLA_FLAGS: --xla_force_host_platform_device_count={found[-1]}: must be an integer") from None


def check_xla_flags(kind: str, devices: int | None = None) -> None:
    """A ValueError (one line, exit 2) when the user's XLA_FLAGS conflicts with what the command does:
    the legacy runtime for work that refuses it (`jaxwheel.runtime.LEGACY_REFUSED`), or a CPU device
    count other than `--devices`. Checked before JAX starts, which reads XLA_FLAGS once."""
    flags = os.environ.get("XLA_FLAGS", "")
    if kind in runtime.LEGACY_REFUSED and runtime.cpu_runtime() == "legacy":
        raise ValueError(
            f"XLA_FLAGS ({flags.strip()}) selects XLA:CPU's legacy runtime, on which "
            f"{runtime.LEGACY_REFUSED[kind]}; run this command without {runtime.LEGACY_FLAG} in XLA_FLAGS"
        )
    count = xla_device_count()
    if devices is not None and count is not None and count != devices:
        raise ValueError(
            f"--devices {devices} conflicts with XLA_FLAGS --xla_force_host_platform_device_count={count}; "
            "give one of them"
        )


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


def cache_counts(hits: int, misses: int) -> str:
    """The compilation cache's counts, in the words of both the stage lines and the summary."""
    return f"{hits} program(s) loaded from the cache, {misses} compiled and stored"


def normal(path) -> Path:
    """`path` as it is printed and used: normalised (`out/x.nc`, not `configs/../out/./x.nc`), still
    relative when it was given relative (to the working directory)."""
    return Path(os.path.normpath(path))


def cache_line() -> str | None:
    """The summary line on the compilation cache (the whole command's counts: the sums of the stage
    lines' counts), or None when it is off or nothing compiled."""
    hits, misses = CACHE_STATS["hits"], CACHE_STATS["misses"]
    if hits == misses == 0:
        return None
    line = f"  compile cache   {cache_counts(hits, misses)}"
    exported = sys.modules.get("jaxwheel.exported")  # imported with the solvers
    if exported is not None:
        stats = exported.STATS
        line += f"; {stats['loaded']} exported program(s) loaded, {stats['traced']} traced"
    return line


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
    prints `... 3.2 s (NOTE)`. A line whose phase compiled or loaded programs ends with the
    compilation cache's counts since the line before (`cache_counts`): the lines' counts add up to
    the summary's `compile cache` line. `quiet` prints nothing.
    """

    def __init__(self, quiet: bool = False):
        self.quiet = quiet
        self.since = T_START
        """Where the next `done` phase began: the command's start, or the last `mark`."""
        self.pending: list[str] = []
        """Lines of `before_loading` phases, printed by the next `done`."""
        self.seen = dict(CACHE_STATS)
        """The cache counts the lines so far have reported."""

    def _counted(self, note: str = "") -> str:
        """` (NOTE; N program(s) loaded from the cache, M compiled and stored)` for the programs since
        the last line, or ` (NOTE)`, or ''."""
        hits, misses = CACHE_STATS["hits"] - self.seen["hits"], CACHE_STATS["misses"] - self.seen["misses"]
        self.seen = dict(CACHE_STATS)
        parts = [note] if note else []
        if hits or misses:
            parts.append(cache_counts(hits, misses))
        return f" ({'; '.join(parts)})" if parts else ""

    @contextlib.contextmanager
    def before_loading(self, what: str):
        """A phase before loading (starting JAX) whose line is printed with the loading line, by the
        next `done`: until the input has loaded, an error stays the only line a bad input prints."""
        t = time.perf_counter()
        yield
        self.pending.append(f"{what}: {time.perf_counter() - t:.1f} s{self._counted()}")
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
        took = time.perf_counter() - (self.since if since is None else since)
        self.say(f"{what}: {took:.1f} s{self._counted()}")

    @contextlib.contextmanager
    def __call__(self, what: str, inner: bool = False):
        stage = types.SimpleNamespace(note="")
        if self.quiet:
            yield stage
            return
        print(f"jaxwheel: {what} ...", end="\n" if inner else "", file=sys.stderr, flush=True)
        _CONSOLE.line_open = not inner
        t = time.perf_counter()
        try:
            yield stage
        except BaseException:
            if not inner:  # the error or interruption line starts on a line of its own
                print(file=sys.stderr, flush=True)
            _CONSOLE.close_line()
            raise
        took = f"{time.perf_counter() - t:.1f} s" + self._counted(stage.note)
        print(f"jaxwheel: {what}: {took}" if inner else f" {took}", file=sys.stderr, flush=True)
        _CONSOLE.close_line()


# ----------------------------------------------------------------------------- warnings


class _Console:
    """Where the command line's warnings go: one line each on stderr, held while a stage line is open
    (`jaxwheel: compiling and solving ...` waits for its time) and printed after it."""

    def __init__(self):
        self.line_open = False
        self.held: list[str] = []
        self.shown: set[str] = set()

    def show(self, message, category, filename, lineno, file=None, line=None) -> None:
        text = " ".join(str(message).split()).removeprefix("jaxwheel: ")  # one line, whatever the library wrapped
        if not category.__module__.startswith("jaxwheel"):  # a library's: say which kind
            text = f"{category.__name__}: {text}"
        text = f"jaxwheel: warning: {text}"
        if text in self.shown:  # once per command (a config is read more than once)
            return
        self.shown.add(text)
        if self.line_open:
            self.held.append(text)
        else:
            print(text, file=sys.stderr, flush=True)

    def close_line(self) -> None:
        self.line_open = False
        for text in self.held:
            print(text, file=sys.stderr, flush=True)
        self.held.clear()


_CONSOLE = _Console()


@contextlib.contextmanager
def console_warnings():
    """The command line's one door for Python warnings (`jaxwheel.cli.main` runs every subcommand in it).

    - A warning is one line, `jaxwheel: warning: ...`, never Python's `file:line: Category` with the
      source line under it, and never inside a stage line.
    - Libraries' FutureWarnings and DeprecationWarnings (ArviZ, xarray, ...) are notices to the
      developers who call those libraries (jaxwheel), not to the command's user: not shown. A config's
      old spelling (`jaxwheel.config.toml.ConfigDeprecation`) is the user's to fix: shown once.
    - `jaxwheel.runtime.RuntimeNote` advises a Python program how to take the fast CPU runtime; the
      command takes the runtime itself (its summary names it), so where this jaxlib has the fast
      runtime the note's advice does not apply to the command and it is not shown.
    """
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", category=FutureWarning)
        warnings.filterwarnings("ignore", category=DeprecationWarning)
        warnings.filterwarnings("default", category=toml.ConfigDeprecation)
        if runtime.legacy_supported():
            warnings.filterwarnings("ignore", category=runtime.RuntimeNote)
        warnings.showwarning = _CONSOLE.show
        try:
            yield
        finally:
            _CONSOLE.close_line()


def add_quiet_option(parser) -> None:
    parser.add_argument(
        "-q",
        "--quiet",
        action="store_true",
        help="no stage lines on stderr (what runs and how long it took); the summary is unchanged",
    )

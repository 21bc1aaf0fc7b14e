"""XLA:CPU's runtime: which one runs, and the opt-in to the fast one.

Since jaxlib 0.4.32 XLA:CPU runs a compiled program on its *thunk* runtime, which
dispatches every kernel of a loop body on its own. A diffrax step of the wheel is a
few dozen small kernels, so the dispatch, not the arithmetic, sets its cost (about
11-15 us a Tsit5 step against numba's 1 us). The *legacy* runtime compiles the whole
while loop into one function and is 3-12x faster on this project's solves and
gradients (docs/performance.md). Its switch, `--xla_cpu_use_thunk_runtime=false`,
works up to jax 0.6.2 and is ignored from 0.7.2 on (jax issues 40150, 30554).

The switch is an XLA flag: it must be in `XLA_FLAGS` before JAX starts its CPU
backend, and it holds for the whole process. The `jaxwheel` command sets it; a
Python program opts in with `use_fast_cpu_runtime()` (or sets `XLA_FLAGS` itself).
Importing jaxwheel never sets it: the legacy runtime has no CPU collectives, which
other code in the same process may need (a sharded computation whose loop needs an
all-reduce aborts with "Legacy XLA:CPU runtime does not support collective
execution").

Nothing here imports JAX: the command line calls it before JAX starts.
"""

import functools
import importlib.metadata
import os
import re
import sys
import warnings

LEGACY_FLAG = "--xla_cpu_use_thunk_runtime=false"
"""The XLA flag that selects the legacy (whole-loop) CPU runtime."""

LAST_LEGACY_JAXLIB = (0, 7, 1)
"""The newest jaxlib release that honours `LEGACY_FLAG` (0.7.2 ignores it with a warning)."""

OPT_IN = "jaxwheel.use_fast_cpu_runtime()"
"""The line a Python program runs, before its first JAX computation, to take the fast runtime."""

LEGACY_REFUSED: dict[str, str] = {}
"""The kinds of work (as the command line names them) that refuse the legacy runtime, and why: the
command keeps them on the default runtime, and a user's XLA_FLAGS that selects the legacy one is an
error before JAX starts. Empty: since issue 29 every kind runs right on it (tests/vehicle/test_vehicle_runtimes.py)."""

_FLAG_RE = re.compile(r"--xla_cpu_use_thunk_runtime(?:=(\S*))?")


class RuntimeNote(UserWarning):
    """A solve ran on XLA:CPU's slow (thunk) runtime; the message says how to take the fast one."""


def _version(text: str) -> tuple[int, ...]:
    parts = []
    for piece in text.split(".")[:3]:
        digits = re.match(r"\d+", piece)
        parts.append(int(digits.group()) if digits else 0)
    return tuple(parts)


@functools.cache
def jaxlib_version() -> tuple[int, ...] | None:
    """The installed jaxlib's version (from package metadata: JAX is not imported), or None."""
    try:
        return _version(importlib.metadata.version("jaxlib"))
    except importlib.metadata.PackageNotFoundError:
        return None


def legacy_supported() -> bool:
    """Whether the installed jaxlib still has the legacy CPU runtime."""
    v = jaxlib_version()
    return v is not None and v <= LAST_LEGACY_JAXLIB


def _flag_in(xla_flags: str) -> bool | None:
    """The last value of --xla_cpu_use_thunk_runtime in an XLA_FLAGS string (None: not named)."""
    found = _FLAG_RE.findall(xla_flags)
    if not found:
        return None
    return found[-1].lower() not in ("false", "0")


def _backend_started() -> bool:
    """Whether JAX has started a backend in this process (then XLA_FLAGS is read already)."""
    if "jax" not in sys.modules:
        return False
    try:
        from jax._src import xla_bridge
    except ImportError:  # pragma: no cover - a JAX without this module: assume the worst
        return True
    return bool(getattr(xla_bridge, "_backends", {}))


def cpu_runtime() -> str:
    """ "legacy" or "thunk": the XLA:CPU runtime that programs compiled in this process run on.

    Read from `XLA_FLAGS` and the jaxlib version (XLA reads its flags once, when the
    backend starts, so a change made after that does not count; see `use_fast_cpu_runtime`).
    """
    use_thunk = _flag_in(os.environ.get("XLA_FLAGS", ""))
    return "legacy" if use_thunk is False and legacy_supported() else "thunk"


def use_fast_cpu_runtime(*, force: bool = False) -> str:
    """Run this process's CPU programs on XLA's legacy runtime, where this jaxlib has it.

    Call it before the first JAX computation (importing jax is fine; creating an array
    is not): it adds `--xla_cpu_use_thunk_runtime=false` to `XLA_FLAGS`. A flag the user
    set in `XLA_FLAGS` wins unless `force`. On jaxlib 0.7.2 and newer, which lack the
    legacy runtime, it changes nothing. Calling it again is harmless.

    **Returns:** the runtime now in force, "legacy" or "thunk" (see `cpu_runtime`).

    **Raises:** `RuntimeError` if JAX's backend has already started without the flag:
    XLA would silently ignore it.
    """
    if not legacy_supported():
        return "thunk"
    flags = os.environ.get("XLA_FLAGS", "")
    named = _flag_in(flags)
    if named is False or (named is True and not force):
        return cpu_runtime()
    if _backend_started():
        raise RuntimeError(
            f"{OPT_IN}: JAX has already started its CPU backend, which read XLA_FLAGS then; "
            "call it before the first JAX computation (right after the imports)"
        )
    os.environ["XLA_FLAGS"] = (_FLAG_RE.sub("", flags).strip() + " " + LEGACY_FLAG).strip()
    if "jax" in sys.modules and cpu_runtime() == "legacy":  # else the first solve applies them
        apply_legacy_fixes()
    return cpu_runtime()


THUNK_FLAG = "--xla_cpu_use_thunk_runtime=true"
"""The XLA flag that selects the thunk (default) CPU runtime, where jaxlib still has the choice."""


def use_runtime(runtime: str) -> str:
    """Make this process's CPU programs run on `runtime` ("legacy" or "thunk"), before JAX starts its backend.

    For a process that must compute as another one does (a Dask worker as the sweep's driver, a
    child process as its parent): unlike `use_fast_cpu_runtime` the request wins over a runtime
    already named in `XLA_FLAGS`. After the backend has started it changes nothing (XLA has read
    its flags); nor on a jaxlib without the legacy runtime, where every process is on "thunk".

    **Returns:** the runtime now in force (`cpu_runtime`); the caller compares it with `runtime`.
    """
    if runtime not in ("legacy", "thunk"):
        raise ValueError(f"runtime = {runtime!r}: must be 'legacy' or 'thunk'")
    if not legacy_supported() or _backend_started() or cpu_runtime() == runtime:
        return cpu_runtime()
    flags = _FLAG_RE.sub("", os.environ.get("XLA_FLAGS", "")).strip()
    os.environ["XLA_FLAGS"] = (flags + " " + (LEGACY_FLAG if runtime == "legacy" else THUNK_FLAG)).strip()
    return cpu_runtime()


def runtime_env(env=None) -> dict:
    """`env` (default `os.environ`) for a child process that is to compute on this process's runtime:
    its `XLA_FLAGS` name this process's runtime (where jaxlib has the choice), whatever they named."""
    env = dict(os.environ if env is None else env)
    if legacy_supported():
        flags = _FLAG_RE.sub("", env.get("XLA_FLAGS", "")).strip()
        env["XLA_FLAGS"] = (flags + " " + (LEGACY_FLAG if cpu_runtime() == "legacy" else THUNK_FLAG)).strip()
    return env


def apply_legacy_fixes() -> None:
    """Work around a wrong result of jaxlib 0.6.2's legacy runtime (idempotent; needs JAX).

    There LAPACK's triangular solve (the `lapack_dtrsm_ffi` call) returns wrong values when its
    right-hand side has one column made by reshaping a vector, as `jax.scipy.linalg.solve_triangular`
    does for a vector (measured: errors of 0.07-1.4 on a well-conditioned 5 x 5 system, while the
    same solve with two or more columns is exact). lineax's QR and so optimistix's
    Levenberg-Marquardt, which the fits use, make such solves. The fix pads a one-column
    right-hand side to two columns and drops the padding: the same arithmetic for that column.
    It patches `jax.lax.linalg.triangular_solve` for the whole process, which runs on the legacy
    runtime anyway; tests/test_runtime.py checks every variant of the solve against NumPy.
    """
    import jax.numpy as jnp
    from jax import lax
    from jax._src.lax import linalg as lax_linalg

    original = lax_linalg.triangular_solve
    if getattr(original, "_jaxwheel_fix", False):
        return

    @functools.wraps(original)
    def triangular_solve(
        a, b, *, left_side=False, lower=False, transpose_a=False, conjugate_a=False, unit_diagonal=False
    ):
        kw = dict(
            left_side=left_side,
            lower=lower,
            transpose_a=transpose_a,
            conjugate_a=conjugate_a,
            unit_diagonal=unit_diagonal,
        )
        axis = -1 if left_side else -2
        b = jnp.asarray(b)
        if b.ndim < 2 or b.shape[axis] != 1:
            return original(a, b, **kw)
        x = original(a, jnp.concatenate([b, jnp.zeros_like(b)], axis=axis), **kw)
        return lax.slice_in_dim(x, 0, 1, axis=b.ndim + axis)

    triangular_solve._jaxwheel_fix = True  # type: ignore[attr-defined]
    lax_linalg.triangular_solve = triangular_solve
    lax.linalg.triangular_solve = triangular_solve


_noted = False


def note_if_slow(platform: str) -> None:
    """Before a solve: on the legacy runtime, `apply_legacy_fixes`; on the thunk runtime, warn once
    per process (`RuntimeNote`) that a faster runtime exists, unless the advice could not be followed:
    the user's XLA_FLAGS named the runtime (it wins over the opt-in). The command line shows no note
    where it chose the runtime itself (`jaxwheel.cli.common.console_warnings`)."""
    global _noted
    if platform == "cpu" and cpu_runtime() == "legacy":
        apply_legacy_fixes()
        return
    if _noted or platform != "cpu":
        return
    _noted = True
    if legacy_supported() and _flag_in(os.environ.get("XLA_FLAGS", "")) is not None:
        return  # the user's XLA_FLAGS chose the thunk runtime: the opt-in would not override it
    if legacy_supported():
        how = f"call {OPT_IN} before the first JAX computation (or set XLA_FLAGS={LEGACY_FLAG}) for 3-12x faster solves"
    else:
        v = ".".join(map(str, jaxlib_version() or ()))
        how = (
            f"this jaxlib ({v}) has no faster runtime; the pinned stack "
            "(pip install 'jaxwheel[cpu]') has it, 3-12x faster"
        )
    # point at the caller's line, outside jaxwheel
    here, level, frame = os.path.dirname(__file__), 2, sys._getframe(1)
    while frame is not None and frame.f_code.co_filename.startswith(here):
        level, frame = level + 1, frame.f_back
    warnings.warn(f"jaxwheel: solving on XLA:CPU's thunk runtime: {how}", RuntimeNote, stacklevel=level)

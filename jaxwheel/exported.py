"""Exported programs: a warm start that traces nothing.

JAX's persistent compilation cache stores XLA's executables, but it finds one only after Python has
traced the program again (diffrax's solve: seconds). A `Program` also stores what tracing produced:
a serialized `jax.export.Exported` (StableHLO, input and output avals) in the `exported/` folder of
the compilation-cache directory (`jaxwheel.use_compilation_cache`). A later process deserializes it
and calls it; XLA's cache then supplies the executable. Nothing is traced.

An entry is keyed by everything that decides the program: the function, its static arguments and
the static fields of its input tree, the tree structure, the shapes and dtypes, the versions of
jax, jaxlib, the JAX libraries and jaxwheel (its source files' hash, so an edited checkout never
loads a stale program), the backend, the XLA:CPU runtime, `XLA_FLAGS` and `EQX_ON_ERROR`. A changed
key is a new entry (traced once). An unreadable entry (truncated, corrupt, another format) is
reported once on stderr, deleted and rebuilt.

Exported programs must be free of host callbacks (JAX cannot serialize them): equinox's runtime
checks are callbacks unless `EQX_ON_ERROR` is "nan" or "off", which `use_compilation_cache` sets.
Where they are callbacks a `Program` is a plain `jax.jit`. Solves report failures by status
(diffrax's `throw=False`); bad input raises a ValueError before anything compiles.
"""

import contextlib
import functools
import hashlib
import importlib.metadata
import io
import os
import pickle
import sys
import threading
import types
from collections.abc import Callable
from pathlib import Path
from typing import Any

import jax
import numpy as np
from jax import export as jax_export

from . import compilation_cache

SUFFIX = ".jaxexport"
"""The file name ending of an exported program."""

_MAGIC = b"jaxwheel exported program 1\n"

STATS = {"traced": 0, "loaded": 0, "stored": 0, "unexportable": 0, "corrupt": 0}
"""What this process's programs did: traced (exported, or jitted without the cache), loaded from
an exported entry, stored as a new entry; unexportable (traced, not stored) and corrupt entries."""

_LIBRARIES = ("jax", "jaxlib", "diffrax", "equinox", "lineax", "optimistix", "optax", "jaxtyping", "numpy")


def directory() -> Path | None:
    """Where exported programs are stored: `exported/` in the compilation-cache directory that
    `use_compilation_cache` turned on, or None (cache off, or runtime checks that are host callbacks)."""
    base = compilation_cache.active_directory()
    if base is None or not compilation_cache.checks_cacheable():
        return None
    return base / "exported"


@functools.cache
def _source_hash() -> str:
    """A hash of jaxwheel's source files: the traced code, whatever its version number says."""
    h = hashlib.sha256()
    root = Path(__file__).parent
    for path in sorted(root.rglob("*.py")):
        h.update(str(path.relative_to(root)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()


@functools.cache
def _versions() -> tuple:
    out = []
    for name in _LIBRARIES:
        try:
            out.append((name, importlib.metadata.version(name)))
        except importlib.metadata.PackageNotFoundError:
            out.append((name, None))
    return tuple(out)


def _environment() -> tuple:
    """What else decides the compiled program: versions, backend, runtime, flags."""
    from .runtime import cpu_runtime

    devices = jax.devices()
    return (
        _versions(),
        _source_hash(),
        sys.version_info[:3],
        jax.default_backend(),
        devices[0].device_kind,
        cpu_runtime(),
        os.environ.get("XLA_FLAGS", ""),
        os.environ.get("EQX_ON_ERROR", ""),
        jax.dtypes.canonicalize_dtype(np.float64) == np.float64,  # float64 on
    )


class _Pickler(pickle.Pickler):
    """Pickles module-level singletons (equinox's MISSING in a Module's tree structure, ...) by
    name, so that they unpickle as the same object."""

    def persistent_id(self, obj):
        if isinstance(obj, (type, types.FunctionType, types.ModuleType, str, bytes, int, float, bool, tuple)):
            return None
        module = sys.modules.get(type(obj).__module__)
        if module is None or module.__name__ == "builtins":
            return None
        for name, value in vars(module).items():
            if value is obj:
                return (module.__name__, name)
        return None


class _Unpickler(pickle.Unpickler):
    def persistent_load(self, pid):
        module, name = pid
        return getattr(sys.modules[module] if module in sys.modules else __import__(module), name)


def _dumps(obj) -> bytes:
    buffer = io.BytesIO()
    _Pickler(buffer, protocol=4).dump(obj)
    return buffer.getvalue()


def _loads(data: bytes):
    return _Unpickler(io.BytesIO(data)).load()


def _is_array(leaf) -> bool:
    return isinstance(leaf, (np.ndarray, np.generic, jax.Array)) and not isinstance(leaf, jax.core.Tracer)


_noted: set[str] = set()


def _note(kind: str, text: str) -> None:
    """One line on stderr per kind of problem and process."""
    if kind not in _noted:
        _noted.add(kind)
        print(f"jaxwheel: note: {text}", file=sys.stderr)


def write_entry(path: Path, exported, out_tree) -> None:
    """Write an entry atomically: magic, header length, the pickled output tree, the serialized
    program, and a SHA-256 of what precedes it."""
    tree = _dumps(out_tree)
    body = _MAGIC + len(tree).to_bytes(8, "little") + tree + bytes(exported.serialize())
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{threading.get_ident()}.tmp")
    tmp.write_bytes(body + hashlib.sha256(body).digest())
    os.replace(tmp, path)


def read_entry(path: Path, avals) -> tuple[Any, Any]:
    """(Exported, output tree) of an entry; ValueError when it is not a complete, matching entry."""
    data = path.read_bytes()
    body, digest = data[:-32], data[-32:]
    if len(data) < len(_MAGIC) + 40 or not body.startswith(_MAGIC) or hashlib.sha256(body).digest() != digest:
        raise ValueError("truncated or corrupt")
    start = len(_MAGIC) + 8
    n_tree = int.from_bytes(body[len(_MAGIC) : start], "little")
    out_tree = _loads(body[start : start + n_tree])
    exported = jax_export.deserialize(bytearray(body[start + n_tree :]))
    want = [(tuple(a.shape), np.dtype(a.dtype)) for a in avals]
    have = [(tuple(a.shape), np.dtype(a.dtype)) for a in exported.in_avals]
    if have != want or len(exported.out_avals) != out_tree.num_leaves:
        raise ValueError("its inputs or outputs do not match the program's")
    return exported, out_tree


class Program:
    """`fn(*args)` compiled once per input structure, and exported when the compilation cache is on.

    `fn` takes pytrees of arrays and returns a pytree of arrays; `ident` is a picklable description
    that, with the input structure, decides `fn`'s program (its module and name, its static
    arguments). Without the cache, with inputs that are not all concrete arrays (traced by the
    caller's jit, Python numbers) or with an `ident` that cannot be pickled, it is `jax.jit(fn)`.
    """

    def __init__(self, fn: Callable, ident):
        self.fn = fn
        self.ident = ident
        self.jitted = jax.jit(fn)
        self._calls: dict = {}
        self._lock = threading.Lock()

    def __call__(self, *args):
        where = directory()
        if where is None:
            return self.jitted(*args)
        leaves, in_tree = jax.tree_util.tree_flatten(args)
        if not all(_is_array(leaf) for leaf in leaves):
            return self.jitted(*args)
        # strongly typed: an exported program's outputs are, so a program fed by another's outputs
        # has the same key whether they came from an entry or from tracing
        avals = tuple(jax.ShapeDtypeStruct(np.shape(leaf), np.result_type(leaf)) for leaf in leaves)
        sig = (in_tree, tuple((a.shape, a.dtype) for a in avals), where)
        entry = self._calls.get(sig)
        if entry is None:
            with self._lock:
                entry = self._calls.get(sig)
                if entry is None:
                    entry = self._calls[sig] = self._build(in_tree, avals, where)
        if entry is False:
            return self.jitted(*args)
        call, out_tree = entry
        return jax.tree_util.tree_unflatten(out_tree, call(*leaves))

    def _build(self, in_tree, avals, where: Path):
        """(jitted call of the Exported, output tree), from its entry or traced and stored; False
        when the program cannot be exported (then `jitted` serves it)."""
        try:
            digest = hashlib.sha256(_dumps((self.ident, in_tree, avals, _environment()))).hexdigest()
        except (pickle.PicklingError, TypeError, AttributeError):
            STATS["unexportable"] += 1
            return False
        path = where / f"{digest[:40]}{SUFFIX}"
        if path.exists():
            try:
                exported, out_tree = read_entry(path, avals)
                STATS["loaded"] += 1
                return jax.jit(exported.call), out_tree
            except Exception as e:  # noqa: BLE001 - any unreadable entry is rebuilt, never a crash
                STATS["corrupt"] += 1
                _note("corrupt", f"exported program {path} is unreadable ({e}); deleted, tracing it again")
                with contextlib.suppress(OSError):
                    path.unlink()
        box: dict = {}

        def flat(*leaves):
            out_leaves, box["tree"] = jax.tree_util.tree_flatten(
                self.fn(*jax.tree_util.tree_unflatten(in_tree, leaves))
            )
            return out_leaves

        STATS["traced"] += 1
        try:
            exported = jax_export.export(jax.jit(flat))(*avals)
            write_entry(path, exported, box["tree"])
        except OSError as e:
            _note("write", f"exported programs not stored in {where} ({e.strerror or e})")
        except Exception as e:  # noqa: BLE001 - a program JAX cannot export runs as a plain jit
            STATS["unexportable"] += 1
            _note("export", f"a program could not be exported ({type(e).__name__}: {e}); it is traced every run")
            return False
        else:
            STATS["stored"] += 1
        return jax.jit(exported.call), box["tree"]


def program(fn: Callable, ident) -> Program:
    """A `Program` of `fn` (a `functools.partial` of a module-level function, or any function that
    `ident` describes): what a module keeps in place of `jax.jit(fn)`."""
    return Program(fn, ident)


def partial_ident(fn: functools.partial):
    """The `ident` of a `functools.partial` of a module-level function with keyword arguments."""
    return (fn.func.__module__, fn.func.__qualname__, fn.args, tuple(sorted(fn.keywords.items())))


def filter_jit(fn: Callable) -> Callable:
    """`equinox.filter_jit(fn)` whose programs are exported `Program`s when the compilation cache is on:
    the arrays of the arguments are the program's inputs, everything else (static fields, numbers,
    functions) is part of its key. Arguments that cannot be pickled, or that the caller's trace holds,
    take `equinox.filter_jit`."""
    import equinox as eqx

    jitted = eqx.filter_jit(fn)
    programs: dict[bytes, Program] = {}
    lock = threading.Lock()

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        if directory() is None:
            return jitted(*args, **kwargs)
        dynamic, static = eqx.partition((args, kwargs), eqx.is_array)
        if any(isinstance(leaf, jax.core.Tracer) for leaf in jax.tree_util.tree_leaves(dynamic)):
            return jitted(*args, **kwargs)
        try:
            key = _dumps(static)
        except (pickle.PicklingError, TypeError, AttributeError):
            return jitted(*args, **kwargs)
        prog = programs.get(key)
        if prog is None:
            with lock:
                prog = programs.get(key)
                if prog is None:

                    def call(dyn, static=static):
                        a, kw = eqx.combine(dyn, static)
                        return jitted(*a, **kw)

                    prog = programs[key] = Program(call, (fn.__module__, fn.__qualname__, key))
        return prog(dynamic)

    wrapper.jitted = jitted  # type: ignore[attr-defined]
    return wrapper

"""Writing a file whole or not at all: a temporary name beside it, renamed when complete."""

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path in `path`'s directory to write to; on success it is renamed to `path`.

    On any failure (an exception, Ctrl-C) the temporary file is removed, so neither a half-written
    `path` nor a stray temporary is left behind. The temporary keeps `path`'s suffix (writers such
    as matplotlib and imageio choose the format by it) and the process id (two processes writing
    the same output do not share one temporary).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.partial-{os.getpid()}{path.suffix}")
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise

"""The TOML layer every config shares: reading, --set overrides, unknown-key errors and value checks.

Every message starts with where the value came from (the file) and names the
section and key, so `jaxwheel: error: configs/x.toml: [joint] mu_A = 'high': must be
a number` points at the line to fix.
"""

import difflib
import math
import tomllib
import warnings
from pathlib import Path


class ConfigDeprecation(FutureWarning):
    """A config uses a spelling that is accepted for one more release (`RESPELT`); the message names
    the new one. A FutureWarning, the category Python shows a program's users."""


RESPELT = {"outputs": "output", "output.plots": "output.plot"}
"""Old spellings (a section, or section.key) and the one spelling every command now takes: a sweep's
[outputs] is the [output] of every other config, a fit's `plots` the `plot` of `simulate`. The old ones
are read as the new ones, with a `ConfigDeprecation`, until the next release."""


def _respell(name: str, where: str) -> str:
    """The current spelling of `name` (a section, or "section.key"), warning when it is an old one."""
    new = RESPELT.get(name)
    if new is None:
        return name
    show = lambda n: f"[{n}]" if "." not in n else "[{}] {}".format(*n.split("."))  # noqa: E731
    warnings.warn(
        f"{where}: {show(name)} is now spelt {show(new)} (the same in every command); "
        f"{show(name)} is read as {show(new)} until the next release",
        ConfigDeprecation,
        stacklevel=3,
    )
    return new


def respell(raw: dict, where: str) -> dict:
    """`raw` with the old spellings of `RESPELT` renamed to the current ones (a `ConfigDeprecation` each);
    both spellings at once are an error."""
    for old in [k for k in raw if k in RESPELT]:
        new = _respell(old, where)
        if new in raw:
            raise ValueError(f"{where}: give [{new}] only, not both [{new}] and [{old}]")
        raw[new] = raw.pop(old)
    out = raw.get("output")
    if isinstance(out, dict):
        for key in [k for k in out if f"output.{k}" in RESPELT]:
            new_key = _respell(f"output.{key}", where).partition(".")[2]
            if new_key in out:
                raise ValueError(f"{where}: give [output] {new_key} only, not both {new_key} and {key}")
            out[new_key] = out.pop(key)
    return raw


def read(path: str | Path, what: str = "config") -> str:
    """The text of a config file (ValueError naming the file when it cannot be read)."""
    path = Path(path)
    try:
        return path.read_text()
    except OSError as e:
        near = ""
        if isinstance(e, FileNotFoundError) and path.parent.is_dir():  # a typo in the name
            siblings = sorted(p.name for p in path.parent.glob(f"*{path.suffix}"))
            near = "".join(f" (did you mean {path.parent / n}?)" for n in suggest(path.name, siblings, n=1))
        raise ValueError(f"{path}: cannot read {what}: {e.strerror}{near}") from None


def loads(text: str, where: str) -> dict:
    """The tables of a config's text, old spellings renamed (`respell`)."""
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ValueError(f"{where}: not valid TOML: {e}") from None
    return respell(raw, where)


def apply_overrides(raw: dict, overrides: dict | None, example: str = "joint.mu_A") -> dict:
    """`raw` with {'section.key': value} overrides (the --set options) applied in place."""
    for dotted, value in (overrides or {}).items():
        section, _, key = dotted.partition(".")
        if not key:
            raise ValueError(f"override {dotted!r}: must be section.key, e.g. {example}")
        section = _respell(section, f"override {dotted!r}")
        if f"{section}.{key}" in RESPELT:
            key = _respell(f"{section}.{key}", f"override {dotted!r}").partition(".")[2]
        table = raw.setdefault(section, {})
        if not isinstance(table, dict):
            raise ValueError(f"override {dotted!r}: {section} is a value, not a [{section}] table")
        table[key] = value
    return raw


def dumps_value(v) -> str:
    """A value as TOML writes it (`true`, `"text"`, `1.5`, `[0.0, 1.0]`): how an override is shown."""
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list):
        return "[" + ", ".join(map(dumps_value, v)) + "]"
    return repr(v)


def suggest(name: str, allowed, n: int = 3) -> list[str]:
    """The allowed names closest to a misspelt one (difflib), best first; case is ignored first."""
    allowed = list(allowed)
    same = [a for a in allowed if a.lower() == name.lower()]
    return same or difflib.get_close_matches(name, allowed, n=n, cutoff=0.5)


def _near(name, allowed) -> str:
    near = suggest(name, allowed)
    return f" (did you mean {' or '.join(map(repr, near))}?)" if near else ""


def check_sections(where: str, raw: dict, allowed, top_level=("description",)) -> None:
    """Every top-level entry is a known section (a table), or a known top-level key."""
    for name, value in raw.items():
        if name in top_level:
            continue
        if name not in allowed:
            raise ValueError(
                f"{where}: unknown section [{name}]; allowed: "
                f"{', '.join('[' + s + ']' for s in allowed)}{_near(name, allowed)}"
            )
        if not isinstance(value, dict):
            raise ValueError(f"{where}: {name} must be a [{name}] table")


def check_keys(where: str, section: str, table: dict, allowed, note: str = "") -> None:
    """Every key of [section] is allowed; otherwise the error lists them and suggests the nearest."""
    for key in table:
        if key not in allowed:
            raise ValueError(
                f"{where}: unknown key {key!r} in [{section}]{note}; allowed: {', '.join(allowed)}{_near(key, allowed)}"
            )


def table(where: str, section: str, value, allowed, note: str = "") -> dict:
    """`value` as the table [section] whose keys are all allowed (`check_keys`)."""
    if not isinstance(value, dict):
        raise ValueError(f"{where}: [{section}]{note} must be a table")
    check_keys(where, section, value, allowed, note)
    return value


def is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def number(where: str, name: str, v, *, finite: bool = False) -> float:
    """A real number (not a bool; with `finite`, not inf or nan); `name` is how the message shows it,
    e.g. '[joint] mu_A'."""
    if not is_number(v) or (finite and not math.isfinite(v)):
        raise ValueError(f"{where}: {name} = {v!r}: must be a {'finite ' if finite else ''}number")
    return float(v)


def numbers(where: str, name: str, v, n: int | None = None, *, finite: bool = False) -> list[float]:
    """A list of n numbers (any non-empty length when n is None)."""
    ok = isinstance(v, list) and all(is_number(x) for x in v) and (len(v) == n if n is not None else bool(v))
    if not ok:
        raise ValueError(
            f"{where}: {name} = {v!r}: must be {f'a list of {n} numbers' if n else 'a non-empty list of numbers'}"
        )
    if finite and not all(math.isfinite(x) for x in v):
        raise ValueError(f"{where}: {name} = {v!r}: values must be finite")
    return [float(x) for x in v]


def boolean(where: str, name: str, v) -> bool:
    if not isinstance(v, bool):
        raise ValueError(f"{where}: {name} = {v!r}: must be true or false")
    return v


def string(where: str, name: str, v) -> str:
    if not isinstance(v, str) or not v:
        raise ValueError(f"{where}: {name} = {v!r}: must be a non-empty string")
    return v


def integer(where: str, name: str, v, minimum: int) -> int:
    if not isinstance(v, int) or isinstance(v, bool) or v < minimum:
        raise ValueError(f"{where}: {name} = {v!r}: must be an integer >= {minimum}")
    return v

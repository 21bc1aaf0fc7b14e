"""TYDEX `.tir` property files (the MF-Tyre/ADAMS format): read, check and write, with no JAX.

A file is sections `[NAME]` of `KEY = value` lines; `$` and `!` start comments, strings are quoted,
and some sections (`[SHAPE]`, tables) hold rows of bare numbers. `read_tir` returns a `TirFile`
keeping every line as written, so `write_tir` on it changes only the values of the coefficients it
is given: unknown sections, unknown keys and comments survive a round trip. The Magic Formula's
coefficients live in the sections of `SECTIONS`.

Errors name the file, the line and the key: a missing section or a required coefficient, a value
that is not a number, a duplicated key, units other than SI, and a file of another model (FITTYP).
[MODEL] FITTYP (`fittyp`) selects the MF 5.2 or MF 6.1 semantics of the law. Keys that
`jaxwheel.tire.magic_formula` does not implement but that would change the forces when set away from
their neutral value (`UNSUPPORTED`: turn slip, the PAC2002 camber scaling factors) give a `TirWarning`
naming them.
"""

import dataclasses
import math
import re
import warnings
from pathlib import Path

SECTIONS = {
    "VXLOW": "MODEL",
    "FNOMIN": "VERTICAL",
    **{
        k: "SCALING_COEFFICIENTS"
        for k in (
            "LFZO",
            "LCX",
            "LMUX",
            "LEX",
            "LKX",
            "LHX",
            "LVX",
            "LCY",
            "LMUY",
            "LEY",
            "LKY",
            "LHY",
            "LVY",
            "LXAL",
            "LYKA",
            "LVYKA",
        )
    },
    **{
        k: "LONGITUDINAL_COEFFICIENTS"
        for k in (
            "PCX1",
            "PDX1",
            "PDX2",
            "PDX3",
            "PEX1",
            "PEX2",
            "PEX3",
            "PEX4",
            "PKX1",
            "PKX2",
            "PKX3",
            "PHX1",
            "PHX2",
            "PVX1",
            "PVX2",
            "RBX1",
            "RBX2",
            "RCX1",
            "REX1",
            "REX2",
            "RHX1",
        )
    },
    **{
        k: "LATERAL_COEFFICIENTS"
        for k in (
            "PCY1",
            "PDY1",
            "PDY2",
            "PDY3",
            "PEY1",
            "PEY2",
            "PEY3",
            "PEY4",
            "PKY1",
            "PKY2",
            "PKY3",
            "PHY1",
            "PHY2",
            "PHY3",
            "PVY1",
            "PVY2",
            "PVY3",
            "PVY4",
            "RBY1",
            "RBY2",
            "RBY3",
            "RCY1",
            "REY1",
            "REY2",
            "RHY1",
            "RHY2",
            "RVY1",
            "RVY2",
            "RVY3",
            "RVY4",
            "RVY5",
            "RVY6",
        )
    },
    # MF 6.1: pressure, the camber stiffness and the moments
    "LONGVL": "MODEL",
    "UNLOADED_RADIUS": "DIMENSION",
    "INFLPRES": "OPERATING_CONDITIONS",
    "NOMPRES": "OPERATING_CONDITIONS",
    "LMUV": "SCALING_COEFFICIENTS",
    "LKYC": "SCALING_COEFFICIENTS",
    "LKZC": "SCALING_COEFFICIENTS",
    "LTR": "SCALING_COEFFICIENTS",
    "LRES": "SCALING_COEFFICIENTS",
    "LS": "SCALING_COEFFICIENTS",
    "LMX": "SCALING_COEFFICIENTS",
    "LVMX": "SCALING_COEFFICIENTS",
    "LMY": "SCALING_COEFFICIENTS",
    "PPX1": "LONGITUDINAL_COEFFICIENTS",
    "PPX2": "LONGITUDINAL_COEFFICIENTS",
    "PPX3": "LONGITUDINAL_COEFFICIENTS",
    "PPX4": "LONGITUDINAL_COEFFICIENTS",
    "RBX3": "LONGITUDINAL_COEFFICIENTS",
    "PKY4": "LATERAL_COEFFICIENTS",
    "PKY5": "LATERAL_COEFFICIENTS",
    "PKY6": "LATERAL_COEFFICIENTS",
    "PKY7": "LATERAL_COEFFICIENTS",
    "PEY5": "LATERAL_COEFFICIENTS",
    "PPY1": "LATERAL_COEFFICIENTS",
    "PPY2": "LATERAL_COEFFICIENTS",
    "PPY3": "LATERAL_COEFFICIENTS",
    "PPY4": "LATERAL_COEFFICIENTS",
    "PPY5": "LATERAL_COEFFICIENTS",
    "RBY4": "LATERAL_COEFFICIENTS",
    "QBZ1": "ALIGNING_COEFFICIENTS",
    "QBZ2": "ALIGNING_COEFFICIENTS",
    "QBZ3": "ALIGNING_COEFFICIENTS",
    "QBZ4": "ALIGNING_COEFFICIENTS",
    "QBZ5": "ALIGNING_COEFFICIENTS",
    "QBZ9": "ALIGNING_COEFFICIENTS",
    "QBZ10": "ALIGNING_COEFFICIENTS",
    "QCZ1": "ALIGNING_COEFFICIENTS",
    "QDZ1": "ALIGNING_COEFFICIENTS",
    "QDZ2": "ALIGNING_COEFFICIENTS",
    "QDZ3": "ALIGNING_COEFFICIENTS",
    "QDZ4": "ALIGNING_COEFFICIENTS",
    "QDZ6": "ALIGNING_COEFFICIENTS",
    "QDZ7": "ALIGNING_COEFFICIENTS",
    "QDZ8": "ALIGNING_COEFFICIENTS",
    "QDZ9": "ALIGNING_COEFFICIENTS",
    "QDZ10": "ALIGNING_COEFFICIENTS",
    "QDZ11": "ALIGNING_COEFFICIENTS",
    "QEZ1": "ALIGNING_COEFFICIENTS",
    "QEZ2": "ALIGNING_COEFFICIENTS",
    "QEZ3": "ALIGNING_COEFFICIENTS",
    "QEZ4": "ALIGNING_COEFFICIENTS",
    "QEZ5": "ALIGNING_COEFFICIENTS",
    "QHZ1": "ALIGNING_COEFFICIENTS",
    "QHZ2": "ALIGNING_COEFFICIENTS",
    "QHZ3": "ALIGNING_COEFFICIENTS",
    "QHZ4": "ALIGNING_COEFFICIENTS",
    "SSZ1": "ALIGNING_COEFFICIENTS",
    "SSZ2": "ALIGNING_COEFFICIENTS",
    "SSZ3": "ALIGNING_COEFFICIENTS",
    "SSZ4": "ALIGNING_COEFFICIENTS",
    "PPZ1": "ALIGNING_COEFFICIENTS",
    "PPZ2": "ALIGNING_COEFFICIENTS",
    "QSX1": "OVERTURNING_COEFFICIENTS",
    "QSX2": "OVERTURNING_COEFFICIENTS",
    "QSX3": "OVERTURNING_COEFFICIENTS",
    "QSX4": "OVERTURNING_COEFFICIENTS",
    "QSX5": "OVERTURNING_COEFFICIENTS",
    "QSX6": "OVERTURNING_COEFFICIENTS",
    "QSX7": "OVERTURNING_COEFFICIENTS",
    "QSX8": "OVERTURNING_COEFFICIENTS",
    "QSX9": "OVERTURNING_COEFFICIENTS",
    "QSX10": "OVERTURNING_COEFFICIENTS",
    "QSX11": "OVERTURNING_COEFFICIENTS",
    "QSX12": "OVERTURNING_COEFFICIENTS",
    "QSX13": "OVERTURNING_COEFFICIENTS",
    "QSX14": "OVERTURNING_COEFFICIENTS",
    "PPMX1": "OVERTURNING_COEFFICIENTS",
    "QSY1": "ROLLING_COEFFICIENTS",
    "QSY2": "ROLLING_COEFFICIENTS",
    "QSY3": "ROLLING_COEFFICIENTS",
    "QSY4": "ROLLING_COEFFICIENTS",
    "QSY5": "ROLLING_COEFFICIENTS",
    "QSY6": "ROLLING_COEFFICIENTS",
    "QSY7": "ROLLING_COEFFICIENTS",
    "QSY8": "ROLLING_COEFFICIENTS",
}
"""Every `MagicFormula` coefficient and the section of a `.tir` file that holds it (its fields, in order;
tests/tire/test_tire_tir.py keeps the two equal)."""

REQUIRED = ("FNOMIN", "PCX1", "PDX1", "PKX1", "PCY1", "PDY1", "PKY1", "PKY2")
"""Coefficients a file must give; a missing other one takes its neutral value (`neutral`)."""

FITTYP = {6: "MF 5.2", 21: "MF 5.2 (PAC2002)", 61: "MF 6.1", 62: "MF 6.2"}
"""[MODEL] FITTYP values of the Magic Formula versions whose Fx, Fy this law evaluates."""

UNITS = {
    "LENGTH": ("meter", "m"),
    "FORCE": ("newton", "n"),
    "ANGLE": ("radian", "radians", "rad"),
    "MASS": ("kg", "kilogram"),
    "TIME": ("second", "s", "sec"),
}
"""[UNITS] the coefficients assume (SI, radians)."""

UNSUPPORTED = {
    # MF 5.2 (PAC2002) camber scaling factors, and one MF 6.1 scaling factor
    "LGAX": 1.0,
    "LGAY": 1.0,
    "LGAZ": 1.0,
    "LCXA": 1.0,
    # turn slip (path curvature and spin): not modelled
    **{
        k: 0.0
        for k in (
            "PDXP1",
            "PDXP2",
            "PDXP3",
            "PKYP1",
            "PDYP1",
            "PDYP2",
            "PDYP3",
            "PDYP4",
            "PHYP1",
            "PHYP2",
            "PHYP3",
            "PHYP4",
            "PECP1",
            "PECP2",
            "QDTP1",
            "QCRP1",
            "QCRP2",
            "QBRP1",
            "QDRP1",
            "QDRP2",
        )
    },
}
"""Keys this law does not evaluate, and the value at which leaving them out changes nothing."""

_LINE = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*=\s*(.*?)\s*$")
_SECTION = re.compile(r"^\s*\[([A-Za-z0-9_]+)\]\s*(?:[$!].*)?$")


class TirWarning(UserWarning):
    """A `.tir` key the Magic Formula here ignores but that would change the forces."""


DEFAULTS = {
    "VXLOW": 1.0,
    "LMUV": 0.0,
    "PKY4": 2.0,
    "QSY7": 1.0,
    "LONGVL": 16.7,
    "UNLOADED_RADIUS": 0.3,
    "NOMPRES": 220000.0,
}
"""The values a missing coefficient takes where `neutral` is not 0 or 1 (INFLPRES: the file's NOMPRES)."""


def neutral(key: str) -> float:
    """The value of a missing coefficient: the one that switches its term off (1 for the scaling factors,
    else 0; `DEFAULTS` where that is another value or where the key is an operating condition)."""
    if key in DEFAULTS:
        return DEFAULTS[key]
    return 1.0 if SECTIONS.get(key) == "SCALING_COEFFICIENTS" else 0.0


@dataclasses.dataclass
class Entry:
    """One `KEY = value` line."""

    key: str
    value: str
    """The value as written (a number, or a quoted string)."""
    comment: str
    """What followed the value ('$...'), kept on writing."""
    line: int
    """1-based line number in the file."""


@dataclasses.dataclass
class TirFile:
    """A parsed `.tir` file: its lines, and each section's entries."""

    path: str
    lines: list[str]
    """The file's lines, as read."""
    sections: dict[str, dict[str, Entry]]
    """Section name -> {key: Entry} (upper-case names)."""
    section_lines: dict[str, int]
    """Section name -> the line of its header."""

    def where(self, line: int | None = None) -> str:
        return f"{self.path}:{line}" if line else self.path

    def entry(self, section: str, key: str) -> Entry | None:
        return self.sections.get(section, {}).get(key)


def _strip_comment(text: str) -> tuple[str, str]:
    """(value, comment) of a line's right-hand side: the first $ or ! outside quotes starts the comment."""
    quoted = False
    for i, c in enumerate(text):
        if c == "'":
            quoted = not quoted
        elif c in "$!" and not quoted:
            return text[:i].rstrip(), text[i:]
    return text, ""


def parse_tir(text: str, path: str = "<tir>") -> TirFile:
    """Parse the text of a `.tir` file (structure only; `coefficients` reads the numbers)."""
    lines = text.splitlines()
    sections: dict[str, dict[str, Entry]] = {}
    section_lines: dict[str, int] = {}
    current = None
    for n, raw in enumerate(lines, 1):
        stripped = raw.strip()
        if not stripped or stripped[0] in "$!":
            continue
        m = _SECTION.match(raw)
        if m:
            current = m.group(1).upper()
            if current in sections:
                raise ValueError(
                    f"{path}:{n}: section [{current}] appears twice (first on line {section_lines[current]})"
                )
            sections[current], section_lines[current] = {}, n
            continue
        m = _LINE.match(raw)
        if m is None or current is None:
            continue  # table rows ({...} headers, bare numbers) belong to their section verbatim
        key = m.group(1).upper()
        value, comment = _strip_comment(m.group(2))
        if key in sections[current]:
            first = sections[current][key].line
            raise ValueError(f"{path}:{n}: [{current}] {key} is given twice (first on line {first})")
        sections[current][key] = Entry(key, value.strip(), comment, n)
    return TirFile(path, lines, sections, section_lines)


def read_tir(path) -> TirFile:
    """Read a `.tir` file (a clear error for a file that is not there)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8", errors="replace")
    except OSError as e:
        raise ValueError(f"{p}: cannot read the .tir file: {e.strerror}") from None
    return parse_tir(text, str(p))


def _number(tir: TirFile, e: Entry, section: str) -> float:
    try:
        v = float(e.value.strip("'\" "))
    except ValueError:
        raise ValueError(f"{tir.where(e.line)}: [{section}] {e.key} = {e.value}: not a number") from None
    if not math.isfinite(v):
        raise ValueError(f"{tir.where(e.line)}: [{section}] {e.key} = {e.value}: must be finite")
    return v


def number(tir: TirFile, section: str, key: str) -> float | None:
    """The number of `[section] key` (checked finite), None where the file has no such key."""
    e = tir.entry(section, key)
    return None if e is None else _number(tir, e, section)


RELAXATION_KEYS = {
    "PTX1": "LONGITUDINAL_COEFFICIENTS",
    "PTX2": "LONGITUDINAL_COEFFICIENTS",
    "PTX3": "LONGITUDINAL_COEFFICIENTS",
    "PTY1": "LATERAL_COEFFICIENTS",
    "PTY2": "LATERAL_COEFFICIENTS",
    "LSGKP": "SCALING_COEFFICIENTS",
    "LSGAL": "SCALING_COEFFICIENTS",
}
"""The keys of the relaxation lengths (`relaxation_lengths`) and their sections; PTX1, PTY1, PTY2 are required."""


def relaxation_lengths(tir: TirFile, f_n: float | None = None, camber: float = 0.0) -> tuple[float, float]:
    """(sigma_kappa, sigma_alpha) [m] of the file's PTX*/PTY* at load `f_n` [N] (default FNOMIN) and `camber`:

        sigma_kappa = Fz (PTX1 + PTX2 dfz) exp(-PTX3 dfz) R0 / Fz0 * LSGKP
        sigma_alpha = PTY1 sin(2 atan(Fz / (PTY2 Fz0))) (1 - PKY3 |camber|) R0 LFZO * LSGAL

    with Fz0 = FNOMIN LFZO and dfz = (Fz - Fz0) / Fz0 (Pacejka 3rd ed.; MFeval's forms). ValueError naming the
    file where PTX1, PTY1 or PTY2 is missing or a length is not > 0."""
    c = coefficients(tir)
    v = {}
    for key, section in RELAXATION_KEYS.items():
        x = number(tir, section, key)
        if x is None and key in ("PTX1", "PTY1", "PTY2"):
            raise ValueError(f"{tir.where()}: [{section}] has no {key}: the file gives no relaxation lengths")
        v[key] = (1.0 if key.startswith("L") else 0.0) if x is None else x
    Fz0 = c["FNOMIN"] * c["LFZO"]
    Fz = c["FNOMIN"] if f_n is None else float(f_n)
    dfz = (Fz - Fz0) / Fz0
    R0 = c["UNLOADED_RADIUS"]
    sk = Fz * (v["PTX1"] + v["PTX2"] * dfz) * math.exp(-v["PTX3"] * dfz) * R0 / Fz0 * v["LSGKP"]
    if v["PTY2"] == 0.0:
        raise ValueError(
            f"{tir.where()}: [LATERAL_COEFFICIENTS] PTY2 = 0: the lateral relaxation length needs PTY2 != 0"
        )
    sa = v["PTY1"] * math.sin(2.0 * math.atan(Fz / (v["PTY2"] * Fz0))) * (1.0 - c["PKY3"] * abs(camber)) * R0
    sa *= c["LFZO"] * v["LSGAL"]
    for name, x in (("sigma_kappa", sk), ("sigma_alpha", sa)):
        if not x > 0:
            raise ValueError(f"{tir.where()}: the relaxation length {name} = {x!r} at Fz = {Fz!r} N: must be > 0")
    return sk, sa


def _string(e: Entry) -> str:
    return e.value.strip().strip("'\"").strip().lower()


def check_model(tir: TirFile) -> None:
    """The file is a Magic Formula file in SI units (else ValueError naming the line and key)."""
    model = tir.sections.get("MODEL")
    if model is None:
        raise ValueError(f"{tir.where()}: no [MODEL] section: a Magic Formula .tir file names its FITTYP there")
    e = model.get("FITTYP")
    if e is None:
        raise ValueError(f"{tir.where(tir.section_lines['MODEL'])}: [MODEL] has no FITTYP (the Magic Formula version)")
    fittyp = _number(tir, e, "MODEL")
    if fittyp not in FITTYP:
        raise ValueError(
            f"{tir.where(e.line)}: [MODEL] FITTYP = {e.value}: the law 'magic_formula' reads Magic Formula files "
            f"({', '.join(f'{k} ({v})' for k, v in FITTYP.items())}); this file is another tire model"
        )
    for key, e in tir.sections.get("UNITS", {}).items():
        allowed = UNITS.get(key)
        if allowed is not None and _string(e) not in allowed:
            raise ValueError(
                f"{tir.where(e.line)}: [UNITS] {key} = {e.value}: the coefficients must be in "
                f"{allowed[0]} (SI units, radians); convert the file"
            )


def fittyp(tir: TirFile) -> int:
    """The file's [MODEL] FITTYP (checked: a Magic Formula version of `FITTYP`)."""
    check_model(tir)
    e = tir.sections["MODEL"]["FITTYP"]
    return int(_number(tir, e, "MODEL"))


def law_coefficients(tir: TirFile) -> dict[str, float]:
    """`coefficients` and the file's FITTYP: the keyword arguments of `MagicFormula`."""
    return {**coefficients(tir), "FITTYP": fittyp(tir)}


def coefficients(tir: TirFile) -> dict[str, float]:
    """{coefficient: value} of every `SECTIONS` key, neutral values for the missing optional ones; warns
    (`TirWarning`) about `UNSUPPORTED` keys set away from their neutral value."""
    check_model(tir)
    out = {}
    for key, section in SECTIONS.items():
        e = tir.entry(section, key)
        if e is None and key in REQUIRED:
            if section not in tir.sections:
                needs = ", ".join(k for k, s in SECTIONS.items() if s == section and k in REQUIRED)
                raise ValueError(f"{tir.where()}: no [{section}] section (the Magic Formula needs its {needs})")
            line = tir.section_lines[section]
            raise ValueError(f"{tir.where(line)}: [{section}] has no {key} (the Magic Formula needs it)")
        out[key] = neutral(key) if e is None else _number(tir, e, section)
    if tir.entry("OPERATING_CONDITIONS", "INFLPRES") is None:
        out["INFLPRES"] = out["NOMPRES"]  # no operating pressure given: the nominal one (dpi = 0)
    ignored = []
    for section, entries in tir.sections.items():
        for key, e in entries.items():
            if key in UNSUPPORTED and key not in SECTIONS:
                try:
                    v = float(e.value.strip("'\" "))
                except ValueError:
                    continue
                if v != UNSUPPORTED[key]:
                    ignored.append(f"{tir.where(e.line)}: [{section}] {key} = {e.value}")
    if ignored:
        warnings.warn(
            "the Magic Formula of jaxwheel does not evaluate these keys (turn slip, PAC2002 camber scaling), "
            "which would change the forces: " + "; ".join(ignored),
            TirWarning,
            stacklevel=2,
        )
    return out


def _format(v: float) -> str:
    return repr(float(v))


TEMPLATE_HEAD = """[MDI_HEADER]
FILE_TYPE                = 'tir'
FILE_VERSION             = 3.0
FILE_FORMAT              = 'ASCII'
$ written by jaxwheel (jaxwheel.tire.tir.write_tir)
[UNITS]
LENGTH                   = 'meter'
FORCE                    = 'newton'
ANGLE                    = 'radians'
MASS                     = 'kg'
TIME                     = 'second'
[MODEL]
FITTYP                   = 6                $ Magic Formula version
"""


def render_tir(
    values: dict[str, float],
    template: TirFile | None = None,
    docs: dict[str, str] | None = None,
    fittyp: int | None = None,
) -> str:
    """The text of a `.tir` file with `values` ({coefficient: value}); with a template, every other line as
    the template has it (its unknown sections and keys kept), else a minimal file; `fittyp` sets [MODEL]
    FITTYP (the template's, or 6: MF 5.2, when None)."""
    unknown = sorted(set(values) - set(SECTIONS))
    if unknown:
        raise ValueError(f"render_tir: {', '.join(unknown)}: not Magic Formula coefficients")
    docs = docs or {}
    tir = template or parse_tir(TEMPLATE_HEAD, "<template>")
    lines = list(tir.lines)
    if fittyp is not None:
        if fittyp not in FITTYP:
            raise ValueError(f"render_tir: FITTYP = {fittyp}: must be one of {', '.join(map(str, FITTYP))}")
        e = tir.entry("MODEL", "FITTYP")
        if e is None:
            raise ValueError(f"render_tir: the template {tir.path} has no [MODEL] FITTYP to set")
        if _number(tir, e, "MODEL") != fittyp:
            lines[e.line - 1] = f"{'FITTYP':<25}= {fittyp:<19}$ {FITTYP[fittyp]}"
    pending: dict[str, list[str]] = {}
    for key, v in values.items():
        section = SECTIONS[key]
        e = tir.entry(section, key)
        if e is not None:
            comment = f"  {e.comment}" if e.comment else ""
            lines[e.line - 1] = f"{key:<25}= {_format(v):<22}{comment}".rstrip()
        else:
            doc = f"  $ {docs[key]}" if key in docs else ""
            pending.setdefault(section, []).append(f"{key:<25}= {_format(v):<22}{doc}".rstrip())
    # new keys go at the end of their section (after its last line); new sections at the end of the file
    inserts: list[tuple[int, list[str]]] = []
    for section, new in pending.items():
        if section in tir.section_lines:
            starts = sorted(tir.section_lines.values())
            after = [s for s in starts if s > tir.section_lines[section]]
            end = (after[0] - 1) if after else len(lines)
            while end > tir.section_lines[section] and not lines[end - 1].strip():
                end -= 1
            inserts.append((end, new))
        else:
            inserts.append((len(lines), [f"[{section}]"] + new))
    # from the end backwards; at one position the later insert first, so they end up in order
    for _, at, new in sorted(((i, at, new) for i, (at, new) in enumerate(inserts)), key=lambda t: (-t[1], -t[0])):
        lines[at:at] = new
    return "\n".join(lines) + "\n"


def write_tir(
    path,
    values: dict[str, float],
    template: TirFile | None = None,
    docs: dict[str, str] | None = None,
    fittyp: int | None = None,
):
    """Write `render_tir(values, template, docs, fittyp)` to `path`."""
    Path(path).write_text(render_tir(values, template, docs, fittyp), encoding="utf-8")

"""The one [road] parser, for wheel and vehicle configs alike.

    [road]  type = "flat" | "incline" | "bumps" | "height_map" | "oscillating" | "split_mu"
            and that road's fields (angles in rad)

`type` is required. "inclined" (the spelling vehicle configs used) is accepted as an
alias of "incline". A height map takes `file` (.npy or CSV, relative to the config
file) or `heights` (a list of rows) instead of the array; a split-mu road takes a
[road.base] table (another road, default flat) instead of `base`.
"""

import dataclasses
from pathlib import Path

import numpy as np

from ..road import ROAD_ALIASES, ROAD_TYPES, HeightMapRoad
from .toml import is_number


def road_keys(kind: str) -> tuple[str, ...]:
    """The [road] keys of a road type (besides `type`)."""
    fields = tuple(f.name for f in dataclasses.fields(ROAD_TYPES[ROAD_ALIASES.get(kind, kind)]))
    if kind == "height_map":
        return ("file", "heights") + tuple(k for k in fields if k != "heights")
    return fields


def parse_road(table: dict, where: str, base_dir: str | Path = ".", section: str = "road"):
    """A road from a [road] table (see the module docstring)."""
    if not isinstance(table, dict):
        raise ValueError(f"{where}: {section} must be a [{section}] table")
    kind = table.get("type")
    kind = ROAD_ALIASES.get(kind, kind)
    if kind not in ROAD_TYPES:
        raise ValueError(f"{where}: [{section}] type = {table.get('type')!r}: must be one of {', '.join(map(repr, ROAD_TYPES))}")
    allowed = road_keys(kind)
    values = {}
    for key, value in table.items():
        if key == "type":
            continue
        if key not in allowed:
            raise ValueError(f"{where}: unknown key {key!r} in [{section}] (type = {kind!r}); allowed: type, {', '.join(allowed)}")
        if key == "base":
            values[key] = parse_road(value, where, base_dir, f"{section}.base")
        elif key == "file":
            if not isinstance(value, str) or not value:
                raise ValueError(f"{where}: [{section}] file = {value!r}: must be a file name (.npy or .csv)")
            values[key] = value
        elif key == "heights":
            ok = isinstance(value, list) and all(isinstance(row, list) and all(is_number(v) for v in row) for row in value)
            if not ok:
                raise ValueError(f"{where}: [{section}] heights: must be a list of rows of numbers")
            values[key] = np.asarray(value, dtype=float) if len({len(r) for r in value}) == 1 else value
        elif not is_number(value):
            raise ValueError(f"{where}: [{section}] {key} = {value!r}: must be a number")
        else:
            values[key] = float(value)
    if kind == "height_map":
        if ("file" in values) == ("heights" in values):
            raise ValueError(f"{where}: [{section}] type = 'height_map' needs exactly one of file = '...' or heights = [[...], ...]")
        if "heights" in values and not isinstance(values["heights"], np.ndarray):
            raise ValueError(f"{where}: [{section}] heights: all rows must have the same length")
    try:
        if "file" in values:
            path = Path(values.pop("file"))
            return HeightMapRoad.from_file(path if path.is_absolute() else Path(base_dir) / path, **values)
        return ROAD_TYPES[kind](**values)
    except ValueError as e:
        raise ValueError(f"{where}: [{section}] {e}") from None

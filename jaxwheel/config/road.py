"""The one [road] parser, for wheel and vehicle configs alike.

    [road]  type = "flat" | "incline" | "bumps" | "height_map" | "oscillating" | "split_mu"
            and that road's fields (angles in rad)

`type` is required. "inclined" (the spelling vehicle configs used) is accepted as an
alias of "incline". A height map takes `file` (.npy or CSV, relative to the config
file) or `heights` (a list of rows) instead of the array; a split-mu road takes a
[road.base] table (another road, default flat) instead of `base`.
"""

from pathlib import Path

import numpy as np

from ..road import ROAD_TYPES, HeightMapRoad
from .schema import ROAD_ALIASES, ROAD_KEYS, check_road


def road_keys(kind: str) -> tuple[str, ...]:
    """The [road] keys of a road type (besides `type`)."""
    return ROAD_KEYS[ROAD_ALIASES.get(kind, kind)]


def parse_road(table: dict, where: str, base_dir: str | Path = ".", section: str = "road"):
    """A road from a [road] table (see the module docstring)."""
    kind = check_road(table, where, section)  # type, keys, numbers: `jaxwheel.config.schema`
    values = {}
    for key, value in table.items():
        if key == "type":
            continue
        if key == "base":
            values[key] = parse_road(value, where, base_dir, f"{section}.base")
        elif key == "file":
            values[key] = value
        elif key == "heights":
            values[key] = np.asarray(value, dtype=float)
        else:
            values[key] = float(value)
    try:
        if "file" in values:
            path = Path(values.pop("file"))
            return HeightMapRoad.from_file(path if path.is_absolute() else Path(base_dir) / path, **values)
        return ROAD_TYPES[kind](**values)
    except ValueError as e:
        raise ValueError(f"{where}: [{section}] {e}") from None

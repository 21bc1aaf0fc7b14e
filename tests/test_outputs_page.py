"""docs/outputs.md is generated from the trajectory classes, so it cannot drift from them.

Its tables are `Trajectory`'s and `VehicleTrajectory`'s fields, in their order, each with the unit
and shape its declaration gives and the meaning its field docstring states (the wheel's units are
the ones stored with results, `jaxwheel.trajectory.VARIABLES` and `PER_RUN`). After changing a
field, regenerate the page with `python tests/test_outputs_page.py`.
"""

import re
import sys
import typing
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "outputs.md"

HEAD = """# Outputs

Every variable a solve returns, with its unit and meaning. `jaxwheel.simulate` and
`simulate_batch` return a `Trajectory`, `simulate_vehicle` and `simulate_vehicle_batch` a
`VehicleTrajectory`; `jaxwheel simulate` stores either in a NetCDF-4 file (written by netCDF4, read by xarray) with
these units on every variable and the parameters, the config text, the status and the jaxwheel version
as attributes (`jaxwheel.storage.netcdf`; open it with `jaxwheel.viz.load_result` or
`xarray.open_dataset`). Names are the spec's; vectors are resolved in the world frame unless the name
says otherwise. Samples after an early stop are NaN (`t_end` says where the integration ended), and a
variable left out by the `outputs` argument is None. The figures drawn from them:
[figures.md](figures.md).

This page is generated from the field declarations of `jaxwheel/trajectory.py` and
`jaxwheel/vehicle/simulate.py` (`python tests/test_outputs_page.py`); `tests/test_outputs_page.py`
checks that it matches them.
"""


def _shape(cls, name) -> str:
    hint = typing.get_type_hints(cls, include_extras=False).get(name)
    text = str(cls.__annotations__.get(name, ""))
    m = re.search(r"'([^']*)'\]|\"([^\"]*)\"\]", text) if isinstance(text, str) else None
    dims = (m.group(1) or m.group(2)) if m else getattr(hint, "dim_str", "")
    return "(" + ", ".join(d.replace("*b", "*batch") for d in dims.split()) + ")" if dims else "()"


def _table(cls, units: dict) -> list[str]:
    # the unit as the parameter registry reads it from a docstring ('[m/s]'; none: dimensionless)
    from jaxwheel.parameters import field_docs, field_unit

    docs = field_docs(cls)
    rows = ["| variable | unit | shape | meaning |", "|---|---|---|---|"]
    for name in cls.__dataclass_fields__:
        unit = units.get(name, (field_unit(cls, name) or "1",))[0]
        doc, found = docs.get(name, ""), field_unit(cls, name)
        for text in (f"[{found}]", "[-]") if found else ():
            if text in doc:
                doc = doc.replace(text, "", 1)
                break
        meaning = re.sub(r"\s+([.,;:])", r"\1", doc).strip()
        rows.append(f"| `{name}` | {unit} | {_shape(cls, name)} | {meaning.replace('|', '/')} |")
    return rows


def page() -> str:
    from jaxwheel.trajectory import PER_RUN, VARIABLES, Trajectory
    from jaxwheel.vehicle.simulate import VehicleTrajectory

    lines = [
        HEAD,
        "## A wheel: `Trajectory`",
        "",
        *_table(Trajectory, {**VARIABLES, **PER_RUN}),
        "",
        "## A car or a quarter car: `VehicleTrajectory`",
        "",
        "Per-wheel variables have a `wheels` axis (FL, FR, RL, RR for a `Vehicle`; one for a `QuarterCar`).",
        "",
        *_table(VehicleTrajectory, {}),
        "",
    ]
    return "\n".join(lines)


def test_the_outputs_page_is_generated_from_the_trajectory_classes():
    assert PAGE.read_text() == page(), "docs/outputs.md is stale: run python tests/test_outputs_page.py"


def test_every_wheel_output_is_on_the_page_with_its_stored_unit():
    from jaxwheel.trajectory import OUTPUTS, VARIABLES

    text = PAGE.read_text()
    for name in OUTPUTS:
        assert f"| `{name}` | {VARIABLES[name][0]} |" in text, name


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    PAGE.write_text(page())
    print(f"wrote {PAGE}")

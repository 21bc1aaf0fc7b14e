"""Sweep definitions: a TOML file names a base wheel, the swept parameters and the outputs.

`SweepSpec` is the parsed, validated sweep; `parse_sweep` / `load_sweep` read it with the
shared config layer (`jaxwheel.config.toml`, the simulation sections of `jaxwheel.config`).

A sweep TOML has the sections of a simulation config ([joint], [body], [world],
[tau], [initial], [time], [solver]; see `jaxwheel.config`) for the base case, plus

    [sweep]            chunk_size, batch_size, samples, seed, sort
    [sweep.parameters] one entry per swept parameter, named in config terms:
                       "joint.mu_A" = {linspace = [0.2, 1.2, 11]}
                       "joint.sAdhesion" = {geomspace = [0.01, 0.1, 5]}
                       "body.m" = {values = [1.0, 2.0]}
                       "initial.vx" = {uniform = [1.0, 10.0]}       (random)
                       "initial.der_angles[2]" = {loguniform = [1, 50]}
    [sweep.table]      explicit cases: equal-length columns, or file = "cases.csv"
    [output]           directory, name, metrics, trajectories

A sweep whose base has a [vehicle] section is a vehicle sweep: the base case is a
four-wheel car's config (the sections of `jaxwheel.config.vehicle`), the parameters are
named as that config spells them ("vehicle.m", "tire.mu_A", "vehicle.stiffness[1]",
"brake.value", "road.factor_high", ...; `jaxwheel.sweep.vehicle`) and the metrics are the
car's (`jaxwheel.sweep.vehicle.METRICS`).

The case table is the outer product of the grid axes (`values`, `linspace`,
`logspace`, `geomspace`, `arange`), of one block of `samples` random draws of
every random parameter (`uniform`, `loguniform`, `normal`, `integers`), drawn
from `seed`, and of the explicit table. Cases are numbered in C order (the last
axis varies fastest); the store keeps them along one flat `case` dimension.
"""

import csv
import dataclasses
import hashlib
import io
import itertools
import json
from pathlib import Path

import numpy as np

from .. import parameters
from ..config import schema, toml
from ..config.simulation import SCHEMA as SIM_SCHEMA
from ..config.simulation import SimulationConfig, parse_config
from ..trajectory import VARIABLES
from .metrics import DEFAULT_METRICS, METRICS
from . import vehicle as _vehicle

_AXES = ("values", "linspace", "logspace", "geomspace", "arange")
_RANDOM = ("uniform", "loguniform", "normal", "integers")
SWEEP_KEYS = {"chunk_size": 1024, "batch_size": 64, "samples": None, "seed": 0, "sort": True}
OUTPUT_KEYS = {"directory": "out", "name": "sweep", "metrics": list(DEFAULT_METRICS), "trajectories": []}
_BASE_SECTIONS = tuple(k for k in SIM_SCHEMA if k != "output")  # every section of a simulation config
_VEHICLE_SECTIONS = schema.VEHICLE_SWEEP_BASE


@dataclasses.dataclass(frozen=True)
class SweepSpec:
    """A parsed, validated sweep: the base case, the case table and what to keep."""

    base: SimulationConfig
    """The base simulation (parameters not swept, time grid, tolerances)."""
    names: tuple[str, ...]
    """Swept parameters in config terms ('joint.mu_A', 'initial.der_angles[2]', ...)."""
    cases: np.ndarray
    """(n_cases, len(names)) float64 case table."""
    grid_axes: tuple[tuple[str, int], ...]
    """(name, size) of each grid axis, in case-numbering order; () if not a pure grid."""
    metrics: tuple[str, ...]
    trajectories: tuple[str, ...]
    chunk_size: int
    batch_size: int
    sort: bool
    output_directory: Path
    output_name: str
    source: str
    """The sweep TOML text (stored with the results)."""
    where: str = "<sweep>"
    kind: str = "wheel"
    """'wheel' (a SlippingWheel base) or 'vehicle' (a four-wheel car's config)."""
    base_tables: dict | None = None
    """A vehicle sweep's base config as TOML tables (each case is built from them)."""
    base_dir: Path = Path(".")
    """Where files named by the base config resolve."""

    def unit(self, name: str) -> str:
        """The unit of a swept parameter."""
        return _vehicle.unit(name) if self.kind == "vehicle" else parameters.unit(name)

    @property
    def metric_catalogue(self) -> dict:
        """{metric: (unit, meaning[, per wheel])} of this kind of sweep."""
        return _vehicle.METRICS if self.kind == "vehicle" else METRICS

    @property
    def n_cases(self) -> int:
        return int(self.cases.shape[0])

    @property
    def n_chunks(self) -> int:
        return -(-self.n_cases // self.chunk_size)

    def chunk_slice(self, i: int) -> slice:
        return slice(i * self.chunk_size, min((i + 1) * self.chunk_size, self.n_cases))

    @property
    def fingerprint(self) -> str:
        """Hash of everything that determines the results (not of the output location)."""
        h = hashlib.sha256()
        h.update(self.source.encode())
        h.update(np.ascontiguousarray(self.cases).tobytes())
        h.update(
            json.dumps(
                [self.names, self.chunk_size, self.batch_size, self.sort, self.metrics, self.trajectories]
            ).encode()
        )
        return h.hexdigest()[:16]

    @property
    def store_path(self) -> Path:
        return self.output_directory / f"{self.output_name}.zarr"


def _err(where, msg):
    return ValueError(f"{where}: {msg}")


def _numbers(where, name, value, n=None):
    """A list of finite numbers; `name` shows where, e.g. '[sweep.parameters] "joint.mu_A": linspace'."""
    return toml.numbers(where, name, value, n, finite=True)


def _count(where, key, n):
    if n != int(n) or n < 1:
        raise _err(where, f"[sweep.parameters] {key}: the number of points {n:g} must be an integer >= 1")
    return int(n)


def _axis(where, name, kind, arg) -> np.ndarray:
    key = f'"{name}" = {{{kind} = {arg!r}}}'
    given = f'[sweep.parameters] "{name}": {kind}'  # the value follows: " = [...]: must be ..."
    if kind == "values":
        return np.asarray(_numbers(where, given, arg), dtype=float)
    if kind == "arange":
        a, b, step = _numbers(where, given, arg, 3)
        if step <= 0 or b <= a:
            raise _err(where, f"[sweep.parameters] {key}: needs start < stop and step > 0")
        return np.arange(a, b, step)
    a, b, n = _numbers(where, given, arg, 3)
    n = _count(where, key, n)
    if kind == "linspace":
        return np.linspace(a, b, n)
    if kind == "logspace":  # exponents, base 10, like numpy.logspace
        return np.logspace(a, b, n)
    if a <= 0 or b <= 0:  # geomspace
        raise _err(where, f"[sweep.parameters] {key}: geomspace needs start > 0 and stop > 0")
    return np.geomspace(a, b, n)


def _random(where, name, kind, arg, rng, n) -> np.ndarray:
    key = f'"{name}" = {{{kind} = {arg!r}}}'
    a, b = _numbers(where, f'[sweep.parameters] "{name}": {kind}', arg, 2)
    if kind == "normal":
        if b <= 0:
            raise _err(where, f"[sweep.parameters] {key}: normal = [mean, std] needs std > 0")
        return rng.normal(a, b, n)
    if b <= a:
        raise _err(where, f"[sweep.parameters] {key}: needs low < high")
    if kind == "uniform":
        return rng.uniform(a, b, n)
    if kind == "integers":
        return rng.integers(int(a), int(b), n, endpoint=True).astype(float)
    if a <= 0:
        raise _err(where, f"[sweep.parameters] {key}: loguniform needs low > 0")
    return np.exp(rng.uniform(np.log(a), np.log(b), n))


def _check_name(where, name, section="[sweep.parameters]", kind="wheel"):
    allowed = _vehicle.registry() if kind == "vehicle" else parameters.registry()
    if name not in allowed:
        what = "vehicle-sweep parameter" if kind == "vehicle" else "parameter"
        raise _err(
            where,
            f"{section}: " + parameters.unknown(name, allowed, what=what, listing="jaxwheel sweep --list-parameters"),
        )


def _read_table(where, table, base_dir, kind="wheel"):
    table = dict(table)
    if "file" in table:
        fname = table.pop("file")
        if table:
            raise _err(where, "[sweep.table]: give either file = '...' or columns, not both")
        path = Path(fname) if Path(fname).is_absolute() else base_dir / fname
        try:
            text = path.read_text()
        except OSError as e:
            raise _err(where, f"[sweep.table] file = {fname!r}: cannot read: {e.strerror}") from None
        rows = list(csv.reader(io.StringIO(text)))
        if len(rows) < 2:
            raise _err(where, f"[sweep.table] file = {fname!r}: needs a header row and at least one case")
        header = [h.strip() for h in rows[0]]
        try:
            data = np.array([[float(v) for v in r] for r in rows[1:] if r], dtype=float)
        except ValueError as e:
            raise _err(where, f"[sweep.table] file = {fname!r}: {e}") from None
        if data.shape[1] != len(header):
            raise _err(where, f"[sweep.table] file = {fname!r}: rows must have {len(header)} values")
        table = {h: data[:, j].tolist() for j, h in enumerate(header)}
    if not table:
        raise _err(where, "[sweep.table]: empty; give columns or file = '...'")
    lengths = set()
    for name, col in table.items():
        _check_name(where, name, "[sweep.table]", kind)
        _numbers(where, f'[sweep.table] "{name}"', col)
        lengths.add(len(col))
    if len(lengths) != 1:
        raise _err(where, f"[sweep.table]: columns must have equal lengths, got {sorted(lengths)}")
    return {k: np.asarray(v, dtype=float) for k, v in table.items()}


def _positive_int(where, section, key, value):
    return toml.integer(where, f"[{section}] {key}", value, 1)


def parse_sweep(
    text: str, where: str = "<sweep>", base_dir: str | Path = ".", overrides: dict | None = None
) -> SweepSpec:
    """Parse sweep TOML text into a `SweepSpec` (no JAX computation happens here); `overrides` maps
    'section.key' to values (the command line's --set), recorded under the text in the store."""
    raw = toml.apply_overrides(toml.loads(text, where), overrides)
    if overrides:
        text += "\n# jaxwheel sweep --set (applied to the config above)\n" + "".join(
            f"# {k} = {toml.dumps_value(v)}\n" for k, v in overrides.items()
        )
    if "quarter_car" in raw:
        raise _err(where, "a quarter car cannot be swept (sweeps take a wheel or a four-wheel [vehicle] base)")
    sweep_kind = "vehicle" if "vehicle" in raw else "wheel"
    sections = _VEHICLE_SECTIONS if sweep_kind == "vehicle" else _BASE_SECTIONS
    allowed = ("description",) + sections + ("sweep", "output")
    for key in raw:
        if key not in allowed:
            raise _err(where, f"unknown section or key {key!r}; allowed: {', '.join(allowed)}")
    base_tables = None
    if sweep_kind == "vehicle":
        from ..config.vehicle import vehicle_config_from_tables

        base_tables = {k: v for k, v in raw.items() if k in ("description",) + sections}
        base = vehicle_config_from_tables(base_tables, where, base_dir)
    else:
        overrides = {}
        for section in _BASE_SECTIONS:
            value = raw.get(section, {})
            if not isinstance(value, dict):
                raise _err(where, f"{section} must be a [{section}] table")
            overrides.update({f"{section}.{k}": v for k, v in value.items()})
        base = parse_config(
            f"description = {json.dumps(str(raw.get('description', '')))}\n", where, overrides, base_dir=base_dir
        )

    sweep = raw.get("sweep")
    if not isinstance(sweep, dict):
        raise _err(where, "missing [sweep] table with [sweep.parameters] and/or [sweep.table]")
    for key in sweep:
        if key not in tuple(SWEEP_KEYS) + ("parameters", "table"):
            raise _err(
                where,
                f"unknown key {key!r} in [sweep]; allowed: {', '.join(tuple(SWEEP_KEYS) + ('parameters', 'table'))}",
            )
    opts = {**SWEEP_KEYS, **{k: v for k, v in sweep.items() if k in SWEEP_KEYS}}
    chunk_size = _positive_int(where, "sweep", "chunk_size", opts["chunk_size"])
    batch_size = _positive_int(where, "sweep", "batch_size", opts["batch_size"])
    batch_size = min(batch_size, chunk_size)
    if chunk_size % batch_size:
        raise _err(where, f"[sweep] chunk_size = {chunk_size} must be a multiple of batch_size = {batch_size}")
    if not isinstance(opts["seed"], int) or isinstance(opts["seed"], bool):
        raise _err(where, f"[sweep] seed = {opts['seed']!r}: must be an integer")
    if not isinstance(opts["sort"], bool):
        raise _err(where, f"[sweep] sort = {opts['sort']!r}: must be true or false")

    params = sweep.get("parameters", {})
    if not isinstance(params, dict):
        raise _err(where, "[sweep.parameters] must be a table")
    blocks = []  # (names, columns (n, k)) combined by outer product
    grid_axes = []
    random = []
    for name, spec in params.items():
        _check_name(where, name, kind=sweep_kind)
        if not isinstance(spec, dict) or len(spec) != 1 or next(iter(spec)) not in _AXES + _RANDOM:
            raise _err(
                where,
                f'[sweep.parameters] "{name}" = {spec!r}: must be one of '
                + ", ".join(f"{{{k} = [...]}}" for k in _AXES + _RANDOM),
            )
        ((kind, arg),) = spec.items()
        if kind in _AXES:
            ax = _axis(where, name, kind, arg)
            blocks.append(((name,), ax[:, None]))
            grid_axes.append((name, ax.size))
        else:
            random.append((name, kind, arg))
    if random:
        for name, kind, arg in random:  # ranges first: they are the likelier mistake
            _random(where, name, kind, arg, np.random.default_rng(0), 0)
        n = opts["samples"]
        if n is None:
            raise _err(
                where, f"[sweep] samples = N is needed for random parameters ({', '.join(r[0] for r in random)})"
            )
        n = _positive_int(where, "sweep", "samples", n)
        rng = np.random.default_rng(opts["seed"])
        cols = [_random(where, name, kind, arg, rng, n) for name, kind, arg in random]
        blocks.append((tuple(r[0] for r in random), np.stack(cols, axis=1)))
    elif opts["samples"] is not None:
        raise _err(where, "[sweep] samples is given but no parameter is random (uniform, loguniform, normal, integers)")
    if "table" in sweep:
        if not isinstance(sweep["table"], dict):
            raise _err(where, "[sweep.table] must be a table")
        table = _read_table(where, sweep["table"], Path(base_dir), sweep_kind)
        blocks.append((tuple(table), np.stack(list(table.values()), axis=1)))
    if not blocks:
        raise _err(where, "[sweep] defines no cases: add [sweep.parameters] or [sweep.table]")
    names = tuple(itertools.chain.from_iterable(b[0] for b in blocks))
    if sweep_kind == "vehicle":
        _vehicle.check_names(names, base_tables, where)
    elif "tau.value" in names and type(getattr(base.wheel, "tau", None)).__name__ != "ConstantTorque":
        raise _err(where, "tau.value can be swept only with a constant axle torque ([tau] value = ..., the default)")
    for name in names if sweep_kind == "wheel" else ():
        if parameters.is_relaxation(name) and base.wheel.joint.relaxation is None:
            raise _err(where, parameters.no_relaxation(name))
        if name.startswith("road."):
            road = base.wheel.road
            field = name.partition(".")[2]
            if road is None or field not in {f.name for f in dataclasses.fields(road)}:
                have = "no [road]" if road is None else f"a {type(road).__name__} road without {field!r}"
                raise _err(where, f"{name} can be swept only when the base config's [road] has it (it has {have})")
    for name in ("initial.y", "initial.vy") if sweep_kind == "wheel" else ():
        if name in names and not base.wheel.joint.elastic_contact:
            raise _err(
                where,
                f"{name} can be swept only with [joint] elastic_contact = true "
                "(rigid contact fixes the height and its rate)",
            )
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise _err(where, f"parameter(s) {sorted(dup)} swept twice")
    idx = np.indices([b[1].shape[0] for b in blocks]).reshape(len(blocks), -1)
    cases = np.concatenate([b[1][i] for b, i in zip(blocks, idx)], axis=1)
    if sweep_kind == "vehicle":
        _vehicle.check_values(names, cases, where)
    pure_grid = not random and "table" not in sweep

    outputs = raw.get("output", {})
    if not isinstance(outputs, dict):
        raise _err(where, "output must be an [output] table")
    for key in outputs:
        if key not in OUTPUT_KEYS:
            raise _err(where, f"unknown key {key!r} in [output]; allowed: {', '.join(OUTPUT_KEYS)}")
    out = {**OUTPUT_KEYS, **outputs}
    catalogue = _vehicle.METRICS if sweep_kind == "vehicle" else METRICS
    if "metrics" not in outputs or out["metrics"] == "all":
        out["metrics"] = list(catalogue)
    metrics = out["metrics"]
    if sweep_kind == "vehicle" and out["trajectories"]:
        raise _err(
            where,
            "[output] trajectories: a vehicle sweep stores metrics only (simulate single cases "
            "with jaxwheel simulate for their trajectories)",
        )
    for key, value, allowed_names in (
        ("metrics", metrics, catalogue),
        ("trajectories", out["trajectories"], VARIABLES),
    ):
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise _err(where, f"[output] {key} = {value!r}: must be a list of names")
        for v in value:
            if v not in allowed_names:
                raise _err(where, f"[output] {key}: unknown name {v!r}; allowed: {', '.join(allowed_names)}")
    if "status" not in metrics:  # the status is always kept: it says which results mean anything
        metrics = ["status"] + list(metrics)
    for key in ("directory", "name"):
        if not isinstance(out[key], str) or not out[key]:
            raise _err(where, f"[output] {key} = {out[key]!r}: must be a non-empty string")
    return SweepSpec(
        base=base,
        names=names,
        cases=cases,
        grid_axes=tuple(grid_axes) if pure_grid else (),
        metrics=tuple(dict.fromkeys(metrics)),
        trajectories=tuple(dict.fromkeys(out["trajectories"])),
        chunk_size=chunk_size,
        batch_size=batch_size,
        sort=opts["sort"],
        output_directory=Path(out["directory"]),
        output_name=out["name"],
        source=text,
        where=where,
        kind=sweep_kind,
        base_tables=base_tables,
        base_dir=Path(base_dir),
    )


def load_sweep(path: str | Path, overrides: dict | None = None) -> SweepSpec:
    """Read and validate a sweep TOML file (relative table files resolve beside it); `overrides` as
    `parse_sweep`'s."""
    path = Path(path)
    return parse_sweep(toml.read(path, "sweep config"), str(path), path.parent, overrides)

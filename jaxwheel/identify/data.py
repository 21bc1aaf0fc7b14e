"""Measured runs: time series of observable signals read from CSV, Parquet or NetCDF.

A file holds a time column (`time`, or `t`) and any subset of the signals in
`jaxwheel.identify.signals.SIGNALS` (the spec's names; vector components as
`v_0_x`, `v_0_y`, `v_0_z`, ...). Missing samples are NaN (an empty CSV cell,
`nan`, `NA`, a Parquet null): they are masked in the loss. A NetCDF file may be
a trajectory written by `jaxwheel simulate` (vectors with a `component` dimension).

Errors name the file, the column and the row. CSV rows are counted from 1 = the
header line, so they match a text editor's line numbers; Parquet and NetCDF have
no header line and count from 1 = the first sample.
"""

import csv
import dataclasses
from pathlib import Path

import numpy as np

from ..torque import AbstractTorque
from .signals import SIGNALS, VECTOR_SIGNALS, VEHICLE_SIGNALS, components

TIME_COLUMNS = ("time", "t")
MISSING = {"", "nan", "NaN", "NAN", "NA", "na", "null", "None"}
"""The cell texts of a missing sample (read as NaN)."""


@dataclasses.dataclass(frozen=True)
class Measurements:
    """Time series of one measured run."""

    times: np.ndarray
    """Sample times, strictly increasing [s]."""
    signals: dict
    """{signal name: values (same length as times), NaN where missing}."""
    source: str = "<memory>"
    """Where the data came from (for messages)."""

    def __post_init__(self):
        t = np.asarray(self.times, float)
        if t.ndim != 1 or t.size < 2:
            raise ValueError(f"{self.source}: need at least 2 samples, got {t.size}")
        for name, v in self.signals.items():
            if name not in SIGNALS:
                raise ValueError(f"{self.source}: unknown signal {name!r}; known: {', '.join(SIGNALS)}")
            if np.shape(v) != t.shape:
                raise ValueError(f"{self.source}: signal {name!r} has {np.size(v)} samples, time has {t.size}")


@dataclasses.dataclass(frozen=True)
class Run:
    """One manoeuvre to fit: its data, initial state, torque, signals, weights and window."""

    name: str
    data: Measurements
    initial: dict
    """Keyword arguments of `jaxwheel.initial_state` (x, z, angles, der_angles, vx, vz)."""
    tau: AbstractTorque | None
    """The applied axle torque of this run (constant or piecewise linear); None for a vehicle run."""
    signals: tuple[str, ...]
    """The signals in the loss."""
    weights: dict = dataclasses.field(default_factory=dict)
    """{signal: weight}; a signal without one gets 1 / sigma^2 when `sigma` names it,
    else 1 / variance of its measured samples in the window."""
    sigma: dict = dataclasses.field(default_factory=dict)
    """{signal: known noise standard deviation} (sets the weight and the covariance scale)."""
    window: tuple[float, float] | None = None
    """(t0, t1): only samples with t0 <= t <= t1 enter the loss (default: all)."""
    t_initial: float = 0.0
    """Time of the initial state [s]; the simulation starts there."""
    vehicle: object = None
    """A vehicle run's car (`jaxwheel.vehicle.Vehicle`: chassis, tires, road, steering, drive and
    brake inputs); `initial` then holds `vehicle_initial_state`'s keywords (x, z, heading, speed, t0).
    None for a wheel run."""

    def __post_init__(self):
        where = f"run {self.name!r} ({self.data.source})"
        kind = "vehicle" if self.vehicle is not None else "wheel"
        wrong = [s for s in self.signals if (s in VEHICLE_SIGNALS) != (self.vehicle is not None)]
        if wrong:
            raise ValueError(
                f"{where}: signals {wrong} are not signals of a {kind} run (a {kind} run fits "
                f"{', '.join(VEHICLE_SIGNALS) if self.vehicle is not None else 'the wheel signals of jaxwheel.identify.signals.WHEEL_SIGNALS'})"
            )
        missing = [s for s in self.signals if s not in self.data.signals]
        if missing:
            raise ValueError(f"{where}: signals {missing} are not in the data (it has {sorted(self.data.signals)})")
        if not self.signals:
            raise ValueError(f"{where}: no signals to fit")
        for key in list(self.weights) + list(self.sigma):
            if key not in self.signals:
                raise ValueError(
                    f"{where}: weight/sigma for {key!r}, which is not among the fitted signals {list(self.signals)}"
                )
        for d, label in ((self.weights, "weight"), (self.sigma, "sigma")):
            for k, v in d.items():
                if not (np.isfinite(v) and v > 0):
                    raise ValueError(f"{where}: {label} of {k!r} = {v!r}: must be > 0")
        t = self.sample_times()
        if t.size < 1:
            raise ValueError(f"{where}: no samples in the window {self.window} after t_initial = {self.t_initial}")

    def in_window(self) -> np.ndarray:
        t = np.asarray(self.data.times)
        keep = t >= self.t_initial
        if self.window is not None:
            keep &= (t >= self.window[0]) & (t <= self.window[1])
        return keep

    def sample_times(self) -> np.ndarray:
        return np.asarray(self.data.times)[self.in_window()]

    def values(self, signal: str) -> np.ndarray:
        return np.asarray(self.data.signals[signal], float)[self.in_window()]

    def weight(self, signal: str) -> float:
        if signal in self.weights:
            return float(self.weights[signal])
        if signal in self.sigma:
            return 1.0 / float(self.sigma[signal]) ** 2
        v = self.values(signal)
        var = float(np.nanvar(v)) if np.isfinite(v).sum() > 1 else 0.0
        if not var > 0:
            raise ValueError(
                f"run {self.name!r} ({self.data.source}): signal {signal!r} is constant in the window, "
                "so its default inverse-variance weight is undefined: set weights or sigma for it"
            )
        return 1.0 / var


def _check_time(path, t, rows):
    if np.any(~np.isfinite(t)):
        i = int(np.flatnonzero(~np.isfinite(t))[0])
        raise ValueError(f"{path}: row {rows[i]}, column 'time': missing time value")
    bad = np.flatnonzero(np.diff(t) <= 0)
    if bad.size:
        i = int(bad[0]) + 1
        raise ValueError(
            f"{path}: row {rows[i]}, column 'time': {float(t[i])!r} does not increase (previous {float(t[i - 1])!r})"
        )


def read_csv_table(path: str | Path, what: str = "data file", check_header=None):
    """(header, values (rows, columns), row numbers) of a CSV file with a header row: missing cells
    (`MISSING`) are NaN, rows are counted from 1 = the header (a text editor's line numbers), blank
    lines are skipped. `check_header(header)` runs before the rows are read; `what` names the file
    in messages. What `read_csv` and `jaxwheel.identify.curves.read_slip_curve` share."""
    path = Path(path)
    try:
        with path.open(newline="") as fh:
            rows = list(csv.reader(fh))
    except OSError as e:
        raise ValueError(f"{path}: cannot read {what}: {e.strerror}") from None
    except (UnicodeDecodeError, csv.Error) as e:
        raise ValueError(f"{path}: not a CSV text file: {e}") from None
    if not rows:
        raise ValueError(f"{path}: empty file")
    header = [h.strip() for h in rows[0]]
    if check_header is not None:
        check_header(header)
    body, numbers = [], []
    for i, r in enumerate(rows[1:], start=2):
        if not r or all(not c.strip() for c in r):
            continue
        if len(r) != len(header):
            raise ValueError(f"{path}: row {i}: {len(r)} fields, the header has {len(header)}")
        body.append(i)
        numbers.append([_to_float(c, path, i, header[j]) for j, c in enumerate(r)])
    if len(body) < 2:
        raise ValueError(f"{path}: need at least 2 data rows, found {len(body)}")
    return header, np.array(numbers, float), body


def _to_float(text: str, path, row: int, column: str) -> float:
    s = text.strip()
    if s in MISSING:
        return np.nan
    try:
        return float(s)
    except ValueError:
        raise ValueError(f"{path}: row {row}, column {column!r}: {text!r} is not a number") from None


def read_csv(path: str | Path) -> Measurements:
    """Read a CSV file with a header row (rows are counted from 1 = the header)."""
    header, numbers, rows = read_csv_table(path, check_header=lambda h: _check_header(path, h, "row 1"))
    return _measurements(path, header, numbers, rows)


def _check_header(path, header, at=None):
    """One time column, known signal names, no repeats; `at` names the header row (CSV)."""
    row = f"{at}, " if at else ""
    lead = f"{at}: " if at else ""
    tcols = [h for h in header if h in TIME_COLUMNS]
    if len(tcols) != 1:
        raise ValueError(
            f"{path}: {lead}need exactly one time column ('time' or 't'), "
            f"{'header is' if at else 'columns are'} {header}"
        )
    for h in header:
        if h not in TIME_COLUMNS and h not in SIGNALS:
            raise ValueError(f"{path}: {row}column {h!r}: unknown signal; known: {', '.join(SIGNALS)}")
    if len(set(header)) != len(header):
        raise ValueError(f"{path}: {lead}repeated column names in {header}")


def _measurements(path, header, a, rows) -> Measurements:
    """Measurements from a (samples, columns) float array; `rows` numbers the samples for messages."""
    ti = next(j for j, h in enumerate(header) if h in TIME_COLUMNS)
    _check_time(path, a[:, ti], rows)
    return Measurements(a[:, ti], {h: a[:, j] for j, h in enumerate(header) if j != ti}, str(path))


def read_parquet(path: str | Path) -> Measurements:
    """Read a Parquet file: a time column and one column per signal (rows counted from 1 = the
    first sample). Numeric columns of any width are taken as they are, nulls and NaN as missing;
    text columns are parsed like CSV cells; a vector signal (`v_0`, ...) may be one list column of
    3 components per row. Other types (bool, timestamps, ...) are errors naming the column."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    path = Path(path)
    try:
        table = pq.read_table(path)
    except (OSError, pa.ArrowException) as e:
        raise ValueError(f"{path}: cannot read Parquet data file: {e}") from None
    n = table.num_rows
    numeric = lambda t: pa.types.is_integer(t) or pa.types.is_floating(t) or pa.types.is_decimal(t)
    listed = lambda t: pa.types.is_list(t) or pa.types.is_large_list(t) or pa.types.is_fixed_size_list(t)
    header, columns = [], []
    for h, col in zip(map(str, table.column_names), table.columns):
        kind = col.type
        if numeric(kind):
            values = [col.cast(pa.float64()).to_numpy(zero_copy_only=False)]
        elif pa.types.is_duration(kind) and h in TIME_COLUMNS:
            scale = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}[kind.unit]
            values = [col.cast(pa.int64()).cast(pa.float64()).to_numpy(zero_copy_only=False) * scale]
        elif pa.types.is_string(kind) or pa.types.is_large_string(kind):
            values = [
                np.array(
                    [np.nan if v is None else _to_float(v, path, i, h) for i, v in enumerate(col.to_pylist(), 1)], float
                )
            ]
        elif listed(kind) and h in VECTOR_SIGNALS and numeric(kind.value_type):
            vec = np.full((n, 3), np.nan)
            for i, v in enumerate(col.to_pylist(), 1):
                if v is None:
                    continue
                if len(v) != 3:
                    raise ValueError(f"{path}: row {i}, column {h!r}: {len(v)} components, a vector has 3")
                vec[i - 1] = [np.nan if x is None else float(x) for x in v]
            values = list(vec.T)
            h = [f"{h}_{c}" for c in components(h)]
        else:
            raise ValueError(f"{path}: column {h!r}: type {kind} is not numeric")
        header += h if isinstance(h, list) else [h]
        columns += values
    _check_header(path, header)
    if n < 2:
        raise ValueError(f"{path}: need at least 2 data rows, found {n}")
    return _measurements(path, header, np.stack(columns, axis=1), list(range(1, n + 1)))


def read_netcdf(path: str | Path) -> Measurements:
    """Read a NetCDF file: a `time` coordinate and signal variables along it."""
    import xarray as xr

    path = Path(path)
    try:
        ds = xr.open_dataset(path, engine="h5netcdf").load()
    except (OSError, ValueError) as e:
        raise ValueError(f"{path}: cannot read NetCDF data file: {e}") from None
    if "time" not in ds.variables:
        raise ValueError(f"{path}: no 'time' coordinate")
    t = np.asarray(ds["time"].values, float)
    _check_time(path, t, list(range(1, len(t) + 1)))
    signals = {}
    for name, da in ds.data_vars.items():
        if da.dims == ("time",) and name in SIGNALS:
            signals[name] = np.asarray(da.values, float)
        elif name in VECTOR_SIGNALS and da.dims and da.dims[0] == "time" and da.ndim == 2 and da.shape[1] == 3:
            for k, c in enumerate(components(name)):
                signals[f"{name}_{c}"] = np.asarray(da.values[:, k], float)
    if not signals:
        raise ValueError(f"{path}: no signal variables along 'time' (known: {', '.join(SIGNALS)})")
    return Measurements(t, signals, str(path))


def read_measurements(path: str | Path) -> Measurements:
    """CSV (.csv, .txt), Parquet (.parquet, .pq) or NetCDF (.nc, .nc4, .h5, .netcdf) by suffix."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix in (".csv", ".txt"):
        return read_csv(path)
    if suffix in (".nc", ".h5", ".netcdf", ".nc4"):
        return read_netcdf(path)
    if suffix in (".parquet", ".pq"):
        return read_parquet(path)
    raise ValueError(f"{path}: unknown data format {suffix!r}: use .csv, .parquet or .nc")


def write_csv(path: str | Path, times, signals: dict, *, digits: int = 10) -> Path:
    """Write a measurement CSV (NaN as empty cells)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    names = list(signals)
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["time"] + names)
        for i, t in enumerate(np.asarray(times, float)):
            row = [repr(float(t))]
            for n in names:
                v = float(np.asarray(signals[n])[i])
                row.append("" if np.isnan(v) else f"{v:.{digits}g}")
            w.writerow(row)
    return path

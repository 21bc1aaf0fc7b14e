"""Steady-state slip curves: force against slip at fixed load and wheel speed, as tire rigs measure them.

A table (CSV, one row per operating point, no time column) holds

- the slip: `v_slip_long` (longitudinal slip velocity of the contact point, m/s, signed), or
  `slip_ratio` together with `v_0_x` (the wheel centre's speed along its heading, m/s), where
  v_slip_long = slip_ratio * v_0_x (jaxwheel's `slip_ratio` output);
- `w_roll`: the wheel's rolling rate (rad/s; only |w_roll| enters);
- `f_n`: the normal force (N);
- the measured friction: `f_long` (N) and/or `mu` = f_long / f_n.

The model is the SlipWheelJoint's friction law in steady state with no lateral slip, as
`jaxwheel.contact.tire_force` evaluates it:

    v_slip    = |v_slip_long| + v_small
    vAdhesion = max(vAdhesion_min, sAdhesion * radius * |w_roll|)
    vSlide    = max(vSlide_min,    sSlide    * radius * |w_roll|)
    f_long    = f_n * limit_S_triple(vAdhesion, vSlide, mu_A, mu_S, v_slip) * v_slip_long / v_slip

so f_long (and mu) carry the sign of v_slip_long, like the simulator's `f_long` output. No ODE is
solved: the residuals are closed-form, cheap and exact. Because the thresholds scale with the
rolling speed, tables at several wheel speeds separate sAdhesion and sSlide from vAdhesion_min and
vSlide_min, which a single speed cannot.
"""

import csv
import dataclasses
from pathlib import Path

import jax.numpy as jnp
import numpy as np

from ..friction import limit_S_triple
from .data import read_csv_table

SLIP_COLUMNS = ("v_slip_long", "slip_ratio")
MEASURED = ("f_long", "mu")
"""Signals a slip-curve table may fit."""
COLUMNS = SLIP_COLUMNS + ("v_0_x", "w_roll", "f_n") + MEASURED


@dataclasses.dataclass(frozen=True)
class SlipCurve:
    """One steady-state table: operating points and the measured friction at each."""

    name: str
    v_slip_long: np.ndarray
    """Longitudinal slip velocity per row [m/s]."""
    w_roll: np.ndarray
    """Rolling rate per row [rad/s]."""
    f_n: np.ndarray
    """Normal force per row [N], > 0."""
    values: dict
    """{'f_long' or 'mu': measured values per row (NaN where missing)}."""
    signals: tuple = ()
    """The measured columns in the loss (default: every one in `values`)."""
    weights: dict = dataclasses.field(default_factory=dict)
    """{signal: weight}; default 1 / sigma^2 when `sigma` names it, else 1 / variance of its values."""
    sigma: dict = dataclasses.field(default_factory=dict)
    source: str = "<memory>"

    def __post_init__(self):
        where = f"slip curve {self.name!r} ({self.source})"
        n = np.size(self.v_slip_long)
        for label in ("w_roll", "f_n"):
            if np.shape(getattr(self, label)) != (n,):
                raise ValueError(f"{where}: {label} has {np.size(getattr(self, label))} rows, v_slip_long has {n}")
        if not self.signals:
            object.__setattr__(self, "signals", tuple(self.values))
        object.__setattr__(self, "signals", tuple(self.signals))
        for s in self.signals:
            if s not in MEASURED:
                raise ValueError(f"{where}: signal {s!r}: a slip curve fits {' or '.join(MEASURED)}")
            if s not in self.values:
                raise ValueError(f"{where}: signal {s!r} is not in the table (it has {', '.join(self.values)})")
        for d, label in ((self.weights, "weight"), (self.sigma, "sigma")):
            for k, v in d.items():
                if k not in self.signals:
                    raise ValueError(
                        f"{where}: {label} for {k!r}, which is not among the fitted signals {list(self.signals)}"
                    )
                if not (np.isfinite(v) and v > 0):
                    raise ValueError(f"{where}: {label} of {k!r} = {v!r}: must be > 0")
        if not np.all(np.isfinite(self.v_slip_long) & np.isfinite(self.w_roll) & np.isfinite(self.f_n)):
            raise ValueError(f"{where}: the operating point (slip, w_roll, f_n) must be given in every row")
        if np.any(np.asarray(self.f_n) <= 0):
            row = int(np.flatnonzero(np.asarray(self.f_n) <= 0)[0])
            raise ValueError(f"{where}: f_n = {float(self.f_n[row])!r} in data row {row + 1}: must be > 0")

    def weight(self, signal: str) -> float:
        if signal in self.weights:
            return float(self.weights[signal])
        if signal in self.sigma:
            return 1.0 / float(self.sigma[signal]) ** 2
        v = np.asarray(self.values[signal], float)
        var = float(np.nanvar(v)) if np.isfinite(v).sum() > 1 else 0.0
        if not var > 0:
            raise ValueError(
                f"slip curve {self.name!r} ({self.source}): {signal!r} is constant, so its default "
                "inverse-variance weight is undefined: set weights or sigma for it"
            )
        return 1.0 / var


def read_slip_curve(path: str | Path, *, name: str | None = None, signals=None, weights=None, sigma=None) -> SlipCurve:
    """Read a slip-curve CSV (header row; rows counted from 1 = the header, like `data.read_csv`)."""
    path = Path(path)

    def check_header(header):
        for h in header:
            if h not in COLUMNS:
                raise ValueError(f"{path}: row 1, column {h!r}: unknown slip-curve column; known: {', '.join(COLUMNS)}")
        if len(set(header)) != len(header):
            raise ValueError(f"{path}: row 1: repeated column names in {header}")
        slip = [h for h in header if h in SLIP_COLUMNS]
        if len(slip) != 1:
            raise ValueError(
                f"{path}: row 1: need exactly one slip column (v_slip_long, or slip_ratio with v_0_x), "
                f"header is {header}"
            )
        need = ["w_roll", "f_n"] + (["v_0_x"] if slip[0] == "slip_ratio" else [])
        missing = [h for h in need if h not in header]
        if missing:
            raise ValueError(f"{path}: row 1: missing column(s) {', '.join(missing)} (header is {header})")
        if not any(h in MEASURED for h in header):
            raise ValueError(f"{path}: row 1: no measured column ({' or '.join(MEASURED)}), header is {header}")

    header, numbers, rows = read_csv_table(path, "slip-curve file", check_header)
    for j, h in enumerate(header):
        if h in MEASURED:
            continue
        bad = np.flatnonzero(np.isnan(numbers[:, j]) if h != "f_n" else ~(numbers[:, j] > 0))
        if bad.size:
            i = int(bad[0])
            if np.isnan(numbers[i, j]):
                raise ValueError(
                    f"{path}: row {rows[i]}, column {h!r}: missing value (only {' and '.join(MEASURED)} may be missing)"
                )
            raise ValueError(f"{path}: row {rows[i]}, column 'f_n': {float(numbers[i, j])!r} must be > 0")
    a = dict(zip(header, numbers.T))
    v = a["v_slip_long"] if "v_slip_long" in a else a["slip_ratio"] * a["v_0_x"]
    return SlipCurve(
        name=name or path.stem,
        v_slip_long=v,
        w_roll=a["w_roll"],
        f_n=a["f_n"],
        values={h: a[h] for h in header if h in MEASURED},
        signals=tuple(signals or ()),
        weights=dict(weights or {}),
        sigma=dict(sigma or {}),
        source=str(path),
    )


def write_slip_curve(path: str | Path, v_slip_long, w_roll, f_n, values: dict, *, digits: int = 10) -> Path:
    """Write a slip-curve CSV (NaN as empty cells)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    cols = {"v_slip_long": v_slip_long, "w_roll": w_roll, "f_n": f_n, **values}
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(list(cols))
        for row in zip(*(np.asarray(c, float) for c in cols.values())):
            w.writerow(["" if np.isnan(x) else f"{x:.{digits}g}" for x in row])
    return path


def steady_f_long(joint: dict, v_slip_long, w_roll, f_n):
    """f_long of the steady-state friction law (module docstring) for joint values {name: value}
    (mu_A, mu_S, sAdhesion, sSlide, vAdhesion_min, vSlide_min, radius, v_small); traceable."""
    rolling = jnp.abs(joint["radius"] * w_roll)
    vA = jnp.maximum(joint["vAdhesion_min"], joint["sAdhesion"] * rolling)
    vS = jnp.maximum(joint["vSlide_min"], joint["sSlide"] * rolling)
    v_slip = jnp.abs(v_slip_long) + joint["v_small"]
    return f_n * limit_S_triple(vA, vS, joint["mu_A"], joint["mu_S"], v_slip) * v_slip_long / v_slip

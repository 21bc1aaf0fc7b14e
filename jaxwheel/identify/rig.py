"""Tire-rig tables: forces against slip ratio and slip angle at given loads and cambers, for any slip law.

A rig table (CSV, one row per operating point) has the columns

- `slip_ratio` [1] and `slip_angle` [rad] (TYDEX signs: slip_ratio > 0 when driving, and for the Magic
  Formula Fy < 0 at slip_angle > 0 when PKY1 < 0), `f_n` [N] (> 0), and optionally `camber` [rad] and
  `pressure` [Pa] (the row's inflation pressure, the Magic Formula's INFLPRES; a law with pressure terms,
  MF 6.1/6.2, is needed; an empty cell or no column: the law's own INFLPRES);
- the measured forces `f_long` (Fx) and/or `f_lat` (Fy) [N] on the tire, along its heading and its
  left, and/or its aligning moment `Mz` [N m] (TYDEX/ISO, about the contact normal; a law with moments)
  (an empty cell: not measured there).

It is a run kind of the one fitting engine (`jaxwheel.identify.problem.Problem`'s steady-state entries,
beside the triple-S slip curves of `jaxwheel.identify.curves`): every row is the contact kinematics at the
rig speed `RIG_SPEED` (v_long = V, v_slip_long = -slip_ratio V, v_slip_lat = V tan(slip_angle), rolling
speed V (1 + slip_ratio)), and the model is the wheel's slip law evaluated there (`AbstractSlipLaw.response`),
so any law is fitted from a rig table, with the global phase, continuation, standard errors, the
identifiability report and the posterior of every fit. The residuals are (model - measured) * sqrt(w)
per force, w = weight / sigma^2 (sigma given, or the signal's standard deviation over the table).
"""

import csv
import dataclasses
from pathlib import Path

import numpy as np

from .data import read_csv_table

SIGNALS = ("f_long", "f_lat", "Mz")
"""What a rig table may measure: Fx and Fy [N], and the aligning moment Mz [N m]."""
COLUMNS = ("slip_ratio", "slip_angle", "f_n", "camber", "pressure") + SIGNALS
RIG_SPEED = 10.0
"""The wheel-centre speed [m/s] at which a rig row's slip ratio and slip angle become contact kinematics
(the Magic Formula's forces depend on the ratios alone above its VXLOW)."""


@dataclasses.dataclass(frozen=True)
class RigTable:
    """One rig table: operating points and the measured forces."""

    name: str
    slip_ratio: np.ndarray
    """Slip ratio per row [1]."""
    slip_angle: np.ndarray
    """Slip angle per row [rad]."""
    f_n: np.ndarray
    """Normal load per row [N]."""
    camber: np.ndarray
    """Inclination angle per row [rad]."""
    values: dict
    """{'f_long' | 'f_lat' | 'Mz': measured force [N] or moment [N m] per row (NaN: not measured)}."""
    signals: tuple = ("f_long", "f_lat")
    """The measured forces (and moment) in the loss."""
    sigma: dict = dataclasses.field(default_factory=dict)
    """{signal: noise standard deviation [N]} (default: the signal's standard deviation)."""
    weight_factor: float = 1.0
    """The table's weight in the loss (`weight` in [[runs]])."""
    source: str = "<memory>"
    pressure: np.ndarray | None = None
    """Inflation pressure per row [Pa] (NaN: the law's INFLPRES); None: no pressure column."""

    def weight(self, signal: str) -> float:
        """The residual weight of a force: weight_factor / sigma^2 [1/N^2]."""
        v = np.asarray(self.values[signal], float)
        sd = self.sigma.get(signal) or float(np.std(v[np.isfinite(v)]))
        if not sd > 0:
            raise ValueError(
                f"rig table {self.name!r} ({self.source}): {signal!r} is constant, so its default "
                "weight (1 / its variance) is undefined: give sigma for it"
            )
        return self.weight_factor / sd**2

    def kinematics(self) -> dict:
        """The contact kinematics of every row at `RIG_SPEED` (the inverse of the TYDEX slip definitions)."""
        k, a = np.asarray(self.slip_ratio, float), np.asarray(self.slip_angle, float)
        V = RIG_SPEED
        return {
            "v_slip_long": -k * V,
            "v_slip_lat": V * np.tan(a),
            "v_roll": V * (1.0 + k),
            "v_long": np.full(k.shape, V),
            "f_n": np.asarray(self.f_n, float),
            "camber": np.asarray(self.camber, float),
        }


def read_rig_table(path, name: str = "", signals=None, sigma=None, weight: float = 1.0) -> RigTable:
    """A rig table from a CSV file (errors name the file, the row and the column)."""
    path = Path(path)

    def check_header(header):
        unknown = [h for h in header if h not in COLUMNS]
        if unknown:
            raise ValueError(f"{path}: unknown column(s) {', '.join(unknown)}; a rig table has {', '.join(COLUMNS)}")
        for need in ("slip_ratio", "slip_angle", "f_n"):
            if need not in header:
                raise ValueError(f"{path}: no {need} column (a rig table has {', '.join(COLUMNS)})")
        if not any(s in header for s in SIGNALS):
            raise ValueError(f"{path}: no measured force: the table needs f_long, f_lat and/or Mz")

    header, data, rows = read_csv_table(path, "the rig table", check_header)
    col = {h: data[:, i] for i, h in enumerate(header)}
    for h in ("slip_ratio", "slip_angle", "f_n"):
        bad = ~np.isfinite(col[h])
        if bad.any():
            raise ValueError(f"{path}: row {rows[int(np.argmax(bad))]}: {h} is missing")
    if np.any(col["f_n"] <= 0):
        raise ValueError(f"{path}: row {rows[int(np.argmax(col['f_n'] <= 0))]}: f_n must be > 0")
    present = tuple(s for s in SIGNALS if s in col)
    signals = tuple(signals or present)
    for s in signals:
        if s not in present:
            raise ValueError(f"{path}: signal {s!r} is not a column (the table has {', '.join(present)})")
    camber = col.get("camber", np.zeros_like(col["f_n"]))
    pressure = col.get("pressure")
    if pressure is not None and np.any(pressure[np.isfinite(pressure)] <= 0):
        bad = np.isfinite(pressure) & (pressure <= 0)
        raise ValueError(f"{path}: row {rows[int(np.argmax(bad))]}: pressure must be > 0 [Pa]")
    return RigTable(
        name or path.stem,
        col["slip_ratio"],
        col["slip_angle"],
        col["f_n"],
        np.nan_to_num(camber),
        {s: col[s] for s in present},
        signals,
        dict(sigma or {}),
        float(weight),
        str(path),
        pressure,
    )


def synthetic_rig(law, loads, slip_ratios, slip_angles, noise: float = 0.0, seed: int = 0) -> RigTable:
    """The rig table of a Magic Formula `law`: an Fx-slip-ratio sweep (slip angle 0) and an Fy-slip-angle
    sweep (slip ratio 0) at each load, with Gaussian noise of standard deviation `noise` * FNOMIN added to
    every force. The forces are the law's closed form (`MagicFormula.forces`), not the engine's route."""
    import jax

    loads, k, a = (np.asarray(v, float) for v in (loads, slip_ratios, slip_angles))
    kappa = np.concatenate([np.concatenate([k, np.zeros_like(a)]) for _ in loads])
    alpha = np.concatenate([np.concatenate([np.zeros_like(k), a]) for _ in loads])
    fz = np.concatenate([np.full(k.size + a.size, fz) for fz in loads])
    fx, fy = (np.asarray(f) for f in jax.jit(lambda m, *x: m.forces(*x))(law, kappa, alpha, fz))
    is_x = np.concatenate([np.concatenate([np.ones(k.size, bool), np.zeros(a.size, bool)]) for _ in loads])
    rng = np.random.default_rng(seed)
    sd = noise * float(law.FNOMIN)
    f_long = np.where(is_x, fx + sd * rng.standard_normal(fx.size), np.nan)
    f_lat = np.where(is_x, np.nan, fy + sd * rng.standard_normal(fy.size))
    sigma = {"f_long": sd, "f_lat": sd} if noise > 0 else {}
    return RigTable(
        "synthetic", kappa, alpha, fz, np.zeros_like(fz), {"f_long": f_long, "f_lat": f_lat}, ("f_long", "f_lat"), sigma
    )


def write_rig_csv(table: RigTable, path) -> None:
    """Write a rig table as CSV (empty cells where a force is not measured; 17 significant digits); the
    camber and pressure columns where the table has them (a camber other than 0, a pressure column), and
    the measured columns it has."""
    cols = {"slip_ratio": table.slip_ratio, "slip_angle": table.slip_angle, "f_n": table.f_n}
    if np.any(np.asarray(table.camber) != 0):
        cols["camber"] = table.camber
    if table.pressure is not None:
        cols["pressure"] = table.pressure
    cols.update({s: table.values[s] for s in SIGNALS if s in table.values})
    with Path(path).open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(tuple(cols))
        for i in range(table.f_n.size):
            cells = [np.asarray(c, float)[i] for c in cols.values()]
            w.writerow(["" if not np.isfinite(c) else f"{c:.17g}" for c in cells])

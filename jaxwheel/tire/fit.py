"""Magic Formula coefficients from tire-rig tables: Fx against slip ratio and Fy against slip angle at several
loads, all tables and both forces in one weighted least-squares problem.

A rig table (CSV, one row per operating point) has the columns

- `slip_ratio` [1] and `slip_angle` [rad] (the TYDEX signs of `MagicFormula.slip`), `f_n` [N] (> 0),
  and optionally `camber` [rad];
- the measured forces `f_long` (Fx) and/or `f_lat` (Fy) [N] (an empty cell: not measured there).

The residuals are (model - measured) / sigma per signal (sigma given, or the signal's standard deviation
over the table) times the table's weight. Levenberg-Marquardt (optimistix) solves for the coefficients,
scaled by their starting values, so a 12-coefficient fit is a small, well-conditioned problem; the
covariance is s^2 (J^T J)^-1 at the optimum, with s^2 = 1 when the sigmas are the known noise and the
residual variance otherwise.
"""

import csv
import dataclasses
import functools
import time
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx

from ..identify.data import read_csv_table
from . import tir
from .magic_formula import MagicFormula

SIGNALS = ("f_long", "f_lat")
"""The forces a rig table may measure: Fx and Fy [N]."""
COLUMNS = ("slip_ratio", "slip_angle", "f_n", "camber") + SIGNALS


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
    """{'f_long' | 'f_lat': measured force per row [N] (NaN: not measured)}."""
    signals: tuple = SIGNALS
    """The measured forces in the loss."""
    sigma: dict = dataclasses.field(default_factory=dict)
    """{signal: noise standard deviation [N]} (default: the signal's standard deviation)."""
    weight: float = 1.0
    """The table's weight in the loss."""
    source: str = "<memory>"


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
            raise ValueError(f"{path}: no measured force: the table needs f_long and/or f_lat")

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
    )


def synthetic_rig(law: MagicFormula, loads, slip_ratios, slip_angles, noise: float = 0.0, seed: int = 0) -> RigTable:
    """The rig table of `law`: an Fx-slip-ratio sweep (slip angle 0) and an Fy-slip-angle sweep (slip ratio 0)
    at each load, with Gaussian noise of standard deviation `noise` * FNOMIN added to every force."""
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
        "synthetic", kappa, alpha, fz, np.zeros_like(fz), {"f_long": f_long, "f_lat": f_lat}, SIGNALS, sigma
    )


def write_rig_csv(table: RigTable, path) -> None:
    """Write a rig table as CSV (empty cells where a force is not measured; 17 significant digits)."""
    with Path(path).open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(("slip_ratio", "slip_angle", "f_n") + SIGNALS)
        for i in range(table.f_n.size):
            cells = [table.slip_ratio[i], table.slip_angle[i], table.f_n[i]] + [table.values[s][i] for s in SIGNALS]
            w.writerow(["" if not np.isfinite(c) else f"{c:.17g}" for c in cells])


@dataclasses.dataclass(frozen=True)
class RigFit:
    """The result of `fit_rig`."""

    names: tuple
    values: np.ndarray
    """Fitted coefficients, in the order of `names`."""
    se: np.ndarray
    """Their standard errors."""
    covariance: np.ndarray
    start: np.ndarray
    cost: float
    """Half the sum of squared weighted residuals at the optimum."""
    n_data: int
    steps: int
    converged: bool
    seconds: float
    """Wall time of the solve (compilation included on a cold cache)."""
    law: MagicFormula
    """The base law with the fitted coefficients."""

    def as_dict(self) -> dict:
        return {
            "parameters": {n: float(v) for n, v in zip(self.names, self.values)},
            "standard_errors": {n: float(v) for n, v in zip(self.names, self.se)},
            "start": {n: float(v) for n, v in zip(self.names, self.start)},
            "cost": self.cost,
            "n_data": self.n_data,
            "steps": self.steps,
            "converged": self.converged,
            "seconds": self.seconds,
        }


def _arrays(tables):
    """The stacked operating points, measurements and residual scales of every (table, signal)."""
    k, a, fz, g, meas, scale, which = [], [], [], [], [], [], []
    for t in tables:
        for s in t.signals:
            v = np.asarray(t.values[s], float)
            ok = np.isfinite(v)
            sd = t.sigma.get(s) or float(np.std(v[ok]))
            for dst, src in ((k, t.slip_ratio), (a, t.slip_angle), (fz, t.f_n), (g, t.camber)):
                dst.append(np.asarray(src, float)[ok])
            meas.append(v[ok])
            scale.append(np.full(int(ok.sum()), np.sqrt(t.weight) / sd))
            which.append(np.full(int(ok.sum()), SIGNALS.index(s)))
    return tuple(np.concatenate(x) for x in (k, a, fz, g, meas, scale, which))


def _residual(x, args):
    base, names, scale, (k, a, fz, g, meas, w, which) = args
    values = tuple(x[i] * scale[i] for i in range(len(names)))
    law = eqx.tree_at(lambda m: tuple(getattr(m, n) for n in names), base, values)
    fx, fy = law.forces(k, a, fz, g)
    return (jnp.where(which == 0, fx, fy) - meas) * w


@functools.partial(jax.jit, static_argnames=("names", "max_steps"))
def _solve(x0, base, scale, data, names, max_steps):
    """LM from x0 (scaled coefficients), and the residual and its Jacobian at the solution: one program."""
    args = (base, names, scale, data)
    solver = optx.LevenbergMarquardt(rtol=1e-12, atol=1e-12)
    sol = optx.least_squares(_residual, solver, x0, args, max_steps=max_steps, throw=False)
    r = _residual(sol.value, args)
    J = jax.jacfwd(_residual)(sol.value, args)
    return sol.value, r, J, sol.stats["num_steps"], sol.result == optx.RESULTS.successful


def fit_rig(
    base: MagicFormula, names, tables, start: dict | None = None, *, max_steps: int = 200, known_noise: bool = False
) -> RigFit:
    """Fit the coefficients `names` of `base` to rig tables (all at once); `start` overrides base's values.

    Compiled once per (names, max_steps, data size): a refit of new data or a new start reuses the program."""
    names = tuple(names)
    unknown = [n for n in names if n not in tir.SECTIONS]
    if unknown:
        raise ValueError(f"fit_rig: {', '.join(unknown)}: not Magic Formula coefficients")
    p0 = np.array([float((start or {}).get(n, np.asarray(getattr(base, n)))) for n in names])
    scale = np.where(p0 != 0, np.abs(p0), 1.0)
    data = tuple(jnp.asarray(x) for x in _arrays(tables))
    base = jax.tree_util.tree_map(jnp.asarray, base)
    t0 = time.perf_counter()
    x, r, J, steps, ok = _solve(jnp.asarray(p0 / scale), base, jnp.asarray(scale), data, names, max_steps)
    x, r, J = np.asarray(x), np.asarray(r), np.asarray(J) / scale
    seconds = time.perf_counter() - t0
    m, n = r.size, len(names)
    s2 = 1.0 if known_noise else float(r @ r) / max(m - n, 1)
    cov = s2 * np.linalg.inv(J.T @ J)
    values = x * scale
    law = eqx.tree_at(lambda m: tuple(getattr(m, nm) for nm in names), base, tuple(np.float64(v) for v in values))
    return RigFit(
        names, values, np.sqrt(np.diag(cov)), cov, p0, 0.5 * float(r @ r), m, int(steps), bool(ok), seconds, law
    )


@dataclasses.dataclass(frozen=True)
class RigFitConfig:
    """A parsed rig-fit config ([fit] law = "magic_formula")."""

    base: MagicFormula
    """The fixed coefficients ([tire]) and the default start."""
    names: tuple
    tables: list
    start: dict
    truth: dict
    steps: int
    known_noise: bool
    template: "tir.TirFile | None"
    """The [tire] tir file, the template of the written one."""
    output_directory: Path
    output_name: str
    description: str


def load_config(path) -> RigFitConfig:
    """Read a rig-fit config (checked first by `jaxwheel.config.schema`; data files beside the config)."""
    from ..config import schema
    from ..config.tire import tire_law

    path = Path(path)
    raw = schema.check(path, "fit").raw
    fit, tire = raw["fit"], raw.get("tire", {})
    where = str(path)
    base = tire_law({**tire, "law": fit["law"]}, where, path.parent)
    template = None
    if "tir" in tire:
        p = Path(tire["tir"])
        template = tir.read_tir(p if p.is_absolute() else path.parent / p)
    tables = []
    for i, run in enumerate(raw["runs"], 1):
        f = Path(run["file"])
        t = read_rig_table(
            f if f.is_absolute() else path.parent / f,
            run.get("name", f"rig{i}"),
            run.get("signals"),
            run.get("sigma"),
            run.get("weight", 1.0),
        )
        tables.append(t)
    out = raw.get("output", {})
    return RigFitConfig(
        base,
        tuple(fit["parameters"]),
        tables,
        dict(fit.get("start", {})),
        dict(raw.get("truth", {})),
        int(fit.get("steps", 200)),
        bool(fit.get("known_noise", False)),
        template,
        Path(out.get("directory", "out")),
        str(out.get("name", "fit")),
        str(raw.get("description", "")),
    )


def table(result: RigFit, truth: dict) -> str:
    """The fitted coefficients: start, value, standard error (and the truth and the error in SEs when known)."""
    head = f"  {'coefficient':<12}{'start':>14}{'fitted':>16}{'std error':>13}"
    if truth:
        head += f"{'truth':>14}{'(fit-truth)/se':>16}"
    lines = [head]
    for n, p0, v, se in zip(result.names, result.start, result.values, result.se):
        line = f"  {n:<12}{p0:>14.6g}{v:>16.8g}{se:>13.3g}"
        if n in truth:
            line += f"{truth[n]:>14.6g}{(v - truth[n]) / se:>16.2f}"
        lines.append(line)
    return "\n".join(lines)


def run_config(config_path, *, output_dir=None, stages=None) -> int:
    """`jaxwheel fit` of a rig-fit config: fit, print the table, write OUTDIR/NAME.tir and NAME.json."""
    import json

    from ..storage.atomic import atomic_path
    from .magic_formula import to_tir

    cfg = load_config(config_path)
    out_dir = Path(output_dir or cfg.output_directory)
    n_data = sum(int(np.isfinite(t.values[s]).sum()) for t in cfg.tables for s in t.signals)
    print(f"jaxwheel fit {config_path}", flush=True)
    if cfg.description:
        print(f"  {cfg.description}")
    print(
        f"  fitting {len(cfg.names)} Magic Formula coefficients ({', '.join(cfg.names)}) to {len(cfg.tables)} rig "
        f"table(s), {n_data} forces; Levenberg-Marquardt, at most {cfg.steps} iterations",
        flush=True,
    )
    if stages is not None:
        stages.done(f"loaded {config_path} and its data")
    result = fit_rig(cfg.base, cfg.names, cfg.tables, cfg.start, max_steps=cfg.steps, known_noise=cfg.known_noise)
    if stages is not None:
        stages.say(f"fit: {result.seconds:.2f} s (compilation included)")
    state = "converged" if result.converged else "NOT converged"
    print(f"  {state} in {result.steps} iterations; cost {result.cost:.6g}")
    print(table(result, cfg.truth))
    out_dir.mkdir(parents=True, exist_ok=True)
    tir_path, json_path = out_dir / f"{cfg.output_name}.tir", out_dir / f"{cfg.output_name}.json"
    with atomic_path(tir_path) as tmp:
        to_tir(result.law, tmp, template=cfg.template)
    doc = {
        "config": str(config_path),
        "law": "magic_formula",
        **result.as_dict(),
        "truth": cfg.truth,
        "tir": str(tir_path),
    }
    with atomic_path(json_path) as tmp:
        tmp.write_text(json.dumps(doc, indent=2) + "\n")
    print(f"  wrote {tir_path}\n  wrote {json_path}")
    return 0 if result.converged else 1

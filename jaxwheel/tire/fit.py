"""Magic Formula coefficients from tire-rig tables (Fx against slip ratio and Fy against slip angle at several
loads) and from a wheel's measured time series, all tables, runs and signals in one weighted least-squares
problem.

A rig table (CSV, one row per operating point) has the columns

- `slip_ratio` [1] and `slip_angle` [rad] (the TYDEX signs of `MagicFormula.slip`), `f_n` [N] (> 0),
  and optionally `camber` [rad];
- the measured forces `f_long` (Fx) and/or `f_lat` (Fy) [N] (an empty cell: not measured there).

A time-series run (`jaxwheel.identify.data.Run`: a data file of wheel signals, the initial state and the
applied torque) is simulated with the fitted law on the fixed elastic wheel; its residuals are those of a
wheel fit, (simulated - measured) * sqrt(w) per sample (w = 1 / sigma^2, given or from the signal's
variance), times the square root of the run's weight.

The residuals are (model - measured) / sigma per signal (sigma given, or the signal's standard deviation
over the table) times the table's weight. Levenberg-Marquardt (optimistix) solves for the coefficients,
scaled by their starting values, so a 12-coefficient fit is a small, well-conditioned problem; the
covariance is s^2 (J^T J)^-1 at the optimum, with s^2 = 1 when the sigmas are the known noise and the
residual variance otherwise.
"""

import csv
import dataclasses
import time
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx

from ..identify.data import read_csv_table
from . import tir
from ..state import WheelState, initial_state
from ..wheel import SlippingWheel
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
    k, a, fz, g, meas, scale, which = ([np.zeros(0)] for _ in range(7))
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


FAILED_RESIDUAL = 1e3
"""The residual of every sample of a run whose simulation fails (the solver's max_steps, an invalid state):
large, so Levenberg-Marquardt rejects the step that led there, and finite, so its Jacobian is."""


class SeriesRun(eqx.Module):
    """One measured time series of a wheel, ready to simulate with a trial law (`series_runs`)."""

    wheel: SlippingWheel
    """The fixed wheel with this run's torque (its law is replaced by the trial one)."""
    state0: WheelState
    """The run's initial state."""
    ts: jax.Array
    """Output times [s]: the initial time, then the run's sample times after it."""
    meas: jax.Array
    """(signals, samples) measured values (0 where not measured)."""
    sqrtw: jax.Array
    """(signals, samples) square roots of the residual weights [1/unit] (0 where not measured)."""
    signals: tuple = eqx.field(static=True)
    first: int = eqx.field(static=True)
    """1 when `ts` starts with the initial time before the first sample, else 0."""


def series_runs(wheel: SlippingWheel, runs, weights=None) -> tuple[SeriesRun, ...]:
    """The time-series runs (`jaxwheel.identify.data.Run`) of the fixed `wheel` (elastic contact, its law the
    base of the fit), each with its run weight (`weights`, default 1) folded into its residual weights."""
    if not runs:
        return ()
    if not wheel.joint.elastic_contact:
        raise ValueError("time-series fits of a load-sensitive slip law need an elastic wheel (elastic_contact=True)")
    out = []
    for r, weight in zip(runs, weights or [1.0] * len(runs)):
        t = r.sample_times()
        first = int(t[0] > r.t_initial)
        ts = np.concatenate([[r.t_initial], t]) if first else t
        meas = np.zeros((len(r.signals), t.size))
        sqrtw = np.zeros_like(meas)
        for j, s in enumerate(r.signals):
            v = r.values(s)
            ok = np.isfinite(v)
            meas[j, ok] = v[ok]
            sqrtw[j, ok] = np.sqrt(r.weight(s) * float(weight))
        w = eqx.tree_at(lambda m: m.tau, wheel, r.tau) if r.tau is not None else wheel
        state0 = initial_state(w, **r.initial)
        out.append(
            SeriesRun(w, state0, jnp.asarray(ts), jnp.asarray(meas), jnp.asarray(sqrtw), tuple(r.signals), first)
        )
    return tuple(out)


def _series_residual(law, run: SeriesRun, rtol: float, atol: float, max_steps: int):
    from ..identify.observe import observe

    wheel = eqx.tree_at(lambda w: w.joint.law, run.wheel, law)
    # forward mode: the fit's Jacobian is jacfwd (few coefficients, many samples)
    vals, ok = observe(
        wheel, run.state0, run.ts, run.signals, rtol=rtol, atol=atol, max_steps=max_steps, mode="forward"
    )
    r = (vals[:, run.first :] - run.meas) * run.sqrtw
    return jnp.where(ok & jnp.isfinite(r), r, FAILED_RESIDUAL * (run.sqrtw > 0)).ravel()


def _residual(x, args):
    base, names, scale, (k, a, fz, g, meas, w, which), series, tol = args
    values = tuple(x[i] * scale[i] for i in range(len(names)))
    law = eqx.tree_at(lambda m: tuple(getattr(m, n) for n in names), base, values)
    fx, fy = law.forces(k, a, fz, g)
    parts = [(jnp.where(which == 0, fx, fy) - meas) * w]
    parts += [_series_residual(law, run, *tol) for run in series]
    return jnp.concatenate(parts)


@eqx.filter_jit
def _solve(x0, base, scale, data, series, names, max_steps, tol):
    """LM from x0 (scaled coefficients), and the residual and its Jacobian at the solution: one program."""
    args = (base, names, scale, data, series, tol)
    solver = optx.LevenbergMarquardt(rtol=1e-12, atol=1e-12)
    # the Jacobian by forward mode, as the time-series runs' ForwardMode adjoint requires
    sol = optx.least_squares(_residual, solver, x0, args, max_steps=max_steps, throw=False, options={"jac": "fwd"})
    r = _residual(sol.value, args)
    J = jax.jacfwd(_residual)(sol.value, args)
    return sol.value, r, J, sol.stats["num_steps"], sol.result == optx.RESULTS.successful


def fit_rig(
    base: MagicFormula,
    names,
    tables,
    start: dict | None = None,
    *,
    series: tuple[SeriesRun, ...] = (),
    max_steps: int = 200,
    known_noise: bool = False,
    rtol: float = 1e-8,
    atol: float = 1e-8,
    solver_max_steps: int = 65536,
) -> RigFit:
    """Fit the coefficients `names` of `base` to rig tables and time-series runs (`series_runs`), all at once;
    `start` overrides base's values. `rtol`, `atol`, `solver_max_steps`: the runs' ODE solver settings.

    Compiled once per (names, max_steps, data size): a refit of new data or a new start reuses the program."""
    names = tuple(names)
    unknown = [n for n in names if n not in tir.SECTIONS]
    if unknown:
        raise ValueError(f"fit_rig: {', '.join(unknown)}: not Magic Formula coefficients")
    if not tables and not series:
        raise ValueError("fit_rig: no data: give rig tables, time-series runs or both")
    p0 = np.array([float((start or {}).get(n, np.asarray(getattr(base, n)))) for n in names])
    scale = np.where(p0 != 0, np.abs(p0), 1.0)
    data = tuple(jnp.asarray(x) for x in _arrays(tables))
    base = jax.tree_util.tree_map(jnp.asarray, base)
    tol = (float(rtol), float(atol), int(solver_max_steps))
    t0 = time.perf_counter()
    x, r, J, steps, ok = _solve(jnp.asarray(p0 / scale), base, jnp.asarray(scale), data, series, names, max_steps, tol)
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
    series: tuple
    """The time-series runs (`SeriesRun`), simulated on the fixed wheel of [joint], [body] and [world]."""
    solver: dict
    """The runs' ODE solver settings: rtol, atol, max_steps ([solver])."""
    output_directory: Path
    output_name: str
    description: str


def load_config(path, overrides: dict | None = None) -> RigFitConfig:
    """Read a rig-fit config (checked first by `jaxwheel.config.schema`; data files beside the config);
    `overrides` maps 'section.key' to values (the command line's --set)."""
    from ..config import schema
    from ..config.tire import tire_law

    path = Path(path)
    raw = schema.check(path, "fit", overrides).raw
    fit, tire = raw["fit"], raw.get("tire", {})
    where = str(path)
    base = tire_law({**tire, "law": fit["law"]}, where, path.parent)
    template = None
    if "tir" in tire:
        p = Path(tire["tir"])
        template = tir.read_tir(p if p.is_absolute() else path.parent / p)
    tables, runs, weights = [], [], []
    for i, run in enumerate(raw["runs"], 1):
        if run.get("kind") == "time_series":
            from ..config.fit import series_run

            runs.append(series_run(where, run.get("name", f"run{i}"), run, path.parent))
            weights.append(float(run.get("weight", 1.0)))
            continue
        f = Path(run["file"])
        t = read_rig_table(
            f if f.is_absolute() else path.parent / f,
            run.get("name", f"rig{i}"),
            run.get("signals"),
            run.get("sigma"),
            run.get("weight", 1.0),
        )
        tables.append(t)
    solver = {"rtol": 1e-8, "atol": 1e-8, "max_steps": 65536, **raw.get("solver", {})}
    series = ()
    if runs:
        from ..wheel import SlipWheelJoint, WheelBody

        try:
            joint = SlipWheelJoint(**{**raw.get("joint", {}), "law": base})
            wheel = SlippingWheel(joint, WheelBody(**raw.get("body", {})), **raw.get("world", {}))
            series = series_runs(wheel, runs, weights)
        except ValueError as e:
            raise ValueError(f"{where}: {e}") from None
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
        series,
        solver,
        Path(out.get("directory", "out")),
        str(out.get("name", "fit")),
        str(raw.get("description", "")),
    )


def stopped_short(steps: int, max_steps: int, config_path) -> list[str]:
    """What to try when a rig fit ends without converging (the command then exits 1)."""
    if steps >= max_steps:
        why = f"it used all {max_steps} iterations ([fit] steps)"
        tries = [
            f"more iterations: jaxwheel fit {config_path} --set fit.steps={2 * max_steps}",
            "starting values nearer the optimum ([fit.start], or [tire] tir = a closer .tir)",
        ]
    else:
        why = f"Levenberg-Marquardt stopped after {steps} of {max_steps} iterations without meeting its tolerance"
        tries = [
            "starting values nearer the optimum ([fit.start], or [tire] tir = a closer .tir)",
            "fewer coefficients in [fit] parameters (the data may not determine them all)",
        ]
    return [f"  not converged: {why}; the coefficients below are where it stopped", f"  try {tries[0]}; or {tries[1]}"]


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


def run_config(config_path, *, output_dir=None, stages=None, overrides: dict | None = None) -> int:
    """`jaxwheel fit` of a rig-fit config: fit, print the table, write OUTDIR/NAME.tir and NAME.json."""
    import json

    from ..storage.atomic import atomic_path
    from .magic_formula import to_tir

    cfg = load_config(config_path, overrides)
    out_dir = Path(output_dir or cfg.output_directory)
    n_data = sum(int(np.isfinite(t.values[s]).sum()) for t in cfg.tables for s in t.signals)
    n_samples = sum(int(np.count_nonzero(np.asarray(r.sqrtw))) for r in cfg.series)
    print(f"jaxwheel fit {config_path}", flush=True)
    if cfg.description:
        print(f"  {cfg.description}")
    if overrides:
        from ..config import toml

        print("  overrides       " + ", ".join(f"{k} = {toml.dumps_value(v)}" for k, v in overrides.items()))
    data = [f"{len(cfg.tables)} rig table(s), {n_data} forces"] if cfg.tables else []
    if cfg.series:
        data.append(f"{len(cfg.series)} time-series run(s), {n_samples} samples")
    print(
        f"  fitting {len(cfg.names)} Magic Formula coefficients ({', '.join(cfg.names)}) to {' and '.join(data)}; "
        f"Levenberg-Marquardt, at most {cfg.steps} iterations",
        flush=True,
    )
    if stages is not None:
        stages.done(f"loaded {config_path} and its data")
    result = fit_rig(
        cfg.base,
        cfg.names,
        cfg.tables,
        cfg.start,
        series=cfg.series,
        max_steps=cfg.steps,
        known_noise=cfg.known_noise,
        rtol=float(cfg.solver["rtol"]),
        atol=float(cfg.solver["atol"]),
        solver_max_steps=int(cfg.solver["max_steps"]),
    )
    if stages is not None:
        stages.say(f"fit: {result.seconds:.2f} s (compilation included)")
    state = "converged" if result.converged else "NOT converged"
    print(f"  {state} in {result.steps} iterations (at most {cfg.steps}); cost {result.cost:.6g}")
    if not result.converged:
        print("\n".join(stopped_short(result.steps, cfg.steps, config_path)))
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

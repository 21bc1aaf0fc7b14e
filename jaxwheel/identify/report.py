"""Running a fit config end to end: progress bar, table, JSON result and figures."""

import json
import time
from pathlib import Path

import numpy as np

from .config import FitConfig
from .fit import FitResult, fit_global
from .params import START_MARGIN
from .problem import Problem


class _Progress:
    """tqdm bar over the optimiser iterations, showing the best loss so far (called by the
    optimiser's Python loop after every iteration; it stops short of `steps` when the fit
    terminates early)."""

    def __init__(self, steps: int, enabled: bool = True):
        self.steps, self.enabled, self.bar, self.best, self.last = steps, enabled, None, np.inf, -1

    def __call__(self, k: int, loss: float):
        if not self.enabled:
            return
        if self.bar is None:
            from tqdm import tqdm

            self.bar = tqdm(total=self.steps, desc="fit", unit="it", leave=True)
        self.best = min(self.best, loss)
        if k > self.last:
            self.bar.update(k - self.last)
            self.last = k
        self.bar.set_postfix(loss=f"{self.best:.4g}", refresh=False)

    def close(self):
        if self.bar is not None:
            self.bar.refresh()
            self.bar.close()


def start_thetas(cfg: FitConfig) -> tuple[np.ndarray, list[str]]:
    """The unconstrained starts of a config (the guess, then the explicit starts) and their names."""
    values, names = [], []
    if cfg.start is not None:
        values.append(cfg.start), names.append("guess")
    for i, st in enumerate(cfg.starts, 1):
        values.append(st), names.append(f"start {i}")
    th = [cfg.param.unconstrained(v, margin=START_MARGIN) for v in values]
    return np.array(th).reshape(-1, cfg.param.size), names


def build_problem(cfg: FitConfig) -> Problem:
    return Problem.build(cfg.wheel, cfg.runs, cfg.param, curves=cfg.curves, rtol=cfg.rtol, atol=cfg.atol,
                         max_steps=cfg.max_steps)


def run_fit(cfg: FitConfig, *, progress: bool = True, say=None) -> tuple[Problem, FitResult]:
    """The fit of a config: the global phase (when `global_samples` and `global_best`), then the
    optimiser from the guess, the explicit starts and the best sample points. `say(text)`:
    progress lines (None: silent)."""
    problem = build_problem(cfg)
    theta0s, names = start_thetas(cfg)
    bar = _Progress(cfg.steps, progress)
    samples = cfg.global_samples if cfg.global_best else 0

    def on_phase(name):
        if say is None:
            return
        if name == "global":
            say(f"  global phase: the loss at {samples} points of the feasible set (compiling the batched "
                "solve on first use) ...")
        else:
            n = len(theta0s) + (cfg.global_best if samples else 0)
            say(f"  local fits: {cfg.optimizer} from {n} start(s) (compiling residuals and Jacobian on first use) ...")

    try:
        result = fit_global(problem, theta0s, origins=names, samples=samples, best=cfg.global_best, seed=cfg.seed,
                            optimizer=cfg.optimizer, steps=cfg.steps, learning_rate=cfg.learning_rate,
                            gradient=cfg.gradient, known_noise=cfg.known_noise, rel_se_max=cfg.rel_se_max,
                            progress=bar if progress else None, on_phase=on_phase)
    finally:
        bar.close()
    return problem, result


def table(result: FitResult, truth: dict | None = None) -> str:
    """The report table: parameter, start, fitted, standard error, true value, identifiability."""
    truth = truth or {}
    u = result.uncertainty
    head = f"{'parameter':<14} {'start':>11} {'fitted':>11} {'std err':>10} {'true':>11} {'error %':>8}  note"
    lines = [head, "-" * len(head)]
    for k, n in enumerate(result.names):
        se = u.se[k] if u is not None else np.nan
        tv = truth.get(n)
        err = f"{100 * (result.fitted[n] - tv) / tv:+8.3f}" if tv else " " * 8
        note = "" if u is None or u.identifiable[k] else f"NOT IDENTIFIABLE: {u.reasons[k]}"
        lines.append(f"{n:<14} {result.start[n]:>11.5g} {result.fitted[n]:>11.5g} "
                     f"{'—' if not np.isfinite(se) else format(se, '.3g'):>10} "
                     f"{'' if tv is None else format(tv, '.5g'):>11} {err}  {note}")
    return "\n".join(lines)


def result_dict(cfg: FitConfig, problem: Problem, result: FitResult) -> dict:
    u = result.uncertainty
    names = result.names
    gp = result.global_phase
    return {
        "optimizer": result.optimizer,
        "starts": int(len(result.losses)),
        "starts_agreeing": result.agree,
        "best_start": result.best,
        "loss": result.loss,
        "final_losses": result.losses.tolist(),
        "loss_history": result.history.tolist(),
        "iterations": None if result.iterations is None else [int(i) for i in result.iterations],
        "evaluations": result.evaluations,
        "gradient": result.gradient,
        "wall_time_s": result.wall_time,
        "compile_time_s": result.compile_time,
        "run_time_s": result.wall_time - result.compile_time,
        "n_residuals": problem.n_residuals,
        "sigma2": None if u is None else u.sigma2,
        "every_start": [
            {"origin": result.origins[k] if result.origins else f"start {k + 1}",
             "initial": dict(zip(names, result.starts_all[k].tolist())),
             "fitted": dict(zip(names, result.fitted_all[k].tolist())),
             "loss": float(result.losses[k]),
             "iterations": None if result.iterations is None else int(result.iterations[k]),
             "agrees_with_best": bool(k in _agreeing(result)),
             "abandoned": bool(result.abandoned[k]) if result.abandoned is not None else False}
            for k in range(len(result.losses))
        ],
        "global_phase": None if gp is None else {
            "samples": int(len(gp.losses)), "seed": cfg.seed, "wall_time_s": gp.wall_time,
            "compile_time_s": gp.compile_time,
            "best_losses": gp.losses[gp.chosen].tolist(),
            "best_points": [dict(zip(names, v)) for v in cfg.param.physical_many(gp.thetas[gp.chosen]).tolist()],
        },
        "bounds": {n: list(cfg.param.box[n]) for n in names},
        "parameters": {
            n: {
                "start": result.start[n],
                "fitted": result.fitted[n],
                "std_err": None if u is None or not np.isfinite(u.se[k]) else float(u.se[k]),
                "true": cfg.truth.get(n),
                "identifiable": None if u is None else bool(u.identifiable[k]),
                "reason": None if u is None else u.reasons[k],
            }
            for k, n in enumerate(names)
        },
        "correlation": None if u is None else u.corr.tolist(),
        "relative_singular_values": None if u is None else u.singular_values.tolist(),
    }


def _agreeing(result: FitResult) -> set:
    """Indices of the starts that reached the best loss (as `FitResult.agree` counts them)."""
    return set(np.flatnonzero(result.agreeing).tolist()) if result.agreeing is not None else {result.best}


def write_outputs(cfg: FitConfig, problem: Problem, result: FitResult, out_dir: Path, *, plots: bool = True,
                  on_file=None) -> list:
    """The JSON result and (with `plots`) the figures; each file is written whole or not at all
    (`jaxwheel.storage.atomic`). `on_file()` is called after each file."""
    from ..storage.atomic import atomic_path

    out_dir.mkdir(parents=True, exist_ok=True)
    files = []
    path = out_dir / f"{cfg.output_name}.json"
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(result_dict(cfg, problem, result), indent=2))
    files.append(path)
    if on_file is not None:
        on_file()
    if plots:
        files += plot_result(cfg, problem, result, out_dir / cfg.output_name, on_file=on_file)
    return files


def model_values(problem: Problem, result: FitResult):
    """(time-series model (runs, signals, samples), slip-curve model (K,)) at the best fit, from the
    residuals the optimiser returned (model = data + r / sqrt(w) where a sample is measured, NaN
    elsewhere): no further solve, so writing the figures compiles nothing."""
    r = np.asarray(result.residuals)
    n = int(np.prod(problem.meas.shape)) if problem.n_runs else 0
    w, wc = np.asarray(problem.sqrtw), np.asarray(problem.curve_sqrtw)
    with np.errstate(invalid="ignore", divide="ignore"):
        series = np.where(w > 0, np.asarray(problem.meas) + r[:n].reshape(w.shape) / w, np.nan)
        curve = np.where(wc > 0, np.asarray(problem.curve_meas) + r[n:] / wc, np.nan)
    return series, curve


def plot_result(cfg: FitConfig, problem: Problem, result: FitResult, prefix: Path, on_file=None) -> list:
    """Per run: measured vs fitted signals with the slip curves (`jaxwheel.viz.plot_fit`); per slip-curve
    table: measured and fitted friction against slip velocity at each wheel speed; the loss history.
    Each figure is written whole or not at all; `on_file()` is called after each."""
    from .. import viz
    from ..storage.atomic import atomic_path
    from .params import base_values

    def written(path):
        if on_file is not None:
            on_file()
        return Path(path)

    pred, _ = model_values(problem, result)
    base = {**base_values(cfg.wheel), "v_small": float(np.asarray(cfg.wheel.joint.v_small))}
    fitted = {**base, **result.fitted}
    true = {**base, **cfg.truth} if cfg.truth else None
    files = []
    ts = np.asarray(problem.ts)
    for i, run in enumerate(cfg.runs):
        t = run.sample_times()
        measured = {"time": t, **{s: run.values(s) for s in run.signals}}
        g = ts[i]
        idx = np.searchsorted(g, t)
        model = {"time": t, **{s: pred[i, problem.signals.index(s), idx] for s in run.signals}}
        path = Path(f"{prefix}_{run.name}.png")
        with atomic_path(path) as tmp:
            viz.plot_fit(measured, model, tmp, variables=list(run.signals)[:4], true_params=true,
                         fitted_params=fitted, title=f"{run.name}: measured vs fitted ({result.optimizer})")
        files.append(written(path))
    plt = viz.pyplot()
    for c in cfg.curves:
        path = Path(f"{prefix}_{c.name}.png")
        with atomic_path(path) as tmp:
            plot_curve_fit(c, fitted, true, tmp, plt)
        files.append(written(path))
    fig, a = plt.subplots(figsize=(5.5, 3.6), constrained_layout=True)
    h = result.history
    a.semilogy(np.arange(len(h)), np.maximum(h, 1e-300), "-o", ms=3)
    a.set(xlabel="iteration", ylabel="loss 0.5 sum(w r^2)", title=f"loss history (best of {len(result.losses)} starts)")
    path = Path(f"{prefix}_loss.png")
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    files.append(written(path))
    return files


def plot_curve_fit(curve, fitted: dict, true: dict | None, path: Path, plt=None) -> Path:
    """Measured friction mu = f_long / f_n of a slip-curve table against v_slip_long, one colour per
    wheel speed, with the fitted (and true) steady-state curves."""
    from .curves import steady_f_long

    if plt is None:
        from .. import viz

        plt = viz.pyplot()
    fig, a = plt.subplots(figsize=(6.4, 4.2), constrained_layout=True)
    sig = "mu" if "mu" in curve.signals else curve.signals[0]
    mu = np.asarray(curve.values[sig], float) / (1.0 if sig == "mu" else np.asarray(curve.f_n))
    speeds = np.round(np.abs(curve.w_roll) * fitted["radius"], 6)
    grid = np.linspace(min(0.0, curve.v_slip_long.min()), curve.v_slip_long.max(), 400)
    for k, V in enumerate(np.unique(speeds)):
        rows = speeds == V
        color = f"C{k % 10}"
        a.plot(curve.v_slip_long[rows], mu[rows], "o", ms=3, color=color, label=f"measured, r|w| = {V:g} m/s")
        w = np.full_like(grid, V / fitted["radius"])
        for params, style, label in ((fitted, "-", "fitted"), (true, ":", "true")):
            if params is None:
                continue
            f = np.asarray(steady_f_long(params, grid, w, np.ones_like(grid)))
            a.plot(grid, f, style, color=color, lw=1.2, label=label if k == 0 else None)
    a.set(xlabel="v_slip_long [m/s]", ylabel="mu = f_long / f_n [1]", title=f"{curve.name}: slip curve, measured vs fitted")
    a.legend(fontsize=7)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def summary(result: FitResult) -> list[str]:
    """The summary lines: best loss, how many starts reached it (a warning when only one did), times."""
    n = len(result.losses)
    lines = [f"  best loss {result.loss:.6g} from {result.origins[result.best] if result.origins else 'start'}; "
             f"{result.agree} of {n} starts reached it"]
    if result.agree == 1 and n > 1:
        lines.append("  WARNING: only one start reached the best loss: the optimum may be a lucky find; add starts "
                     "([fit] global_best, global_samples or starts) and check that more of them agree")
    gp = result.global_phase
    run = result.wall_time - result.compile_time
    lines.append(f"  time: {result.wall_time:.1f} s = compile {result.compile_time:.1f} s + run {run:.1f} s"
                 + (f" (global phase {gp.wall_time - gp.compile_time:.1f} s of it, {len(gp.losses)} points; "
                    f"local fits {run - gp.wall_time + gp.compile_time:.1f} s, {int(np.max(result.iterations))} iterations)"
                    if gp is not None else ""))
    return lines


def main_fit(config_path, *, output_dir=None, no_plot=False, progress=True, stages=None, check_outputs=None) -> int:
    """`jaxwheel fit`: `stages` (`jaxwheel.cli.common.Stages`) prints the phases and their times on
    stderr; `check_outputs(files=, dirs=)` raises a ValueError when the outputs cannot be written,
    called before anything compiles."""
    from .config import load_fit_config

    cfg = load_fit_config(config_path)
    out_dir = Path(output_dir) if output_dir else cfg.output_directory
    if check_outputs is not None:
        check_outputs(files=[out_dir / f"{cfg.output_name}.json"], dirs=[out_dir])
    if stages is not None:
        stages.done(f"loaded {config_path} and its data")
    n_data = sum(int(np.isfinite(r.values(s)).sum()) for r in cfg.runs for s in r.signals)
    n_data += sum(int(np.isfinite(np.asarray(c.values[s], float)).sum()) for c in cfg.curves for s in c.signals)
    say = lambda text: print(text, flush=True)
    say(f"jaxwheel fit {config_path}")
    if cfg.description:
        say(f"  {cfg.description}")
    what = [f"{len(cfg.runs)} run(s)"] + ([f"{len(cfg.curves)} slip-curve table(s)"] if cfg.curves else [])
    n_starts = (cfg.start is not None) + len(cfg.starts) + (cfg.global_best if cfg.global_samples else 0)
    say(f"  fitting {', '.join(cfg.param.names)} to {' and '.join(what)}, {n_data} samples; "
        f"{cfg.optimizer}, at most {cfg.steps} iterations, {n_starts} starts"
        + ("" if cfg.start is not None else " (no guess: the fixed sections' values break a constraint)"))
    phase = {}

    def say_phase(text):
        if text:
            say(text)
        if stages is not None:  # the time of the phase that ended, on stderr
            now = time.perf_counter()
            if phase:
                stages.say(f"{phase['name']}: {now - phase['t']:.1f} s (compilation included)")
            phase.update(name="global phase" if text.startswith("  global") else "local fits", t=now)

    problem, result = run_fit(cfg, progress=progress, say=say_phase)
    say_phase("")  # closes the last phase
    for line in summary(result):
        say(line)
    say(table(result, cfg.truth))
    plots = cfg.plots and not no_plot
    t = time.perf_counter()
    n_figures = len(cfg.runs) + len(cfg.curves) + 1
    if plots:
        say(f"  writing the JSON result and {n_figures} figure(s) to {out_dir} ...")
    bar = None
    if plots and progress:
        from tqdm import tqdm

        bar = tqdm(total=n_figures + 1, desc="writing", unit="file", leave=False)
    try:
        files = write_outputs(cfg, problem, result, out_dir, plots=plots, on_file=bar.update if bar else None)
    finally:
        if bar is not None:
            bar.close()
    for f in files:
        say(f"  wrote {f}")
    if plots:
        say(f"  outputs written in {time.perf_counter() - t:.1f} s")
    return 0

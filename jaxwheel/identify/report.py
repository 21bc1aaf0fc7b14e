"""Running a fit config end to end: progress bar, table, JSON result and figures."""

import json
import time
from pathlib import Path

import jax
import numpy as np

from .config import FitConfig
from .fit import FitResult, fit
from .problem import Problem, predict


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


def run_fit(cfg: FitConfig, *, progress: bool = True) -> tuple[Problem, FitResult]:
    problem = Problem.build(cfg.wheel, cfg.runs, cfg.param, rtol=cfg.rtol, atol=cfg.atol, max_steps=cfg.max_steps)
    theta0s = cfg.param.sample_starts(cfg.start, cfg.bounds, cfg.starts, cfg.seed)
    bar = _Progress(cfg.steps, progress)
    try:
        result = fit(problem, theta0s, optimizer=cfg.optimizer, steps=cfg.steps, learning_rate=cfg.learning_rate,
                     gradient=cfg.gradient, known_noise=cfg.known_noise, rel_se_max=cfg.rel_se_max, progress=bar if progress else None)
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
        "n_residuals": problem.n_residuals,
        "sigma2": None if u is None else u.sigma2,
        "parameters": {
            n: {
                "start": result.start[n],
                "fitted": result.fitted[n],
                "std_err": None if u is None or not np.isfinite(u.se[k]) else float(u.se[k]),
                "true": cfg.truth.get(n),
                "identifiable": None if u is None else bool(u.identifiable[k]),
                "reason": None if u is None else u.reasons[k],
            }
            for k, n in enumerate(result.names)
        },
        "correlation": None if u is None else u.corr.tolist(),
        "relative_singular_values": None if u is None else u.singular_values.tolist(),
    }


def write_outputs(cfg: FitConfig, problem: Problem, result: FitResult, out_dir: Path, *, plots: bool = True) -> list:
    out_dir.mkdir(parents=True, exist_ok=True)
    files = []
    path = out_dir / f"{cfg.output_name}.json"
    path.write_text(json.dumps(result_dict(cfg, problem, result), indent=2))
    files.append(path)
    if plots:
        files += plot_result(cfg, problem, result, out_dir / cfg.output_name)
    return files


def plot_result(cfg: FitConfig, problem: Problem, result: FitResult, prefix: Path) -> list:
    """Per run: measured vs fitted signals with the slip curves (`jaxwheel.viz.plot_fit`); the loss history."""
    from .. import viz
    from .params import base_values

    pred, _ = predict(problem, jax.numpy.asarray(result.theta))
    pred = np.asarray(pred)
    base = base_values(cfg.wheel)
    fitted = {**base, **result.fitted}
    true = {**base, **cfg.truth} if cfg.truth else None
    files = []
    ts = np.asarray(problem.ts)
    for i, run in enumerate(cfg.runs):
        t = run.sample_times()
        measured = {"time": t, **{s: run.values(s) for s in run.signals}}
        g = ts[i]
        n = int(np.searchsorted(g, t[-1]) + 1)
        model = {"time": g[:n], **{s: pred[i, problem.signals.index(s), :n] for s in run.signals}}
        files.append(viz.plot_fit(measured, model, f"{prefix}_{run.name}.png", variables=list(run.signals)[:4],
                                  true_params=true, fitted_params=fitted,
                                  title=f"{run.name}: measured vs fitted ({result.optimizer})"))
    plt = viz._pyplot()
    fig, a = plt.subplots(figsize=(5.5, 3.6), constrained_layout=True)
    h = result.history
    a.semilogy(np.arange(len(h)), np.maximum(h, 1e-300), "-o", ms=3)
    a.set(xlabel="iteration", ylabel="loss 0.5 sum(w r^2)", title=f"loss history (best of {len(result.losses)} starts)")
    path = Path(f"{prefix}_loss.png")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    files.append(path)
    return files


def main_fit(config_path, *, output_dir=None, no_plot=False, progress=True) -> int:
    from .config import load_fit_config

    cfg = load_fit_config(config_path)
    n_data = sum(int(np.isfinite(r.values(s)).sum()) for r in cfg.runs for s in r.signals)
    print(f"jaxwheel fit {config_path}")
    if cfg.description:
        print(f"  {cfg.description}")
    print(f"  fitting {', '.join(cfg.param.names)} to {len(cfg.runs)} run(s), {n_data} samples; "
          f"{cfg.optimizer}, at most {cfg.steps} iterations, {cfg.starts} starts", flush=True)
    t = time.perf_counter()
    problem, result = run_fit(cfg, progress=progress)
    print(f"  best loss {result.loss:.6g}; {result.agree} of {len(result.losses)} starts agree; "
          f"{time.perf_counter() - t:.1f} s (compilation included)")
    print(table(result, cfg.truth))
    out_dir = Path(output_dir) if output_dir else cfg.output_directory
    for f in write_outputs(cfg, problem, result, out_dir, plots=cfg.plots and not no_plot):
        print(f"  wrote {f}")
    return 0

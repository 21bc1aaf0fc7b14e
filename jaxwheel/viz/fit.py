"""The figures of a fit (`jaxwheel fit`): measured against fitted signals per run, measured against
fitted slip curves per slip-curve table, and the loss history.

The model values come from the fit's residuals (`jaxwheel.identify.report.model_values`), so drawing
the figures solves and compiles nothing.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..storage.atomic import atomic_path
from .plots import plot_fit
from .style import pyplot

if TYPE_CHECKING:
    from ..config.fit import FitConfig
    from ..identify.curves import SlipCurve
    from ..identify.fit import FitResult
    from ..identify.problem import Problem


def plot_fit_result(cfg: FitConfig, problem: Problem, result: FitResult, prefix: Path, model: np.ndarray,
                    on_file=None) -> list[Path]:
    """Every figure of a fit, written to `{prefix}_{run name}.png`, `{prefix}_{table name}.png` and
    `{prefix}_loss.png`: per run, measured vs fitted signals (at most 4) with the slip curves
    (`plot_fit`); per slip-curve table, `plot_curve_fit`; the loss history (`plot_loss`). `model`:
    (runs, signals, samples) model values at the best fit. Each figure is written whole or not at
    all; `on_file()` is called after each."""
    from ..identify.params import base_values
    from ..identify.signals import VEHICLE_SIGNALS

    def written(path):
        if on_file is not None:
            on_file()
        return Path(path)

    if cfg.wheel is None:
        # a car's runs: the front tires' slip law (per axle where fitted so, else the shared one)
        base = base_values(cfg.runs[0].vehicle)

        def curve_params(values):
            v = {**base, **values}
            shared = {k[len("tire."):]: x for k, x in v.items() if k.startswith("tire.")}
            return {**shared, **{k[len("front.tire."):]: x for k, x in values.items() if k.startswith("front.tire.")}}

        fitted, true = curve_params(result.fitted), curve_params(cfg.truth) if cfg.truth else None
    else:
        base = {**base_values(cfg.wheel), "v_small": float(np.asarray(cfg.wheel.joint.v_small))}
        fitted, true = {**base, **result.fitted}, {**base, **cfg.truth} if cfg.truth else None
    files = []
    ts = np.asarray(problem.ts)
    for i, run in enumerate(cfg.runs):
        t = run.sample_times()
        idx = np.searchsorted(ts[i], t)
        measured = {"time": t, **{s: run.values(s) for s in run.signals}}
        fit = {"time": t, **{s: model[i, problem.signals.index(s), idx] for s in run.signals}}
        title = f"{run.name}: measured vs fitted ({result.optimizer})"
        extra: dict = {}
        if cfg.wheel is None:
            speed = float(run.initial.get("speed", 0.0))
            title += f"; front tires' slip curve at {speed:g} m/s"
            extra = {"rolling_speed": speed, "units": {s: VEHICLE_SIGNALS[s][0] for s in run.signals}}
        path = Path(f"{prefix}_{run.name}.png")
        with atomic_path(path) as tmp:
            plot_fit(measured, fit, tmp, variables=list(run.signals)[:4], true_params=true, fitted_params=fitted,
                     title=title, **extra)
        files.append(written(path))
    for c in cfg.curves:
        files.append(written(plot_curve_fit(c, fitted, true, Path(f"{prefix}_{c.name}.png"))))
    files.append(written(plot_loss(result, Path(f"{prefix}_loss.png"))))
    return files


def plot_loss(result: FitResult, path: Path) -> Path:
    """The best start's loss against the iteration (log scale), written whole or not at all."""
    plt = pyplot()
    fig, a = plt.subplots(figsize=(5.5, 3.6), constrained_layout=True)
    h = result.history
    a.semilogy(np.arange(len(h)), np.maximum(h, 1e-300), "-o", ms=3)
    a.set(xlabel="iteration", ylabel="loss 0.5 sum(w r^2)", title=f"loss history (best of {len(result.losses)} starts)")
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return path


def plot_curve_fit(curve: SlipCurve, fitted: dict, true: dict | None, path: Path) -> Path:
    """Measured friction mu = f_long / f_n of a slip-curve table against v_slip_long, one colour per
    wheel speed, with the fitted (and true) steady-state curves; written whole or not at all."""
    from ..identify.curves import steady_f_long

    plt = pyplot()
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
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return path


def draw_job(job: str | Path) -> list[Path]:
    """Draw the figures of a pickled fit (`jaxwheel.identify.report.draw_in_background`'s job file,
    deleted first): what that background process runs."""
    import pickle

    import jax

    jax.config.update("jax_enable_x64", True)  # the slip curves are evaluated in float64, as in the fit
    job = Path(job)
    with open(job, "rb") as f:
        cfg, problem, result, out_dir, model = pickle.load(f)
    job.unlink()
    return plot_fit_result(cfg, problem, result, Path(out_dir) / cfg.output_name, model)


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
    from ..identify.posterior import Posterior
    from ..identify.problem import Problem


def plot_fit_result(
    cfg: FitConfig,
    problem: Problem,
    result: FitResult,
    prefix: Path,
    model: np.ndarray,
    on_file=None,
    posterior: Posterior | None = None,
) -> list[Path]:
    """Every figure of a fit, written to `{prefix}_{run name}.png`, `{prefix}_{table name}.png` and
    `{prefix}_loss.png`: per run, measured vs fitted signals (at most 4) with the slip curves
    (`plot_fit`); per slip-curve table, `plot_curve_fit`; the loss history (`plot_loss`). `model`:
    (runs, signals, samples) model values at the best fit. Each figure is written whole or not at
    all; `on_file()` is called after each."""
    from ..identify.params import base_values, model_law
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
            shared = {k[len("tire.") :]: x for k, x in v.items() if k.startswith("tire.")}
            return {**shared, **{k[len("front.tire.") :]: x for k, x in values.items() if k.startswith("front.tire.")}}

        fitted, true = curve_params(result.fitted), curve_params(cfg.truth) if cfg.truth else None
    else:
        base = {**base_values(cfg.wheel), "v_small": float(np.asarray(cfg.wheel.joint.v_small))}
        fitted, true = {**base, **result.fitted}, {**base, **cfg.truth} if cfg.truth else None
    triple_s = model_law(cfg.wheel if cfg.wheel is not None else cfg.runs[0].vehicle) == "triple_s"
    curve_fitted, curve_true = fitted, true
    if not triple_s:
        fitted = true = None  # the slip-curve panel draws the triple-S law; another law's forces are its runs'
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
            plot_fit(
                measured,
                fit,
                tmp,
                variables=list(run.signals)[:4],
                true_params=true,
                fitted_params=fitted,
                title=title,
                **extra,
            )
        files.append(written(path))
    from ..identify.rig import RigTable

    curve_model = None
    at = 0
    for c in cfg.curves:
        n = np.size(c.f_n) * len(c.signals)
        if isinstance(c, RigTable) or not triple_s:
            if curve_model is None:  # the steady-state entries at the optimum: closed form, evaluated eagerly
                curve_model = np.asarray(problem.predict_curves(np.asarray(result.theta)))
            plot = plot_rig_fit if isinstance(c, RigTable) else plot_curve_model
            files.append(written(plot(c, curve_model[at : at + n], Path(f"{prefix}_{c.name}.png"))))
        else:
            files.append(written(plot_curve_fit(c, curve_fitted, curve_true, Path(f"{prefix}_{c.name}.png"))))
        at += n
    files.append(written(plot_loss(result, Path(f"{prefix}_loss.png"))))
    if posterior is not None:
        files.append(
            written(
                plot_corner(posterior, Path(f"{prefix}_posterior.png"), fitted=result.fitted, truth=cfg.truth or None)
            )
        )
    return files


def plot_corner(posterior: Posterior, path: Path, *, fitted: dict | None = None, truth: dict | None = None) -> Path:
    """The corner plot of the posterior draws: histograms of each parameter on the diagonal (its 5 %
    and 95 % quantiles dashed), the draws of every pair below it (divergent ones in red), the fitted
    optimum (and the truth, when known) marked; written whole or not at all."""
    plt = pyplot()
    names = posterior.names
    P = len(names)
    x = posterior.draws.reshape(-1, P)
    div = posterior.diverging.reshape(-1)
    fig, ax = plt.subplots(P, P, figsize=(2.2 * P + 0.6, 2.2 * P + 0.4), squeeze=False)
    for i in range(P):
        for j in range(P):
            a = ax[i, j]
            if j > i:
                a.axis("off")
                continue
            if i == j:
                a.hist(x[:, i], bins=40, color="C0", alpha=0.8)
                for q in np.quantile(x[:, i], [0.05, 0.95]):
                    a.axvline(q, color="k", ls="--", lw=0.8)
                a.set_yticks([])
            else:
                a.plot(x[:, j], x[:, i], ".", ms=1.0, color="C0", alpha=0.3)
                if div.any():
                    a.plot(x[div, j], x[div, i], ".", ms=3, color="C3")
            for vals, style in ((fitted, dict(color="C1", lw=1.0)), (truth, dict(color="k", lw=0.8, ls=":"))):
                if vals is not None and names[j] in vals:
                    a.axvline(vals[names[j]], **style)
                    if i != j and names[i] in vals:
                        a.axhline(vals[names[i]], **style)
            if i == P - 1:
                a.set_xlabel(names[j])
            else:
                a.set_xticklabels([])
            if j == 0 and i > 0:
                a.set_ylabel(names[i])
            elif j > 0:
                a.set_yticklabels([])
            a.tick_params(labelsize=7)
    s = posterior.summary()
    # every line style drawn, and only those, explained
    styles = ["dashed: 5 % and 95 % quantiles"]
    if fitted is not None and any(n in fitted for n in names):
        styles.append("orange: fitted optimum")
    if truth is not None and any(n in truth for n in names):
        styles.append("dotted: truth")
    if div.any():
        styles.append("red: divergent draws")
    fig.suptitle(
        f"posterior: {s['sampler']}, {s['chains']} x {s['draws']} draws, {s['divergences']} divergences\n"
        f"({'; '.join(styles)})",
        fontsize=8,
    )
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=100)
    plt.close(fig)
    return path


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
    a.set(
        xlabel="v_slip_long [m/s]",
        ylabel="mu = f_long / f_n [1]",
        title=f"{curve.name}: slip curve, measured vs fitted",
    )
    a.legend(fontsize=7)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return path


def plot_curve_model(curve: SlipCurve, model, path: Path) -> Path:
    """A slip-curve table's measured values and the fitted law's at the same rows (a law other than the
    triple-S law, which `plot_curve_fit` draws as curves), against v_slip_long, one colour per wheel speed."""
    plt = pyplot()
    sigs = list(curve.signals)
    fig, axes = plt.subplots(1, len(sigs), figsize=(5.6 * len(sigs), 4.2), constrained_layout=True, squeeze=False)
    model = np.asarray(model).reshape(len(sigs), -1)
    v = np.asarray(curve.v_slip_long, float)
    speeds = np.round(np.abs(np.asarray(curve.w_roll, float)), 6)
    for j, (s, a) in enumerate(zip(sigs, axes[0])):
        y = np.asarray(curve.values[s], float)
        for k, w in enumerate(np.unique(speeds)):
            rows = speeds == w
            order = np.flatnonzero(rows)[np.argsort(v[rows])]
            a.plot(v[rows], y[rows], "o", ms=3, color=f"C{k % 10}", label=f"measured, |w_roll| = {w:g} rad/s")
            a.plot(v[order], model[j, order], "-", color=f"C{k % 10}", lw=1.2, label="fitted" if k == 0 else None)
        a.set(xlabel="v_slip_long [m/s]", ylabel=s, title=f"{curve.name}: {s}, measured vs fitted")
        a.legend(fontsize=7)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return path


def plot_rig_fit(table, model, path: Path) -> Path:
    """A rig table's measured forces and the fitted law's at the same rows: Fx against slip ratio, Fy and Mz
    against slip angle (one panel per measured signal), one colour per load (and camber, pressure); `model` the fitted
    values of the table's entries (signal by signal, row by row). Written whole or not at all."""
    plt = pyplot()
    sigs = list(table.signals)
    fig, axes = plt.subplots(1, len(sigs), figsize=(5.6 * len(sigs), 4.2), constrained_layout=True, squeeze=False)
    model = np.asarray(model).reshape(len(sigs), -1)
    loads = np.round(np.asarray(table.f_n, float), 6)
    camber = np.round(np.asarray(table.camber, float), 9)
    p = getattr(table, "pressure", None)
    pressure = np.zeros_like(loads) if p is None else np.nan_to_num(np.round(np.asarray(p, float), 3))
    for j, (s, a) in enumerate(zip(sigs, axes[0])):
        x = np.asarray(table.slip_ratio if s == "f_long" else table.slip_angle, float)
        other = np.asarray(table.slip_angle if s == "f_long" else table.slip_ratio, float)
        v = np.asarray(table.values[s], float)
        for k, (fz, g, pi) in enumerate(sorted(set(zip(loads, camber, pressure)))):
            rows = (loads == fz) & (camber == g) & (pressure == pi) & np.isfinite(v)
            pure = rows & (other == 0) if np.any(rows & (other == 0)) else rows
            order = np.flatnonzero(pure)[np.argsort(x[pure])]
            if order.size == 0:
                continue
            color = f"C{k % 10}"
            label = f"f_n = {fz:g} N" + (f", camber {g:g} rad" if g else "") + (f", {pi:g} Pa" if pi else "")
            a.plot(x[rows], v[rows], "o", ms=3, color=color, label=f"measured, {label}")
            a.plot(x[order], model[j, order], "-", color=color, lw=1.2, label="fitted" if k == 0 else None)
        a.set(
            xlabel="slip ratio [1]" if s == "f_long" else "slip angle [rad]",
            ylabel={"f_long": "Fx [N]", "f_lat": "Fy [N]"}.get(s, "Mz [N m]"),
            title=f"{table.name}: {s}, measured vs fitted",
        )
        a.legend(fontsize=7)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return path


def draw_job(job: str | Path, runtime: str | None = None) -> list[Path]:
    """Draw the figures of a pickled fit (`jaxwheel.identify.report.draw_in_background`'s job file,
    deleted first): what that background process runs. `runtime`: the fitting process's XLA:CPU
    runtime, which this process must compute on too (its environment names it); a ValueError otherwise."""
    import pickle

    import jax

    from ..runtime import apply_legacy_fixes, cpu_runtime

    jax.config.update("jax_enable_x64", True)  # the slip curves are evaluated in float64, as in the fit
    job = Path(job)
    with open(job, "rb") as f:
        cfg, problem, result, out_dir, model, posterior = pickle.load(f)
    job.unlink()
    try:
        if runtime is not None and cpu_runtime() != runtime:
            raise ValueError(
                f"draw_job: this process computes on XLA:CPU's {cpu_runtime()} runtime, the fit on "
                f"{runtime}; start it with the environment jaxwheel.runtime.runtime_env() gives"
            )
        if cpu_runtime() == "legacy":
            apply_legacy_fixes()
        return plot_fit_result(cfg, problem, result, Path(out_dir) / cfg.output_name, model, posterior=posterior)
    except Exception:  # nobody watches this process: say why in the output folder
        import traceback

        (Path(out_dir) / f"{cfg.output_name}_figures.log").write_text(traceback.format_exc())
        raise

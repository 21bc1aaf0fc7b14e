"""Running a fit config (`jaxwheel.config.fit`) and reporting it: progress bar, table, summary, JSON
result; the figures are `jaxwheel.viz.fit`'s. The command is `jaxwheel.cli.fit`."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .fit import FitResult, fit_global
from .params import START_MARGIN
from .problem import Problem

if TYPE_CHECKING:
    from ..config.fit import FitConfig
    from .posterior import Posterior


class _Progress:
    """tqdm bar over the optimiser iterations, showing the best loss so far (called by the
    optimiser's Python loop after every iteration). A fit that terminates early (every start
    converged) completes the bar at the iteration it stopped and says so, rather than leaving
    it short of `steps` as if it had frozen."""

    def __init__(self, steps: int, enabled: bool = True):
        self.steps, self.enabled, self.best, self.last = steps, enabled, np.inf, -1
        self.bar: Any = None  # a tqdm bar once the first iteration is reported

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

    def finish(self):
        """The fit ended normally: an early end completes the bar, with the reason."""
        done = self.last + 1
        if self.bar is not None and done < self.steps:
            self.bar.total = done
            self.bar.set_postfix_str(
                f"loss={self.best:.4g}, converged after {done} iterations (at most {self.steps})", refresh=False
            )

    def close(self):
        if self.bar is not None:
            self.bar.refresh()
            self.bar.close()


def start_thetas(cfg: FitConfig) -> tuple[np.ndarray, list[str]]:
    """The unconstrained starts of a config (the guess, then the explicit starts) and their names."""
    values, names = [], []
    if cfg.start is not None:
        values.append(cfg.start)
        names.append("guess")
    for i, st in enumerate(cfg.starts, 1):
        values.append(st)
        names.append(f"start {i}")
    th = [cfg.param.unconstrained(v, margin=START_MARGIN) for v in values]
    return np.array(th).reshape(-1, cfg.param.size), names


def build_problem(cfg: FitConfig) -> Problem:
    return Problem.build(
        cfg.wheel, cfg.runs, cfg.param, curves=cfg.curves, rtol=cfg.rtol, atol=cfg.atol, max_steps=cfg.max_steps
    )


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
            say(
                f"  global phase: the loss at {samples} points of the feasible set (compiling the batched "
                "solve on first use) ..."
            )
        else:
            n = len(theta0s) + (cfg.global_best if samples else 0)
            say(f"  local fits: {cfg.optimizer} from {n} start(s) (compiling residuals and Jacobian on first use) ...")

    try:
        result = fit_global(
            problem,
            theta0s,
            origins=names,
            samples=samples,
            best=cfg.global_best,
            seed=cfg.seed,
            optimizer=cfg.optimizer,
            steps=cfg.steps,
            learning_rate=cfg.learning_rate,
            gradient=cfg.gradient,
            known_noise=cfg.known_noise,
            rel_se_max=cfg.rel_se_max,
            progress=bar if progress else None,
            on_phase=on_phase,
            continuation=cfg.continuation,
            continuation_steps=cfg.continuation_steps,
            rtol=cfg.tolerance,
            atol=cfg.tolerance,
        )
        bar.finish()
    finally:
        bar.close()
    return problem, result


def table(result: FitResult, truth: dict | None = None) -> str:
    """The report table: parameter, start, fitted, standard error, true value, identifiability."""
    truth = truth or {}
    u = result.uncertainty
    wn = max([14] + [len(n) for n in result.names])
    head = f"{'parameter':<{wn}} {'start':>11} {'fitted':>11} {'std err':>10} {'true':>11} {'error %':>8}  note"
    lines = [head, "-" * len(head)]
    for k, n in enumerate(result.names):
        se = u.se[k] if u is not None else np.nan
        tv = truth.get(n)
        err = f"{100 * (result.fitted[n] - tv) / tv:+8.3f}" if tv else " " * 8
        note = "" if u is None or u.identifiable[k] else f"NOT IDENTIFIABLE: {u.reasons[k]}"
        lines.append(
            f"{n:<{wn}} {result.start[n]:>11.5g} {result.fitted[n]:>11.5g} "
            f"{'—' if not np.isfinite(se) else format(se, '.3g'):>10} "
            f"{'' if tv is None else format(tv, '.5g'):>11} {err}  {note}"
        )
    return "\n".join(lines)


def parameter_units(names) -> dict:
    """{name: unit} of fitted parameters (the registry's `joint.`, `body.`, `tire.` or `tire.relaxation.`
    path; a car's `front.tire.mu_A` that of its field), '' if unknown."""
    from .. import parameters

    out = {}
    for n in names:
        field = n.rpartition(".")[2]
        out[n] = next(
            (
                parameters.registry()[p].unit
                for p in (f"joint.{field}", f"body.{field}", f"tire.{field}", f"tire.relaxation.{field}")
                if p in parameters.registry()
            ),
            "",
        )
    return out


def run_posterior(cfg: FitConfig, problem: Problem, result: FitResult, settings, *, say=None) -> Posterior:
    """NUTS from the fit's optimum (`jaxwheel.identify.posterior.sample_posterior`)."""
    from .posterior import sample_posterior

    done = (lambda c: say(f"  chain {c + 1} of {settings.n_chains()} done")) if say is not None else None

    def draws(chain, k, n, divergences, step_size):
        what = "warmup done" if k == 0 else f"{k}/{n} draws"
        say(f"  chain {chain + 1}: {what}, {divergences} divergences, step size {step_size:.3g}")

    return sample_posterior(
        problem,
        result.theta,
        result.residuals,
        settings,
        known_noise=cfg.known_noise,
        jacobian=result.jacobian,
        progress=done,
        on_draws=draws if say is not None else None,
    )


def write_posterior(cfg: FitConfig, posterior: Posterior, out_dir: Path) -> Path:
    """OUTDIR/NAME.posterior.nc (`arviz.from_netcdf` reads it), written whole or not at all."""
    from ..storage.atomic import atomic_path

    path = out_dir / f"{cfg.output_name}.posterior.nc"
    out_dir.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        posterior.inference_data(parameter_units(posterior.names)).to_netcdf(str(tmp))
    return path


def result_dict(cfg: FitConfig, problem: Problem, result: FitResult, posterior: Posterior | None = None) -> dict:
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
            {
                "origin": result.origins[k] if result.origins else f"start {k + 1}",
                "initial": dict(zip(names, result.starts_all[k].tolist())),
                "fitted": dict(zip(names, result.fitted_all[k].tolist())),
                "loss": float(result.losses[k]),
                "iterations": None if result.iterations is None else int(result.iterations[k]),
                "agrees_with_best": bool(k in _agreeing(result)),
                "abandoned": bool(result.abandoned[k]) if result.abandoned is not None else False,
            }
            for k in range(len(result.losses))
        ],
        "global_phase": None
        if gp is None
        else {
            "samples": int(len(gp.losses)),
            "seed": cfg.seed,
            "wall_time_s": gp.wall_time,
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
        "posterior": None if posterior is None else posterior.summary(),
    }


def _agreeing(result: FitResult) -> set:
    """Indices of the starts that reached the best loss (as `FitResult.agree` counts them)."""
    return set(np.flatnonzero(result.agreeing).tolist()) if result.agreeing is not None else {result.best}


def write_outputs(
    cfg: FitConfig,
    problem: Problem,
    result: FitResult,
    out_dir: Path,
    *,
    plots: bool = True,
    on_file=None,
    posterior: Posterior | None = None,
) -> list:
    """The JSON result (with the posterior's summary when given) and (with `plots`) the figures; each
    file is written whole or not at all (`jaxwheel.storage.atomic`). `on_file()` is called after each file."""
    from ..storage.atomic import atomic_path

    out_dir.mkdir(parents=True, exist_ok=True)
    files = []
    path = out_dir / f"{cfg.output_name}.json"
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(result_dict(cfg, problem, result, posterior), indent=2))
    files.append(path)
    if on_file is not None:
        on_file()
    if cfg.law == "magic_formula":
        files.append(write_tir(cfg, result, out_dir))
    if plots:
        from ..viz.fit import plot_fit_result

        files += plot_fit_result(
            cfg,
            problem,
            result,
            out_dir / cfg.output_name,
            model_values(problem, result)[0],
            on_file=on_file,
            posterior=posterior,
        )
    return files


def write_tir(cfg: FitConfig, result: FitResult, out_dir: Path) -> Path:
    """OUTDIR/NAME.tir: the Magic Formula of a law fit with its fitted coefficients (the [tire] file the
    template: its other lines kept as they are)."""
    import dataclasses

    import equinox as eqx

    from ..storage.atomic import atomic_path
    from ..tire.magic_formula import to_tir

    law = cfg.wheel.joint.law
    # the law's coefficients (a fitted relaxation length is the joint's, not a coefficient of the file: its
    # PTX*/PTY* are formulas in the load, and the fitted length is in NAME.json)
    names = tuple(n for n in result.fitted if n in {f.name for f in dataclasses.fields(law)})
    law = eqx.tree_at(
        lambda m: tuple(getattr(m, n) for n in names), law, tuple(np.float64(result.fitted[n]) for n in names)
    )
    path = out_dir / f"{cfg.output_name}.tir"
    with atomic_path(path) as tmp:
        to_tir(law, tmp, template=cfg.template)
    return path


def figure_paths(cfg: FitConfig, out_dir: Path, posterior: bool = False) -> list[Path]:
    """The figures `write_outputs` (or `draw_in_background`) writes, in order."""
    prefix = out_dir / cfg.output_name
    return (
        [Path(f"{prefix}_{r.name}.png") for r in cfg.runs]
        + [Path(f"{prefix}_{c.name}.png") for c in cfg.curves]
        + [Path(f"{prefix}_loss.png")]
        + ([Path(f"{prefix}_posterior.png")] if posterior else [])
    )


def draw_in_background(
    cfg: FitConfig, problem: Problem, result: FitResult, out_dir: Path, posterior: Posterior | None = None
):
    """Start a process that draws the figures (`write_outputs`' figures; each file written whole or not
    at all) and return it (a `subprocess.Popen`) without waiting: matplotlib takes seconds for them
    (7 s for configs/fit_example.toml's five), the fit's result is complete without them. The
    process reads what it draws from a pickle in `out_dir`, which it deletes first, and runs on after
    this process ends; if drawing fails, it writes the error to `out_dir/NAME_figures.log`."""
    import os
    import pickle
    import subprocess
    import sys
    import tempfile

    import jax

    from ..runtime import cpu_runtime, runtime_env

    out_dir.mkdir(parents=True, exist_ok=True)
    host = jax.tree_util.tree_map(lambda a: np.asarray(a) if isinstance(a, jax.Array) else a, problem)
    fd, job = tempfile.mkstemp(prefix=f".{cfg.output_name}.figures.", suffix=".pkl", dir=out_dir)
    with os.fdopen(fd, "wb") as f:
        pickle.dump((cfg, host, result, out_dir, model_values(problem, result)[0], posterior), f)
    code = f"from jaxwheel.viz.fit import draw_job; draw_job({job!r}, {cpu_runtime()!r})"
    # no pipe of ours stays open in it: a caller reading this command's output is not kept waiting;
    # it computes (the slip curves) on this process's XLA:CPU runtime
    return subprocess.Popen(
        [sys.executable, "-c", code],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
        env=runtime_env(),
    )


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


def summary(result: FitResult, steps: int | None = None, windows: int = 0) -> list[str]:
    """The summary lines: best loss, how many starts reached it (a warning when only one did), whether the
    best start converged within `steps` iterations (when given; `windows`: the most iterations the
    continuation windows may add), times."""
    n = len(result.losses)
    lines = [
        f"  best loss {result.loss:.6g} from {result.origins[result.best] if result.origins else 'start'}; "
        f"{result.agree} of {n} starts reached it"
    ]
    if steps is not None and result.iterations is not None and result.optimizer != "adam":
        k = int(result.iterations[result.best])
        if k < steps:  # the last phase alone stopped before its cap
            lines.append(
                f"  converged after {k} iterations (at most {steps}"
                + (f" + {windows} in the windows)" if windows else ")")
            )
        elif k < steps + windows:
            lines.append(
                f"  stopped after {k} iterations, the continuation windows' included (at most {steps} + {windows})"
            )
        else:
            lines.append(
                f"  WARNING: not converged: the best start used all {steps + windows} iterations; raise "
                "[fit] steps (or give a better [fit.start]) and fit again"
            )
    if result.agree == 1 and n > 1:
        lines.append(
            "  WARNING: only one start reached the best loss: the optimum may be a lucky find; add starts "
            "([fit] global_best, global_samples or starts) and check that more of them agree"
        )
    gp = result.global_phase
    run = result.wall_time - result.compile_time
    lines.append(
        f"  time: {result.wall_time:.1f} s = compile {result.compile_time:.1f} s + run {run:.1f} s"
        + (
            f" (global phase {gp.wall_time - gp.compile_time:.1f} s of it, {len(gp.losses)} points; "
            f"local fits {run - gp.wall_time + gp.compile_time:.1f} s, {int(np.max(result.iterations))} iterations)"
            if gp is not None
            else ""
        )
    )
    return lines

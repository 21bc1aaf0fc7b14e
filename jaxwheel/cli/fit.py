"""`jaxwheel fit`: identify tire parameters from measured runs.

The config is read by `jaxwheel.config.fit`, the fit run and reported by `jaxwheel.identify.report`,
the figures drawn by `jaxwheel.viz.fit`.
"""

import argparse
import dataclasses
import time

from ..config import schema, toml
from ..config.tire import is_law_fit
from .common import (
    Stages,
    add_cache_options,
    add_set_option,
    check_outputs,
    choose_runtime,
    description_lines,
    normal,
    overrides_of,
    start_jax,
)

HELP = """\
Fit slip-curve (and other) parameters to measured runs by gradient-based
optimisation through the ODE solve. The config names the fitted parameters,
optimiser, starts and bounds ([fit], [fit.start], [fit.bounds]), the fixed wheel
([joint], [body], [world], [solver] as for `simulate`), optional true values
([truth]) and the runs ([[runs]]: data file (CSV, Parquet or NetCDF), signals, weights,
sigma, window, [runs.initial], [runs.tau]). Prints a progress bar and a table,
writes a JSON result and figures (measured vs fitted, slip curves, loss history)
into [output] directory (relative to the working directory; the data files are
read relative to the config). docs/cli.md describes every section.
Example: jaxwheel fit configs/fit_example.toml
With [fit] law = "magic_formula" the fit is one of Magic Formula coefficients (named
by their .tir names in [fit] parameters) to tire-rig tables ([[runs]] file, signals
f_long, f_lat and Mz, sigma, weight) and time series, the fixed coefficients from [tire]
(tir = file, or inline), by the same engine; it also writes OUTDIR/NAME.tir.
Example: jaxwheel fit configs/fit_mf_rig.toml
         jaxwheel fit configs/fit_mf_rig.toml --set fit.steps=400
Exit status: 0 done, converged or not (a fit that used all its iterations says so, and what to
try), 2 bad input, 130 interrupted.
"""


def add_parser(sub):
    ft = sub.add_parser(
        "fit",
        help="identify tire parameters from measured runs (TOML fit config)",
        description=HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ft.add_argument("config", help="fit TOML, e.g. configs/fit_example.toml")
    add_set_option(ft)
    ft.add_argument("--output-dir", help="write results here instead of [output] directory")
    ft.add_argument("--no-plot", action="store_true", help="skip the figures")
    ft.add_argument(
        "--wait",
        action="store_true",
        help="draw the figures before the command ends (default: a background process draws them "
        "after the result is printed and written; they appear a few seconds later)",
    )
    ft.add_argument(
        "--posterior",
        action="store_true",
        help="after the fit, sample the parameters' posterior by NUTS ([fit.posterior]: draws, warmup, "
        "chains, seed; defaults 1000, 1000, one chain per core, 0): OUTDIR/NAME.posterior.nc, a "
        "table, a corner plot and the summary in the JSON result",
    )
    ft.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_cache_options(ft)
    ft.set_defaults(func=run)


def run(args):
    if args.output_dir:  # known before anything is loaded
        check_outputs(dirs=[args.output_dir])
    # the config's sections and keys and the outputs, before JAX starts
    overrides = overrides_of(args)
    raw = schema.check(args.config, "fit", overrides).raw
    output = raw.get("output", {})
    out_dir = normal(args.output_dir or output.get("directory", "out"))
    check_outputs(files=[out_dir / f"{output.get('name', 'fit')}.json"], dirs=[out_dir])
    runs = raw.get("runs")
    vehicle = isinstance(runs, list) and any(isinstance(r, dict) and "vehicle" in r for r in runs)
    # a rig fit (no ODE) stays on the default runtime, where its results are tested
    choose_runtime("rig_fit" if is_law_fit(raw) else "vehicle_fit" if vehicle else "wheel_fit")
    stages = Stages(args.quiet)
    start_jax(args, stages, "jaxwheel.identify.report")
    return fit(
        args.config,
        output_dir=args.output_dir,
        no_plot=args.no_plot,
        progress=not args.no_progress,
        stages=stages,
        wait=args.wait,
        posterior=args.posterior,
        overrides=overrides,
    )


def fit(
    config_path,
    *,
    output_dir=None,
    no_plot=False,
    progress=True,
    stages: Stages | None = None,
    wait: bool = False,
    posterior: bool = False,
    overrides: dict | None = None,
) -> int:
    """Load the fit config, fit, print the table and write the outputs; `stages` prints the phases and
    their times on stderr. The outputs are checked (`check_outputs`) before anything compiles. The
    figures are drawn by a background process after the JSON result is written, unless `wait`. With
    `posterior` (or a [fit.posterior] table) NUTS samples the posterior after the fit's outputs are
    written; its summary then joins the JSON result."""
    import numpy as np

    from ..config.fit import load_fit_config
    from ..identify.posterior import PosteriorSettings
    from ..identify.report import (
        draw_in_background,
        figure_paths,
        run_fit,
        run_posterior,
        summary,
        table,
        write_outputs,
        write_posterior,
    )

    cfg = load_fit_config(config_path, overrides)
    settings = (
        cfg.posterior if cfg.posterior is not None else PosteriorSettings(priors=cfg.prior) if posterior else None
    )
    if settings is not None and cfg.runs and cfg.runs[0].vehicle is not None:
        if cfg.posterior is None:  # --posterior on a car: the Laplace approximation (NUTS is for wheel fits)
            settings = dataclasses.replace(settings, method="laplace")
        elif settings.method != "laplace":
            raise ValueError(
                f"{config_path}: [fit.posterior] method = {settings.method!r}: NUTS samples wheel fits only (a car's "
                'gradient is a reverse pass through four tires and Kane\'s equations); a vehicle fit takes method = "laplace"'
            )
    out_dir = normal(output_dir or cfg.output_directory)
    check_outputs(files=[out_dir / f"{cfg.output_name}.json"], dirs=[out_dir])
    if stages is not None:
        stages.done(f"loaded {config_path} and its data")
    n_data = sum(int(np.isfinite(r.values(s)).sum()) for r in cfg.runs for s in r.signals)
    n_data += sum(int(np.isfinite(np.asarray(c.values[s], float)).sum()) for c in cfg.curves for s in c.signals)
    say = lambda text: print(text, flush=True)
    say(f"jaxwheel fit {config_path}")
    for line in description_lines(cfg.description, overrides or {}):
        say(line)
    what = [f"{len(cfg.runs)} run(s)"] + ([f"{len(cfg.curves)} steady-state table(s)"] if cfg.curves else [])
    n_starts = (cfg.start is not None) + len(cfg.starts) + (cfg.global_best if cfg.global_samples else 0)
    say(
        f"  fitting {', '.join(cfg.param.names)} to {' and '.join(what)}, {n_data} samples; "
        f"{cfg.optimizer}, at most {cfg.steps} iterations, {n_starts} starts"
        + ("" if cfg.start is not None else " (no guess: the fixed sections' values break a constraint)")
    )
    phase: dict = {}

    def say_phase(text):
        # the end of the phase before (its time, on stderr), then the start of the next (stdout): in order
        now = time.perf_counter()
        if stages is not None and phase:
            stages.say(f"{phase['name']}: {now - phase['t']:.1f} s (compilation included)")
        if text:
            say(text)
        phase.update(name="global phase" if text.startswith("  global") else "local fits", t=now)

    problem, result = run_fit(cfg, progress=progress, say=say_phase)
    say_phase("")  # closes the last phase
    windows = len(cfg.continuation) * cfg.continuation_steps if cfg.runs and cfg.wheel is not None else 0
    for line in summary(result, cfg.steps, windows):
        say(line)
        if line.startswith("  WARNING: not converged"):  # the command that tries more iterations
            say(
                f"  try             jaxwheel fit {config_path} --set fit.steps={2 * cfg.steps}"
                + "".join(f" --set {k}={toml.dumps_value(v)}" for k, v in (overrides or {}).items() if k != "fit.steps")
            )
    say(table(result, cfg.truth))
    plots = cfg.plots and not no_plot
    t = time.perf_counter()
    n_figures = len(cfg.runs) + len(cfg.curves) + 1
    draw_now = plots and wait and settings is None
    if draw_now:
        say(f"  writing the JSON result and {n_figures} figure(s) to {out_dir} ...")
    bar = None
    if draw_now and progress:
        from tqdm import tqdm

        bar = tqdm(total=n_figures + 1, desc="writing", unit="file", leave=False)
    try:
        files = write_outputs(cfg, problem, result, out_dir, plots=draw_now, on_file=bar.update if bar else None)
    finally:
        if bar is not None:
            bar.close()
    for f in files:
        say(f"  wrote {f}")
    if draw_now:
        say(f"  outputs written in {time.perf_counter() - t:.1f} s")
    post = None
    if settings is not None:
        say(
            f"  posterior: NUTS from the optimum, {settings.n_chains()} chain(s) x {settings.draws} draws after "
            f"{settings.warmup} warmup (compiling on first use) ..."
            if settings.method == "nuts"
            else f"  posterior: the Laplace approximation at the optimum (Gaussian in the sampler's coordinates, mapped "
            f"onto the feasible set), {settings.n_chains()} x {settings.draws} independent draws ..."
        )
        post = run_posterior(cfg, problem, result, settings, say=say)
        say(post.table())
        say(f"  posterior: {post.wall_time:.1f} s (compilation {post.compile_time:.1f} s)")
        for f in [write_posterior(cfg, post, out_dir)] + write_outputs(
            cfg, problem, result, out_dir, plots=False, posterior=post
        ):
            say(f"  wrote {f}")
        if plots and wait:
            figures = write_outputs(cfg, problem, result, out_dir, plots=True, posterior=post)
            for f in [p for p in figures if p.suffix == ".png"]:
                say(f"  wrote {f}")
    if plots and not wait:
        job = draw_in_background(cfg, problem, result, out_dir, posterior=post)
        names = figure_paths(cfg, out_dir, post is not None)
        say(
            f"  drawing {len(names)} figure(s) in the background (process {job.pid}; --wait draws them before the "
            f"command ends): {', '.join(str(p) for p in names)}"
        )
    return 0

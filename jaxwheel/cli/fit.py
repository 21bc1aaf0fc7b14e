"""`jaxwheel fit`: identify tire parameters from measured runs."""

import argparse

from ..config import schema
from .common import Stages, add_cache_options, check_outputs, start_jax

HELP = """\
Fit slip-curve (and other) parameters to measured runs by gradient-based
optimisation through the ODE solve. The config names the fitted parameters,
optimiser, starts and bounds ([fit], [fit.start], [fit.bounds]), the fixed wheel
([joint], [body], [world], [solver] as for `simulate`), optional true values
([truth]) and the runs ([[runs]]: data file (CSV, Parquet or NetCDF), signals, weights,
sigma, window, [runs.initial], [runs.tau]). Prints a progress bar and a table,
writes a JSON result and figures (measured vs fitted, slip curves, loss history).
Example: jaxwheel fit configs/fit_example.toml
"""


def add_parser(sub):
    ft = sub.add_parser("fit", help="identify tire parameters from measured runs (TOML fit config)",
                        description=HELP, formatter_class=argparse.RawDescriptionHelpFormatter)
    ft.add_argument("config", help="fit TOML, e.g. configs/fit_example.toml")
    ft.add_argument("--output-dir", help="write results here instead of [output] directory")
    ft.add_argument("--no-plot", action="store_true", help="skip the figures")
    ft.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_cache_options(ft)
    ft.set_defaults(func=run)


def run(args):
    if args.output_dir:  # known before anything is loaded
        check_outputs(dirs=[args.output_dir])
    schema.check(args.config, "fit")  # the config's sections and keys, before JAX starts
    stages = Stages(args.quiet)
    start_jax(args, stages, "jaxwheel.identify.report")
    from ..identify.report import main_fit

    return main_fit(args.config, output_dir=args.output_dir, no_plot=args.no_plot, progress=not args.no_progress,
                    stages=stages, check_outputs=check_outputs)

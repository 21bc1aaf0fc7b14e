"""`jaxwheel plot`: a figure of a stored trajectory or sweep."""

from pathlib import Path

from .common import Stages, check_outputs, check_result, normal, parse_assignments

SWEEP_HELP = """\
Sweeps: the cases of a sweep store lie along one flat `case` dimension; the plot regrids
them by their swept parameters. A 1-parameter sweep is a line, 2 a heatmap, 3 or 4 a grid
of heatmaps of the first two (rows and columns over the others, at most 6 values each);
random or table cases that form no grid are drawn as points.
  --x/--y NAME            the swept parameters on the axes (default: the first two)
  --select NAME=VALUE     fix a swept parameter at its nearest value (printed), or pick
                          along a dimension (case=3, time=0.5); repeatable
  --reduce HOW            time: final (default: last finite sample), max, min, mean,
                          absmax, or '' to keep time as a dimension; max, min, mean and
                          absmax also reduce every swept parameter off the axes
  --reduce NAME=HOW       reduce one parameter (max, min, mean, absmax) or time; repeatable
Examples:
  jaxwheel plot out/sweep_braking.zarr --var braking_distance
  jaxwheel plot out/sweep_braking.zarr --var braking_distance --x joint.mu_S --y joint.mu_A \\
      --select initial.vx=20 --select joint.sAdhesion=0.04
  jaxwheel plot out/sweep_braking.zarr --var braking_distance --x initial.vx --y joint.mu_S --reduce mean
  jaxwheel plot STORE.zarr --var f_long --reduce absmax --reduce joint.mu_A=max
"""


def add_parser(sub):
    import argparse

    pl = sub.add_parser(
        "plot",
        help="plot a stored trajectory or sweep to PNG (or PDF, SVG)",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=SWEEP_HELP,
        description="Plot a stored result: the dashboard of a wheel or vehicle trajectory written by "
        "`jaxwheel simulate` (--kind dashboard, the default for one trajectory), a wheel's "
        "slip curve with the operating points (--kind slip-curve), or a sweep variable over "
        "the swept parameters (--kind sweep --var NAME).",
    )
    pl.add_argument("trajectory", help="a trajectory (.nc) or sweep store (.nc, .zarr)")
    pl.add_argument("-o", "--output", help="figure path, format by suffix (default: PNG beside the input)")
    pl.add_argument("--kind", default="auto", choices=("auto", "dashboard", "slip-curve", "sweep"))
    pl.add_argument("--var", help="sweep variable to plot (e.g. distance, braking_distance, final_speed)")
    pl.add_argument("--x", help="swept parameter on the x axis (default: the first swept one)")
    pl.add_argument("--y", help="swept parameter on the y axis of the heatmap (default: the second swept one)")
    pl.add_argument(
        "--reduce",
        action="append",
        metavar="[NAME=]HOW",
        help="time reduction final|max|min|mean|absmax ('' keeps time; max/min/mean/absmax also reduce "
        "the swept parameters off the axes), or NAME=HOW for one parameter (repeatable)",
    )
    pl.add_argument(
        "--select",
        action="append",
        metavar="NAME=VALUE",
        help="fix a swept parameter (nearest value) or pick along a dimension, e.g. "
        "--select joint.mu_S=0.3 or --select case=3 (repeatable)",
    )
    pl.add_argument("--title", help="figure title")
    pl.set_defaults(func=run)


def parse_reduce(items) -> tuple[str | None, dict]:
    """(HOW for time and the free parameters, {NAME: HOW}) from repeated --reduce options."""
    bare, named, seen = "final", {}, None
    for item in items or ():
        name, sep, how = item.rpartition("=")
        if sep:
            if not name.strip():
                raise ValueError(f"--reduce {item!r}: expected HOW or NAME=HOW")
            named[name.strip()] = how.strip() or None
        else:
            if seen is not None:
                raise ValueError(f"--reduce {seen!r} and --reduce {item!r}: give one bare HOW (NAME=HOW for more)")
            seen = item
            bare = item.strip() or None
    return bare, named


def viz_module():
    try:
        from .. import viz
    except ImportError as e:  # the plotting stack is the optional [viz] extra
        raise ValueError(f"{e} (pip install 'jaxwheel[viz]')") from None
    return viz


def run(args):
    stages = Stages(args.quiet)
    reduce, reduce_dims = parse_reduce(args.reduce)
    select = parse_assignments(args.select, "--select", "NAME=VALUE")
    out = normal(args.output) if args.output else normal(Path(args.trajectory).with_suffix(".png"))
    check_outputs(files=[out])  # before the data is read
    check_result(args.trajectory, "plot")  # before matplotlib and xarray are imported
    viz = viz_module()
    from ..storage.atomic import atomic_path

    # a sweep figure of one variable reads only that variable (a sweep store may hold trajectories)
    only = [args.var] if args.var and args.kind in ("auto", "sweep") else None
    notes = []
    stages.mark()
    ds = viz.load_result(args.trajectory, select, variables=only, notes=notes)
    stages.done(f"read {args.trajectory}")  # printed at its end: a bad --select stays the only line
    with stages(f"plotting {out}"), atomic_path(out) as tmp:
        viz.plot(
            ds,
            tmp,
            kind=args.kind,
            var=args.var,
            x=args.x,
            y=args.y,
            reduce=reduce,
            reduce_dims=reduce_dims,
            title=args.title,
            source=args.trajectory,
            notes=notes,
        )
    for note in notes:
        print(f"  {note}")
    print(f"wrote {out}")
    return 0

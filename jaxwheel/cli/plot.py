"""`jaxwheel plot`: a figure of a stored trajectory or sweep."""

from pathlib import Path

from .common import check_outputs, parse_assignments


def add_parser(sub):
    pl = sub.add_parser("plot", help="plot a stored trajectory or sweep to PNG (or PDF, SVG)",
                        description="Plot a stored result: the dashboard of a trajectory written by `jaxwheel "
                                    "simulate` (--kind dashboard, the default for one trajectory), its slip curve "
                                    "with the operating points (--kind slip-curve), or a heatmap / line plot of a "
                                    "sweep variable over the swept coordinates (--kind sweep --var NAME).")
    pl.add_argument("trajectory", help="a trajectory (.nc) or sweep store (.nc, .zarr)")
    pl.add_argument("-o", "--output", help="figure path, format by suffix (default: PNG beside the input)")
    pl.add_argument("--kind", default="auto", choices=("auto", "dashboard", "slip-curve", "sweep"))
    pl.add_argument("--var", help="sweep variable to plot (e.g. distance, final_speed)")
    pl.add_argument("--x", help="sweep coordinate on the x axis (default: the first swept one)")
    pl.add_argument("--y", help="second sweep coordinate (heatmap, or one line per value with --kind sweep)")
    pl.add_argument("--reduce", default="final", choices=("final", "max", "min", "mean", "absmax", ""),
                    help="how a time dimension collapses in a sweep figure ('' keeps it)")
    pl.add_argument("--select", action="append", metavar="DIM=VALUE",
                    help="pick sweep members (nearest coordinate value; repeatable), e.g. --select case=3")
    pl.add_argument("--title", help="figure title")
    pl.set_defaults(func=run)


def viz_module():
    try:
        from .. import viz
    except ImportError as e:  # the plotting stack is the optional [viz] extra
        raise ValueError(f"{e} (pip install 'jaxwheel[viz]')") from None
    return viz


def run(args):
    out = Path(args.output) if args.output else Path(args.trajectory).with_suffix(".png")
    check_outputs(files=[out])  # before the data is read
    viz = viz_module()
    from ..storage.atomic import atomic_path

    # a sweep figure of one variable reads only that variable (a sweep store may hold trajectories)
    only = [args.var] if args.var and args.kind in ("auto", "sweep") else None
    ds = viz.load_result(args.trajectory, parse_assignments(args.select, "--select", "DIM=VALUE"), variables=only)
    with atomic_path(out) as tmp:
        viz.plot(ds, tmp, kind=args.kind, var=args.var, x=args.x, y=args.y, reduce=args.reduce or None, title=args.title)
    print(f"wrote {out}")
    return 0

"""`jaxwheel render`: an animation (.mp4, .gif, .png) or interactive viewer (.html) of a stored trajectory."""

import argparse
import json
import time
from pathlib import Path

from .common import check_outputs, check_result, normal, parse_assignments
from .plot import viz_module


def add_parser(sub):
    r = sub.add_parser(
        "render",
        help="animate a stored trajectory: .mp4, .gif, .png (one frame) or .html",
        description="Draw the wheel as the spec describes it (tire of the given radius, width and "
        "color, two rim spokes turning with it), the ground with the contact track, "
        "force arrows and a time label, seen by a camera that follows the wheel. "
        "A vehicle trajectory (car or quarter car) draws the chassis in its pose and "
        "every wheel steered and spinning, each wheel's track and forces, on its road "
        "(split-mu zones coloured, bumps shaded), seen by a chase camera. "
        ".html writes a self-contained interactive viewer with a time slider.",
    )
    r.add_argument("trajectory", help="a trajectory (.nc), or a sweep store with --select")
    r.add_argument(
        "-o", "--output", help="wheel.mp4, wheel.gif, frame.png or view.html (default: MP4 beside the input)"
    )
    r.add_argument("--fps", type=float, default=30.0, help="video frames per second (default 30)")
    r.add_argument("--speed", type=float, default=1.0, help="playback speed, 1 = real time, 0.25 = slow motion")
    r.add_argument("--size", type=_size, default=(640, 480), help="WIDTHxHEIGHT in pixels (default 640x480)")
    r.add_argument("--t0", type=float, help="first simulated time to show [s]")
    r.add_argument("--t1", type=float, help="last simulated time to show [s]")
    r.add_argument("--no-forces", action="store_true", help="no contact-force arrows")
    r.add_argument(
        "--camera",
        choices=("chase", "follow", "fixed"),
        help="chase: behind, along the path (default for vehicles); follow: from a fixed direction, "
        "moving along (default for a wheel); fixed: one camera seeing the whole path",
    )
    r.add_argument("--supersample", type=int, default=1, help="anti-aliasing factor (2: 4x slower)")
    r.add_argument("--select", action="append", metavar="DIM=VALUE", help="pick one member of a sweep")
    r.set_defaults(func=run)


def _size(text):
    w, sep, h = text.lower().partition("x")
    try:
        size = (int(w), int(h))
    except ValueError:
        raise argparse.ArgumentTypeError(f"size {text!r}: expected WIDTHxHEIGHT, e.g. 640x480") from None
    if min(size) < 16:
        raise argparse.ArgumentTypeError(f"size {text!r}: at least 16x16")
    return size


def run(args):
    out = normal(args.output) if args.output else normal(Path(args.trajectory).with_suffix(".mp4"))
    suffix = out.suffix.lower()
    # the output is checked before the data is read
    if suffix not in (".html", ".mp4", ".gif", ".png"):
        raise ValueError(f"{out}: output must end in .mp4, .gif, .png (one frame) or .html (interactive)")
    check_outputs(files=[out])
    check_result(args.trajectory, "render")  # before the drawing code is imported
    viz = viz_module()
    from ..storage.atomic import atomic_path

    ds = viz.load_result(args.trajectory, parse_assignments(args.select, "--select", "DIM=VALUE"))
    if "x" in ds.variables and not viz.is_trajectory(ds):
        raise ValueError(f"{args.trajectory}: {how_to_pick(ds, viz.select_members)}")
    t = time.perf_counter()
    notes = []
    with atomic_path(out) as tmp:
        if suffix == ".html":
            if args.t0 is not None or args.t1 is not None:
                notes.append(
                    "  note: --t0 and --t1 do not apply to .html (the viewer shows the whole run, with a time slider)"
                )
            viz.write_html(ds, tmp, size=args.size, speed=args.speed)
        else:
            scene = viz.scene_of(ds, forces=not args.no_forces)
            notes += clipped(args.t0, args.t1, scene.t0, scene.t1)
            try:
                viz.render_animation(
                    scene,
                    tmp,
                    fps=args.fps,
                    speed=args.speed,
                    size=args.size,
                    forces=not args.no_forces,
                    t_range=(args.t0, args.t1),
                    camera=args.camera,
                    supersample=args.supersample,
                    progress=not args.quiet,
                )
            except ImportError as e:
                raise ValueError(str(e)) from None
    for note in notes:
        print(note)
    print(f"wrote {out} in {time.perf_counter() - t:.1f} s")
    return 0


def clipped(t0, t1, start: float, end: float) -> list[str]:
    """Notes for a --t0/--t1 window that reaches past the trajectory (it is clipped to it)."""
    notes = []
    if t0 is not None and t0 < start:
        notes.append(f"  note: --t0 {t0:g} is before the trajectory's start: rendered from t = {start:g} s")
    if t1 is not None and t1 > end:
        notes.append(f"  note: --t1 {t1:g} is past the trajectory's end: rendered up to t = {end:g} s")
    return notes


def how_to_pick(ds, select_members=None) -> str:
    """What to say when `render` is given a sweep store without --select: its dimensions, the swept
    parameters and a --select that picks one member (a sweep's cases carry the swept values as
    coordinates)."""
    dims = [d for d in ds["x"].dims if d != "time"]
    named = json.loads(ds.attrs.get("swept_parameters", "[]"))  # the sweep's order
    swept = [str(c) for c in ds.coords if "." in str(c) and set(ds[c].dims) <= set(dims) and ds[c].ndim]
    swept = sorted(swept, key=lambda c: named.index(c) if c in named else len(named))
    picks = " ".join(f"--select {d}=0" for d in dims)
    text = (
        f"holds {int(ds['x'].size // max(ds.sizes.get('time', 1), 1))} trajectories (dimensions "
        f"{', '.join(f'{d} = {ds.sizes[d]}' for d in dims)}); render one member: {picks}"
    )
    first = {c: ds[c].values.ravel()[0] for c in swept}
    try:  # offered only where --select takes a swept parameter's value
        select_members is not None and select_members(ds, first)
    except ValueError:
        first = {}
    if first:
        text += f", or by its swept parameters ({', '.join(swept)}; nearest value), e.g. " + " ".join(
            f"--select {c}={v:.6g}" for c, v in first.items()
        )
    return text

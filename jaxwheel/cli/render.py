"""`jaxwheel render`: an animation (.mp4, .gif, .png) or interactive viewer (.html) of a stored trajectory."""

import argparse
import time
from pathlib import Path

from .common import parse_assignments
from .plot import viz_module


def add_parser(sub):
    r = sub.add_parser("render", help="animate a stored trajectory: .mp4, .gif, .png (one frame) or .html",
                       description="Draw the wheel as the spec describes it (tire of the given radius, width and "
                                   "color, two rim spokes turning with it), the ground with the contact track, "
                                   "force arrows and a time label, seen by a camera that follows the wheel. "
                                   "A vehicle trajectory (car or quarter car) draws the chassis in its pose and "
                                   "every wheel steered and spinning, each wheel's track and forces, on its road "
                                   "(split-mu zones coloured, bumps shaded), seen by a chase camera. "
                                   ".html writes a self-contained interactive viewer with a time slider.")
    r.add_argument("trajectory", help="a trajectory (.nc), or a sweep store with --select")
    r.add_argument("-o", "--output", help="wheel.mp4, wheel.gif, frame.png or view.html (default: MP4 beside the input)")
    r.add_argument("--fps", type=float, default=30.0, help="video frames per second (default 30)")
    r.add_argument("--speed", type=float, default=1.0, help="playback speed, 1 = real time, 0.25 = slow motion")
    r.add_argument("--size", type=_size, default=(640, 480), help="WIDTHxHEIGHT in pixels (default 640x480)")
    r.add_argument("--t0", type=float, help="first simulated time to show [s]")
    r.add_argument("--t1", type=float, help="last simulated time to show [s]")
    r.add_argument("--no-forces", action="store_true", help="no contact-force arrows")
    r.add_argument("--camera", choices=("chase", "follow", "fixed"),
                   help="chase: behind, along the path (default for vehicles); follow: from a fixed direction, "
                        "moving along (default for a wheel); fixed: one camera seeing the whole path")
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
    viz = viz_module()
    ds = viz.load_result(args.trajectory, parse_assignments(args.select, "--select", "DIM=VALUE"))
    out = Path(args.output) if args.output else Path(args.trajectory).with_suffix(".mp4")
    suffix = out.suffix.lower()
    t = time.perf_counter()
    if suffix == ".html":
        path = viz.write_html(ds, out, size=args.size, speed=args.speed)
    elif suffix in (".mp4", ".gif", ".png"):
        try:
            path = viz.render_animation(ds, out, fps=args.fps, speed=args.speed, size=args.size,
                                        forces=not args.no_forces, t_range=(args.t0, args.t1),
                                        camera=args.camera, supersample=args.supersample)
        except ImportError as e:
            raise ValueError(str(e)) from None
    else:
        raise ValueError(f"{out}: output must end in .mp4, .gif, .png (one frame) or .html (interactive)")
    print(f"wrote {path} in {time.perf_counter() - t:.1f} s")
    return 0

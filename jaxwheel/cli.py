"""The `jaxwheel` console command."""

import argparse
import os
import sys
import time
import tomllib
from pathlib import Path

SIMULATE_HELP = """\
Simulate one SlippingWheel from a TOML config and write the trajectory (NetCDF)
and a PNG of the key signals. The config sections are [joint] (every
SlipWheelJoint parameter: radius, mu_A, mu_S, sAdhesion, sSlide, vAdhesion_min,
vSlide_min, v_small, c_z, d_z, elastic_contact, sequence, ...), [body] (m,
I_axis, I_long), [world] (g, n), [road] (type = flat, incline, bumps,
height_map, oscillating or split_mu, and that road's fields; sets surface =
true), [initial] (x, z, angles, der_angles, vx, vz, y, vy), [time] (t0, t1,
n_save), [solver] (rtol, atol, max_steps, method = "tsit5" | "kvaerno5") and [output] (directory, name,
trajectory, plot). Unknown keys are errors.
A config with a [vehicle] (four-wheel car) or [quarter_car] section simulates a
vehicle instead (see jaxwheel/vehicle/config.py for its sections).
Example: jaxwheel simulate configs/default.toml --set joint.mu_A=1.1
         jaxwheel simulate configs/car_step_steer.toml --set initial.speed=25
"""


def _parse_assignments(items, flag: str, form: str) -> dict:
    """{key: value} from repeated `flag KEY=VALUE` options; values are read as TOML, else kept as text."""
    out = {}
    for item in items or ():
        key, sep, value = item.partition("=")
        if not sep:
            raise ValueError(f"{flag} {item!r}: expected {form}")
        try:
            out[key.strip()] = tomllib.loads(f"v = {value}")["v"]
        except tomllib.TOMLDecodeError:
            out[key.strip()] = value
    return out


def _setup_jax(cache_dir):
    import jax

    jax.config.update("jax_enable_x64", True)
    cache_dir = cache_dir or os.environ.get("JAXWHEEL_COMPILATION_CACHE")
    if cache_dir and os.environ.get("EQX_ON_ERROR") not in ("nan", "off"):
        # equinox's runtime checks are host callbacks, and JAX never caches an
        # executable that holds one; jaxwheel validates inputs before compiling.
        print("jaxwheel: note: the compilation cache only takes effect with EQX_ON_ERROR=nan set "
              "in the environment", file=sys.stderr)
    if cache_dir:
        jax.config.update("jax_compilation_cache_dir", str(cache_dir))
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
        jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)


def _time_to_rolling(ts, v_slip, vAdhesion):
    import numpy as np

    rolling = np.asarray(v_slip) < np.asarray(vAdhesion)
    # first time after which the contact stays in adhesion
    if not rolling[-1]:
        return None
    idx = len(rolling) - np.argmax(~rolling[::-1]) if (~rolling).any() else 0
    return float(ts[idx])


def cmd_simulate(args):
    _setup_jax(args.compilation_cache)
    import jax
    import numpy as np

    from .config import load_config
    from .io import save_trajectory, to_dataset
    from .simulate import simulate

    overrides = _parse_assignments(args.set, "--set", "section.key=value")
    from .config import is_vehicle_config

    if is_vehicle_config(args.config):  # a [vehicle] or [quarter_car] config: jaxwheel.vehicle
        from .vehicle.cli import simulate_command

        return simulate_command(args, overrides)
    cfg = load_config(args.config, overrides)
    state0 = cfg.state0()
    t = time.perf_counter()
    traj = simulate(cfg.wheel, state0, cfg.ts, rtol=cfg.rtol, atol=cfg.atol, max_steps=cfg.max_steps, solver=cfg.solver())
    jax.block_until_ready(traj.x)
    wall = time.perf_counter() - t
    out_dir = Path(args.output_dir) if args.output_dir else cfg.output_directory
    files = []
    if cfg.write_trajectory:
        files.append(save_trajectory(out_dir / f"{cfg.output_name}.nc", traj, cfg.wheel, config_text=cfg.source))
    if cfg.write_plot and not args.no_plot:
        from .viz import plot_trajectory

        files.append(plot_trajectory(to_dataset(traj, cfg.wheel), out_dir / f"{cfg.output_name}.png", title=f"{args.config}: {traj.messages()[0]}"))

    ok = np.asarray(traj.ts) <= float(traj.t_end)
    last = int(np.flatnonzero(ok)[-1])
    e = np.asarray(traj.energy)
    t_roll = _time_to_rolling(np.asarray(traj.ts)[ok], np.asarray(traj.v_slip)[ok], np.asarray(traj.vAdhesion)[ok])
    speed = float(np.linalg.norm(np.asarray(traj.v_0)[last]))
    print(f"jaxwheel simulate {args.config}")
    if cfg.description:
        print(f"  {cfg.description}")
    print(f"  status          {traj.messages()[0]}")
    print(f"  simulated       {float(traj.ts[0]):.3g} .. {float(traj.t_end):.4g} s in {int(traj.num_steps)} steps "
          f"({int(traj.num_accepted_steps)} accepted), {wall:.2f} s wall (compile included)")
    print(f"  final centre    x = {float(traj.x[last]):+.4f} m, y = {float(traj.y[last]):.4f} m, z = {float(traj.z[last]):+.4f} m")
    print(f"  final speed     |v_0| = {speed:.4f} m/s, w_roll = {float(traj.w_roll[last]):+.4f} rad/s, "
          f"w_axis = {float(traj.w_axis[last]):+.4f} rad/s")
    print(f"  normal force    f_n in [{float(np.min(np.asarray(traj.f_n)[ok])):.4g}, {float(np.max(np.asarray(traj.f_n)[ok])):.4g}] N")
    print(f"  energy          {e[0]:.4g} J -> {e[last]:.4g} J (dissipated {e[0] - e[last]:.4g} J)")
    print(f"  rolling from    {'t = %.3f s' % t_roll if t_roll is not None else 'not reached'} (v_slip < vAdhesion)")
    for f in files:
        print(f"  wrote           {f}")
    return 0 if int(traj.status) in (0,) else 3


def _viz():
    try:
        from . import viz
    except ImportError as e:  # the plotting stack is the optional [viz] extra
        raise ValueError(f"{e} (pip install 'jaxwheel[viz]')") from None
    return viz


def cmd_plot(args):
    viz = _viz()
    # a sweep figure of one variable reads only that variable (a sweep store may hold trajectories)
    only = [args.var] if args.var and args.kind in ("auto", "sweep") else None
    ds = viz.load_result(args.trajectory, _parse_assignments(args.select, "--select", "DIM=VALUE"), variables=only)
    out = Path(args.output) if args.output else Path(args.trajectory).with_suffix(".png")
    print(f"wrote {viz.plot(ds, out, kind=args.kind, var=args.var, x=args.x, y=args.y, reduce=args.reduce or None, title=args.title)}")
    return 0


def _size(text):
    w, sep, h = text.lower().partition("x")
    try:
        size = (int(w), int(h))
    except ValueError:
        raise argparse.ArgumentTypeError(f"size {text!r}: expected WIDTHxHEIGHT, e.g. 640x480") from None
    if min(size) < 16:
        raise argparse.ArgumentTypeError(f"size {text!r}: at least 16x16")
    return size


def cmd_render(args):
    viz = _viz()
    ds = viz.load_result(args.trajectory, _parse_assignments(args.select, "--select", "DIM=VALUE"))
    out = Path(args.output) if args.output else Path(args.trajectory).with_suffix(".mp4")
    suffix = out.suffix.lower()
    t = time.perf_counter()
    if suffix == ".html":
        path = viz.write_html(ds, out, size=args.size, speed=args.speed)
    elif suffix in (".mp4", ".gif", ".png"):
        try:
            path = viz.render_animation(ds, out, fps=args.fps, speed=args.speed, size=args.size,
                                        forces=not args.no_forces, t_range=(args.t0, args.t1),
                                        supersample=args.supersample)
        except ImportError as e:
            raise ValueError(str(e)) from None
    else:
        raise ValueError(f"{out}: output must end in .mp4, .gif, .png (one frame) or .html (interactive)")
    print(f"wrote {path} in {time.perf_counter() - t:.1f} s")
    return 0


SWEEP_HELP = """\
Run a parameter sweep from a TOML file: the base wheel ([joint], [body], [world],
[initial], [time], [solver] as for `simulate`), the swept parameters
([sweep.parameters]: values, linspace, logspace, geomspace, arange grids;
uniform, loguniform, normal, integers random draws with [sweep] samples, seed;
[sweep.table] explicit cases) and the outputs ([outputs] directory, name,
metrics, trajectories). Results go to a zarr store written chunk by chunk;
an interrupted sweep continues with --resume.
Example: jaxwheel sweep configs/sweep_braking.toml
"""


def _parse_shard(text):
    i, sep, n = (text or "").partition("/")
    try:
        i, n = int(i), int(n)
    except ValueError:
        raise ValueError(f"--shard {text!r}: expected i/N, e.g. 0/4") from None
    if not (sep and 0 <= i < n):
        raise ValueError(f"--shard {text!r}: expected i/N with 0 <= i < N")
    return i, n


def cmd_sweep(args):
    shard = _parse_shard(args.shard) if args.shard else None
    if args.merge is not None and (shard or args.scheduler):
        raise ValueError("--merge N combines finished shard stores; give it without --shard and --scheduler")
    import jax

    # One XLA CPU device per core: must be set before JAX initialises its backend, which
    # parsing the config already does (when main() is called from a process whose JAX is
    # running, keep its devices).
    try:
        jax.config.update("jax_num_cpu_devices", args.devices or os.cpu_count() or 1)
    except RuntimeError:
        print(f"  note            JAX is already initialised: using its {len(jax.devices('cpu'))} CPU device(s)")
    _setup_jax(args.compilation_cache)
    from .sweep_spec import load_sweep

    spec = load_sweep(args.config)  # every config error is raised here, before any compilation
    if args.chunk_size:
        import dataclasses

        if args.chunk_size % spec.batch_size:
            raise ValueError(f"--chunk-size {args.chunk_size}: must be a multiple of [sweep] batch_size = {spec.batch_size}")
        spec = dataclasses.replace(spec, chunk_size=args.chunk_size)
    store = Path(args.output_dir) / f"{spec.output_name}.zarr" if args.output_dir else spec.store_path
    from . import sweep

    print(f"jaxwheel sweep {args.config}: {spec.n_cases} cases in {spec.n_chunks} chunks of {spec.chunk_size}, "
          f"swept {', '.join(spec.names)}", flush=True)
    if args.merge is not None:
        result = sweep.merge_shards(spec, args.merge, store=store, resume=args.resume, overwrite=args.overwrite,
                                    progress=not args.no_progress)
    else:
        where = f"Dask scheduler {args.scheduler}" if args.scheduler else f"{len(jax.devices('cpu'))} CPU device(s)"
        print(f"  running on      {where}" + (f", shard {shard[0]}/{shard[1]}" if shard else ""), flush=True)
        result = sweep.run_sweep(spec, store=store, resume=args.resume, overwrite=args.overwrite,
                                 scheduler=args.scheduler, shard=shard, progress=not args.no_progress)
    print(result.summary())
    if result.interrupted:
        return 130
    return 0 if result.complete else 1


FIT_HELP = """\
Fit slip-curve (and other) parameters to measured runs by gradient-based
optimisation through the ODE solve. The config names the fitted parameters,
optimiser, starts and bounds ([fit], [fit.start], [fit.bounds]), the fixed wheel
([joint], [body], [world], [solver] as for `simulate`), optional true values
([truth]) and the runs ([[runs]]: data file (CSV, Parquet or NetCDF), signals, weights,
sigma, window, [runs.initial], [runs.tau]). Prints a progress bar and a table,
writes a JSON result and figures (measured vs fitted, slip curves, loss history).
Example: jaxwheel fit configs/fit_example.toml
"""


def cmd_fit(args):
    _setup_jax(args.compilation_cache)
    from .identify.report import main_fit

    return main_fit(args.config, output_dir=args.output_dir, no_plot=args.no_plot, progress=not args.no_progress)


def build_parser():
    p = argparse.ArgumentParser(
        prog="jaxwheel",
        description="Wheels with slip-dependent friction (Multibody.jl's SlipWheelJoint) in JAX.",
    )
    sub = p.add_subparsers(dest="command", required=True)
    s = sub.add_parser("simulate", help="simulate one wheel (or a vehicle) from a TOML config", description=SIMULATE_HELP,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    s.add_argument("config", help="TOML config, e.g. configs/default.toml")
    s.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE", help="override a config value (repeatable)")
    s.add_argument("--output-dir", help="write results here instead of [output] directory")
    s.add_argument("--no-plot", action="store_true", help="skip the PNG")
    s.add_argument("--compilation-cache", metavar="DIR",
                   help="JAX persistent compilation cache directory (or env JAXWHEEL_COMPILATION_CACHE): "
                        "a second run reuses the compiled solver; needs EQX_ON_ERROR=nan in the environment")
    s.set_defaults(func=cmd_simulate)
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
    pl.set_defaults(func=cmd_plot)
    r = sub.add_parser("render", help="animate a stored trajectory: .mp4, .gif, .png (one frame) or .html",
                       description="Draw the wheel as the spec describes it (tire of the given radius, width and "
                                   "color, two rim spokes turning with it), the ground with the contact track, "
                                   "force arrows and a time label, seen by a camera that follows the wheel. "
                                   ".html writes a self-contained interactive viewer with a time slider.")
    r.add_argument("trajectory", help="a trajectory (.nc), or a sweep store with --select")
    r.add_argument("-o", "--output", help="wheel.mp4, wheel.gif, frame.png or view.html (default: MP4 beside the input)")
    r.add_argument("--fps", type=float, default=30.0, help="video frames per second (default 30)")
    r.add_argument("--speed", type=float, default=1.0, help="playback speed, 1 = real time, 0.25 = slow motion")
    r.add_argument("--size", type=_size, default=(640, 480), help="WIDTHxHEIGHT in pixels (default 640x480)")
    r.add_argument("--t0", type=float, help="first simulated time to show [s]")
    r.add_argument("--t1", type=float, help="last simulated time to show [s]")
    r.add_argument("--no-forces", action="store_true", help="no contact-force arrows")
    r.add_argument("--supersample", type=int, default=1, help="anti-aliasing factor (2: 4x slower)")
    r.add_argument("--select", action="append", metavar="DIM=VALUE", help="pick one member of a sweep")
    r.set_defaults(func=cmd_render)
    sw = sub.add_parser("sweep", help="run a parameter sweep from a TOML file into a zarr store",
                        description=SWEEP_HELP, formatter_class=argparse.RawDescriptionHelpFormatter)
    sw.add_argument("config", help="sweep TOML, e.g. configs/sweep_braking.toml")
    sw.add_argument("--resume", action="store_true", help="continue an interrupted sweep (keeps completed chunks)")
    sw.add_argument("--overwrite", action="store_true", help="replace an existing store")
    sw.add_argument("--output-dir", help="write the store here instead of [outputs] directory")
    sw.add_argument("--devices", type=int, metavar="N", help="XLA CPU devices, one thread each (default: all cores)")
    sw.add_argument("--chunk-size", type=int, metavar="N", help="override [sweep] chunk_size")
    sw.add_argument("--scheduler", metavar="ADDRESS", help="Dask scheduler, e.g. tcp://host:8786: chunks become tasks "
                    "on its workers, which write to the same store (a shared file system)")
    sw.add_argument("--shard", metavar="I/N", help="do only shard I of N (chunks I, I+N, ...) into its own store, "
                    "e.g. a SLURM array task; then --merge N")
    sw.add_argument("--merge", type=int, metavar="N", help="combine the N finished shard stores into the final store")
    sw.add_argument("--no-progress", action="store_true", help="no progress bar")
    sw.add_argument("--compilation-cache", metavar="DIR", help="JAX persistent compilation cache directory")
    sw.set_defaults(func=cmd_sweep)
    ft = sub.add_parser("fit", help="identify tire parameters from measured runs (TOML fit config)",
                        description=FIT_HELP, formatter_class=argparse.RawDescriptionHelpFormatter)
    ft.add_argument("config", help="fit TOML, e.g. configs/fit_example.toml")
    ft.add_argument("--output-dir", help="write results here instead of [output] directory")
    ft.add_argument("--no-plot", action="store_true", help="skip the figures")
    ft.add_argument("--no-progress", action="store_true", help="no progress bar")
    ft.add_argument("--compilation-cache", metavar="DIR", help="JAX persistent compilation cache directory")
    ft.set_defaults(func=cmd_fit)
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except ValueError as e:
        print(f"jaxwheel: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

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
I_axis, I_long), [world] (g, n), [initial] (x, z, angles, der_angles, vx, vz,
y, vy), [time] (t0, t1, n_save), [solver] (rtol, atol, max_steps) and [output]
(directory, name, trajectory, plot). Unknown keys are errors.
Example: jaxwheel simulate configs/default.toml --set joint.mu_A=1.1
"""


def _parse_set(items):
    out = {}
    for item in items or ():
        key, sep, value = item.partition("=")
        if not sep:
            raise ValueError(f"--set {item!r}: expected section.key=value")
        try:
            out[key.strip()] = tomllib.loads(f"v = {value}")["v"]
        except tomllib.TOMLDecodeError:
            out[key.strip()] = value
    return out


def _setup_jax(cache_dir):
    import jax

    jax.config.update("jax_enable_x64", True)
    cache_dir = cache_dir or os.environ.get("JAXWHEEL_COMPILATION_CACHE")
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

    cfg = load_config(args.config, _parse_set(args.set))
    state0 = cfg.state0()
    t = time.perf_counter()
    traj = simulate(cfg.wheel, state0, cfg.ts, rtol=cfg.rtol, atol=cfg.atol, max_steps=cfg.max_steps)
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


def cmd_plot(args):
    from .io import load_trajectory
    from .viz import plot_trajectory

    ds = load_trajectory(args.trajectory)
    out = Path(args.output) if args.output else Path(args.trajectory).with_suffix(".png")
    print(f"wrote {plot_trajectory(ds, out)}")
    return 0


def build_parser():
    p = argparse.ArgumentParser(
        prog="jaxwheel",
        description="Wheels with slip-dependent friction (Multibody.jl's SlipWheelJoint) in JAX.",
    )
    sub = p.add_subparsers(dest="command", required=True)
    s = sub.add_parser("simulate", help="simulate one wheel from a TOML config", description=SIMULATE_HELP,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    s.add_argument("config", help="TOML config, e.g. configs/default.toml")
    s.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE", help="override a config value (repeatable)")
    s.add_argument("--output-dir", help="write results here instead of [output] directory")
    s.add_argument("--no-plot", action="store_true", help="skip the PNG")
    s.add_argument("--compilation-cache", metavar="DIR",
                   help="JAX persistent compilation cache directory (or env JAXWHEEL_COMPILATION_CACHE): "
                        "a second run reuses the compiled solver")
    s.set_defaults(func=cmd_simulate)
    pl = sub.add_parser("plot", help="plot a stored trajectory (.nc) to PNG",
                        description="Plot the key signals of a trajectory written by `jaxwheel simulate`.")
    pl.add_argument("trajectory", help="a .nc file from jaxwheel simulate")
    pl.add_argument("-o", "--output", help="PNG path (default: beside the trajectory)")
    pl.set_defaults(func=cmd_plot)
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

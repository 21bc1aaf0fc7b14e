"""`jaxwheel simulate`: one wheel, or a vehicle (a config with [vehicle] or [quarter_car])."""

import argparse
import time

from ..config import schema
from .common import (
    Stages,
    add_cache_options,
    add_set_option,
    cache_line,
    check_outputs,
    choose_runtime,
    description_lines,
    normal,
    overrides_of,
    prefetch,
    runtime_line,
    start_jax,
)

HELP = """\
Simulate one SlippingWheel from a TOML config and write the trajectory (NetCDF)
and a PNG of the key signals. The config sections are [joint] (every
SlipWheelJoint parameter: radius, mu_A, mu_S, sAdhesion, sSlide, vAdhesion_min,
vSlide_min, v_small, c_z, d_z, elastic_contact, sequence, ...), [body] (m,
I_axis, I_long), [world] (g, n), [tau] (the axle torque that drives or brakes
the wheel, N*m: value = constant, or times = [...] and values = [...], a table),
[road] (type = flat, incline, bumps, height_map, oscillating or split_mu, and
that road's fields; sets surface = true), [initial] (x, z, angles, der_angles,
vx, vz, y, vy), [time] (t0, t1, n_save), [solver] (rtol, atol, max_steps,
method = "tsit5" | "unrolled_tsit5" | "stiff" | "auto") and [output]
(directory, name, trajectory, plot). Unknown keys are errors.
A config with a [vehicle] (four-wheel car) or [quarter_car] section simulates a
vehicle instead. docs/cli.md describes every section, with an example of each.
Output paths are relative to the working directory.
Example: jaxwheel simulate configs/default.toml --set joint.mu_A=1.1
         jaxwheel simulate configs/default.toml --set tau.value=-2.0
         jaxwheel simulate configs/car_step_steer.toml --set initial.speed=25
Exit status: 0 done, 2 bad input, 3 the solve ended early (its status says why),
130 interrupted.
"""


def add_parser(sub):
    s = sub.add_parser(
        "simulate",
        help="simulate one wheel (or a vehicle) from a TOML config",
        description=HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    s.add_argument("config", help="TOML config, e.g. configs/default.toml")
    add_set_option(s)
    s.add_argument("--output-dir", help="write results here instead of [output] directory")
    s.add_argument("--no-plot", action="store_true", help="skip the PNG")
    add_cache_options(s)
    s.set_defaults(func=run)


def _outputs(args, checked):
    """(.nc, .png, whether to plot) of a wheel or vehicle config ([output]; `--output-dir` instead of
    its directory), relative to the working directory, checked writable before any work."""
    out = checked.raw.get("output", {})
    out_dir = normal(args.output_dir or out.get("directory", "out"))
    name = out.get("name", "vehicle" if checked.kind == "vehicle" else "trajectory")
    nc, png = out_dir / f"{name}.nc", out_dir / f"{name}.png"
    plot = out.get("plot", True) and not args.no_plot
    check_outputs(files=[nc] * out.get("trajectory", True) + [png] * plot, dirs=[out_dir])
    return nc, png, plot


def run(args):
    stages = Stages(args.quiet)
    overrides = overrides_of(args)
    if args.output_dir:  # known before anything is loaded
        check_outputs(dirs=[args.output_dir])
    # the config (sections, keys, values, overrides) and the outputs, before JAX starts
    checked = schema.check(args.config, "simulate", overrides)
    outputs = _outputs(args, checked)
    choose_runtime(checked.kind)
    start_jax(args, stages, "jaxwheel.vehicle" if checked.kind == "vehicle" else "jaxwheel.simulate")
    figure = "jaxwheel.viz.vehicle" if checked.kind == "vehicle" else "jaxwheel.viz"
    prefetch("jaxwheel.storage.netcdf", *((figure,) if outputs[2] else ()))
    if checked.kind == "vehicle":  # a [vehicle] or [quarter_car] config: jaxwheel.vehicle
        return run_vehicle(args, overrides, stages, outputs)
    import jax
    import numpy as np

    from ..config import load_config
    from ..simulate import simulate
    from ..storage.atomic import atomic_path
    from ..sweep import metrics

    cfg = load_config(args.config, overrides)
    nc, png, plot = outputs
    stages.done(f"loaded {args.config}")
    state0 = cfg.state0()
    t = time.perf_counter()
    with stages("compiling and solving"):
        traj = simulate(
            cfg.wheel, state0, cfg.ts, rtol=cfg.rtol, atol=cfg.atol, max_steps=cfg.max_steps, solver=cfg.solver()
        )
        jax.block_until_ready(traj.x)
    wall = time.perf_counter() - t
    with stages("summarising"):
        ok = np.asarray(traj.ts) <= float(traj.t_end)
        last = int(np.flatnonzero(ok)[-1])
        e = np.asarray(traj.energy)
        t_roll = metrics.of_trajectory(traj)["time_to_rolling"]  # the sweep's metric: NaN if not rolling at the end
        speed = float(np.linalg.norm(np.asarray(traj.v_0)[last]))
        h = jax.device_get(traj)  # the summary's values on the host: nothing compiles after the stage lines
    files = []
    from ..storage.netcdf import save_trajectory, to_dataset  # imported meanwhile by `prefetch`

    if cfg.write_trajectory:
        with stages(f"writing {nc}"):
            files.append(save_trajectory(nc, traj, cfg.wheel, config_text=cfg.source))
    if plot:
        from ..viz import plot_trajectory

        with stages(f"plotting {png}"), atomic_path(png) as tmp:
            plot_trajectory(to_dataset(traj, cfg.wheel), tmp, title=f"{args.config}: {traj.messages()[0]}")
        files.append(png)

    print(f"jaxwheel simulate {args.config}")
    for line in description_lines(cfg.description, overrides):
        print(line)
    print(f"  status          {h.messages()[0]}")
    print(
        f"  simulated       {float(h.ts[0]):.3g} .. {float(h.t_end):.4g} s in {int(h.num_steps)} steps "
        f"({int(h.num_accepted_steps)} accepted), {wall:.2f} s wall (compile included)"
    )
    if cache_line():
        print(cache_line())
    print(runtime_line())
    print(
        f"  final centre    x = {float(h.x[last]):+.4f} m, y = {float(h.y[last]):.4f} m, z = {float(h.z[last]):+.4f} m"
    )
    print(
        f"  final speed     |v_0| = {speed:.4f} m/s, w_roll = {float(h.w_roll[last]):+.4f} rad/s, "
        f"w_axis = {float(h.w_axis[last]):+.4f} rad/s"
    )
    print(W_LINE)
    print(
        f"  normal force    f_n in [{float(np.min(np.asarray(h.f_n)[ok])):.4g}, {float(np.max(np.asarray(h.f_n)[ok])):.4g}] N"
    )
    print(f"  energy          {e[0]:.4g} J -> {e[last]:.4g} J (dissipated {e[0] - e[last]:.4g} J)")
    print(f"  rolling from    {'t = %.3f s' % t_roll if np.isfinite(t_roll) else 'not reached'} (v_slip < vAdhesion)")
    for f in files:
        print(f"  wrote           {f}")
    return 0 if int(traj.status) in (0,) else 3


W_LINE = (
    "                  (w_roll = der(angles[2]), its sign set by the Cardan branch, |w_roll| in the slip law; "
    "w_axis = w_0 . e_axis_0, the spin about the axle)"
)
"""What the two spin rates of the summary are (docs/model.md "Angles"): they agree in size for an
upright wheel and may differ in sign, which looks contradictory without it."""


def run_vehicle(args, overrides: dict, stages, outputs) -> int:
    """`jaxwheel simulate` of a vehicle config (`outputs`: what `_outputs` gave)."""
    import jax

    from ..config.vehicle import load_vehicle_config
    from ..status import VehicleStatus
    from ..storage.atomic import atomic_path
    from ..storage.netcdf import save_vehicle_trajectory
    from ..vehicle import simulate_vehicle

    cfg = load_vehicle_config(args.config, overrides)
    nc, png, plot = outputs
    stages.done(f"loaded {args.config}")
    state0 = cfg.state0()
    tic = time.perf_counter()
    with stages("compiling and solving"):
        traj = simulate_vehicle(cfg.model, state0, cfg.ts, rtol=cfg.rtol, atol=cfg.atol, max_steps=cfg.max_steps)
        jax.block_until_ready(traj.f_n)
    wall = time.perf_counter() - tic
    names = cfg.model.wheel_names
    with stages("summarising"):  # all that compiles inside a stage line: its counts add up to the summary's
        lines = vehicle_summary(traj, names, wall)
    files = []
    if cfg.write_trajectory:
        with stages(f"writing {nc}"):
            files.append(save_vehicle_trajectory(nc, traj, names, config_text=cfg.source))
    if plot:
        from ..viz.vehicle import plot_dashboard

        with stages(f"plotting {png}"), atomic_path(png) as tmp:
            plot_dashboard(traj, names, tmp, title=f"{args.config}: {traj.messages(names)[0]}")
        files.append(png)
    print(f"jaxwheel simulate {args.config} ({type(cfg.model).__name__})")
    for line in description_lines(cfg.description, overrides):
        print(line)
    lines.insert(2, runtime_line())  # under the `simulated` line (and the cache's), as for a wheel
    if cache_line():
        lines.insert(2, cache_line())
    for line in lines:
        print(line)
    for f in files:
        print(f"  wrote           {f}")
    return 0 if int(traj.status) in (VehicleStatus.success, VehicleStatus.wheel_lifted_off) else 3


def vehicle_summary(traj, wheel_names, wall: float) -> list[str]:
    """The lines `jaxwheel simulate` prints for a vehicle trajectory."""
    import numpy as np

    if len(wheel_names) == 1:
        return quarter_car_summary(traj, wheel_names, wall)

    ok = np.asarray(traj.ts) <= float(traj.t_end)
    last = int(np.flatnonzero(ok)[-1])
    f_n = np.asarray(traj.f_n)[ok]
    e = np.asarray(traj.energy)
    lines = [
        f"  status          {traj.messages(tuple(wheel_names))[0]}",
        f"  simulated       {float(traj.ts[0]):.3g} .. {float(traj.t_end):.4g} s in {int(traj.num_steps)} steps "
        f"({int(traj.num_accepted_steps)} accepted), {wall:.2f} s wall (compile included)",
        f"  final position  r = [{', '.join(f'{x:+.4f}' for x in np.asarray(traj.r[last]))}] m, "
        f"heading {np.degrees(float(traj.angles[last, 0])):+.3f} deg",
        f"  final speed     |v| = {float(np.linalg.norm(np.asarray(traj.v[last]))):.4f} m/s, "
        f"yaw rate {float(traj.omega[last, 1]):+.4f} rad/s",
    ]
    for i, nm in enumerate(wheel_names):
        lines.append(f"  f_n {nm:<12s} in [{f_n[:, i].min():.5g}, {f_n[:, i].max():.5g}] N")
    lines.append(f"  energy          {e[0]:.6g} J -> {e[last]:.6g} J")
    return lines


def quarter_car_summary(traj, wheel_names, wall: float) -> list[str]:
    """The lines `jaxwheel simulate` prints for a quarter car: travel, tire load, lift-off, transfer ratio
    (no heading, yaw rate or final position: its body only moves up and down)."""
    import numpy as np

    from ..viz.quarter_car import quarter_car_summary_lines

    ok = np.asarray(traj.ts) <= float(traj.t_end)
    last = int(np.flatnonzero(ok)[-1])
    e = np.asarray(traj.energy)
    return [
        f"  status          {traj.messages(tuple(wheel_names))[0]}",
        f"  simulated       {float(traj.ts[0]):.3g} .. {float(traj.t_end):.4g} s in {int(traj.num_steps)} steps "
        f"({int(traj.num_accepted_steps)} accepted), {wall:.2f} s wall (compile included)",
        *quarter_car_summary_lines(traj),
        f"  energy          {e[0]:.6g} J -> {e[last]:.6g} J",
    ]

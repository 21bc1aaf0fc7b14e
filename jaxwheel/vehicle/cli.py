"""`jaxwheel simulate` of a vehicle config (one with a [vehicle] or [quarter_car] section)."""

import time
from pathlib import Path


def simulate_command(args, overrides: dict) -> int:
    import jax

    from ..config.vehicle import load_vehicle_config
    from .report import plot_dashboard, save_trajectory, summary
    from .simulate import VehicleStatus, simulate_vehicle

    cfg = load_vehicle_config(args.config, overrides)
    state0 = cfg.state0()
    tic = time.perf_counter()
    traj = simulate_vehicle(cfg.model, state0, cfg.ts, rtol=cfg.rtol, atol=cfg.atol, max_steps=cfg.max_steps)
    jax.block_until_ready(traj.f_n)
    wall = time.perf_counter() - tic
    names = cfg.model.wheel_names
    out_dir = Path(args.output_dir) if args.output_dir else cfg.output_directory
    files = []
    if cfg.write_trajectory:
        files.append(save_trajectory(out_dir / f"{cfg.output_name}.nc", traj, names, config_text=cfg.source))
    if cfg.write_plot and not args.no_plot:
        files.append(plot_dashboard(traj, names, out_dir / f"{cfg.output_name}.png", title=f"{args.config}: {traj.messages(names)[0]}"))
    print(f"jaxwheel simulate {args.config} ({type(cfg.model).__name__})")
    if cfg.description:
        print(f"  {cfg.description}")
    for line in summary(traj, names, wall):
        print(line)
    for f in files:
        print(f"  wrote           {f}")
    return 0 if int(traj.status) in (VehicleStatus.success, VehicleStatus.wheel_lifted_off) else 3

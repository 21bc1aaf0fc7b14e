"""A vehicle trajectory as a NetCDF file, a dashboard figure and a text summary (for `jaxwheel simulate`)."""

from pathlib import Path

import numpy as np

from .simulate import OUTPUTS, VehicleTrajectory

_XYZ = {"r", "v", "accel", "omega", "omega_body", "angles"}


def to_dataset(traj: VehicleTrajectory, wheel_names, *, config_text: str | None = None):
    """An xarray Dataset of one unbatched trajectory: dims time, wheel, and xyz / quat / row, col."""
    import xarray as xr

    from .. import __version__

    data = {}
    for name in OUTPUTS:
        v = getattr(traj, name)
        if v is None:
            continue
        v = np.asarray(v)
        if name == "quat":
            dims = ("time", "quat")
        elif name == "R":
            dims = ("time", "row", "col")
        elif name in _XYZ:
            dims = ("time", "xyz")
        elif v.ndim == 1:
            dims = ("time",)
        else:
            dims = ("time", "wheel") + (("xyz",) if v.ndim == 3 else ())
        data[name] = xr.Variable(dims, v)
    for name in ("status", "t_end", "num_steps", "num_accepted_steps"):
        data[name] = xr.Variable((), np.asarray(getattr(traj, name)))
    for name in ("liftoff_impulse", "liftoff_time"):
        data[name] = xr.Variable(("wheel",), np.asarray(getattr(traj, name)))
    ds = xr.Dataset(data, coords={"time": np.asarray(traj.ts), "wheel": list(wheel_names)})
    ds.attrs.update(jaxwheel_version=__version__, model="vehicle", status_message=traj.messages(tuple(wheel_names))[0])
    if config_text is not None:
        ds.attrs["config"] = config_text
    return ds


def save_trajectory(path, traj, wheel_names, *, config_text=None) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".partial")
    to_dataset(traj, wheel_names, config_text=config_text).to_netcdf(tmp, engine="h5netcdf")
    tmp.replace(path)
    return path


def plot_dashboard(traj: VehicleTrajectory, wheel_names, path, *, title: str = ""):
    """Path, speed and yaw rate, wheel loads, suspension travel, wheel surface speeds, slip velocities."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.asarray(traj.ts)
    fig, axes = plt.subplots(2, 3, figsize=(14, 7.5), dpi=80)
    ax = axes[0, 0]
    r = np.asarray(traj.r)
    if len(wheel_names) == 1:  # quarter car: heights
        ax.plot(t, r[:, 1], label="sprung mount height y [m]")
        ax.plot(t, np.asarray(traj.r_0[:, 0, 1]), label="wheel centre height [m]")
        ax.plot(t, np.asarray(traj.r_road_0[:, 0, 1]), label="road under the wheel [m]")
        ax.set_xlabel("t [s]")
        ax.legend(fontsize=8)
        ax.set_title("heights")
    else:
        ax.plot(r[:, 0], -r[:, 2], "k")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("-z (left) [m]")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_title("path of the mass centre")
    ax = axes[0, 1]
    ax.plot(t, np.linalg.norm(np.asarray(traj.v), axis=1), label="speed [m/s]")
    ax.plot(t, np.asarray(traj.omega[:, 1]), label="yaw rate [rad/s]")
    ax.plot(t, np.degrees(np.asarray(traj.angles[:, 2])), label="roll [deg]")
    ax.plot(t, np.degrees(np.asarray(traj.angles[:, 1])), label="pitch [deg]")
    ax.set_xlabel("t [s]")
    ax.legend(fontsize=8)
    ax.set_title("chassis")
    panels = [
        (axes[0, 2], np.asarray(traj.f_n), "f_n [N]", "normal forces"),
        (axes[1, 0], np.asarray(traj.travel) * 1e3, "travel [mm]", "suspension travel (+: extension)"),
        (axes[1, 1], np.abs(np.asarray(traj.w_roll)), "|w_roll| [rad/s]", "wheel spin about frame_a z"),
        (axes[1, 2], np.hypot(np.asarray(traj.v_slip_long), np.asarray(traj.v_slip_lat)), "|slip velocity| [m/s]", "contact-point slip"),
    ]
    for ax, v, ylabel, name in panels:
        for i, nm in enumerate(wheel_names):
            ax.plot(t, v[:, i], f"C{i}", label=nm)
        ax.set_xlabel("t [s]")
        ax.set_ylabel(ylabel)
        ax.set_title(name)
        ax.legend(fontsize=8)
    if title:
        fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path


def summary(traj: VehicleTrajectory, wheel_names, wall: float) -> list[str]:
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

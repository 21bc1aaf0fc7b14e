"""The dashboard figure of a vehicle trajectory (for `jaxwheel simulate` of a vehicle config)."""

import types
from pathlib import Path

import numpy as np

from .quarter_car import plot_quarter_car
from .style import pyplot


def _arrays(ds):
    """A stored vehicle trajectory (`vehicle_dataset`) read like a VehicleTrajectory."""
    return types.SimpleNamespace(ts=ds["time"].values, **{str(k): ds[k].values for k in ds.data_vars})


def _law_moments(traj) -> dict | None:
    """{"Mx", "My", "Mz": (times, wheels)} where the slip law gives its moments (any finite), else None."""
    values = {k: getattr(traj, k, None) for k in ("Mx", "My", "Mz")}
    if any(v is None for v in values.values()):
        return None
    values = {k: np.asarray(v) for k, v in values.items()}
    return values if np.isfinite(values["Mz"]).any() else None


def plot_dashboard(traj, wheel_names, path, *, title: str = ""):
    """The dashboard of a vehicle trajectory (`VehicleTrajectory` or its stored Dataset).

    A car: path, speed and yaw rate, wheel loads, suspension travel, wheel surface
    speeds, slip velocities, and where the slip law gives them (the Magic Formula) the tire moments
    Mz, Mx, My. A quarter car (one wheel): `plot_quarter_car`.
    `path` None returns the figure.
    """
    if len(wheel_names) == 1:
        return plot_quarter_car(traj, path, title=title)
    if hasattr(traj, "data_vars"):
        traj = _arrays(traj)
    plt = pyplot()
    t = np.asarray(traj.ts)
    moments = _law_moments(traj)
    fig, axes = plt.subplots(3 if moments else 2, 3, figsize=(14, 11.0 if moments else 7.5), dpi=80)
    ax = axes[0, 0]
    r = np.asarray(traj.r)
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
        (
            axes[1, 2],
            np.hypot(np.asarray(traj.v_slip_long), np.asarray(traj.v_slip_lat)),
            "|slip velocity| [m/s]",
            "contact-point slip",
        ),
    ]
    if moments:  # the slip law's moments (the Magic Formula's; a law without them gives NaN and no row)
        panels += [
            (axes[2, 0], moments["Mz"], "Mz [N m]", "aligning moments (outputs: no steering compliance)"),
            (axes[2, 1], moments["Mx"], "Mx [N m]", "overturning moments"),
            (axes[2, 2], moments["My"], "My [N m]", "rolling resistance moments"),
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
    if path is None:
        return fig
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path

"""Figures of trajectories (matplotlib; install with `pip install jaxwheel[viz]`)."""

from pathlib import Path

import numpy as np


def _pyplot():
    try:
        import matplotlib
    except ImportError:
        raise ImportError("plotting needs matplotlib: pip install 'jaxwheel[viz]'") from None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_trajectory(ds, path: str | Path | None = None, *, title: str | None = None):
    """Six panels of the key signals of one trajectory.

    **Arguments:**

    - `ds`: an xarray Dataset from `jaxwheel.io.to_dataset` / `load_trajectory`.
    - `path`: where to save a PNG; None returns the figure unsaved.
    - `title`: figure title (default: the status message).
    """
    plt = _pyplot()
    t = ds["time"].values
    fig, ax = plt.subplots(2, 3, figsize=(15, 8), constrained_layout=True)
    a = ax[0, 0]
    a.plot(ds["x"], ds["z"], label="wheel centre")
    a.plot(ds["s"], ds["w"], "--", lw=0.8, label="contact track")
    a.plot(ds["x"][0], ds["z"][0], "go", label="start")
    a.set(xlabel="x [m]", ylabel="z [m]", title="path in the ground plane")
    a.set_aspect("equal", adjustable="datalim")
    a.legend(fontsize=8)

    radius = float(np.nanmax(np.linalg.norm(ds["delta_0"].values, axis=-1)))
    speed = np.linalg.norm(ds["v_0"].values[:, [0, 2]], axis=-1)
    a = ax[0, 1]
    a.plot(t, speed, label="|v_0| horizontal")
    a.plot(t, radius * np.abs(ds["w_axis"].values), "--", label="radius*|w_axis|")
    a.plot(t, radius * np.abs(ds["w_roll"].values), ":", label="radius*|w_roll|")
    a.set(xlabel="t [s]", ylabel="[m/s]", title="speed and rolling speed")
    a.legend(fontsize=8)

    a = ax[0, 2]
    a.plot(t, ds["v_slip_long"], label="v_slip_long")
    a.plot(t, ds["v_slip_lat"], label="v_slip_lat")
    a.plot(t, ds["vAdhesion"], "k:", lw=0.8, label="vAdhesion")
    a.plot(t, ds["vSlide"], "k--", lw=0.8, label="vSlide")
    a.set(xlabel="t [s]", ylabel="[m/s]", title="slip velocities")
    a.legend(fontsize=8)

    a = ax[1, 0]
    for name in ("f_n", "f_long", "f_lat"):
        a.plot(t, ds[name], label=name)
    a.set(xlabel="t [s]", ylabel="[N]", title="contact forces")
    a.legend(fontsize=8)

    a = ax[1, 1]
    a.plot(t, np.clip(ds["slip_ratio"].values, -2, 2))
    a.set(xlabel="t [s]", ylabel="[1]", title="slip_ratio (clipped to +-2)")

    a = ax[1, 2]
    a.plot(t, ds["energy"], label="energy [J]")
    camber = np.degrees(np.arcsin(np.clip(np.abs(ds["e_axis_0"].values[:, 1]), 0, 1)))
    a2 = a.twinx()
    a2.plot(t, camber, "C1", label="camber [deg]")
    a.set(xlabel="t [s]", ylabel="energy [J]", title="energy and camber")
    a2.set_ylabel("camber [deg]")

    status = int(ds["status"].values)
    if status != 0:
        t_end = float(ds["t_end"].values)
        for a in ax.flat[1:]:
            a.axvline(t_end, color="r", lw=1)
    fig.suptitle(title or f"jaxwheel: {ds.attrs.get('status_message', '')}")
    if path is not None:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=100)
        plt.close(fig)
        return path
    return fig

"""Regenerate the dashboard, slip-curve and animation figures (README.md, docs/figures.md):  python experiments/readme_figures.py

docs/default.png      dashboard of configs/default.toml (Multibody.jl's "slip wheel in world")
docs/slip_curve.png   the friction curve: spec defaults and the default config, at rest and rolling
docs/wheel_frame.png  two frames of `jaxwheel render` of the same run (t = 0.25 s sliding, t = 1.5 s leaning)

Add --video to also write out/readme/wheel.mp4 and wheel.gif (not committed) and print the render speed.
"""

import jax

jax.config.update("jax_enable_x64", True)

import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from PIL import Image  # noqa: E402

from jaxwheel import SlipWheelJoint  # noqa: E402
from jaxwheel.config import load_config  # noqa: E402
from jaxwheel.storage.netcdf import to_dataset  # noqa: E402
from jaxwheel.viz.raster import render_frame  # noqa: E402
from jaxwheel.viz.video import frame_times  # noqa: E402
from jaxwheel.viz.wheel3d import wheel_scene  # noqa: E402
from jaxwheel.simulate import simulate  # noqa: E402
from jaxwheel.viz import plot_slip_curve, plot_trajectory, render_animation  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def main(video: bool = False):
    cfg = load_config(ROOT / "configs/default.toml")
    traj = simulate(cfg.wheel, cfg.state0(), cfg.ts, rtol=cfg.rtol, atol=cfg.atol)
    ds = to_dataset(traj, cfg.wheel)
    out = plot_trajectory(
        ds, ROOT / "docs/default.png", dpi=80, title="configs/default.toml: slip wheel in world (Multibody.jl scenario)"
    )
    print(f"wrote {out}")

    spec, run = SlipWheelJoint(), cfg.wheel.joint
    # four curves: (spec defaults, default config) x (at rest, rolling at 2 m/s)
    out = plot_slip_curve(
        [spec, run],
        ROOT / "docs/slip_curve.png",
        rolling_speed=[0.0, 2.0],
        dpi=90,
        labels=[
            "spec defaults, at rest",
            "spec defaults, radius·|w_roll| = 2 m/s",
            "configs/default.toml, at rest",
            "configs/default.toml, radius·|w_roll| = 2 m/s",
        ],
        title="slip curve mu(v_slip); vAdhesion, vSlide grow with the rolling speed",
    )
    print(f"wrote {out}")

    scene = wheel_scene(ds)
    # two frames side by side: sliding (friction arrow) and later, leaning into the curve with its track
    frames = [render_frame(scene, t, size=(400, 300), supersample=2) for t in (0.25, 1.5)]
    Image.fromarray(np.concatenate(frames, axis=1)).save(ROOT / "docs/wheel_frame.png", optimize=True)
    print(f"wrote {ROOT / 'docs/wheel_frame.png'}")

    if video:
        times = frame_times(scene.t0, scene.t1, 30)
        t = time.perf_counter()
        for tt in times:
            render_frame(scene, tt, size=(640, 480))
        dt = time.perf_counter() - t
        print(f"render speed 640x480: {len(times) / dt:.1f} frames/s ({len(times)} frames in {dt:.1f} s)")
        for name in ("wheel.mp4", "wheel.gif"):
            t = time.perf_counter()
            p = render_animation(
                ds, ROOT / "out/readme" / name, size=(640, 480) if name.endswith("mp4") else (320, 240)
            )
            print(f"wrote {p} in {time.perf_counter() - t:.1f} s")


if __name__ == "__main__":
    main(video="--video" in sys.argv[1:])

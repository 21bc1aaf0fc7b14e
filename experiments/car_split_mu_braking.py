"""Four-wheel car braking on a split-mu road (right wheels on ice), nobody steering.

    python experiments/car_split_mu_braking.py [configs/car_split_mu_braking.toml]

Runs the config and the same stop on a uniform road ([experiment] uniform_factor on
both sides; same model structure, so one compilation), and writes
docs/car_split_mu_braking.png: paths, yaw, speed, wheel speeds (the ice wheels lock),
brake forces.
"""

import jax

jax.config.update("jax_enable_x64", True)

import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import equinox as eqx  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import jaxwheel as jw  # noqa: E402
from jaxwheel.config.vehicle import load_vehicle_config  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
NAMES = ("front-left", "front-right", "rear-left", "rear-right")


def main(path=ROOT / "configs/car_split_mu_braking.toml"):
    cfg = load_vehicle_config(path)
    s0 = cfg.state0()
    uniform = eqx.tree_at(
        lambda m: m.road.factor_high, cfg.model, jnp.float64(cfg.experiment.get("uniform_factor", 1.0))
    )
    ts = jnp.asarray(cfg.ts)
    runs = {}
    for label, model in (("split mu", cfg.model), ("uniform", uniform)):
        tic = time.perf_counter()
        tr = jw.simulate_vehicle(model, s0, ts, rtol=cfg.rtol, atol=cfg.atol, max_steps=cfg.max_steps)
        jax.block_until_ready(tr.f_n)
        runs[label] = tr
        print(
            f"{label}: {tr.messages()[0]}; {int(tr.num_steps)} steps, {time.perf_counter() - tic:.1f} s (the first includes compilation)"
        )
    t = np.asarray(ts)
    for label, tr in runs.items():
        n = len(t) - 1
        print(
            f"  {label}: at t = {t[n]:g} s speed {np.linalg.norm(np.asarray(tr.v[n])):.2f} m/s, heading {np.degrees(float(tr.angles[n, 0])):+.2f} deg, "
            f"lateral offset {-float(tr.r[n, 2]):+.2f} m (left +), travelled {float(tr.r[n, 0]):.1f} m"
        )

    fig, axes = plt.subplots(2, 3, figsize=(14, 7.5), dpi=80)
    ax = axes[0, 0]
    for label, tr in runs.items():
        ax.plot(np.asarray(tr.r[:, 0]), -np.asarray(tr.r[:, 2]), label=label)
    ax.axhline(-float(cfg.model.road.boundary), color="k", lw=0.6, ls=":")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("-z (left) [m]")
    ax.set_title("path (right of the dotted line: ice)")
    ax.legend(fontsize=8)
    ax = axes[0, 1]
    for label, tr in runs.items():
        ax.plot(t, np.degrees(np.asarray(tr.angles[:, 0])), label=f"heading, {label}")
        ax.plot(t, np.degrees(np.asarray(tr.omega[:, 1])), ls="--", label=f"yaw rate [deg/s], {label}")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("[deg], [deg/s]")
    ax.set_title("yaw: the dry side pulls left (no ABS, no countersteer)")
    ax.legend(fontsize=8)
    ax = axes[0, 2]
    for label, tr in runs.items():
        ax.plot(t, np.linalg.norm(np.asarray(tr.v), axis=1), label=label)
    ax.plot(t, np.asarray(runs["split mu"].brake[:, 0]) / 100, "C7", lw=0.8, label="front brake torque / 100 [N m]")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("speed [m/s]")
    ax.set_title("speed")
    ax.legend(fontsize=8)
    tr = runs["split mu"]
    radius = float(cfg.model.corners[0].joint.radius)
    ax = axes[1, 0]
    ax.plot(t, np.linalg.norm(np.asarray(tr.v), axis=1), "k", lw=0.8, label="car speed")
    rolling = (radius - np.asarray(tr.pen)) * np.abs(np.asarray(tr.w_roll))  # surface speed of the loaded wheel
    for i in range(4):
        ax.plot(t, rolling[:, i], f"C{i}", label=f"(radius - pen) |w_roll|, {NAMES[i]}")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("[m/s]")
    ax.set_title("split mu: wheel speeds (the ice wheels lock)")
    ax.legend(fontsize=8)
    ax = axes[1, 1]
    for i in range(4):
        ax.plot(t, np.asarray(tr.f_long[:, i]), f"C{i}", label=NAMES[i])
    ax.set_xlabel("t [s]")
    ax.set_ylabel("f_long [N] (> 0: braking)")
    ax.set_title("split mu: longitudinal tire forces")
    ax.legend(fontsize=8)
    ax = axes[1, 2]
    for i in range(4):
        ax.plot(t, np.asarray(tr.f_n[:, i]), f"C{i}", label=NAMES[i])
    ax.set_xlabel("t [s]")
    ax.set_ylabel("f_n [N]")
    ax.set_title("split mu: wheel loads (pitch: load moves forward)")
    ax.legend(fontsize=8)
    fig.suptitle(f"{Path(path).name}: {cfg.description}", fontsize=9)
    fig.tight_layout()
    out = ROOT / "docs/car_split_mu_braking.png"
    fig.savefig(out)
    print(f"wrote {out}")


if __name__ == "__main__":
    main(*sys.argv[1:])

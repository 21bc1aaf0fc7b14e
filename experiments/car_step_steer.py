"""Four-wheel car, step steer at 20 m/s (ISO 7401 style).

    python experiments/car_step_steer.py [configs/car_step_steer.toml]

Reads the config, starts the car rolling straight in its static equilibrium, applies
the steering table and writes docs/car_step_steer.png: path, yaw rate, lateral
acceleration and roll, wheel loads (lateral load transfer), slip angles. Prints the
compile time and the cost per simulated second (timed on a second, compiled run).
"""

import jax

jax.config.update("jax_enable_x64", True)

import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import jax.numpy as jnp  # noqa: E402
import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import jaxwheel as jw  # noqa: E402
from jaxwheel.config.vehicle import load_vehicle_config  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
NAMES = ("front-left", "front-right", "rear-left", "rear-right")


def timed_run(cfg, state0):
    """(trajectory, compile-and-run seconds, run seconds of a second call)."""
    ts = jnp.asarray(cfg.ts)
    tic = time.perf_counter()
    tr = jw.simulate_vehicle(cfg.model, state0, ts, rtol=cfg.rtol, atol=cfg.atol, max_steps=cfg.max_steps)
    jax.block_until_ready(tr.f_n)
    first = time.perf_counter() - tic
    tic = time.perf_counter()
    tr = jw.simulate_vehicle(cfg.model, state0, ts, rtol=cfg.rtol, atol=cfg.atol, max_steps=cfg.max_steps)
    jax.block_until_ready(tr.f_n)
    return tr, first, time.perf_counter() - tic


def main(path=ROOT / "configs/car_step_steer.toml"):
    cfg = load_vehicle_config(path)
    s0 = cfg.state0()
    tr, first, run = timed_run(cfg, s0)
    t = np.asarray(tr.ts)
    span = float(t[-1] - t[0])
    print(f"{path}: {tr.messages()[0]}; {int(tr.num_steps)} steps ({int(tr.num_accepted_steps)} accepted)")
    print(
        f"first call {first:.1f} s (compile + run), compiled run {run * 1e3:.1f} ms = {run / span * 1e6:.0f} us per simulated second"
    )

    R = np.asarray(tr.R)
    left = -R[:, :, 2]  # chassis -z: the car's left
    ahead = R[:, :, 0]
    v = np.asarray(tr.v)
    a_lat = np.sum(np.asarray(tr.accel) * left, axis=1)
    yaw_rate = np.asarray(tr.omega[:, 1])
    speed = np.linalg.norm(v, axis=1)
    beta = np.arctan2(np.sum(v * left, axis=1), np.sum(v * ahead, axis=1))
    steer = np.asarray(tr.steer[:, 0])
    L = float(cfg.model.corners[0].position[0] - cfg.model.corners[2].position[0])
    v_long = np.einsum("twi,twi->tw", np.asarray(tr.v_0), np.asarray(tr.e_long_0))
    alpha = np.arctan2(np.asarray(tr.v_slip_lat), np.abs(v_long))
    f_n = np.asarray(tr.f_n)
    n = len(t) - 1
    print(
        f"steady state at t = {t[-1]:g} s: yaw rate {yaw_rate[n]:.4f} rad/s (kinematic v delta / L = {speed[n] * steer[n] / L:.4f}), "
        f"lateral acceleration {a_lat[n]:.3f} m/s^2 (v r = {speed[n] * yaw_rate[n]:.3f}), roll {np.degrees(tr.angles[n, 2]):.3f} deg, "
        f"sideslip {np.degrees(beta[n]):.3f} deg"
    )
    print("wheel loads at the end [N]: " + ", ".join(f"{nm} {f:.0f}" for nm, f in zip(NAMES, f_n[n])))

    fig, axes = plt.subplots(2, 3, figsize=(14, 7.5), dpi=80)
    ax = axes[0, 0]
    ax.plot(np.asarray(tr.r[:, 0]), -np.asarray(tr.r[:, 2]), "k")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("-z (left) [m]")
    ax.set_title("path of the mass centre")
    ax.set_aspect("equal", adjustable="datalim")
    ax = axes[0, 1]
    ax.plot(t, yaw_rate, "C0", label="yaw rate [rad/s]")
    ax.plot(t, speed * steer / L, "C0--", lw=0.8, label="kinematic v delta / L")
    ax.plot(t, steer * 10, "C7", label="front steer angle x 10 [rad]")
    ax.set_xlabel("t [s]")
    ax.set_title("steering input and yaw rate")
    ax.legend(fontsize=8)
    ax = axes[0, 2]
    ax.plot(t, a_lat, "C1", label="lateral acceleration [m/s^2]")
    ax.plot(t, np.degrees(np.asarray(tr.angles[:, 2])), "C2", label="roll [deg]")
    ax.plot(t, np.degrees(beta), "C4", label="sideslip angle [deg]")
    ax.set_xlabel("t [s]")
    ax.legend(fontsize=8)
    ax.set_title("lateral response")
    ax = axes[1, 0]
    for i in range(4):
        ax.plot(t, f_n[:, i], f"C{i}", label=NAMES[i])
    ax.set_xlabel("t [s]")
    ax.set_ylabel("f_n [N]")
    ax.set_title("wheel loads: lateral load transfer")
    ax.legend(fontsize=8)
    ax = axes[1, 1]
    for i in range(4):
        ax.plot(t, np.degrees(alpha[:, i]), f"C{i}", label=NAMES[i])
    ax.set_xlabel("t [s]")
    ax.set_ylabel("slip angle atan(v_slip_lat / v_long) [deg]")
    ax.set_title("tire slip angles")
    ax.legend(fontsize=8)
    ax = axes[1, 2]
    for i in range(4):
        ax.plot(t, np.asarray(tr.f_lat[:, i]), f"C{i}", label=NAMES[i])
    ax.set_xlabel("t [s]")
    ax.set_ylabel("f_lat [N]")
    ax.set_title("lateral tire forces (spec sign: opposes v_slip_lat)")
    ax.legend(fontsize=8)
    fig.suptitle(f"{Path(path).name}: {cfg.description}", fontsize=9)
    fig.tight_layout()
    out = ROOT / "docs/car_step_steer.png"
    fig.savefig(out)
    print(f"wrote {out}")


if __name__ == "__main__":
    main(*sys.argv[1:])

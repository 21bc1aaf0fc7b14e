"""Braking a car on split mu: stopping distance and heading over mu split x brake torque.

    python experiments/sweep_car_braking.py        # runs (or resumes) the sweep, writes docs/sweep_car_braking.png

The sweep is configs/sweep_car_braking.toml (the same as `jaxwheel sweep
configs/sweep_car_braking.toml`): a car braking from 25 m/s with its left wheels on dry
asphalt and its right wheels on a surface whose friction factor is swept, brake torque
T on each front wheel and T/4 on each rear wheel from t = 0, nobody steering.

While no wheel locks the brakes set the deceleration: a = (sum T / lam) / (m + 4 m_u +
4 I_axis / lam^2), lam the loaded radius (the contact's lever arm). Once the wheels lock
they slide, the deceleration is at most mu g, and on split mu the grippy side pulls the
car round (yaw).
"""

import os
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_num_cpu_devices", os.cpu_count() or 1)

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from jaxwheel.sweep import load_sweep, open_sweep, run_sweep, to_grid  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def main():
    spec = load_sweep(ROOT / "configs/sweep_car_braking.toml")
    store = ROOT / spec.store_path
    result = run_sweep(spec, store=store, resume=store.exists(), progress=True)
    print(result.summary())
    ds = to_grid(open_sweep(store).load())
    car = spec.base.model
    v0 = float(spec.base.initial["speed"])
    g = float(car.g)
    joint = car.corners[0].joint
    m = float(car.chassis.m) + sum(float(c.wheel.m) for c in car.corners)
    spin = sum(float(c.wheel.I_axis) for c in car.corners)
    lam = float(joint.radius) - (float(car.chassis.m) * g / 4 + float(car.corners[0].wheel.m) * g) / float(joint.c_z)
    share = sum(float(c.brake.value) for c in car.corners) / float(car.corners[0].brake.value)
    torque = ds["brake.value"].values
    a_brake = share * torque / lam / (m + spin / lam**2)
    mu_A, mu_S = float(joint.mu_A), float(joint.mu_S)

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.4), constrained_layout=True)
    ax = axes[0]
    for f in ds["road.factor_high"].values:
        sel = ds.sel({"road.factor_high": f})
        ax.plot(torque, sel.stopping_distance, "o-", ms=4, label=f"right side x {f:.1f}")
    ax.plot(torque, v0**2 / (2 * a_brake), "k--", lw=1, label="no lock: v^2 / (2 a_brake)")
    ax.axhline(v0**2 / (2 * mu_S * g), color="grey", ls=":", lw=1)
    ax.axhline(v0**2 / (2 * mu_A * g), color="grey", ls=":", lw=1)
    ax.text(torque[0], v0**2 / (2 * mu_S * g), " all locked, dry (mu_S)", va="bottom", fontsize=7, color="grey")
    ax.text(torque[0], v0**2 / (2 * mu_A * g), " peak friction, dry (mu_A)", va="top", fontsize=7, color="grey")
    ax.set(
        xlabel="front brake torque per wheel [N m] (rear: 1/4)",
        ylabel="stopping distance [m]",
        title=f"stopping distance from {v0:g} m/s (missing: not stopped)",
        ylim=(30, None),
    )
    ax.legend(fontsize=7)

    ax = axes[1]
    heading = np.degrees(ds.final_heading.transpose("road.factor_high", "brake.value"))
    im = ax.pcolormesh(
        torque,
        ds["road.factor_high"],
        heading,
        shading="nearest",
        cmap="magma",
        norm=matplotlib.colors.SymLogNorm(linthresh=1.0, vmin=0, vmax=float(heading.max())),
    )
    fig.colorbar(im, ax=ax, label="final heading [deg] (+: turned left)")
    ax.set(
        xlabel="front brake torque per wheel [N m]",
        ylabel="right-side friction factor",
        title="yaw: the dry left side pulls the car round",
    )

    ax = axes[2]
    for f, style in ((float(ds["road.factor_high"].min()), "-"), (1.0, "--")):
        sel = ds.sel({"road.factor_high": f}, method="nearest")
        for w, color in (("FL", "C0"), ("FR", "C3"), ("RL", "C2"), ("RR", "C1")):
            ax.plot(
                torque,
                sel.lock_time.sel(wheel=w),
                style,
                marker="o",
                ms=3,
                color=color,
                label=f"{w}, right side x {float(sel['road.factor_high']):.1f}",
            )
    ax.set(
        xlabel="front brake torque per wheel [N m]",
        ylabel="first wheel-lock time [s]",
        yscale="log",
        title="when each wheel locks (missing: never)",
    )
    ax.legend(fontsize=7, ncol=2)
    n_ok = int((ds.status == 0).sum())
    fig.suptitle(
        f"jaxwheel sweep configs/sweep_car_braking.toml: {spec.n_cases} cars ({n_ok} success), "
        "split-mu friction factor x brake torque",
        fontsize=10,
    )
    out = ROOT / "docs/sweep_car_braking.png"
    fig.savefig(out, dpi=110)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""The free wheel on road surfaces: python experiments/road_surfaces.py

docs/road_incline.png  configs/incline_45.toml, rigid and elastic contact, against the rolling wheel's
                       analytic g sin(45 deg) / (1 + I_axis / (m r^2)) = 5.2007 m/s^2
docs/road_bumps.png    configs/bumps.toml, rigid and elastic contact: centre and contact heights, f_n,
                       where the contact point sits relative to the centre, tire compression

Prints the compile and run times of each simulation (the first call compiles).
"""

import jax

jax.config.update("jax_enable_x64", True)

import time  # noqa: E402
from pathlib import Path  # noqa: E402

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from jaxwheel.config import load_config  # noqa: E402
from jaxwheel.simulate import simulate  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
ELASTIC = {"joint.elastic_contact": True, "initial.y": "static"}


def run(config, overrides=None):
    cfg = load_config(ROOT / config, overrides)
    state0 = cfg.state0()
    t = time.perf_counter()
    tr = simulate(cfg.wheel, state0, cfg.ts, rtol=cfg.rtol, atol=cfg.atol, max_steps=cfg.max_steps)
    jax.block_until_ready(tr.x)
    first = time.perf_counter() - t
    t = time.perf_counter()
    jax.block_until_ready(simulate(cfg.wheel, state0, cfg.ts, rtol=cfg.rtol, atol=cfg.atol, max_steps=cfg.max_steps).x)
    again = time.perf_counter() - t
    kind = "elastic" if cfg.wheel.joint.elastic_contact else "rigid"
    print(
        f"{config} ({kind}): {tr.messages()[0]}, {int(tr.num_steps)} steps; first call {first:.1f} s "
        f"(compile + run), run {again * 1e3:.0f} ms for {float(cfg.ts[-1] - cfg.ts[0]):g} s simulated"
    )
    return cfg, tr


def steady_slip_acceleration(wheel, lam):
    """Acceleration down an incline once vAdhesion = sAdhesion radius |w| (tests/test_road.py derives it):
    the slip v_s = eps radius w with eps = sAdhesion xi, mu_A (1.5 xi - 0.5 xi^3) = the mu rolling needs."""
    j, b = wheel.joint, wheel.body
    theta, g, m, I, r = float(wheel.road.angle), float(wheel.g), float(b.m), float(b.I_axis), float(j.radius)
    gs, gc = g * np.sin(theta), g * np.cos(theta)
    eps = 0.0
    for _ in range(50):
        a = gs / (1 + I / (m * lam * (lam + eps * r)))
        mu = (gs - a) / gc
        xi = mu / (1.5 * float(j.mu_A))
        for _ in range(50):
            xi = (mu / float(j.mu_A) + 0.5 * xi**3) / 1.5
        eps = float(j.sAdhesion) * xi
    return a


def incline():
    (cfg, rigid), (_, elastic) = run("configs/incline_45.toml"), run("configs/incline_45.toml", ELASTIC)
    w = cfg.wheel
    theta = float(w.road.angle)
    m, I, r, g = float(w.body.m), float(w.body.I_axis), float(w.joint.radius), float(w.g)
    a_roll = g * np.sin(theta) / (1 + I / (m * r**2))
    downhill = np.array([np.cos(theta), -np.sin(theta), 0.0])
    t = np.asarray(rigid.ts)

    fig, ax = plt.subplots(2, 2, figsize=(11, 7), constrained_layout=True)
    for tr, label, style in ((rigid, "rigid contact", "-"), (elastic, "elastic contact", "--")):
        p = (np.stack([tr.x, tr.y, tr.z], axis=-1) - np.stack([rigid.x[0], rigid.y[0], rigid.z[0]])) @ downhill
        v = np.asarray(tr.v_0) @ downhill
        acc = np.gradient(v, t)
        ax[0, 0].plot(t, p, style, label=label)
        ax[0, 1].plot(t[2:-2], acc[2:-2], style, label=label)
        ax[1, 0].plot(t, tr.v_slip_long, style, label=f"v_slip_long, {label}")
        ax[1, 1].plot(t, tr.f_n, style, label=label)
    ax[1, 0].plot(t, rigid.vAdhesion, ":", color="grey", label="vAdhesion")
    ax[0, 0].plot(t, 0.5 * a_roll * t**2, ":", color="k", label="rolling wheel: a t^2 / 2")
    ax[0, 1].axhline(a_roll, color="k", ls=":", label=f"rolling wheel: {a_roll:.4f} m/s^2")
    ax[0, 1].axhline(
        steady_slip_acceleration(w, r), color="C2", ls=":", label="with the slip vAdhesion = sAdhesion radius |w| needs"
    )
    ax[1, 1].axhline(m * g * np.cos(theta), color="k", ls=":", label="m g cos(45 deg)")
    ax[0, 0].set(xlabel="t [s]", ylabel="distance down the slope [m]", title="position")
    ax[0, 1].set(
        xlabel="t [s]",
        ylabel="acceleration down the slope [m/s^2]",
        title="acceleration (slip constant, then growing with the speed)",
    )
    ax[0, 1].set_ylim(a_roll - 0.01, a_roll + 0.04)
    ax[1, 0].set(xlabel="t [s]", ylabel="[m/s]", title="the steady slip the friction curve needs")
    ax[1, 1].set(xlabel="t [s]", ylabel="f_n [N]", title="normal force")
    ax[1, 1].set_ylim(m * g * np.cos(theta) - 0.5, m * g * np.cos(theta) + 0.5)
    for a in ax.flat:
        a.legend(fontsize=8)
        a.grid(alpha=0.3)
    fig.suptitle("configs/incline_45.toml: a wheel set down on a 45 deg incline (InclinedRoad)")
    out = ROOT / "docs/road_incline.png"
    fig.savefig(out, dpi=80)
    plt.close(fig)
    print(f"wrote {out}")


def bumps():
    (cfg, rigid), (_, elastic) = run("configs/bumps.toml"), run("configs/bumps.toml", ELASTIC)
    t = np.asarray(rigid.ts)
    fig, ax = plt.subplots(2, 2, figsize=(11, 7), constrained_layout=True)
    for tr, label, style in ((rigid, "rigid", "-"), (elastic, "elastic (c_z = 250 kN/m)", "--")):
        ax[0, 0].plot(t, tr.y, style, color="C0", label=f"centre y, {label}")
        ax[0, 0].plot(t, np.asarray(tr.r_road_0)[:, 1], style, color="C3", label=f"contact point y, {label}")
        ax[0, 1].plot(t, tr.f_n, style, label=label)
        d = np.asarray(tr.r_road_0) - np.stack([tr.x, tr.y, tr.z], axis=-1)
        # on bumps the contact point moves ahead of / behind the centre (on flat ground it is right below)
        v = np.asarray(tr.v_0) * np.array([1.0, 0.0, 1.0])  # horizontal direction of travel
        heading = v / np.linalg.norm(v, axis=-1, keepdims=True)
        ax[1, 0].plot(t, np.sum(d * heading, axis=-1) * 1e3, style, label=label)
        if tr is elastic:
            ax[1, 1].plot(t, np.asarray(tr.pen) * 1e6, style, color="C1", label="pen, elastic")
    m, g = float(cfg.wheel.body.m), float(cfg.wheel.g)
    ax[0, 1].axhline(m * g, color="k", ls=":", label="m g")
    ax[0, 0].set(xlabel="t [s]", ylabel="[m]", title="the wheel centre and the contact point")
    ax[0, 1].set(xlabel="t [s]", ylabel="f_n [N]", title="normal force: m (g + the centre's vertical acceleration)")
    ax[1, 0].set(
        xlabel="t [s]", ylabel="[mm]", title="contact point ahead of the centre (horizontally, along the path)"
    )
    ax[1, 1].set(xlabel="t [s]", ylabel="[um]", title="tire compression pen = radius - |delta_0|")
    ax[1, 1].axhline(m * g / float(cfg.wheel.joint.c_z) * 1e6, color="k", ls=":", label="static m g / c_z")
    for a in ax.flat:
        a.legend(fontsize=8)
        a.grid(alpha=0.3)
    road = cfg.wheel.road
    fig.suptitle(
        f"configs/bumps.toml: rolling at 2 m/s over BumpRoad(amplitude={float(road.amplitude)}, "
        f"wavelength={float(road.wavelength)}, azimuth={float(road.azimuth)})"
    )
    out = ROOT / "docs/road_bumps.png"
    fig.savefig(out, dpi=80)
    plt.close(fig)
    print(f"wrote {out}")


if __name__ == "__main__":
    incline()
    bumps()

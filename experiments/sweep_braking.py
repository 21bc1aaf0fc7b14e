"""Braking distance of a skidding wheel over mu_A x mu_S x sAdhesion x initial speed.

    python experiments/sweep_braking.py            # runs (or resumes) the sweep, writes docs/sweep_braking.png

The middle panel is what `jaxwheel plot` draws for the same selection (the command is in the
docs/sweeps.md).

The sweep is configs/sweep_braking.toml: a wheel launched at vx with no spin
skids until friction has spun it up to rolling. While it slides faster than
vSlide the friction force is mu_S m g, so (docs/model.md, k = m r^2 / I_axis)
the skid lasts t = v0 / (mu_S g (1 + k)) and covers
d = v0 t - mu_S g t^2 / 2 = v0^2 (1 + 2k) / (2 mu_S g (1 + k)^2).
The figure compares the sweep with that formula and shows where the adhesion
peak mu_A (the last centimetres of slip) matters.
"""

import os
import sys
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_num_cpu_devices", os.cpu_count() or 1)

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from jaxwheel.sweep import load_sweep, open_sweep, run_sweep, to_grid  # noqa: E402
from jaxwheel.viz import plot_sweep  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def main():
    spec = load_sweep(ROOT / "configs/sweep_braking.toml")
    store = ROOT / spec.store_path
    result = run_sweep(spec, store=store, resume=store.exists(), progress=True)
    print(result.summary())
    flat = open_sweep(store).load()
    ds = to_grid(flat)
    wheel = spec.base.wheel
    g, m, r, I = (float(v) for v in (wheel.g, wheel.body.m, wheel.joint.radius, wheel.body.I_axis))
    k = m * r**2 / I
    analytic = lambda v0, mu_S: v0**2 * (1 + 2 * k) / (2 * mu_S * g * (1 + k) ** 2)

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.4), constrained_layout=True)
    ax = axes[0]
    sel = ds.sel({"joint.mu_A": 0.8, "joint.sAdhesion": 0.04}, method="nearest")
    v0 = sel["initial.vx"].values
    for j, mu_S in enumerate(sel["joint.mu_S"].values[::2]):
        (line,) = ax.plot(v0, sel.braking_distance.sel({"joint.mu_S": mu_S}), "o-", ms=3, label=f"mu_S = {mu_S:.1f}")
        ax.plot(v0, analytic(v0, mu_S), "--", color=line.get_color(), lw=1)
    ax.set(
        xlabel="initial speed vx [m/s]",
        ylabel="braking distance (skid) [m]",
        title="skid length, mu_A = 0.8 (dashed: sliding formula)",
    )
    ax.legend(fontsize=8)

    ax = axes[1]
    # the same view as the command line draws: `jaxwheel plot out/sweep_braking.zarr --var braking_distance
    # --x joint.mu_S --y joint.mu_A --select initial.vx=20 --select joint.sAdhesion=0.04`
    vmax = float(ds["initial.vx"].max())
    plot_sweep(
        flat,
        "braking_distance",
        x="joint.mu_S",
        y="joint.mu_A",
        select={"initial.vx": vmax, "joint.sAdhesion": 0.04},
        ax=ax,
        title="skid length over mu_S x mu_A",
    )

    ax = axes[2]
    rel = 100 * (ds.braking_distance / analytic(ds["initial.vx"], ds["joint.mu_S"]) - 1)
    ratio = (ds["joint.mu_A"] / ds["joint.mu_S"]).broadcast_like(rel)
    speed = ds["initial.vx"].broadcast_like(rel)
    sc = ax.scatter(ratio.values.ravel(), rel.values.ravel(), c=speed.values.ravel(), s=4, cmap="plasma")
    fig.colorbar(sc, ax=ax, label="initial speed vx [m/s]")
    ax.axhline(0, color="k", lw=0.5)
    ax.set(
        xlabel="mu_A / mu_S",
        ylabel="deviation from the sliding formula [%]",
        title="all cases: the end of the skid (adhesion peak, slow cases)",
    )
    n_ok = int((ds.status == 0).sum())
    fig.suptitle(
        "jaxwheel sweep configs/sweep_braking.toml: "
        f"{spec.n_cases} cases ({n_ok} success), "
        "mu_A x mu_S x sAdhesion x vx",
        fontsize=10,
    )
    out = ROOT / "docs/sweep_braking.png"
    fig.savefig(out, dpi=110)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

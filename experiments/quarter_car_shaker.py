"""Quarter car on a shaker road: frequency response against the linear 2-DOF transfer function.

    python experiments/quarter_car_shaker.py [configs/quarter_car_shaker.toml]

Reads the config, sweeps the shaker frequency ([experiment] frequencies, one vmapped
solve per amplitude in [experiment] amplitudes) from the static equilibrium, fits the
steady-state response (fundamental harmonic over the last `fit_window` seconds) and
writes docs/quarter_car_shaker.png. Prints the table of amplitude ratios.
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


def linear_response(qc, freqs):
    """|Z_s/A|, |Z_u/A| of the linearised quarter car (tire always in contact)."""
    w = 2 * np.pi * np.asarray(freqs)
    ms, mu = float(qc.sprung_mass), float(qc.wheel.m)
    k, c = float(qc.suspension.stiffness), float(qc.suspension.damping)
    kt, ct = float(qc.joint.c_z), float(qc.joint.d_z)
    out = []
    for wi in w:
        K = np.array(
            [
                [k + 1j * c * wi - ms * wi**2, -(k + 1j * c * wi)],
                [-(k + 1j * c * wi), k + 1j * c * wi + kt + 1j * ct * wi - mu * wi**2],
            ]
        )
        out.append(np.linalg.solve(K, np.array([0.0, kt + 1j * ct * wi])))
    out = np.asarray(out)
    return np.abs(out[:, 0]), np.abs(out[:, 1])


def fundamental(t, y, f):
    """Amplitude of the sin/cos component at frequency f (least squares with an offset)."""
    w = 2 * np.pi * f
    X = np.stack([np.ones_like(t), np.sin(w * t), np.cos(w * t)], axis=1)
    coef = np.linalg.lstsq(X, y, rcond=None)[0]
    return float(np.hypot(coef[1], coef[2]))


def main(path=ROOT / "configs/quarter_car_shaker.toml"):
    cfg = load_vehicle_config(path)
    exp = cfg.experiment
    freqs = np.asarray(exp.get("frequencies", [1.2]), dtype=float)
    amps = np.asarray(exp.get("amplitudes", [float(cfg.model.road.amplitude)]), dtype=float)
    window = float(exp.get("fit_window", 2.0))
    ts = jnp.asarray(cfg.ts)
    t = np.asarray(ts)
    keep = t >= t[-1] - window
    stack = lambda xs: jax.tree.map(lambda *x: jnp.stack([jnp.asarray(v, dtype=jnp.float64) for v in x]), *xs)
    results = {}
    for amp in amps:
        models = [
            eqx.tree_at(lambda m: (m.road.amplitude, m.road.frequency), cfg.model, (jnp.float64(amp), jnp.float64(f)))
            for f in freqs
        ]
        states = [jw.vehicle_initial_state(m) for m in models]
        tic = time.perf_counter()
        tr = jw.simulate_vehicle_batch(
            stack(models), stack(states), ts, rtol=cfg.rtol, atol=cfg.atol, outputs=("r", "r_0", "f_n")
        )
        jax.block_until_ready(tr.f_n)
        print(
            f"amplitude {amp * 1e3:g} mm: {len(freqs)} frequencies in {time.perf_counter() - tic:.1f} s (compile included)"
        )
        ys, yw = np.asarray(tr.r[:, :, 1]), np.asarray(tr.r_0[:, :, 0, 1])
        results[amp] = dict(
            body=np.array([fundamental(t[keep], ys[i, keep], f) / amp for i, f in enumerate(freqs)]),
            wheel=np.array([fundamental(t[keep], yw[i, keep], f) / amp for i, f in enumerate(freqs)]),
            lifted=np.asarray(tr.status) == jw.VehicleStatus.wheel_lifted_off,
            f_n=np.asarray(tr.f_n[:, :, 0]),
            ok=np.asarray(tr.status),
        )
    lin_body, lin_wheel = linear_response(cfg.model, freqs)
    ff = np.geomspace(freqs.min(), freqs.max(), 400)
    lb, lw = linear_response(cfg.model, ff)

    print(
        f"{'f [Hz]':>7} {'linear body':>12} {'linear wheel':>13}"
        + "".join(f" {'body %gmm' % (a * 1e3):>11} {'wheel %gmm' % (a * 1e3):>11} {'lift-off':>8}" for a in amps)
    )
    for i, f in enumerate(freqs):
        row = f"{f:7.2f} {lin_body[i]:12.4f} {lin_wheel[i]:13.4f}"
        for a in amps:
            r = results[a]
            row += f" {r['body'][i]:11.4f} {r['wheel'][i]:11.4f} {'yes' if r['lifted'][i] else 'no':>8}"
        print(row)
    small = amps.min()
    err = max(
        np.abs(results[small]["body"] / lin_body - 1).max(), np.abs(results[small]["wheel"] / lin_wheel - 1).max()
    )
    print(f"largest relative deviation from the linear transfer function at {small * 1e3:g} mm: {err:.2e}")

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.6), dpi=90)
    ax = axes[0]
    ax.loglog(ff, lb, "C0-", lw=1, label="body, linear 2-DOF")
    ax.loglog(ff, lw, "C1-", lw=1, label="wheel, linear 2-DOF")
    marks = {small: "o", amps.max(): "x"}
    for a in amps:
        r = results[a]
        m = marks.get(a, "s")
        ax.loglog(freqs, r["body"], "C0" + m, ms=5, mfc="none", label=f"body, simulated, {a * 1e3:g} mm")
        ax.loglog(freqs, r["wheel"], "C1" + m, ms=5, mfc="none", label=f"wheel, simulated, {a * 1e3:g} mm")
        if r["lifted"].any():
            ax.loglog(freqs[r["lifted"]], r["wheel"][r["lifted"]], "r" + m, ms=8, mfc="none")
    ax.set_xlabel("shaker frequency [Hz]")
    ax.set_ylabel("steady-state amplitude / road amplitude")
    ax.set_title("quarter car: response to the shaker (red: the tire lifted off)")
    ax.legend(fontsize=7, loc="lower left")
    ax.grid(True, which="both", alpha=0.3)
    ax = axes[1]
    big = amps.max()
    i = int(np.argmax(results[big]["wheel"]))
    sel = t >= t[-1] - 1.0
    ax.plot(t[sel], results[big]["f_n"][i, sel], "C3", label=f"f_n at {big * 1e3:g} mm, {freqs[i]:g} Hz")
    j = int(np.argmin(np.abs(freqs - freqs[i])))
    ax.plot(t[sel], results[small]["f_n"][j, sel], "C2", label=f"f_n at {small * 1e3:g} mm, {freqs[j]:g} Hz")
    static = (float(cfg.model.sprung_mass) + float(cfg.model.wheel.m)) * float(cfg.model.g)
    ax.axhline(static, color="k", lw=0.8, ls="--", label="static load")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("normal force f_n [N]")
    ax.set_title("tire normal force near wheel hop (30 mm: it lifts off)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    out = ROOT / "docs/quarter_car_shaker.png"
    fig.savefig(out)
    print(f"wrote {out}")


if __name__ == "__main__":
    main(*sys.argv[1:])

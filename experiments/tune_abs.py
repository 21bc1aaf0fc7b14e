"""Tune a car's ABS and yaw controller by gradient descent through the simulation; and the open-loop view.

    python experiments/tune_abs.py [configs/car_abs_braking.toml] [--budget N]

Closed loop (split-mu road, 25 m/s, right wheels on ice, the pedal locks every wheel):
the ABS's slip target and sharpness and the yaw controller's gain and release are
tuned for the shortest stop with the heading kept within 5 degrees, as the loss

    J = stopping distance [m] + 10 * integral of max(0, |heading| - 5 deg)^2 dt  [deg^2 s]

by optax Adam (one reverse-mode gradient per step), against no ABS, the config's
hand-tuned values, and scipy's Nelder-Mead with the same number of simulations (a
gradient counts as one simulation; the wall time of each is reported as well).

Open loop (the same car on a uniform dry road, controllers off): the brake-torque
tables (piecewise-linear in time, one per axle) are optimised by the same gradient
for the shortest stop without lock: J = distance + 10 * integral of max(0, slip - 0.15)^2 dt
over the wheels, against the best constant torques below lock.

Every run is one model structure (the controllers switched off by zero gains), so one
compiled forward solve and one compiled gradient serve them all. Writes
docs/tune_abs.png and prints the markdown table of docs/vehicles.md.
"""

import jax

jax.config.update("jax_enable_x64", True)

import argparse  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import equinox as eqx  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import optax  # noqa: E402
import scipy.optimize  # noqa: E402

import jaxwheel as jw  # noqa: E402
from jaxwheel.config.vehicle import load_vehicle_config  # noqa: E402
from jaxwheel.vehicle.stopping import stop  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
KNOTS = np.array([0.0, 0.2, 1.0, 2.0, 3.0, 4.5])
"""Brake-table times [s] (the pedal ramp of the closed-loop runs; the open-loop variables)."""
T1 = 8.0
N_SAVE = 161
HEADING_W, LOCK_W, SLIP_MAX = 10.0, 10.0, 0.15


def unpack(P):
    """P = [slip_target, log sharpness, yaw gain / 1000, release / 10, authority, ice factor, tables (4 x K) / 1000]."""
    return dict(
        slip_target=P[0],
        sharpness=jnp.exp(P[1]),
        gain=1000 * P[2],
        release=10 * P[3],
        authority=P[4],
        ice=P[5],
        tables=1000 * P[6:].reshape(4, len(KNOTS)),
    )


def make_car(base, P):
    p = unpack(P)
    yaw, abs_ = base.controller.controllers
    chain = jw.Chain(
        (
            eqx.tree_at(lambda c: (c.gain, c.release), yaw, (p["gain"], p["release"])),
            eqx.tree_at(
                lambda c: (c.slip_target, c.sharpness, c.authority),
                abs_,
                (p["slip_target"], p["sharpness"], p["authority"]),
            ),
        )
    )
    car = eqx.tree_at(lambda m: m.controller, base, chain)
    car = eqx.tree_at(lambda m: m.road.factor_high, car, p["ice"])
    brakes = tuple(jw.PiecewiseLinearTorque(jnp.asarray(KNOTS), p["tables"][i]) for i in range(4))
    return eqx.tree_at(lambda m: tuple(c.brake for c in m.corners), car, brakes)


def loss_terms(r):
    dt = r.ts[1] - r.ts[0]
    over = jnp.maximum(0.0, jnp.degrees(jnp.abs(r.heading)) - 5.0)
    lock = jnp.maximum(0.0, r.slip_ratio - SLIP_MAX)
    return r.distance, jnp.sum(over**2) * dt, jnp.sum(lock**2) * dt


def main(path, budget):
    cfg = load_vehicle_config(path)
    s0 = cfg.state0()
    base = cfg.model
    yaw, abs_ = base.controller.controllers
    pedal = np.array([float(c.brake.values[-1]) for c in base.corners])
    ramp = np.minimum(KNOTS / 0.2, 1.0)
    ice = float(base.road.factor_high)

    def P_of(slip_target, sharpness, gain, release, authority, ice, tables):
        return jnp.asarray(
            np.concatenate(
                [[slip_target, np.log(sharpness), gain / 1000, release / 10, authority, ice], np.ravel(tables) / 1000]
            ),
            dtype=float,
        )

    closed = lambda x, authority=1.0: P_of(x[0], x[1], x[2], x[3], authority, ice, np.outer(pedal, ramp))
    run = lambda P: stop(make_car(base, P), s0, T1, n_save=N_SAVE, rtol=cfg.rtol, atol=cfg.atol)

    def loss(P, w):
        d, heading_pen, lock_pen = loss_terms(run(P))
        return d + w[0] * heading_pen + w[1] * lock_pen

    value_and_grad = jax.jit(jax.value_and_grad(loss))
    forward = jax.jit(loss)
    w_closed, w_open = jnp.array([HEADING_W, 0.0]), jnp.array([0.0, LOCK_W])

    def report(label, P, sims, wall):
        r = run(P)
        d, hp, lp = (float(x) for x in loss_terms(r))
        peak = float(np.degrees(np.max(np.abs(np.asarray(r.heading)))))
        slip = float(np.max(np.asarray(r.slip_ratio)[np.asarray(r.speed) > 3.0]))
        row = dict(
            label=label,
            distance=d,
            time=float(r.time),
            stopped=bool(r.stopped),
            peak=peak,
            slip=slip,
            sims=sims,
            wall=wall,
            run=r,
        )
        print(
            f"  {label}: {d:.2f} m in {float(r.time):.2f} s{'' if row['stopped'] else ' (not stopped)'}, peak |heading| {peak:.1f} deg, "
            f"peak slip {slip:.2f}, {sims} simulations, {wall:.0f} s",
            flush=True,
        )
        return row

    tic = time.perf_counter()
    hand = np.array([float(abs_.slip_target), float(abs_.sharpness), float(yaw.gain), float(yaw.release)])
    P_hand = closed(hand)
    jax.block_until_ready(forward(P_hand, w_closed))
    t_fwd_compile = time.perf_counter() - tic
    tic = time.perf_counter()
    jax.block_until_ready(value_and_grad(P_hand, w_closed))
    t_grad_compile = time.perf_counter() - tic
    tic = time.perf_counter()
    jax.block_until_ready(forward(P_hand, w_closed))
    t_fwd = time.perf_counter() - tic
    tic = time.perf_counter()
    jax.block_until_ready(value_and_grad(P_hand, w_closed))
    t_grad = time.perf_counter() - tic
    print(
        f"compile: forward {t_fwd_compile:.0f} s, gradient {t_grad_compile:.0f} s; one forward loss {t_fwd:.2f} s, one value+gradient {t_grad:.2f} s"
    )

    rows = []
    print("closed loop, split mu:")
    rows.append(report("no ABS (pedal locks the wheels)", closed(hand, authority=0.0).at[2:4].set(0.0), 1, t_fwd))
    rows.append(report("hand-tuned ABS + yaw control (the config)", P_hand, 1, t_fwd))

    # gradient descent on x = [slip_target, log sharpness, gain/1000, release/10] (entries 0..3 of P)
    # Adam's steps are ~ the learning rate in every variable: 0.005 in slip_target, 5 % in sharpness,
    # 50 N m s/rad in gain, 0.5 s/rad in release
    opt = optax.chain(optax.scale_by_adam(), optax.scale(-jnp.array([0.005, 0.05, 0.05, 0.05])))
    P = P_hand
    state = opt.init(P[:4])
    hist_grad = []
    tic = time.perf_counter()
    for k in range(budget):
        J, g = value_and_grad(P, w_closed)
        hist_grad.append(float(J))
        upd, state = opt.update(g[:4], state)
        x = optax.apply_updates(P[:4], upd)
        x = x.at[0].set(jnp.clip(x[0], 0.02, 0.5)).at[2:4].set(jnp.maximum(x[2:4], 0.0))
        P = P.at[:4].set(x)
    wall_grad = time.perf_counter() - tic
    rows.append(report(f"gradient-tuned (Adam, {budget} gradients)", P, budget, wall_grad))
    P_grad = P

    # Nelder-Mead on the same variables and the same number of simulations
    hist_nm = []

    def f(x):
        x = np.asarray(x, dtype=float)
        if not (0.02 <= x[0] <= 0.5 and x[2] >= 0 and x[3] >= 0):
            hist_nm.append(np.nan)
            return 1e6
        J = float(forward(P_hand.at[:4].set(jnp.asarray(x)), w_closed))
        hist_nm.append(J)
        return J

    tic = time.perf_counter()
    x0 = np.asarray(P_hand[:4])
    res = scipy.optimize.minimize(
        f,
        x0,
        method="Nelder-Mead",
        options=dict(maxfev=budget, initial_simplex=x0 + np.vstack([np.zeros(4), np.diag([0.02, 0.3, 0.5, 0.3])])),
    )
    wall_nm = time.perf_counter() - tic
    rows.append(
        report(
            f"Nelder-Mead ({len(hist_nm)} simulations)", P_hand.at[:4].set(jnp.asarray(res.x)), len(hist_nm), wall_nm
        )
    )
    n_same_wall = max(budget, int(wall_grad / t_fwd))
    hist_nm_budget, hist_nm = hist_nm, []
    tic = time.perf_counter()
    res_wall = scipy.optimize.minimize(
        f,
        x0,
        method="Nelder-Mead",
        options=dict(maxfev=n_same_wall, initial_simplex=x0 + np.vstack([np.zeros(4), np.diag([0.02, 0.3, 0.5, 0.3])])),
    )
    wall_nm2 = time.perf_counter() - tic
    rows.append(
        report(
            f"Nelder-Mead, the gradients' wall time ({len(hist_nm)} simulations)",
            P_hand.at[:4].set(jnp.asarray(res_wall.x)),
            len(hist_nm),
            wall_nm2,
        )
    )
    hist_nm_wall, hist_nm = hist_nm, hist_nm_budget

    # open loop: uniform dry road, controllers off, brake tables per axle
    print("open loop, uniform dry road:")
    off = lambda tables: P_of(hand[0], hand[1], 0.0, 0.0, 0.0, 1.0, tables)
    front, rear = 1150.0, 450.0  # N m, constant: about the largest that do not lock (slip < 0.15) at 25 m/s
    tables0 = np.outer([front, front, rear, rear], np.minimum(KNOTS / 0.2, 1.0))
    rows.append(report("open loop: constant torques below lock", off(tables0), 1, t_fwd))
    opt = optax.adam(0.05)
    P = off(tables0)
    axle = jnp.asarray(tables0[[0, 2]] / 1000)  # (2, K): front, rear
    state = opt.init(axle)
    hist_open = []
    tic = time.perf_counter()
    for k in range(budget):
        J, g = value_and_grad(P, w_open)
        hist_open.append(float(J))
        g = g[6:].reshape(4, -1)
        upd, state = opt.update(jnp.stack([g[0] + g[1], g[2] + g[3]]), state)
        axle = jnp.maximum(optax.apply_updates(axle, upd), 0.0).at[:, 0].set(0.0)
        P = P.at[6:].set(jnp.concatenate([axle[0], axle[0], axle[1], axle[1]]))
    wall_open = time.perf_counter() - tic
    rows.append(report(f"open loop: gradient-optimised tables ({budget} gradients)", P, budget, wall_open))
    tables_opt = np.asarray(unpack(P)["tables"])
    print(
        f"  optimised front table [N m] {np.round(tables_opt[0]).tolist()}, rear {np.round(tables_opt[2]).tolist()} at t = {KNOTS.tolist()} s"
    )
    print(
        f"  tuned: slip_target {float(P_grad[0]):.3f}, sharpness {float(jnp.exp(P_grad[1])):.1f}, yaw gain {1000 * float(P_grad[2]):.0f} N m s/rad, "
        f"release {10 * float(P_grad[3]):.2f} s/rad (hand: {hand.tolist()}); Nelder-Mead: {res.x[0]:.3f}, {np.exp(res.x[1]):.1f}, "
        f"{1000 * res.x[2]:.0f}, {10 * res.x[3]:.2f}"
    )

    print(
        "\n| case | stopping distance [m] | time to stop [s] | peak heading [deg] | peak slip ratio | simulations | wall time [s] |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|")
    for row in rows:
        d = f"{row['distance']:.2f}" + ("" if row["stopped"] else " (not stopped)")
        print(
            f"| {row['label']} | {d} | {row['time']:.2f} | {row['peak']:.1f} | {row['slip']:.2f} | {row['sims']} | {row['wall']:.1f} |"
        )

    fig, axes = plt.subplots(2, 2, figsize=(12, 8), dpi=80)
    ax = axes[0, 0]
    ax.plot(
        np.arange(1, len(hist_grad) + 1),
        hist_grad,
        "o-",
        label=f"Adam (1 gradient = 1 simulation, {t_grad:.1f} s each)",
    )
    ax.plot(
        np.arange(1, len(hist_nm_wall) + 1),
        hist_nm_wall,
        ".-",
        color="C1",
        label=f"Nelder-Mead ({t_fwd:.1f} s per simulation)",
    )
    ax.set_xscale("log")
    ax.set_xlabel("simulations")
    ax.set_ylabel("loss J [m]")
    ax.set_title("closed loop, split mu: tuning ABS + yaw controller")
    ax.legend(fontsize=8)
    ax = axes[0, 1]
    for row in rows[:5]:
        r = row["run"]
        ax.plot(
            np.asarray(r.ts),
            np.degrees(np.asarray(r.heading)),
            label=f"{row['label'].split(' (')[0]}: {row['distance']:.1f} m",
        )
    ax.axhspan(-5, 5, color="0.9")
    ax.set_ylim(-10, 40)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("heading [deg]")
    ax.set_title("heading (grey: the 5 degree band)")
    ax.legend(fontsize=8)
    ax = axes[1, 0]
    r = rows[2]["run"]
    for i, name in enumerate(("FL (dry)", "FR (ice)", "RL (dry)", "RR (ice)")):
        ax.plot(np.asarray(r.ts), np.asarray(r.slip_ratio[:, i]), f"C{i}", label=name)
    ax.set_ylim(-0.05, 1.05)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("slip ratio")
    ax.set_title("gradient-tuned: slip ratios")
    ax.legend(fontsize=8)
    ax = axes[1, 1]
    ax.plot(KNOTS, tables0[0], "C0--", label="front, constant")
    ax.plot(KNOTS, tables0[2], "C1--", label="rear, constant")
    ax.plot(
        KNOTS,
        tables_opt[0],
        "C0o-",
        label=f"front, optimised ({rows[-1]['distance']:.1f} m vs {rows[-2]['distance']:.1f} m)",
    )
    ax.plot(KNOTS, tables_opt[2], "C1o-", label="rear, optimised")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("brake torque [N m]")
    ax.set_title("open loop, dry road: brake tables without lock")
    ax.legend(fontsize=8)
    fig.tight_layout()
    out = ROOT / "docs/tune_abs.png"
    fig.savefig(out)
    print(f"wrote {out}")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("config", nargs="?", default=str(ROOT / "configs/car_abs_braking.toml"))
    ap.add_argument("--budget", type=int, default=12, help="simulations per optimiser (a gradient counts as one)")
    a = ap.parse_args()
    main(a.config, a.budget)

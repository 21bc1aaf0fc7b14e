"""The quarter car's response (NumPy) and its dashboard: travel, tire load and lift-off, transfer ratio.

A `QuarterCar` has no yaw, roll, pitch or tire slip worth a panel; what a suspension
engineer reads from a run is how far the body and the wheel move, whether the tire
keeps its load (lift-off: f_n = 0), and how much of the road's motion reaches the body.
On a shaker (a periodic road) the transfer ratio |X_body / X_road| is measured cycle by
cycle: half the peak-to-peak of the body's height over one road period divided by the
road's; its last value is the steady-state ratio once the start transient has decayed.
`quarter_car_response` works on a `VehicleTrajectory` or its stored Dataset alike.
"""

from pathlib import Path

import numpy as np

from .style import STYLE, finish, pyplot


def _get(traj, name):
    if hasattr(traj, "data_vars"):
        return np.asarray(traj[name].values, float) if name in traj.variables else None
    v = getattr(traj, name, None)
    return None if v is None else np.asarray(v, float)


def _cycles(t, road, *signals):
    """Upward crossings of the road's mid-range -> (t_mid, {half peak-to-peak ratio per cycle}), or None
    when the road does not oscillate with a steady period (at least two whole cycles)."""
    mid = 0.5 * (road.max() + road.min())
    rc = road - mid
    up = np.flatnonzero((rc[:-1] < 0) & (rc[1:] >= 0)) + 1
    if len(up) < 3:
        return None
    t_up = t[up - 1] + (t[up] - t[up - 1]) * (-rc[up - 1]) / (rc[up] - rc[up - 1])  # linear between samples
    periods = np.diff(t_up)
    if periods.max() > 1.05 * periods.min():
        return None
    t_mid, ratios = [], [[] for _ in signals]
    for i0, i1 in zip(up[:-1], up[1:]):
        road_amp = np.ptp(road[i0 : i1 + 1])
        t_mid.append(0.5 * (t[i0] + t[i1]))
        for r, s in zip(ratios, signals):
            r.append(np.ptp(s[i0 : i1 + 1]) / road_amp)
    return np.asarray(t_mid), [np.asarray(r) for r in ratios], float(np.median(periods)), (t_up[-2], t_up[-1])


def quarter_car_response(traj) -> dict:
    """What the quarter-car dashboard and summary show, from a one-wheel vehicle trajectory.

    **Returns:** a dict of NumPy arrays over the simulated output times (samples after
    an early stop dropped): 't' [s]; 'body', 'wheel', 'road': heights of the sprung
    mass, the wheel centre and the road under the wheel relative to their start [m];
    'travel' (suspension, + extension) and 'pen' (tire compression) [m]; 'f_n' [N];
    'accel' (body vertical acceleration) [m/s^2] or None; 'no_contact' (f_n <= 0 per
    sample); 'liftoff_time' (first output time without contact, NaN: none) [s];
    'transfer': None without road motion, else {'kind': 'cycle' or 'peak-to-peak',
    'body', 'wheel': ratios (per cycle, or one for the whole run), 't': cycle mid
    times, 'frequency' [Hz] (cycles), 'last': (body, wheel) ratio of the last full
    cycle (or of the whole run), 'window': its time span}.
    """
    t = np.asarray(traj["time"].values if hasattr(traj, "data_vars") else traj.ts, float)
    t_end = float(np.asarray(_get(traj, "t_end")))
    ok = (t <= t_end) & np.isfinite(_get(traj, "r")[:, 1])
    r, r_0, r_road = _get(traj, "r")[ok], _get(traj, "r_0")[ok], _get(traj, "r_road_0")[ok]
    f_n = _get(traj, "f_n")[ok][:, 0]
    accel = _get(traj, "accel")
    out = dict(
        t=t[ok],
        body=r[:, 1] - r[0, 1],
        wheel=r_0[:, 0, 1] - r_0[0, 0, 1],
        road=r_road[:, 0, 1] - r_road[0, 0, 1],
        travel=_get(traj, "travel")[ok][:, 0],
        pen=_get(traj, "pen")[ok][:, 0],
        f_n=f_n,
        accel=None if accel is None else accel[ok][:, 1],
        no_contact=f_n <= 0,
        liftoff_time=float(np.ravel(_get(traj, "liftoff_time"))[0]),
    )
    road = out["road"]
    transfer = None
    if np.ptp(road) > 1e-9:
        cyc = _cycles(out["t"], road, out["body"], out["wheel"])
        if cyc is not None:
            t_mid, (body, wheel), period, window = cyc
            transfer = dict(
                kind="cycle",
                t=t_mid,
                body=body,
                wheel=wheel,
                frequency=1.0 / period,
                last=(float(body[-1]), float(wheel[-1])),
                window=window,
            )
        else:
            body, wheel = np.ptp(out["body"]) / np.ptp(road), np.ptp(out["wheel"]) / np.ptp(road)
            transfer = dict(
                kind="peak-to-peak",
                t=None,
                body=np.array([body]),
                wheel=np.array([wheel]),
                frequency=None,
                last=(float(body), float(wheel)),
                window=(out["t"][0], out["t"][-1]),
            )
    out["transfer"] = transfer
    return out


def _spans(t, mask):
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return [(t[i0], t[min(i1, len(t) - 1)]) for i0, i1 in zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1))]


def quarter_car_summary_lines(traj) -> list[str]:
    """The lines on travel, tire load and transfer ratio `jaxwheel simulate` prints for a quarter car."""
    q = quarter_car_response(traj)
    mm = lambda a: f"[{1e3 * a.min():+.3f}, {1e3 * a.max():+.3f}] mm"
    lines = [
        f"  body travel     {mm(q['body'])} (sprung mass height from t0; peak-to-peak {1e3 * np.ptp(q['body']):.3f} mm)",
        f"  wheel travel    {mm(q['wheel'])} (wheel centre height from t0); suspension travel {mm(q['travel'] - q['travel'][0])}",
        f"  tire load       f_n in [{q['f_n'].min():.5g}, {q['f_n'].max():.5g}] N",
    ]
    if np.isfinite(q["liftoff_time"]) or q["no_contact"].any():
        frac = 100 * q["no_contact"].mean()
        first = q["liftoff_time"] if np.isfinite(q["liftoff_time"]) else q["t"][np.argmax(q["no_contact"])]
        lines.append(
            f"  lift-off        from t = {first:.4g} s (first output time without contact), "
            f"out of contact in {frac:.1f} % of the samples"
        )
    else:
        lines.append("  lift-off        no lift-off (f_n > 0 throughout)")
    tr = q["transfer"]
    if tr is None:
        lines.append("  transfer        no road motion under the wheel: no transfer ratio")
    elif tr["kind"] == "cycle":
        (b, w), (t0, t1) = tr["last"], tr["window"]
        lines.append(
            f"  transfer        |X_body/X_road| = {b:.4f}, |X_wheel/X_road| = {w:.4f} "
            f"(last full {tr['frequency']:.4g} Hz road cycle, t = {t0:.3f} .. {t1:.3f} s)"
        )
    else:
        b, w = tr["last"]
        lines.append(
            f"  transfer        body/road peak-to-peak {b:.4f}, wheel/road {w:.4f} (whole run; the road is not periodic)"
        )
    return lines


def plot_quarter_car(traj, path: str | Path | None = None, *, title: str = "", dpi: int = 80):
    """The quarter-car dashboard: six panels over time.

    Body, wheel and road heights from their start [mm]; suspension travel [mm];
    tire load f_n with lift-off shaded red and its first time marked; tire
    compression pen [mm] (contact ends at 0); the transfer ratio |X_body/X_road| and
    |X_wheel/X_road| per road cycle (shaker) or over the run; body acceleration.

    **Arguments:**

    - `traj`: a one-wheel `VehicleTrajectory` or its Dataset (`vehicle_dataset`, a
      file from `jaxwheel simulate` of a [quarter_car] config).
    - `path`: where to save; None returns the figure.
    """
    plt = pyplot()
    q = quarter_car_response(traj)
    t = q["t"]
    lift = _spans(t, q["no_contact"])
    with plt.rc_context(STYLE):
        fig, ax = plt.subplots(2, 3, figsize=(14, 7.5), constrained_layout=True)
        a = ax[0, 0]
        a.plot(t, 1e3 * q["wheel"], color="C1", label="wheel centre")
        a.plot(t, 1e3 * q["body"], color="C0", label="body (sprung mass)")
        a.plot(t, 1e3 * q["road"], "k--", lw=0.8, label="road under the wheel")
        a.set(ylabel="height from t0 [mm]", title="body, wheel and road motion")
        a.legend(loc="best")

        a = ax[0, 1]
        a.plot(t, 1e3 * (q["travel"] - q["travel"][0]), color="C2")
        a.set(ylabel="travel from t0 [mm]", title="suspension travel (+: extension)")

        a = ax[0, 2]
        a.plot(t, q["f_n"], color="C3", label="f_n")
        a.axhline(float(np.mean(q["f_n"])), color="C3", ls=":", lw=0.8, label=f"mean {np.mean(q['f_n']):.5g} N")
        if lift:  # the zero line only where the tire reaches it: else it squashes the load's variation
            a.axhline(0.0, color="k", lw=0.6)
        for t0, t1 in lift:
            a.axvspan(t0, t1, color="tab:red", alpha=0.2, lw=0)
        if np.isfinite(q["liftoff_time"]):
            k = int(np.searchsorted(t, q["liftoff_time"]))
            a.plot([t[k]], [q["f_n"][k]], "v", color="tab:red", ms=8, label=f"lift-off t = {q['liftoff_time']:.4g} s")
        a.set(
            ylabel="f_n [N]",
            title="tire load"
            + (" (red: lift-off, f_n = 0)" if lift else f": no lift-off (min {q['f_n'].min():.5g} N)"),
        )
        a.legend(loc="best")

        a = ax[1, 0]
        a.plot(t, 1e3 * q["pen"], color="C4")
        if lift:
            a.axhline(0.0, color="k", lw=0.6)
        for t0, t1 in lift:
            a.axvspan(t0, t1, color="tab:red", alpha=0.2, lw=0)
        a.set(ylabel="pen [mm]", title="tire compression (contact lost at 0)")

        a = ax[1, 1]
        tr = q["transfer"]
        if tr is None:
            a.text(0.5, 0.5, "no road motion under the wheel", ha="center", va="center", transform=a.transAxes)
            a.set(ylabel="ratio [1]", title="transfer ratio")
        elif tr["kind"] == "cycle":
            a.plot(tr["t"], tr["body"], "o-", ms=3, color="C0", label="|X_body / X_road|")
            a.plot(tr["t"], tr["wheel"], "s-", ms=3, color="C1", label="|X_wheel / X_road|")
            a.set(
                ylabel="amplitude ratio [1]",
                ylim=(0, None),
                title=f"transfer ratio per {tr['frequency']:.3g} Hz road cycle (last: {tr['last'][0]:.3f})",
            )
            a.legend(loc="best")
        else:
            a.bar(["body / road", "wheel / road"], [tr["last"][0], tr["last"][1]], color=["C0", "C1"])
            a.set(ylabel="peak-to-peak ratio [1]", title="transfer ratio over the run (road not periodic)")

        a = ax[1, 2]
        if q["accel"] is not None:
            a.plot(t, q["accel"], color="C5")
            rms = float(np.sqrt(np.mean(q["accel"] ** 2)))
            a.set(ylabel="body acceleration [m/s²]", title=f"body vertical acceleration (rms {rms:.3g} m/s²)")
        else:
            a.set(title="body vertical acceleration (not stored)")
        for a in ax.flat:
            if a is not ax[1, 1] or (tr is not None and tr["kind"] == "cycle"):
                a.set_xlabel("t [s]")
        fig.suptitle(title or "quarter car")
    return finish(fig, path, dpi)

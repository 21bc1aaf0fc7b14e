"""Figures of results (matplotlib, Agg backend): trajectories, slip curves, sweeps, fits."""

import json
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from .load import load_result as load_result
from .load import select_members as select_members
from .wheel3d import wheel_parameters
from .style import STYLE as _STYLE
from .style import finish as _finish
from .style import legend as _legend
from .style import pyplot as pyplot


SLIP_PARAMETERS = ("vAdhesion_min", "vSlide_min", "sAdhesion", "sSlide", "mu_A", "mu_S")
"""The SlipWheelJoint fields of the slip law (`jaxwheel.limit_S_triple`)."""


def _spec_defaults() -> dict:
    from ..wheel import SlipWheelJoint

    return {k: SlipWheelJoint.__dataclass_fields__[k].default for k in SLIP_PARAMETERS}


_REGIME_COLORS = {"sliding": "tab:red", "transition": "gold"}
_REGIME_ALPHA = {"sliding": 0.12, "transition": 0.3}
"""Shading of the time panels (gold needs more than red to show on white)."""


# ----------------------------------------------------------------------------- loading


DASHBOARD_VARIABLES = (
    "x",
    "z",
    "s",
    "w",
    "v_0",
    "w_roll",
    "v_slip_long",
    "v_slip_lat",
    "v_slip",
    "vAdhesion",
    "vSlide",
    "f_n",
    "f_long",
    "f_lat",
    "slip_ratio",
    "energy",
    "e_axis_0",
)


def is_trajectory(ds) -> bool:
    """True for one trajectory (the wheel position depends on time only)."""
    return "x" in ds.variables and tuple(ds["x"].dims) == ("time",)


def _stored_parameters(ds) -> dict:
    """The parameter attribute of a trajectory (`parameters`) or sweep (`base_parameters`),
    overridden by scalar coordinates of a selected sweep member (`joint.mu_A`, ...)."""
    p = json.loads(ds.attrs.get("parameters") or ds.attrs.get("base_parameters") or "{}")
    for name in ds.coords:
        if "." in str(name) and np.ndim(ds[name]) == 0:
            p[str(name)] = ds[name].item()
    return p


# ----------------------------------------------------------------------------- dashboard


def _runs(mask: np.ndarray):
    """(start, stop) index pairs of the True runs of mask."""
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))


def contact_events(ds) -> dict:
    """Times where something happened in a trajectory.

    Returns {'regime': array of 'adhesion' / 'transition' / 'sliding' per sample
    (v_slip below vAdhesion, between, above vSlide), 'rolling_from': first time
    after which the contact stays in adhesion (or None), 'negative_f_n': times
    with f_n < 0, 't_end' and 'status' (message)}.
    """
    t = ds["time"].values
    v, va, vs = (np.asarray(ds[k].values, float) for k in ("v_slip", "vAdhesion", "vSlide"))
    with np.errstate(invalid="ignore"):
        regime = np.where(v > vs, "sliding", np.where(v > va, "transition", "adhesion"))
        adh = v <= va
    # a slip law without the thresholds (the Magic Formula: vAdhesion, vSlide are NaN) has no regimes
    valid = np.isfinite(v) & np.isfinite(va) & np.isfinite(vs)
    rolling_from = None
    if valid.any() and adh[valid][-1]:
        last = np.flatnonzero(valid)[-1]
        not_adh = np.flatnonzero(~adh[: last + 1] & valid[: last + 1])
        rolling_from = float(t[not_adh[-1] + 1]) if len(not_adh) else float(t[0])
    with np.errstate(invalid="ignore"):
        neg = t[np.asarray(ds["f_n"].values) < 0]
    t_end = float(ds["t_end"].values) if "t_end" in ds.variables else float(t[-1])
    return {
        "regime": np.where(valid, regime, ""),
        "rolling_from": rolling_from,
        "negative_f_n": neg,
        "t_end": t_end,
        "status": ds.attrs.get("status_message", ""),
        "status_code": int(ds["status"].values) if "status" in ds.variables else 0,
    }


def plot_trajectory(ds, path: str | Path | None = None, *, title: str | None = None, dpi: int = 110):
    """The dashboard of one trajectory: six panels sharing the time axis.

    Path of the centre and the contact track in the x-z plane; horizontal speed
    and the rolling speed radius*|w_axis| (with the slip law's radius*|w_roll|); slip velocities with vAdhesion and vSlide; f_n, f_long,
    f_lat; slip ratio; energy and camber. The contact regime shades every time
    panel (yellow: v_slip between vAdhesion and vSlide, red: sliding beyond
    vSlide; the legend names the regimes that occur, with their durations); markers show the start, the time rolling is reached, samples with
    f_n < 0 and an early end of the integration (status).

    **Arguments:**

    - `ds`: an xarray Dataset from `jaxwheel.storage.netcdf.to_dataset` / `load_trajectory`.
    - `path`: where to save (PNG, PDF, SVG by suffix); None returns the figure.
    - `title`: figure title (default: the status message).
    """
    plt = pyplot()
    if not is_trajectory(ds):
        raise ValueError("plot_trajectory needs one trajectory (x over time only); select a sweep member first")
    missing = [v for v in DASHBOARD_VARIABLES if v not in ds.variables]
    if missing:
        raise ValueError(f"the dashboard needs the trajectory variables {missing}, which are not stored")
    t = ds["time"].values
    radius = wheel_parameters(ds)["radius"]
    ev = contact_events(ds)
    with plt.rc_context(_STYLE):
        fig, ax = plt.subplots(2, 3, figsize=(13, 7.2), constrained_layout=True)
        time_axes = list(ax.flat[1:])
        for a in time_axes[1:]:
            a.sharex(time_axes[0])

        a = ax[0, 0]
        a.plot(ds["x"], ds["z"], color="C0", label="wheel centre (x, z)")
        a.plot(ds["s"], ds["w"], "--", color="0.3", lw=0.8, label="contact track (s, w)")
        a.plot(ds["x"][0], ds["z"][0], "o", color="tab:green", label="start")
        valid = np.flatnonzero(np.isfinite(ds["x"].values))
        if len(valid):
            a.plot(ds["x"][valid[-1]], ds["z"][valid[-1]], "s", color="k", label=f"end t = {t[valid[-1]]:.3g} s")
        if ev["rolling_from"] is not None:
            k = int(np.searchsorted(t, ev["rolling_from"]))
            a.plot(
                ds["x"][k],
                ds["z"][k],
                "*",
                ms=10,
                color="tab:orange",
                label=f"rolling from t = {ev['rolling_from']:.3g} s",
            )
        a.set(xlabel="x [m]", ylabel="z [m]", title="path in the ground plane (x-z)")
        a.set_aspect("equal", adjustable="datalim")
        _legend(a, loc="best")

        speed = np.linalg.norm(ds["v_0"].values[:, [0, 2]], axis=-1)
        a = ax[0, 1]
        a.plot(t, speed, label="|v_0| horizontal")
        # The rolling speed a reader expects is the spin about the axle (w_axis). The spec's w_roll
        # = der(angles[2]) is a Cardan-angle rate: it passes through 0 where the angles change
        # branch while the wheel rolls on steadily, which looks like a bug unless it is labelled.
        if "w_axis" in ds.variables:
            a.plot(t, radius * np.abs(ds["w_axis"].values), "--", label="rolling speed, radius·|w_axis|")
            a.plot(
                t,
                radius * np.abs(ds["w_roll"].values),
                ":",
                color="0.55",
                lw=0.9,
                label="radius·|w_roll| (slip law's Cardan rate: dips\nto 0 where the angles change branch)",
            )
        else:
            a.plot(t, radius * np.abs(ds["w_roll"].values), "--", label="radius·|w_roll| (Cardan rate)")
        a.set(ylabel="speed [m/s]", title="centre speed and rolling speed")
        _legend(a, loc="center right")

        a = ax[0, 2]
        a.plot(t, ds["v_slip_long"], label="v_slip_long")
        a.plot(t, ds["v_slip_lat"], label="v_slip_lat")
        a.plot(t, ds["vAdhesion"], "k:", lw=0.9, label="vAdhesion")
        a.plot(t, ds["vSlide"], "k--", lw=0.9, label="vSlide")
        a.set(ylabel="slip velocity [m/s]", title="slip velocities")
        _legend(a, loc="best")

        a = ax[1, 0]
        for name in ("f_n", "f_long", "f_lat"):
            a.plot(t, ds[name], label=name)
        if len(ev["negative_f_n"]):
            a.plot(ev["negative_f_n"], np.zeros(len(ev["negative_f_n"])), "rx", label="f_n < 0")
        a.set(ylabel="force [N]", title="contact forces")
        _legend(a, loc="best")
        if all(k in ds.variables for k in ("Mx", "My", "Mz")) and np.isfinite(ds["Mz"].values).any():
            # the slip law's moments (the Magic Formula's; NaN for the triple-S law, which has none)
            a2 = a.twinx()
            for i, name in enumerate(("Mz", "Mx", "My")):
                a2.plot(t, ds[name], ":", color=f"C{i + 3}", label=name)
            a2.set_ylabel("tire moment [N m]")
            _legend(a2, loc="lower right", fontsize=8)
            a.set_title("contact forces and tire moments")

        a = ax[1, 1]
        sr = ds["slip_ratio"].values
        a.plot(t, np.clip(sr, -2, 2), color="C4")
        a.set(ylabel="slip ratio [1]", title="slip_ratio (clipped to ±2)", ylim=(-2.1, 2.1))

        a = ax[1, 2]
        a.plot(t, ds["energy"], label="energy")
        a.set(ylabel="energy [J]", title="energy and camber")
        camber = np.degrees(np.arcsin(np.clip(np.abs(ds["e_axis_0"].values[:, 1]), 0, 1)))
        a2 = a.twinx()
        a2.plot(t, camber, color="C1", label="camber")
        a2.set_ylabel("camber [deg]", color="C1")
        a2.grid(False)

        for a in ax[1, :]:
            a.set_xlabel("t [s]")
        for a in ax[0, 1:]:
            a.set_xlabel("t [s]")
        regime = ev["regime"]
        for a in time_axes:
            for name, color in _REGIME_COLORS.items():
                for i0, i1 in _runs(regime == name):
                    a.axvspan(t[i0], t[min(i1, len(t) - 1)], color=color, alpha=_REGIME_ALPHA[name], lw=0)
            if ev["rolling_from"] is not None:
                a.axvline(ev["rolling_from"], color="tab:orange", lw=0.9, ls="-.")
            if ev["status_code"] != 0:
                a.axvline(ev["t_end"], color="r", lw=1.2)
        from matplotlib.patches import Patch

        # a regime gets a legend entry only where it is drawn, with how long it lasted (a
        # transition of one sample is a band too thin to see: its duration says it happened)
        handles = []
        for n, c in _REGIME_COLORS.items():
            runs = _runs(regime == n)
            if runs:
                took = sum(t[min(i1, len(t) - 1)] - t[i0] for i0, i1 in runs)
                where = "> vSlide" if n == "sliding" else "in (vAdhesion, vSlide]"
                handles.append(Patch(color=c, alpha=2 * _REGIME_ALPHA[n], label=f"{n} (v_slip {where}): {took:.3g} s"))
        from matplotlib.lines import Line2D

        if ev["rolling_from"] is not None:  # drawn only then (never under a law without vAdhesion)
            handles.append(
                Line2D([], [], color="tab:orange", ls="-.", label="rolling reached (v_slip <= vAdhesion from here)")
            )
        if ev["status_code"] != 0:
            handles.append(Line2D([], [], color="r", label=f"integration ended: {ev['status']}"))
        if handles:
            fig.legend(handles=handles, loc="outside lower center", ncols=len(handles), frameon=False)
        fig.suptitle(title or f"jaxwheel trajectory: {ev['status']}")
    return _finish(fig, path, dpi)


# ----------------------------------------------------------------------------- slip curve


_JIT_CURVE: list = []


def _limit_S_triple():
    """jaxwheel.limit_S_triple, jitted once (eager jax would compile every primitive per shape)."""
    if not _JIT_CURVE:
        import jax

        from ..friction import limit_S_triple

        _JIT_CURVE.append(jax.jit(limit_S_triple))
    return _JIT_CURVE[0]


def slip_parameters(p=None) -> dict:
    """The six slip-law parameters of a SlipWheelJoint, SlippingWheel, mapping
    (keys with or without the `joint.` prefix; missing ones take the spec's
    defaults) or trajectory Dataset (its `parameters` attribute)."""
    out = _spec_defaults()
    if p is None:
        return out
    if hasattr(p, "attrs") and hasattr(p, "variables"):
        p = _stored_parameters(p)
    if hasattr(p, "joint") and not isinstance(p, Mapping):
        p = p.joint
    law = p.get("tire.type") if isinstance(p, Mapping) else type(getattr(p, "law", None)).__name__
    if law not in (None, "NoneType"):
        # the figure draws limit_S_triple from the joint's fields: another law's curve would be wrong
        raise ValueError(f"the slip-curve figure draws the spec's triple-S law; this tire's law is {law}")
    for k in SLIP_PARAMETERS:
        if isinstance(p, Mapping):
            for name in (k, f"joint.{k}"):
                if name in p:
                    out[k] = float(np.asarray(p[name]))
        elif hasattr(p, k):
            out[k] = float(np.asarray(getattr(p, k)))
    return out


def slip_curve(params=None, v_slip=None, rolling_speed: float = 0.0):
    """(v_slip, mu, vAdhesion, vSlide) of the friction law at a rolling speed
    radius*|w_roll| [m/s]: vAdhesion = max(vAdhesion_min, sAdhesion*rolling_speed)
    and likewise vSlide (spec), mu = limit_S_triple(vAdhesion, vSlide, mu_A, mu_S, v_slip)."""
    p = slip_parameters(params)
    va = max(p["vAdhesion_min"], p["sAdhesion"] * abs(rolling_speed))
    vs = max(p["vSlide_min"], p["sSlide"] * abs(rolling_speed))
    if v_slip is None:
        v_slip = np.linspace(0.0, 2.5 * vs, 400)
    v_slip = np.asarray(v_slip, float)
    mu = np.asarray(_limit_S_triple()(va, vs, p["mu_A"], p["mu_S"], v_slip), float)
    return v_slip, mu, va, vs


ZOOM_VSLIDE = 3.0
"""The slip-curve figure's main axis ends at this many times the largest vSlide; a
longer range (the samples of a fast skid) goes to an inset."""


def _curves(params, rolling_speed):
    param_list = list(params) if isinstance(params, (list, tuple)) else [params]
    speeds = list(np.atleast_1d(rolling_speed)) if rolling_speed is not None else [0.0]
    return [(p, s) for p in param_list for s in speeds], len(speeds)


def _draw_slip_curves(a, params, rolling_speed, labels, v_max, style="-", colors=None, mark=True, zoom=None):
    curves, n_speeds = _curves(params, rolling_speed)
    if v_max is None:
        v_max = 2.0 * max(slip_curve(p, [0.0], s)[3] for p, s in curves)
    # dense over the zoomed range too: the adhesion peak is a few cm/s wide
    v_grid = np.union1d(np.linspace(0.0, v_max, 500), np.linspace(0.0, min(zoom or v_max, v_max), 500))
    for i, (p, s) in enumerate(curves):
        v, mu, va, vs = slip_curve(p, v_grid, s)
        q = slip_parameters(p)
        if labels is not None:
            label = labels[i]
        else:
            label = f"mu_A={q['mu_A']:.3g}, mu_S={q['mu_S']:.3g}" + (
                f", r|w_roll|={s:.3g} m/s" if n_speeds > 1 or s else ""
            )
        c = colors[i] if colors is not None else f"C{i % 10}"
        a.plot(v, mu, style, color=c, label=label)
        if mark:
            a.plot([va], [q["mu_A"]], "o", color=c, ms=5)
            a.plot([vs], [q["mu_S"]], "s", color=c, ms=5)
            a.axvline(va, color=c, ls=":", lw=0.8)
            a.axvline(vs, color=c, ls="--", lw=0.8)
    return v_max


def plot_slip_curve(
    params=None,
    path: str | Path | None = None,
    *,
    rolling_speed: float | Sequence[float] = 0.0,
    v_slip_max: float | None = None,
    labels: Sequence[str] | None = None,
    trajectory=None,
    title: str | None = None,
    dpi: int = 110,
):
    """The friction curve mu(v_slip) = f / f_n with vAdhesion (circle, dotted line)
    and vSlide (square, dashed line) marked; several curves overlaid.

    The main axis shows [0, ZOOM_VSLIDE x the largest vSlide], where the adhesion
    peak and the transition lie; when the curves or samples reach further (a skid
    at several m/s), an inset shows the whole range [0, v_slip_max] with the
    zoomed window shaded.

    **Arguments:**

    - `params`: one parameter set or a list of them (SlipWheelJoint, SlippingWheel,
      mapping of SLIP_PARAMETERS, or a trajectory Dataset); None: the spec's defaults.
    - `rolling_speed`: radius*|w_roll| [m/s], one or several (a curve each): it
      moves vAdhesion and vSlide (spec: max(vAdhesion_min, sAdhesion*|radius*w_roll|)).
    - `v_slip_max`: right end of the full range (default twice the largest vSlide,
      or just beyond the largest v_slip of `trajectory`).
    - `labels`: one per curve (params x rolling speeds).
    - `trajectory`: a trajectory Dataset whose samples (v_slip, f/f_n) are drawn
      as operating points, coloured by time.
    """
    plt = pyplot()
    curves, _ = _curves(params, rolling_speed)
    vs_max = max(slip_curve(p, [0.0], s)[3] for p, s in curves)
    mu_max = max(slip_parameters(p)["mu_A"] for p, _ in curves)
    zoom = ZOOM_VSLIDE * vs_max
    with plt.rc_context(_STYLE):
        fig, a = plt.subplots(figsize=(6.4, 4.2), constrained_layout=True)
        if trajectory is not None and v_slip_max is None:
            v_slip_max = 1.05 * float(np.nanmax(trajectory["v_slip"].values))
        v_max = _draw_slip_curves(a, params, rolling_speed, labels, v_slip_max, zoom=zoom)
        inset = v_max > 1.25 * zoom
        if trajectory is not None:
            f_n = np.asarray(trajectory["f_n"].values, float)
            with np.errstate(invalid="ignore", divide="ignore"):
                mu = np.asarray(trajectory["f"].values, float) / f_n
            v_s, t_s = trajectory["v_slip"].values, trajectory["time"].values
            sc = a.scatter(v_s, mu, c=t_s, s=6, cmap="viridis", zorder=3, label="trajectory samples")
            fig.colorbar(sc, ax=a, label="t [s]")
        a.set(
            xlabel="v_slip [m/s]",
            ylabel="mu = f / f_n [1]",
            xlim=(0, zoom if inset else v_max),
            ylim=(0, 1.45 * mu_max if inset else None),
            title=title or "slip curve limit_S_triple(vAdhesion, vSlide, mu_A, mu_S, v_slip)",
        )
        if inset:
            ins = a.inset_axes([0.5, 0.62, 0.47, 0.33])
            _draw_slip_curves(ins, params, rolling_speed, labels, v_max, colors=None, mark=False, zoom=zoom)
            if trajectory is not None:
                ins.scatter(v_s, mu, c=t_s, s=2, cmap="viridis", zorder=3)
            ins.axvspan(0, zoom, color="0.5", alpha=0.15, lw=0)
            ins.set_xlim(0, v_max)
            ins.set_ylim(0, 1.1 * mu_max)
            ins.tick_params(labelsize=7)
            ins.set_title(f"full range to {v_max:.3g} m/s (shaded: main axis)", fontsize=7)
            ins.set_label("full range")
        from matplotlib.lines import Line2D

        handles, _ = a.get_legend_handles_labels()
        handles += [
            Line2D([], [], color="0.3", ls=":", marker="o", label="vAdhesion (peak mu_A)"),
            Line2D([], [], color="0.3", ls="--", marker="s", label="vSlide (plateau mu_S)"),
        ]
        a.legend(handles=handles, loc="lower right")
    return _finish(fig, path, dpi)


# ----------------------------------------------------------------------------- fits


def _as_signals(obj):
    """A Dataset stays; an object with `times` and `signals` (e.g. identify's
    Measurements) becomes the mapping {'time': times, **signals}."""
    if not hasattr(obj, "data_vars") and hasattr(obj, "times") and hasattr(obj, "signals"):
        return {"time": np.asarray(obj.times, float), **{k: np.asarray(v, float) for k, v in obj.signals.items()}}
    return obj


def _signals(obj, names):
    """{name: (t, values)} from a Dataset (time coordinate) or mapping with a 'time' entry."""
    if hasattr(obj, "data_vars"):
        return {n: (obj["time"].values, np.asarray(obj[n].values, float)) for n in names}
    if "time" not in obj:
        raise ValueError("plot_fit: a mapping of signals needs a 'time' entry")
    return {n: (np.asarray(obj["time"], float), np.asarray(obj[n], float)) for n in names}


def plot_fit(
    measured,
    fitted,
    path: str | Path | None = None,
    *,
    variables: Sequence[str] | None = None,
    true_params=None,
    fitted_params=None,
    rolling_speed: float = 0.0,
    title: str | None = None,
    units: Mapping[str, str] | None = None,
    dpi: int = 110,
):
    """Measured data versus a fitted model, and the true versus fitted slip curve.

    **Arguments:**

    - `measured`, `fitted`: Datasets with a time coordinate (trajectories),
      mappings {'time': t, name: values, ...} or objects with `times` and a
      `signals` mapping; the fitted signals are drawn as lines over the
      measured points, with the residual below each.
    - `variables`: the signals to show (default: those in both, at most 4).
    - `true_params`, `fitted_params`: slip-law parameter sets (anything
      `slip_parameters` reads); when given, a last panel overlays the two curves.
    - `rolling_speed`: radius*|w_roll| [m/s] for the slip-curve panel.
    - `units`: {name: unit} for mappings (Datasets carry their own).
    """
    plt = pyplot()
    measured, fitted = _as_signals(measured), _as_signals(fitted)
    m_names = set(measured.data_vars) if hasattr(measured, "data_vars") else set(measured) - {"time"}
    f_names = set(fitted.data_vars) if hasattr(fitted, "data_vars") else set(fitted) - {"time"}
    if variables is None:
        order = [n for n in ("x", "z", "v_slip_long", "w_roll", "f_long", "f_lat") if n in m_names & f_names]
        variables = order[:4] or sorted(m_names & f_names)[:4]
    missing = [v for v in variables if v not in m_names or v not in f_names]
    if missing:
        raise ValueError(f"plot_fit: {missing} missing from the measured or fitted signals")
    if not variables:
        raise ValueError("plot_fit: no common signals to compare")
    meas, fit = _signals(measured, variables), _signals(fitted, variables)
    units = dict(units or {})
    for src in (measured, fitted):
        if hasattr(src, "data_vars"):
            for n in variables:
                units.setdefault(n, src[n].attrs.get("units", ""))
    curve = true_params is not None or fitted_params is not None
    ncol = len(variables) + int(curve)
    with plt.rc_context(_STYLE):
        fig, ax = plt.subplots(
            2,
            ncol,
            figsize=(3.6 * ncol, 5.2),
            constrained_layout=True,
            gridspec_kw={"height_ratios": [3, 1]},
            squeeze=False,
        )
        for i, n in enumerate(variables):
            tm, ym = meas[n]
            tf, yf = fit[n]
            u = units.get(n, "")
            lab = f"{n} [{u}]" if u else n
            a = ax[0, i]
            a.plot(tm, ym, "o", ms=2.5, color="0.35", label="measured")
            a.plot(tf, yf, "-", color="C3", lw=1.4, label="fit")
            a.set(ylabel=lab, title=n)
            _legend(a, loc="best")
            r = ax[1, i]
            res = ym - np.interp(tm, tf, yf)
            r.plot(tm, res, ".", ms=2.5, color="C0")
            r.axhline(0, color="k", lw=0.6)
            rms = float(np.sqrt(np.nanmean(res**2)))
            r.set(xlabel="t [s]", ylabel=f"residual [{u}]" if u else "residual", title=f"rms {rms:.3g}")
            r.sharex(a)
        if curve:
            a = ax[0, -1]
            sets, labels = [], []
            if true_params is not None:
                sets.append(true_params)
                labels.append("true")
            if fitted_params is not None:
                sets.append(fitted_params)
                labels.append("fitted")
            v_max = 2.0 * max(slip_curve(p, [0.0], rolling_speed)[3] for p in sets)
            for p, lab, style, c in zip(sets, labels, ("-", "--"), ("0.2", "C3")):
                _draw_slip_curves(a, p, rolling_speed, [lab], v_max, style=style, colors=[c])
            a.set(
                xlabel="v_slip [m/s]",
                ylabel="mu = f / f_n [1]",
                title="slip curve: true vs fitted",
                xlim=(0, v_max),
                ylim=(0, None),
            )
            a.legend(loc="lower right")
            txt = ax[1, -1]
            txt.axis("off")
            rows = []
            for k in SLIP_PARAMETERS:
                tv = slip_parameters(true_params)[k] if true_params is not None else None
                fv = slip_parameters(fitted_params)[k] if fitted_params is not None else None
                rows.append([k, "" if tv is None else f"{tv:.4g}", "" if fv is None else f"{fv:.4g}"])
            tab = txt.table(cellText=rows, colLabels=["parameter", "true", "fitted"], loc="center", cellLoc="right")
            tab.auto_set_font_size(False)
            tab.set_fontsize(7.5)
            tab.scale(1.0, 0.95)
        fig.suptitle(title or "fit: measured vs fitted")
    return _finish(fig, path, dpi)


# ----------------------------------------------------------------------------- dispatcher

PLOT_KINDS = ("auto", "dashboard", "slip-curve", "sweep")


def is_vehicle_trajectory(ds) -> bool:
    """True for one stored vehicle trajectory (`jaxwheel.storage.netcdf.vehicle_dataset`)."""
    return ds.attrs.get("model") == "vehicle" and "r" in ds.variables and tuple(ds["r"].dims) == ("time", "xyz")


def plot(
    ds,
    path: str | Path,
    *,
    kind: str = "auto",
    var: str | None = None,
    x: str | None = None,
    y: str | None = None,
    reduce: str | None = "final",
    reduce_dims: Mapping[str, str | None] | None = None,
    select: Mapping[str, object] | None = None,
    title: str | None = None,
    source: str = "plot",
    notes: list | None = None,
):
    """Plot a stored result: the dashboard of a wheel or vehicle trajectory ('auto' /
    'dashboard'), a wheel's slip curve with the operating points ('slip-curve'), or a
    sweep figure ('sweep', the default for anything that is not one trajectory; see
    `plot_sweep` for `x`, `y`, `select`, `reduce`, `reduce_dims`). Errors name `source`;
    `notes`, a list, receives what the sweep figure has to say (values selected, ...)."""
    if kind not in PLOT_KINDS:
        raise ValueError(f"kind = {kind!r}: choose one of {PLOT_KINDS}")
    traj = is_trajectory(ds)
    vehicle = is_vehicle_trajectory(ds)
    if kind == "auto":
        kind = "dashboard" if (traj or vehicle) and var is None else "sweep"
    if kind == "dashboard" and vehicle:
        from .vehicle import plot_dashboard

        return plot_dashboard(ds, [str(w) for w in ds["wheel"].values], path, title=title or "")
    if kind == "slip-curve" and vehicle:
        raise ValueError(
            f"{source}: kind slip-curve is drawn for a wheel trajectory (jaxwheel simulate of a wheel "
            "config); a vehicle trajectory has the dashboard (--kind dashboard)"
        )
    if kind in ("dashboard", "slip-curve") and not traj:
        dims = (
            [d for d in ds.dims if d != "time"] if "x" not in ds.variables else [d for d in ds["x"].dims if d != "time"]
        )
        raise ValueError(
            f"kind {kind} needs one trajectory, this has dimensions {dims}: select one member "
            f"(--select NAME=VALUE) or use --kind sweep"
        )
    if kind == "dashboard":
        return plot_trajectory(ds, path, title=title)
    if kind == "slip-curve":
        # curves at rest and at the fastest rolling speed of the run, which span its vAdhesion, vSlide
        speeds = [0.0]
        if "w_roll" in ds.variables:
            fastest = float(np.nanmax(wheel_parameters(ds)["radius"] * np.abs(ds["w_roll"].values)))
            speeds += [round(fastest, 3)] if fastest > 0 else []
        points = all(k in ds.variables for k in ("v_slip", "f", "f_n"))
        return plot_slip_curve(ds, path, rolling_speed=speeds, trajectory=ds if points else None, title=title)
    from .sweep import plot_sweep, sweep_view

    view = sweep_view(ds, var, x=x, y=y, select=select, reduce=reduce, reduce_dims=reduce_dims, source=source)
    return plot_sweep(view, path=path, title=title, notes=notes)

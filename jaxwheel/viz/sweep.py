"""Figures of parameter sweeps: the flat `case` dimension regridded by its swept parameters.

A sweep store keeps its cases along one `case` dimension with every swept parameter a
coordinate on it (`jaxwheel.sweep.store`). `sweep_view` turns one variable into what a
figure can show: the cases regridded to one dimension per swept parameter (a grid sweep;
random or table cases that form no grid stay cases, drawn as a scatter), time reduced,
parameters fixed (`select`) or reduced, and the parameters beyond the two axes laid out as
rows and columns of panels (small multiples). `plot_sweep` draws the view.
"""

import dataclasses
import json
import math
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .load import run_dimension, select_members, swept_parameters
from .style import STYLE, finish, fmt, label, pyplot

TIME_REDUCTIONS = ("final", "max", "min", "mean", "absmax")
"""How a time dimension collapses: the last finite sample, or a statistic over time."""
PARAMETER_REDUCTIONS = ("max", "min", "mean", "absmax")
"""How a swept parameter that is not on an axis collapses (NaN cases are skipped)."""
MAX_PANELS = 6
"""Rows (and columns) of panels at most: a longer parameter shows this many of its values, evenly spaced."""


@dataclasses.dataclass(frozen=True)
class SweepView:
    """One variable of a sweep, ready to draw."""

    data: Any
    """xarray DataArray with dims (x[, y][, row][, col]) on a grid, or the cases (scatter)."""
    var: str
    """Name of the variable."""
    label: str
    """Its axis / colour-bar label, with the time reduction and unit."""
    x: str
    y: str | None
    row: str | None
    """Parameter over the rows of panels (None: one row)."""
    col: str | None
    """Parameter over the columns of panels (None: one column)."""
    kind: str
    """'line', 'heatmap' or 'scatter'."""
    run: str | None
    """The flat case dimension of a scatter (None on a grid)."""
    fixed: tuple[str, ...]
    """'name = value' of every swept parameter with one value here (selected, or not varied)."""
    reduced: tuple[str, ...]
    """'mean over name' of every parameter reduced."""
    notes: tuple[str, ...]
    """What was done that the user should know: regridding, panels showing some values only."""


def _reduce(da, dim: str, how: str):
    if how == "final":
        # the last finite sample of each member (early stops leave NaN after t_end)
        idx = (np.isfinite(da) * np.arange(da.sizes[dim])).max(dim)
        out = da.isel({dim: idx.astype(int)}).drop_vars(dim, errors="ignore")
    else:
        with warnings.catch_warnings():  # all-NaN slices (failed cases) stay NaN
            warnings.simplefilter("ignore", RuntimeWarning)
            out = abs(da).max(dim) if how == "absmax" else getattr(da, how)(dim)
    out.attrs = dict(da.attrs)
    out.name = da.name
    return out


def regrid(da, names, *, grid: bool | None = None):
    """`da` with its flat run dimension replaced by one dimension per swept parameter.

    Returns (regridded, True), or (da, False) when the cases form no grid: two cases
    with the same parameters, or (unless `grid`, a store's word that it is one) fewer
    cases than the product of the parameters' distinct values, as random samples.
    Missing grid points (cases of unfinished chunks) are NaN.
    """
    run = run_dimension(da, names)
    if run is None:
        return da, True
    along = [n for n in names if da[n].dims == (run,)]
    values = np.stack([np.asarray(da[n].values, float) for n in along], axis=1)
    n = values.shape[0]
    distinct = [len(np.unique(v)) for v in values.T]
    if len(np.unique(values, axis=0)) < n or (not grid and math.prod(distinct) != n):
        return da, False
    out = da.drop_vars(run) if run in da.coords else da
    out = out.set_index({run: along}).unstack(run)
    return out.transpose(*[d for d in out.dims if d not in along], *along), True


def _unknown(flag, value, var, params, dims):
    if params:
        extra = [d for d in dims if d not in params]
        return f"{flag} = {value!r} is not a swept parameter of {var}: choose from {', '.join(params)}" + (
            f" (or the dimension {', '.join(extra)})" if extra else ""
        )
    return f"{flag} = {value!r} is not a dimension of {var}: {list(dims)}"


def sweep_view(
    data,
    var: str | None = None,
    *,
    x: str | None = None,
    y: str | None = None,
    select: Mapping[str, object] | None = None,
    reduce: str | None = "final",
    reduce_dims: Mapping[str, str | None] | None = None,
    kind: str = "auto",
    source: str = "plot_sweep",
) -> SweepView:
    """What `plot_sweep` draws: one variable of a sweep on its axes and panels.

    **Arguments:**

    - `data`: a sweep Dataset (a store from `jaxwheel.sweep.open_sweep`, or any
      Dataset / DataArray whose swept parameters are coordinates) and `var` the
      variable; a flat case dimension is regridded by the parameters.
    - `x`, `y`: swept parameters (or dimensions) on the axes. Defaults: the first
      two swept parameters; a 1-parameter sweep is a line, 2 a heatmap.
    - `select`: `{name: value}` fixes swept parameters (nearest value) or picks
      along dimensions (`select_members`).
    - `reduce`: 'final' (last finite sample), 'max', 'min', 'mean', 'absmax' for a
      time dimension, or None to keep time; 'max', 'min', 'mean', 'absmax' also
      reduce every swept parameter that is neither on an axis nor selected.
    - `reduce_dims`: `{name: how}` for one dimension each (a swept parameter, or
      'time' with any of the time reductions, None keeping it).
    - `kind`: 'auto', 'heatmap', 'line' (x on the axis, a curve per value of y).

    Swept parameters left over beyond x and y become rows and columns of panels
    (at most two of them; `MAX_PANELS` values each). Errors (`ValueError`) name
    the swept parameters to choose from.
    """
    notes: list[str] = []
    if select:
        data = select_members(data, select, source=source, notes=notes)
    names = swept_parameters(data)
    grid = bool(json.loads(data.attrs.get("grid_axes") or "[]"))
    if hasattr(data, "data_vars"):
        if var is None:
            variables = sorted(v for v in data.data_vars if v != "chunk_complete")
            raise ValueError(f"{source}: name the variable to plot (var=..., --var); variables: {variables}")
        if var not in data.data_vars:
            raise ValueError(f"{source}: no variable {var!r}; variables: {sorted(data.data_vars)}")
        da = data[var]
    else:
        da = data
        var = str(da.name or "value")
    reduce_dims = dict(reduce_dims or {})
    axes = {a for a in (x, y) if a is not None}
    if reduce is not None and reduce not in TIME_REDUCTIONS:
        raise ValueError(f"{source}: reduce = {reduce!r}: choose one of {', '.join(TIME_REDUCTIONS)} or None")
    if x is not None and x == y:
        raise ValueError(f"{source}: x and y are both {x!r}: pick two different swept parameters")

    lab = str(var)
    time_how = reduce_dims.pop("time", reduce)
    if "time" in da.dims and "time" not in axes and time_how is not None:
        if time_how not in TIME_REDUCTIONS:
            raise ValueError(f"{source}: reduce time = {time_how!r}: choose one of {', '.join(TIME_REDUCTIONS)}")
        da = _reduce(da, "time", time_how)
        lab += " (final)" if time_how == "final" else f" ({time_how} over time)"
    lab = label(da, lab)

    run = run_dimension(da, names)
    if run is not None and run not in axes:
        da, regridded = regrid(da, names, grid=grid)
        if not regridded:
            return _scatter_view(da, var, lab, names, run, x, y, reduce_dims, kind, source, notes)
    for n in names:  # a parameter with one value here is a fixed value, not an axis
        if n in da.dims and da.sizes[n] == 1:
            da = da.squeeze(n)
    params = [d for d in da.dims if d in names]
    dims = list(da.dims)
    for flag, a in (("x", x), ("y", y)):
        if a is not None and a not in dims:
            if a in names:
                raise ValueError(
                    f"{source}: {flag} = {a!r} has one value here ({a} = {fmt(np.ravel(da[a].values)[0])}): "
                    f"it was selected or is not varied; choose from {', '.join(params)}"
                )
            raise ValueError(f"{source}: " + _unknown(flag, a, var, params, dims))

    reduced = []
    for d, how in reduce_dims.items():
        if d not in dims:
            raise ValueError(f"{source}: " + _unknown("reduce", d, var, params, dims))
        if d in axes:
            raise ValueError(f"{source}: {d} is on an axis and cannot also be reduced")
        if how not in PARAMETER_REDUCTIONS:
            raise ValueError(f"{source}: reduce {d} = {how!r}: choose one of {', '.join(PARAMETER_REDUCTIONS)}")
        da = _reduce(da, d, how)
        reduced.append(f"{how} over {d}")
    params = [d for d in da.dims if d in names]
    dims = list(da.dims)
    if not dims:
        raise ValueError(f"{source}: {var} has no dimensions left to plot")
    x = x or (params[0] if params else dims[0])
    if y is None:
        rest = [p for p in params if p != x] or [d for d in dims if d != x]
        y = rest[0] if rest else None
    if reduce in PARAMETER_REDUCTIONS:  # a bare statistic also reduces every parameter off the axes
        for d in [p for p in params if p not in (x, y)]:
            da = _reduce(da, d, reduce)
            reduced.append(f"{reduce} over {d}")
    dims = list(da.dims)
    leftover = [d for d in dims if d not in (x, y)]
    facets = [d for d in leftover if d in names]
    others = [d for d in leftover if d not in names]
    if others:
        raise ValueError(
            f"{source}: {var} has more dimensions {dims} than the axes {x!r}, {y!r}: "
            f"select the others first (e.g. --select {others[0]}=...)"
            + (" or reduce time (--reduce final|max|min|mean|absmax)" if "time" in others else "")
        )
    if len(facets) > 2:
        raise ValueError(
            f"{source}: {var} varies over {len(params)} swept parameters; x = {x}, y = {y}, and panel "
            f"rows and columns show two more, not {', '.join(facets)}: fix some with "
            f"--select NAME=VALUE or reduce them with --reduce NAME=mean|min|max (or --reduce mean)"
        )
    row, col = (facets[0], facets[1]) if len(facets) == 2 else (None, facets[0]) if facets else (None, None)
    for d in facets:
        n = da.sizes[d]
        if n > MAX_PANELS:
            idx = np.unique(np.round(np.linspace(0, n - 1, MAX_PANELS)).astype(int))
            da = da.isel({d: idx})
            notes.append(
                f"panels show {len(idx)} of the {n} values of {d}: "
                f"{', '.join(fmt(v) for v in da[d].values)} (--select {d}=VALUE for one of the others)"
            )
    if kind == "auto":
        kind = "heatmap" if y is not None else "line"
    if kind == "heatmap" and y is None:
        raise ValueError(f"{source}: a heatmap needs two dimensions")
    if kind not in ("heatmap", "line"):
        raise ValueError(f"{source}: kind = {kind!r}: choose 'auto', 'heatmap' or 'line'")
    da = da.transpose(*[d for d in (row, col, y, x) if d is not None])
    fixed = tuple(f"{n} = {fmt(da[n].values)}" for n in names if n in da.coords and da[n].ndim == 0)
    return SweepView(da, str(var), lab, x, y, row, col, kind, None, fixed, tuple(reduced), tuple(notes))


def _scatter_view(da, var, lab, names, run, x, y, reduce_dims, kind, source, notes):
    varying = [n for n in names if da[n].dims == (run,) and len(np.unique(da[n].values)) > 1]
    for flag, a in (("x", x), ("y", y)):
        if a is not None and a not in varying:
            raise ValueError(f"{source}: " + _unknown(flag, a, var, varying, []))
    if reduce_dims:
        raise ValueError(
            f"{source}: cannot reduce over {', '.join(reduce_dims)}: the {da.sizes[run]} cases form no grid "
            "(random or table cases); plot them as points over --x (and --y), or --select cases"
        )
    x = x or varying[0]
    if y is None and len(varying) > 1:
        y = next(n for n in varying if n != x)
    others = [d for d in da.dims if d != run]
    if others:
        raise ValueError(f"{source}: {var} has dimensions {list(da.dims)}: select or reduce {', '.join(others)} first")
    if kind not in ("auto", "scatter"):
        raise ValueError(
            f"{source}: the {da.sizes[run]} cases form no grid (random or table cases): "
            f"kind {kind!r} needs one; they are drawn as a scatter"
        )
    also = [n for n in varying if n not in (x, y)]
    notes.append(
        f"the {da.sizes[run]} cases form no grid over {', '.join(varying)} (random or table cases): "
        "a scatter of every case" + (f"; {', '.join(also)} also vary between the points" if also else "")
    )
    fixed = tuple(f"{n} = {fmt(np.ravel(da[n].values)[0])}" for n in names if n not in varying)
    return SweepView(da, str(var), lab, x, y, None, None, "scatter", run, fixed, (), tuple(notes))


def _panel_title(view, r, c):
    parts = [f"{d} = {fmt(v)}" for d, v in ((view.row, r), (view.col, c)) if d is not None]
    return ", ".join(parts)


def plot_sweep(
    data,
    var: str | None = None,
    path: str | Path | None = None,
    *,
    x: str | None = None,
    y: str | None = None,
    select: Mapping[str, object] | None = None,
    reduce: str | None = "final",
    reduce_dims: Mapping[str, str | None] | None = None,
    kind: str = "auto",
    title: str | None = None,
    dpi: int = 110,
    ax=None,
    notes: list | None = None,
):
    """A heatmap, line plot or small multiples of one variable over the swept parameters.

    **Arguments:**

    - `data`, `var`, `x`, `y`, `select`, `reduce`, `reduce_dims`, `kind`: as
      `sweep_view` (or `data` a `SweepView`): a 1-parameter sweep is a line, 2 a
      heatmap, 3 or 4 a grid of heatmaps over the first two with the others on
      the rows and columns; cases that form no grid are a scatter.
    - `path`: where to save (PNG, PDF, SVG by suffix); None returns the figure.
    - `ax`: draw a one-panel view into these axes (returns them).
    - `notes`: a list that receives the lines `sweep_view` has to say (values
      selected, panels showing some values only, no grid).
    """
    view = (
        data
        if isinstance(data, SweepView)
        else sweep_view(data, var, x=x, y=y, select=select, reduce=reduce, reduce_dims=reduce_dims, kind=kind)
    )
    if notes is not None:
        notes.extend(view.notes)
    plt = pyplot()
    da = view.data
    rows = list(da[view.row].values) if view.row else [None]
    cols = list(da[view.col].values) if view.col else [None]
    if view.row is None and len(cols) > 4:  # one facet parameter: wrap its panels
        panels = [(None, c) for c in cols]
        nr, nc = -(-len(cols) // 4), 4
    else:
        panels = [(r, c) for r in rows for c in cols]
        nr, nc = len(rows), len(cols)
    if ax is not None and len(panels) > 1:
        raise ValueError(
            f"plot_sweep: ax= draws one panel; this view has {len(panels)} (select or reduce {view.row or view.col})"
        )
    heading = title or (f"{view.var} over {view.x}" + (f" and {view.y}" if view.y else ""))
    sub = ", ".join([*view.fixed, *view.reduced])
    with plt.rc_context(STYLE):
        if ax is not None:
            fig, axes = ax.figure, np.array([[ax]])
        elif len(panels) == 1:
            fig, axes = plt.subplots(figsize=(6.4, 4.6), constrained_layout=True, squeeze=False)
        else:
            fig, axes = plt.subplots(
                nr,
                nc,
                figsize=(2.7 * nc + 1.3, 2.3 * nr + 0.9),
                constrained_layout=True,
                squeeze=False,
                sharex=True,
                sharey=True,
            )
        values = np.asarray(da.values, float)
        finite = values[np.isfinite(values)]
        norm = dict(vmin=float(finite.min()), vmax=float(finite.max())) if finite.size else {}
        xlab = label(da[view.x], view.x) if view.x in da.coords else view.x
        ylab = (label(da[view.y], view.y) if view.y in da.coords else view.y) if view.y else view.label
        mappable = None
        for k, a in enumerate(axes.flat):
            if k >= len(panels):
                a.set_visible(False)
                continue
            r, c = panels[k]
            part = da.sel({d: v for d, v in ((view.row, r), (view.col, c)) if d is not None})
            mappable = _draw_panel(plt, a, view, part, norm) or mappable
            if len(panels) > 1:
                a.set_title(_panel_title(view, r, c), fontsize=8)
            if k // nc == nr - 1 or k + nc >= len(panels):
                a.set_xlabel(xlab)
            if k % nc == 0:
                a.set_ylabel(ylab)
            if view.kind == "heatmap":
                a.grid(False)
        if mappable is not None:
            fig.colorbar(mappable, ax=axes if len(panels) > 1 else axes[0, 0], label=view.label)
        if view.kind == "line" and view.y is not None:
            n_lines = da.sizes[view.y]
            axes.flat[0].legend(loc="best", ncols=1 + n_lines // 8, fontsize=7 if len(panels) > 1 else None)
        text = heading + (f"\n{sub}" if sub else "")
        if len(panels) > 1:
            fig.suptitle(text)
        else:
            axes[0, 0].set_title(text)
    if ax is not None:
        return ax
    return finish(fig, path, dpi)


def _draw_panel(plt, a, view, part, norm):
    """One panel; returns the mappable for the colour bar (heatmap, scatter) or None."""
    xs = part[view.x].values if view.x in part.coords else np.arange(part.sizes[view.x])
    if view.kind == "heatmap":
        ys = part[view.y].values if view.y in part.coords else np.arange(part.sizes[view.y])
        z = part.transpose(view.y, view.x).values
        return a.pcolormesh(xs, ys, np.ma.masked_invalid(z), shading="nearest", cmap="viridis", **norm)
    if view.kind == "scatter":
        vals = np.asarray(part.values, float)
        if view.y is None:
            a.plot(xs, vals, "o", ms=3)
            return None
        return a.scatter(xs, part[view.y].values, c=vals, s=14, cmap="viridis", **norm)
    style = "o-" if len(xs) <= 30 else "-"  # markers only where they show the sampled values
    if view.y is None:
        a.plot(xs, part.values, style, ms=3)
        return None
    ys = part[view.y].values if view.y in part.coords else np.arange(part.sizes[view.y])
    cmap = plt.get_cmap("viridis")
    for i, yv in enumerate(ys):
        a.plot(
            xs,
            part.isel({view.y: i}).values,
            style,
            ms=3,
            color=cmap(i / max(len(ys) - 1, 1)),
            label=f"{view.y} = {fmt(yv)}",
        )
    return None

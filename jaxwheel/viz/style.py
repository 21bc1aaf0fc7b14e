"""The house style of the figures and the matplotlib entry points every figure module shares."""

from pathlib import Path

STYLE = {
    "font.size": 9,
    "axes.titlesize": 10,
    "axes.labelsize": 9,
    "legend.fontsize": 8,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "savefig.bbox": "tight",
}
"""matplotlib rc settings of every jaxwheel figure."""


def pyplot():
    """matplotlib.pyplot on the Agg backend (imported on first use: the core never needs it)."""
    try:
        import matplotlib
    except ImportError:
        raise ImportError("plotting needs matplotlib: pip install 'jaxwheel[viz]'") from None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def finish(fig, path, dpi):
    """The figure itself when `path` is None, else save it there (format by suffix), close it, return the path."""
    plt = pyplot()
    if path is None:
        return fig
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def label(da, name: str | None = None) -> str:
    """'name [unit]' of a DataArray (its units attribute), or the bare name."""
    name = name or da.name or ""
    unit = da.attrs.get("units", "")
    return f"{name} [{unit}]" if unit else str(name)


def fmt(value) -> str:
    """A coordinate value for a title or legend: 4 significant digits for numbers."""
    try:
        return f"{float(value):.4g}"
    except (TypeError, ValueError):
        return str(value)


def legend(ax, **kw):
    """`ax.legend(**kw)` with an entry only for what is drawn: a line whose points are all NaN (a
    threshold a slip law leaves undefined, say vAdhesion under the Magic Formula) gets none, and
    an axes with nothing drawn gets no legend (None)."""
    import numpy as np
    from matplotlib.lines import Line2D

    def drawn(h):
        if not isinstance(h, Line2D):
            return True
        xy = np.asarray(h.get_xydata(), dtype=float).reshape(-1, 2)
        return bool(np.isfinite(xy).all(axis=1).any())

    pairs = [(h, lab) for h, lab in zip(*ax.get_legend_handles_labels()) if drawn(h)]
    if not pairs:
        return None
    handles, labels = zip(*pairs)
    return ax.legend(handles, labels, **kw)

"""No legend entry without a drawn artist, and every line style explained (issue 33).

The trajectories come from the real command, as a user makes them: the default wheel (it reaches
rolling) and the same wheel on the Magic Formula (which has no vAdhesion, so no rolling marker).
"""

import types

import matplotlib.colors as mcolors
import numpy as np
import pytest
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from cli_run import cli_env, jaxwheel
from jaxwheel.storage.netcdf import load_trajectory
from jaxwheel.viz import plot_trajectory
from jaxwheel.viz.fit import plot_corner

MF = ["--set", 'tire.law="magic_formula"', "--set", "joint.elastic_contact=true"]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    env = cli_env(tmp_path_factory.mktemp("xdg"))
    out = {}
    for name, extra in (("triple_s", []), ("magic_formula", MF)):
        d = tmp_path_factory.mktemp(name)
        p = jaxwheel(
            env,
            "simulate",
            "configs/default.toml",
            "--output-dir",
            d,
            "--no-plot",
            "--set",
            "time.t1=1.5",
            "--set",
            "time.n_save=151",
            *extra,
        )
        assert p.returncode == 0, p.stderr
        out[name] = load_trajectory(d / "default.nc")
    return out


def finite(line) -> bool:
    xy = np.asarray(line.get_xydata(), float).reshape(-1, 2)
    return bool(np.isfinite(xy).all(axis=1).any())


def drawn_like(fig, handle) -> bool:
    """Some axes of `fig` draws what the legend handle shows: a line of its colour and style with a
    finite point, or a patch of its colour."""
    for ax in fig.axes:
        if isinstance(handle, Line2D):
            for line in ax.lines:
                same = (
                    mcolors.same_color(line.get_color(), handle.get_color())
                    and line.get_linestyle() == handle.get_linestyle()
                    and line.get_marker() == handle.get_marker()
                )
                if same and finite(line):
                    return True
        elif isinstance(handle, Patch):
            for patch in ax.patches:
                if mcolors.same_color(patch.get_facecolor()[:3], handle.get_facecolor()[:3]):
                    return True
    return False


def legend_entries(fig):
    legends = [ax.get_legend() for ax in fig.axes] + list(fig.legends)
    return [(h, t.get_text()) for lg in legends if lg is not None for h, t in zip(lg.legend_handles, lg.get_texts())]


@pytest.mark.parametrize("law", ["triple_s", "magic_formula"])
def test_every_dashboard_legend_entry_has_a_drawn_artist(runs, law):
    fig = plot_trajectory(runs[law])
    entries = legend_entries(fig)
    assert len(entries) >= 10
    undrawn = [label for h, label in entries if not drawn_like(fig, h)]
    assert not undrawn, undrawn
    labels = [label for _, label in entries]
    rolling = any(label.startswith("rolling reached") for label in labels)
    thresholds = {"vAdhesion", "vSlide"} <= set(labels)
    if law == "triple_s":  # it slides, then rolls: the marker and the thresholds are drawn
        assert rolling and thresholds, labels
    else:  # the Magic Formula has no thresholds: no rolling marker, no regime bands, no threshold lines
        assert not rolling and not thresholds, labels
        assert not any(isinstance(h, Patch) for h, _ in entries)
        assert np.all(np.isnan(runs[law]["vAdhesion"].values))


def fake_posterior(seed=0, n=400, diverging=0):
    rng = np.random.default_rng(seed)
    draws = rng.normal([1.0, 0.5], [0.02, 0.01], size=(1, n, 2))
    div = np.zeros((1, n), bool)
    div[0, :diverging] = True
    summary = {"sampler": "NUTS", "chains": 1, "draws": n, "divergences": diverging}
    return types.SimpleNamespace(names=("mu_A", "mu_S"), draws=draws, diverging=div, summary=lambda: summary)


@pytest.mark.parametrize("truth, diverging", [(None, 0), ({"mu_A": 1.0, "mu_S": 0.5}, 3)])
def test_the_corner_plot_names_every_line_style_it_draws_and_no_other(tmp_path, monkeypatch, truth, diverging):
    import matplotlib.pyplot as plt

    figures = []
    monkeypatch.setattr(plt, "close", figures.append)  # keep the figure to look at it
    plot_corner(
        fake_posterior(diverging=diverging), tmp_path / "corner.png", fitted={"mu_A": 1.0, "mu_S": 0.5}, truth=truth
    )
    (fig,) = figures
    title = fig._suptitle.get_text()
    styles = {ls for ax in fig.axes for line in ax.lines for ls in [line.get_linestyle()] if ls not in ("None", "")}
    assert "--" in styles and "dashed: 5 % and 95 % quantiles" in title
    assert ("dotted: truth" in title) == (":" in styles) == (truth is not None)
    assert "orange: fitted optimum" in title
    red = any(mcolors.same_color(line.get_color(), "C3") for ax in fig.axes for line in ax.lines)
    assert ("red: divergent draws" in title) == red == bool(diverging)
    assert (tmp_path / "corner.png").stat().st_size > 0

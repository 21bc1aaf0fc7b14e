"""`jaxwheel plot` of a sweep store (jaxwheel.viz.sweep): the flat case dimension regridded by
the swept parameters, --x/--y/--select/--reduce, small multiples, non-grid cases as a scatter.

The store is a real 4-parameter grid sweep of the shared test structure (tests/sweep/sweeps.py,
so the chunk solver compiled for the other sweep tests serves it too); every command runs in a
subprocess, all of them at once (they only read the store).
"""

import itertools
import json
import re
import subprocess
import sys

import jax
import numpy as np
import pytest
import xarray as xr

from jaxwheel import viz
from jaxwheel.sweep import open_sweep, run_sweep
from jaxwheel.sweep.spec import parse_sweep

from sweeps import BASE, NAMES, table_sweep

PIL = pytest.importorskip("PIL")
from PIL import Image  # noqa: E402

pytest.importorskip("matplotlib")

MU_A, MU_S, VX, TILT = NAMES
GRID4 = (
    BASE
    + """
[sweep]
chunk_size = 8
batch_size = 4
[sweep.parameters]
"joint.mu_A" = {values = [0.5, 0.8, 1.1]}
"joint.mu_S" = {values = [0.3, 0.6]}
"initial.vx" = {values = [1.0, 2.0, 4.0]}
"initial.angles[3]" = {values = [0.0, 0.1]}
"""
)


@pytest.fixture(scope="module")
def stores(tmp_path_factory):
    """The 4-parameter grid store (36 cases) and a non-grid store: 7 of its cases as a table."""
    root = tmp_path_factory.mktemp("sweep_plot")
    grid = root / "grid.zarr"
    result = run_sweep(parse_sweep(GRID4, "grid4.toml"), store=grid, devices=jax.devices()[:1])
    assert result.complete and result.status_counts == {"success": 36}
    ds = open_sweep(grid).load()
    pick = [0, 5, 9, 14, 22, 27, 35]  # no grid: 7 cases over 3 x 2 x 3 x 2 values
    table = ds.isel(case=pick).assign_coords(case=np.arange(len(pick)))
    table.attrs["grid_axes"] = "[]"
    table.attrs["config"] = table_sweep(np.stack([ds[n].values[pick] for n in NAMES], 1))
    table.to_zarr(root / "table.zarr", consolidated=False, zarr_format=3)
    return {"grid": grid, "table": root / "table.zarr", "ds": ds, "dir": root}


COMMANDS = {
    "default": ["--var", "braking_distance"],
    "heatmap": [
        "--var",
        "braking_distance",
        "--x",
        VX,
        "--y",
        MU_A,
        "--select",
        f"{MU_S}=0.31",
        "--reduce",
        f"{TILT}=mean",
    ],
    "line": ["--var", "braking_distance", "--select", f"{MU_S}=0.3", "--select", f"{VX}=2", "--select", f"{TILT}=0"],
    "time": ["--var", "f_long", "--x", VX, "--y", MU_A, "--reduce", "absmax", "--reduce", f"{MU_S}=max"],
    "bad_y": ["--var", "braking_distance", "--x", VX, "--y", "joint.mu_Z"],
    "bad_select": ["--var", "braking_distance", "--select", "joint.radius=0.3"],
    "scatter": ["--var", "braking_distance", "--store", "table"],
}


@pytest.fixture(scope="module")
def runs(stores):
    """Every command of COMMANDS through the real CLI, in parallel: {name: (returncode, stdout, stderr, png)}."""
    procs = {}
    for name, args in COMMANDS.items():
        args = list(args)
        store = stores["grid"]
        if "--store" in args:
            i = args.index("--store")
            store = stores[args[i + 1]]
            del args[i : i + 2]
        png = stores["dir"] / f"{name}.png"
        procs[name] = (
            subprocess.Popen(
                [sys.executable, "-m", "jaxwheel", "plot", str(store), *args, "-o", str(png)],
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
            ),
            png,
        )
    out = {}
    for name, (p, png) in procs.items():
        stdout, stderr = p.communicate(timeout=300)
        out[name] = (p.returncode, stdout, stderr, png)
    return out


def _ok(runs, name):
    rc, out, err, png = runs[name]
    assert rc == 0 and "Traceback" not in err, (name, out, err)
    assert f"wrote {png}" in out and png.stat().st_size > 5000
    with Image.open(png) as im:
        return out, np.asarray(im.convert("RGB"))


def _meshes(fig):
    return [
        (a, a.collections[0])
        for a in fig.axes
        if a.collections and hasattr(a.collections[0], "get_array") and a.get_label() != "<colorbar>"
    ]


# ----------------------------------------------------------------------------- grid: default and axes


def test_four_parameters_default_to_small_multiples_of_heatmaps(stores, runs):
    ds = stores["ds"]
    # the CLI: a figure of 3 rows (initial.vx) x 2 columns (initial.angles[3]) of panels, no sawtooth over case
    out, img = _ok(runs, "default")
    h, w, _ = img.shape
    assert h > w  # 3 rows of 2 panels
    fig = viz.plot_sweep(ds, "braking_distance")
    panels = _meshes(fig)
    assert len(panels) == 6
    for a, mesh in panels:
        # every panel: the heatmap of the first two parameters at its (vx, tilt), the cases' own values
        vx, tilt = (float(part.split(" = ")[1]) for part in a.get_title().split(", "))
        assert a.get_title().startswith(f"{VX} = ")
        sub = ds.isel(case=np.flatnonzero(np.isclose(ds[VX], vx) & np.isclose(ds[TILT], tilt)))
        expect = np.full((2, 3), np.nan)  # rows mu_S (0.3, 0.6), columns mu_A (0.5, 0.8, 1.1)
        for k in range(sub.sizes["case"]):
            i = [0.3, 0.6].index(round(float(sub[MU_S][k]), 6))
            j = [0.5, 0.8, 1.1].index(round(float(sub[MU_A][k]), 6))
            expect[i, j] = float(sub.braking_distance[k])
        np.testing.assert_allclose(np.asarray(mesh.get_array()).reshape(2, 3), expect, rtol=1e-12)
    axes = [a for a, _ in panels]
    assert {a.get_xlabel() for a in axes} == {f"{MU_A} [1]", ""} and {a.get_ylabel() for a in axes} == {
        f"{MU_S} [1]",
        "",
    }
    # one shared colour scale: a skid is longer on less friction and from a higher speed
    norms = {(m.norm.vmin, m.norm.vmax) for _, m in panels}
    assert len(norms) == 1
    bd = ds.braking_distance
    assert norms.pop() == (pytest.approx(float(bd.min())), pytest.approx(float(bd.max())))
    at = lambda **k: float(bd.isel(case=np.flatnonzero(np.all([np.isclose(ds[n], v) for n, v in k.items()], 0)))[0])
    assert at(**{MU_A: 0.8, MU_S: 0.3, VX: 4.0, TILT: 0.0}) > at(**{MU_A: 0.8, MU_S: 0.6, VX: 4.0, TILT: 0.0})
    assert at(**{MU_A: 0.8, MU_S: 0.3, VX: 4.0, TILT: 0.0}) > at(**{MU_A: 0.8, MU_S: 0.3, VX: 2.0, TILT: 0.0})


def test_x_y_select_and_reduce_over_the_rest(stores, runs):
    ds = stores["ds"]
    out, _ = _ok(runs, "heatmap")
    assert f"{MU_S} = 0.3 (nearest to 0.31; swept over 0.3 .. 0.6): 18 of 36 cases" in out
    view = viz.sweep_view(ds, "braking_distance", x=VX, y=MU_A, select={MU_S: 0.31}, reduce_dims={TILT: "mean"})
    assert view.kind == "heatmap" and view.data.dims == (MU_A, VX) and (view.row, view.col) == (None, None)
    assert view.fixed == (f"{MU_S} = 0.3",) and view.reduced == (f"mean over {TILT}",)
    for i, mu_a in enumerate([0.5, 0.8, 1.1]):
        for j, vx in enumerate([1.0, 2.0, 4.0]):
            cases = np.isclose(ds[MU_A], mu_a) & np.isclose(ds[VX], vx) & np.isclose(ds[MU_S], 0.3)
            assert view.data.values[i, j] == pytest.approx(float(ds.braking_distance[cases].mean()), rel=1e-12)
    # a bare statistic reduces every parameter off the axes
    both = viz.sweep_view(ds, "braking_distance", x=VX, y=MU_A, reduce="max")
    assert both.reduced == (f"max over {MU_S}", f"max over {TILT}")
    np.testing.assert_allclose(
        both.data.sel({VX: 4.0}).values,
        [float(ds.braking_distance[np.isclose(ds[MU_A], m) & np.isclose(ds[VX], 4.0)].max()) for m in (0.5, 0.8, 1.1)],
        rtol=1e-12,
    )


def test_one_free_parameter_is_a_line_and_time_reduces_first(stores, runs):
    ds = stores["ds"]
    out, _ = _ok(runs, "line")
    assert (
        f"{VX} = 2: 6 of 18 cases" in out and f"{TILT} = 0: 3 of 6 cases" in out
    )  # the notes say which value each selection used
    fig = viz.plot_sweep(ds, "braking_distance", select={MU_S: 0.3, VX: 2, TILT: 0})
    (line,) = fig.axes[0].get_lines()
    cases = np.isclose(ds[MU_S], 0.3) & np.isclose(ds[VX], 2.0) & np.isclose(ds[TILT], 0.0)
    np.testing.assert_allclose(line.get_xdata(), ds[MU_A][cases])
    np.testing.assert_allclose(line.get_ydata(), ds.braking_distance[cases])
    assert fig.axes[0].get_xlabel() == f"{MU_A} [1]" and fig.axes[0].get_ylabel() == "braking_distance [m]"
    # a trajectory variable: time reduced (absmax), mu_S by max, and the bare absmax also takes the tilt
    _ok(runs, "time")
    view = viz.sweep_view(ds, "f_long", x=VX, y=MU_A, reduce="absmax", reduce_dims={MU_S: "max"})
    assert view.label == "f_long (absmax over time) [N]" and (view.row, view.col) == (None, None)
    assert view.reduced == (f"max over {MU_S}", f"absmax over {TILT}")
    k = np.flatnonzero(np.isclose(ds[MU_A], 1.1) & np.isclose(ds[VX], 4.0))
    peak = float(np.nanmax(np.abs(ds.f_long.values[k]), axis=1).max())
    assert view.data.sel({MU_A: 1.1, VX: 4.0}).item() == pytest.approx(peak, rel=1e-12)
    # the peak traction force is the adhesion peak mu_A f_n (f_n = m g on flat ground, m = 2 kg)
    assert peak == pytest.approx(1.1 * 2.0 * 9.80665, rel=0.02)


def test_unknown_names_are_clear_errors(runs):
    swept = f"{MU_A}, {MU_S}, {VX}, {TILT}"
    rc, out, err, png = runs["bad_y"]
    assert rc == 2 and not png.exists() and "Traceback" not in err
    assert (
        f"jaxwheel: error: {png.parent / 'grid.zarr'}: y = 'joint.mu_Z' is not a swept parameter of "
        f"braking_distance: choose from {swept}" in err
    )
    rc, out, err, png = runs["bad_select"]
    assert rc == 2 and not png.exists() and "Traceback" not in err
    assert "cannot select joint.radius=0.3: not a swept parameter or dimension" in err and swept in err


def test_views_that_cannot_be_drawn_say_why(stores):
    ds = stores["ds"]
    with pytest.raises(ValueError, match=r"select the others first .* or reduce time"):
        viz.sweep_view(ds, "f_long", reduce=None)  # time kept and not on an axis
    with pytest.raises(ValueError, match=re.escape(f"x = '{TILT}' has one value here ({TILT} = 0.1)")):
        viz.sweep_view(ds, "braking_distance", x=TILT, select={TILT: 0.1})
    with pytest.raises(ValueError, match="reduce joint.mu_S = 'final'"):
        viz.sweep_view(ds, "braking_distance", reduce_dims={MU_S: "final"})
    # five free parameters: rows and columns show two beyond x and y
    corners = np.array(list(itertools.product(*[[0.0, 1.0]] * 5)))
    five = xr.DataArray(
        np.arange(32.0), dims="case", name="q", coords={f"p{i}": ("case", corners[:, i]) for i in range(5)}
    )
    with pytest.raises(ValueError, match="x = p0, y = p1, and panel rows and columns show two more, not p2, p3, p4"):
        viz.sweep_view(five)
    assert viz.sweep_view(five, select={"p4": 1}).data.dims == ("p2", "p3", "p1", "p0")  # rows, columns, y, x


# ----------------------------------------------------------------------------- cases that form no grid


def test_cases_that_form_no_grid_are_a_scatter(stores, runs):
    out, img = _ok(runs, "scatter")
    assert "the 7 cases form no grid" in out and "a scatter of every case" in out
    ds = viz.load_result(stores["table"])
    fig = viz.plot_sweep(ds, "braking_distance")
    sc = fig.axes[0].collections[0]
    np.testing.assert_allclose(sc.get_offsets(), np.stack([ds[MU_A].values, ds[MU_S].values], 1))
    np.testing.assert_allclose(sc.get_array(), ds.braking_distance.values)
    assert json.loads(ds.attrs["grid_axes"]) == []
    with pytest.raises(ValueError, match="cannot reduce over joint.mu_S: the 7 cases form no grid"):
        viz.sweep_view(ds, "braking_distance", reduce_dims={MU_S: "mean"})

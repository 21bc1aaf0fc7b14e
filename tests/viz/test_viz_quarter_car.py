"""The quarter car's summary and dashboard (jaxwheel.viz.quarter_car) through `jaxwheel simulate` and `jaxwheel plot`.

Two runs of configs/quarter_car_shaker.toml: the shipped 1 mm at 1.2 Hz (4 s), whose tire keeps
contact and whose steady transfer ratios are the linear 2-DOF ones, and 30 mm at 9 Hz (near wheel
hop, 1 s), which lifts off. The second run loads the first one's compiled solver from a cache directory.
"""

import os
import re
import subprocess
import sys

import numpy as np
import pytest
import xarray as xr

from jaxwheel import viz
from jaxwheel.viz.quarter_car import quarter_car_response

PIL = pytest.importorskip("PIL")
from PIL import Image  # noqa: E402

pytest.importorskip("matplotlib")

SHORT = ["--set", "time.t1=4.0", "--set", "time.n_save=801"]
RUNS = {"shaker": [], "hop": ["--set", "road.amplitude=0.03", "--set", "road.frequency=9.0", "--set", "time.t1=1.0"]}


def linear_transfer(f):
    """|X_body/X_road|, |X_wheel/X_road| of the linear 2-DOF quarter car of configs/quarter_car_shaker.toml."""
    ms, mu, k, c, kt, ct = 400.0, 40.0, 25000.0, 1800.0, 250000.0, 500.0
    w = 2 * np.pi * f
    K = np.array(
        [
            [k + 1j * c * w - ms * w**2, -(k + 1j * c * w)],
            [-(k + 1j * c * w), k + 1j * c * w + kt + 1j * ct * w - mu * w**2],
        ]
    )
    return np.abs(np.linalg.solve(K, [0.0, kt + 1j * ct * w]))


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """{name: (stdout, Dataset, dashboard PNG)}: simulate in turn (sharing the compiled solver), plot in parallel."""
    root = tmp_path_factory.mktemp("quarter_car")
    env = dict(os.environ, JAXWHEEL_COMPILATION_CACHE=str(root / "cache"))
    out = {}
    for name, extra in RUNS.items():
        done = subprocess.run(
            [
                sys.executable,
                "-m",
                "jaxwheel",
                "simulate",
                "configs/quarter_car_shaker.toml",
                *SHORT,
                *extra,
                "--output-dir",
                str(root / name),
                "--no-plot",
            ],
            capture_output=True,
            text=True,
            env=env,
            timeout=600,
        )
        assert done.returncode == 0 and "Traceback" not in done.stderr, done.stderr
        out[name] = done.stdout
    plots = {
        name: subprocess.Popen(
            [
                sys.executable,
                "-m",
                "jaxwheel",
                "plot",
                str(root / name / "quarter_car_shaker.nc"),
                "-o",
                str(root / f"{name}.png"),
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for name in RUNS
    }
    result = {}
    for name, p in plots.items():
        stdout, stderr = p.communicate(timeout=300)
        assert p.returncode == 0 and "Traceback" not in stderr, stderr
        with xr.open_dataset(root / name / "quarter_car_shaker.nc", engine="h5netcdf") as ds:
            result[name] = (out[name], ds.load(), root / f"{name}.png")
    return result


def _line(stdout, key):
    return next(line for line in stdout.splitlines() if line.strip().startswith(key))


def test_summary_of_the_shaker_run(runs):
    stdout, ds, _ = runs["shaker"]
    # no heading, yaw rate or final position lines: the body only moves up and down
    assert "heading" not in stdout and "yaw rate" not in stdout and "final position" not in stdout
    assert "no lift-off (f_n > 0 throughout)" in _line(stdout, "lift-off")
    body, wheel = (
        float(v) for v in re.search(r"\|X_body/X_road\| = ([\d.]+), \|X_wheel/X_road\| = ([\d.]+)", stdout).groups()
    )
    assert "last full 1.2 Hz road cycle" in _line(stdout, "transfer")
    # after 3 s the start transient (body mode: damping ratio 0.28 at 1.2 Hz) has decayed to < 1e-3
    np.testing.assert_allclose([body, wheel], linear_transfer(1.2), rtol=5e-3)
    # the printed ranges are the stored motion, from the static equilibrium at t0
    y = ds["r"].values[:, 1] - ds["r"].values[0, 1]
    assert f"[{1e3 * y.min():+.3f}, {1e3 * y.max():+.3f}] mm" in _line(stdout, "body travel")
    f_n = ds["f_n"].values[:, 0]
    assert f"f_n in [{f_n.min():.5g}, {f_n.max():.5g}] N" in _line(stdout, "tire load")
    # the tire carries the weight of both masses on average, (400 + 40) kg * g
    assert f_n.mean() == pytest.approx(440 * 9.80665, rel=2e-3)


def test_summary_of_a_lift_off(runs):
    stdout, ds, _ = runs["hop"]
    t_lift = float(ds["liftoff_time"].values[0])
    assert np.isfinite(t_lift) and t_lift < 0.2
    assert f"from t = {t_lift:.4g} s (first output time without contact)" in _line(stdout, "lift-off")
    assert "f_n in [0, " in _line(stdout, "tire load")
    frac = float(re.search(r"out of contact in ([\d.]+) %", stdout).group(1))
    assert 5 < frac < 60 and frac == pytest.approx(100 * np.mean(ds["f_n"].values[:, 0] <= 0), abs=0.06)


def test_dashboard_panels_show_the_quarter_car(runs):
    for name in RUNS:
        stdout, ds, png = runs[name]
        fig = viz.plot_dashboard(ds, ["wheel"], None)
        panels = {a.get_title().split(" (")[0].split(":")[0]: a for a in fig.axes if a.get_title()}
        assert list(panels) == [
            "body, wheel and road motion",
            "suspension travel",
            "tire load",
            "tire compression",
            f"transfer ratio per {'1.2' if name == 'shaker' else '9'} Hz road cycle",
            "body vertical acceleration",
        ]
        for a in panels.values():
            assert re.search(r"\[.+\]", a.get_ylabel()) and a.get_xlabel() == "t [s]", a.get_title()
        q = quarter_car_response(ds)
        f_n = panels["tire load"].get_lines()[0]
        np.testing.assert_allclose(f_n.get_ydata(), ds["f_n"].values[:, 0])
        # heights in mm from t0: the shaker's body moves +-2.3 mm, not a panel scaled to 0.28 m
        body = next(ln for ln in panels["body, wheel and road motion"].get_lines() if ln.get_label().startswith("body"))
        np.testing.assert_allclose(body.get_ydata(), 1e3 * (ds["r"].values[:, 1] - ds["r"].values[0, 1]))
        ratio = panels[next(k for k in panels if k.startswith("transfer"))].get_lines()[0]
        assert ratio.get_ydata()[-1] == pytest.approx(q["transfer"]["last"][0])
        lifted = [p for p in panels["tire load"].patches]  # red spans where f_n = 0
        if name == "shaker":
            assert not lifted and panels["tire load"].get_ylim()[0] > 4000  # scaled to the load, not to 0
            assert panels["tire load"].get_title() == f"tire load: no lift-off (min {q['f_n'].min():.5g} N)"
        else:
            assert 6 <= len(lifted) <= 9  # one span per hop, at most one per road cycle (9 Hz for 1 s)
            spans = [(p.get_x(), p.get_x() + p.get_width()) for p in lifted]
            t = ds["time"].values
            inside = np.zeros(len(t), bool)
            for t0, t1 in spans:
                inside |= (t >= t0) & (t <= t1)
            assert inside[ds["f_n"].values[:, 0] <= 0].all()  # every sample without contact is shaded
            marker = next(ln for ln in panels["tire load"].get_lines() if ln.get_label().startswith("lift-off"))
            assert marker.get_xdata()[0] == pytest.approx(float(ds["liftoff_time"].values[0]))
        # the written figure: 6 panels at 80 dpi, and the lift-off shading is in it
        with Image.open(png) as im:
            img = np.asarray(im.convert("RGB")).astype(int)
        assert img.shape[1] > 1000
        pink = (img[..., 0] > 235) & (img[..., 1] > 195) & (img[..., 1] < 225) & (abs(img[..., 1] - img[..., 2]) < 12)
        assert (pink.sum() > 2000) == (name == "hop")

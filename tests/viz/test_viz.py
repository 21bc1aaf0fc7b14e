"""Figures, the 3D renderer, videos and the HTML viewer (no display needed: Agg, Pillow, imageio)."""

import json
import math
import re
import shutil
import subprocess
import sys
import warnings

import numpy as np
import pytest
import xarray as xr
from conftest import grid

import jaxwheel as jw
from jaxwheel import viz
from jaxwheel.config import load_config
from jaxwheel.cli import main
from jaxwheel.storage.netcdf import to_dataset
from jaxwheel.sweep import metrics
from jaxwheel.viz.camera import Camera, follow_camera
from jaxwheel.viz.raster import frame_label, render_frame
from jaxwheel.viz.scene import RIM_COLOR, RigidBody, Scene, box_mesh, combine_scenes, subdivide, wheel_meshes
from jaxwheel.viz.video import frame_times, gif_delays, render_frames, write_video
from jaxwheel.viz.wheel3d import wheel_parameters, wheel_scene
from jaxwheel.viz.html import read_html_data

PIL = pytest.importorskip("PIL")
from PIL import Image  # noqa: E402

iio = pytest.importorskip("imageio.v2")


@pytest.fixture(scope="module")
def traj_and_wheel():
    """The default scenario (slip wheel in world) for 1 s: it slides, then rolls."""
    cfg = load_config("configs/default.toml")
    return jw.simulate(cfg.wheel, cfg.state0(), grid(1.0)), cfg.wheel


@pytest.fixture(scope="module")
def run(traj_and_wheel):
    return to_dataset(*traj_and_wheel)


@pytest.fixture(scope="module")
def run_file(run, tmp_path_factory):
    path = tmp_path_factory.mktemp("run") / "run.nc"
    run.to_netcdf(path, engine="h5netcdf")  # what save_trajectory writes
    return path


def _png_size(path):
    with Image.open(path) as im:
        return im.size, np.asarray(im.convert("RGB"))


# ----------------------------------------------------------------------------- figures


def test_dashboard_axes_units_events_and_size(run, traj_and_wheel, tmp_path):
    fig = viz.plot_trajectory(run)
    axes = [a for a in fig.axes if a.get_title()]
    assert len(axes) == 6
    for a in axes:  # every panel labelled, with units
        assert re.search(r"\[.+\]", a.get_xlabel()) and re.search(r"\[.+\]", a.get_ylabel()), a.get_title()
    ev = viz.contact_events(run)
    # the time rolling is reached agrees with the sweep metric the CLI summary prints
    assert ev["rolling_from"] == pytest.approx(metrics.of_trajectory(traj_and_wheel[0])["time_to_rolling"])
    assert 0.2 < ev["rolling_from"] < 0.6
    assert ev["regime"][0] == "sliding" and ev["regime"][-1] == "adhesion"
    out = viz.plot_trajectory(run, tmp_path / "dash.png", dpi=50)
    (w, h), img = _png_size(out)
    assert (w, h) == (650, 360)  # figsize (13, 7.2) at 50 dpi
    # the sliding phase is shaded red: a pinkish band exists in the image
    pink = (img[..., 0] > 230) & (img[..., 1] > 200) & (img[..., 1] < 230) & (img[..., 2] < 230)
    assert pink.sum() > 200


def test_dashboard_draws_the_rolling_speed_from_w_axis_and_only_regimes_that_occur(run):
    fig = viz.plot_trajectory(run)
    speed = next(a for a in fig.axes if a.get_title() == "centre speed and rolling speed")
    lines = {ln.get_label(): ln for ln in speed.get_lines()}
    radius = viz.plots.wheel_parameters(run)["radius"]
    rolling = lines["rolling speed, radius·|w_axis|"]
    np.testing.assert_allclose(rolling.get_ydata(), radius * np.abs(run["w_axis"].values))
    # the Cardan rate is drawn too, faint, with the note on why it dips
    (cardan,) = [ln for name, ln in lines.items() if name.startswith("radius·|w_roll|")]
    assert "change branch" in cardan.get_label() and cardan.get_color() == "0.55"
    # the legend has a regime only where it is drawn, with its duration
    legend = [t.get_text() for lg in fig.legends for t in lg.get_texts()]
    regime = viz.contact_events(run)["regime"]
    for name in ("sliding", "transition"):
        entries = [t for t in legend if t.startswith(name)]
        assert len(entries) == int((regime == name).any()), (name, legend)
        if entries:
            assert re.search(r": \d[\d.e-]* s$", entries[0]), entries[0]
    ds = run.copy()  # no transition at all: no transition entry
    ds["vSlide"] = ds["vAdhesion"] * (1 + 1e-12)
    legend = [t.get_text() for lg in viz.plot_trajectory(ds).legends for t in lg.get_texts()]
    assert not any(t.startswith("transition") for t in legend), legend


def test_dashboard_marks_an_early_stop(run):
    ds = run.copy()
    ds["status"] = xr.DataArray(np.int32(jw.Status.wheel_lying_flat))
    ds["t_end"] = xr.DataArray(0.5)
    fig = viz.plot_trajectory(ds)
    red_vlines = [
        ln for a in fig.axes for ln in a.get_lines() if ln.get_color() == "r" and np.allclose(ln.get_xdata(), 0.5)
    ]
    assert len(red_vlines) == 5  # one per time panel
    assert any("integration ended" in t.get_text() for lg in fig.legends for t in lg.get_texts())


def test_slip_curve_values_and_markers(tmp_path):
    params = [jw.SlipWheelJoint(), {"mu_A": 1.1, "mu_S": 0.7, "vAdhesion_min": 0.08, "vSlide_min": 0.2}]
    fig = viz.plot_slip_curve(params, rolling_speed=[0.0, 3.0])
    curves = [ln for ln in fig.axes[0].get_lines() if len(ln.get_xdata()) > 10]
    assert len(curves) == 4  # 2 parameter sets x 2 rolling speeds
    v, mu = curves[0].get_xdata(), curves[0].get_ydata()
    np.testing.assert_allclose(mu, jw.limit_S_triple(0.05, 0.15, 0.8, 0.6, v), atol=1e-6)
    # at rolling speed 3 m/s: vAdhesion = max(0.05, 0.04*3) = 0.12, vSlide = max(0.15, 0.12*3) = 0.36
    _, _, va, vs = viz.slip_curve(params[0], rolling_speed=3.0)
    assert (va, vs) == pytest.approx((0.12, 0.36))
    markers = [(ln.get_xdata()[0], ln.get_ydata()[0]) for ln in fig.axes[0].get_lines() if len(ln.get_xdata()) == 1]
    assert (pytest.approx(0.12), pytest.approx(0.8)) in markers and (pytest.approx(0.36), pytest.approx(0.6)) in markers
    out = viz.plot_slip_curve(None, tmp_path / "mu.png", dpi=50)
    assert _png_size(out)[0] == (320, 210)


def test_slip_curve_of_a_trajectory(run, tmp_path):
    assert viz.slip_parameters(run)["mu_A"] == 0.95  # read from the stored parameters
    out = viz.plot(run, tmp_path / "s.png", kind="slip-curve")
    assert out.stat().st_size > 10000


def _sweep(n_t=5):
    mu = np.repeat([0.6, 0.8, 1.0], 4)
    sa = np.tile([0.02, 0.04, 0.06, 0.08], 3)
    v = np.outer(mu + sa, np.linspace(0, 1, n_t))
    v[0, -1] = np.nan  # an early stop: 'final' is the last finite sample
    return xr.Dataset(
        {
            "distance": (("case",), 10 * mu + sa, {"units": "m", "long_name": "distance"}),
            "speed": (("case", "time"), v, {"units": "m/s"}),
        },
        coords={
            "case": np.arange(12),
            "time": ("time", np.linspace(0, 1, n_t), {"units": "s"}),
            "joint.mu_A": ("case", mu, {"units": "1"}),
            "joint.sAdhesion": ("case", sa, {"units": "1"}),
        },
        attrs={"grid_axes": json.dumps([["joint.mu_A", "values"], ["joint.sAdhesion", "values"]])},
    )


def test_sweep_heatmap_over_grid_axes(tmp_path):
    ds = _sweep()
    fig = viz.plot_sweep(ds, "distance")
    a = fig.axes[0]
    mesh = a.collections[0]
    z = np.asarray(mesh.get_array()).reshape(4, 3)  # rows: sAdhesion, columns: mu_A
    np.testing.assert_allclose(z, (10 * ds["joint.mu_A"] + ds["joint.sAdhesion"]).values.reshape(3, 4).T)
    assert a.get_xlabel() == "joint.mu_A [1]" and a.get_ylabel() == "joint.sAdhesion [1]"
    assert fig.axes[1].get_ylabel() == "distance [m]"  # the colour bar
    (w, h), img = _png_size(viz.plot_sweep(ds, "distance", tmp_path / "h.png", dpi=50))
    assert (w, h) == (320, 230) and len(np.unique(img.reshape(-1, 3), axis=0)) > 50


def test_sweep_lines_and_reductions():
    ds = _sweep()
    fig = viz.plot_sweep(ds, "speed", kind="line", reduce="final")
    lines = fig.axes[0].get_lines()
    assert len(lines) == 4  # one per sAdhesion value, over mu_A
    # case 0 (mu 0.6, sA 0.02) stopped early: its final value is the sample before the NaN
    assert lines[0].get_ydata()[0] == pytest.approx(0.62 * 0.75)
    assert lines[1].get_ydata()[2] == pytest.approx(1.04)
    fig = viz.plot_sweep(ds.speed, x="time", y="case", reduce=None, kind="line")
    assert len(fig.axes[0].get_lines()) == 12
    fig = viz.plot_sweep(ds.speed.isel(case=slice(0, 4)), reduce="max", x="joint.sAdhesion")
    # max skips the NaN of the early stop
    np.testing.assert_allclose(fig.axes[0].get_lines()[0].get_ydata(), [0.62 * 0.75, 0.64, 0.66, 0.68])


def test_sweep_errors_name_the_problem():
    ds = _sweep()
    with pytest.raises(ValueError, match="variables: \\['distance', 'speed'\\]"):
        viz.plot_sweep(ds)
    three = xr.DataArray(np.zeros((2, 2, 2)), dims=("a", "b", "c"), name="q")
    with pytest.raises(ValueError, match="select the others first"):
        viz.plot_sweep(three)
    with pytest.raises(ValueError, match="not a dimension"):
        viz.plot_sweep(three.isel(c=0), x="zz")


def test_fit_figure(tmp_path):
    rng = np.random.default_rng(0)
    t = np.linspace(0, 1, 50)
    true = {"mu_A": 0.95, "mu_S": 0.5, "sAdhesion": 0.04, "sSlide": 0.12, "vAdhesion_min": 0.05, "vSlide_min": 0.15}
    fitted = dict(true, mu_A=0.9, mu_S=0.55)
    signal = {"time": t, "x": np.sin(t), "f_long": 10 * np.exp(-3 * t)}
    measured = {
        "time": t,
        "x": np.sin(t) + 0.01 * rng.normal(size=t.size),
        "f_long": signal["f_long"] + 0.1 * rng.normal(size=t.size),
    }
    fig = viz.plot_fit(measured, signal, true_params=true, fitted_params=fitted, units={"x": "m", "f_long": "N"})
    assert len(fig.axes) == 6  # 2 signals + slip-curve column, data over residual
    assert fig.axes[0].get_ylabel() == "x [m]"
    res = measured["x"] - signal["x"]
    assert fig.axes[3].get_title() == f"rms {np.sqrt(np.mean(res**2)):.3g}"  # residual panel of x
    curves = [ln for ln in fig.axes[2].get_lines() if len(ln.get_xdata()) > 10]
    assert len(curves) == 2 and max(curves[0].get_ydata()) == pytest.approx(0.95, abs=1e-3)
    assert max(curves[1].get_ydata()) == pytest.approx(0.9, abs=1e-3)
    with pytest.raises(ValueError, match="missing"):
        viz.plot_fit(measured, signal, variables=["z"])

    # measured runs as objects with times and a signals mapping; parameters with the joint. prefix
    class Run:
        times = t
        signals = {"x": measured["x"]}

    fig = viz.plot_fit(Run(), signal, fitted_params={"joint.mu_A": 1.2})
    assert len(fig.axes) == 4 and max(fig.axes[1].get_lines()[0].get_ydata()) == pytest.approx(1.2, abs=1e-3)
    (w, h), _ = _png_size(viz.plot_fit(measured, signal, tmp_path / "fit.png", dpi=40))
    assert (w, h) == (288, 208)  # two signal columns of 3.6 x 5.2 in at 40 dpi


# ----------------------------------------------------------------------------- 3D scene


def test_meshes_match_the_spec_geometry():
    r, w = 0.3, 0.035
    tire, rim1, rim2 = wheel_meshes(r, w, (1, 0, 0, 1))
    ring = tire.vertices[:-2]
    np.testing.assert_allclose(np.hypot(ring[:, 0], ring[:, 1]), r)
    assert set(np.round(ring[:, 2], 12)) == {-w / 2, w / 2}
    assert rim1.vertices[:, 0].min() == pytest.approx(-r) and rim1.vertices[:, 0].max() == pytest.approx(r)
    assert rim2.vertices[:, 1].min() == pytest.approx(-r) and rim2.vertices[:, 1].max() == pytest.approx(r)
    assert np.ptp(rim1.vertices[:, 1]) == pytest.approx(r / 3) and rim1.color == RIM_COLOR
    for m in (tire, rim1, box_mesh([0, 0, 0], [1, 0, 0], 2.0, 1.0, 0.5, (0, 0, 1))):
        tri = m.vertices[m.faces]
        # outward windings: the divergence theorem gives a positive volume
        vol = np.sum(np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2]))) / 6
        assert vol > 0
    box = box_mesh([0, 0, 0], [1, 0, 0], 2.0, 1.0, 0.5, (0, 0, 1))
    tri = box.vertices[box.faces]
    assert np.sum(np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2]))) / 6 == pytest.approx(1.0)


def test_camera_projects_the_target_to_the_image_centre():
    cam = Camera(np.array([1.0, 2.0, 3.0]), np.array([0.5, 0.3, -1.0]), width=200, height=100)
    col, row, depth = cam.project(cam.target)
    assert (col, row) == pytest.approx((100, 50)) and depth == pytest.approx(np.linalg.norm(cam.target - cam.eye))
    right, up, _ = cam.basis()
    c2, r2, _ = cam.project(cam.target + 0.1 * right + 0.1 * up)
    assert c2 > 100 and r2 < 50  # right is +column, up is -row


def _is_tire(px, color=(1, 0, 0)):
    px = np.asarray(px, float)
    main = int(np.argmax(color))
    others = [i for i in range(3) if i != main]
    return px[main] > 90 and all(px[i] < 0.55 * px[main] for i in others)


def _is_grey(px):
    px = np.asarray(px, float)
    return px.min() > 100 and np.ptp(px) < 25


def _body_point_px(scene, k, p_body, size):
    """Pixel (row, col) of a body point of the wheel at sample k, by the renderer's camera."""
    body = scene.bodies[0]
    t = float(scene.times[k])
    cam = follow_camera(scene, t, size=size)
    r_0, R = body.pose(t)
    col, row, _ = cam.project(r_0 + R.T @ np.asarray(p_body))
    return int(row), int(col), cam, r_0, R


@pytest.mark.parametrize("k", [0, 60, 140, 200])
def test_tire_and_spokes_are_drawn_where_the_trajectory_says(run, k):
    scene = wheel_scene(run)
    size = (320, 240)
    frame = render_frame(scene, float(scene.times[k]), size=size, forces=False)
    assert frame.shape == (240, 320, 3) and frame.dtype == np.uint8
    radius, width = 0.3, 0.035
    _, _, cam, r_0, R = _body_point_px(scene, k, [0, 0, 0], size)
    side = np.sign((cam.eye - r_0) @ R[2])  # the tire face toward the camera (frame_a z = R[2] in world)
    # between the spokes (45 deg in frame_a) at 0.75 radius: tire colour
    for ang in (45, 135, 225, 315):
        p = [0.75 * radius * np.cos(np.radians(ang)), 0.75 * radius * np.sin(np.radians(ang)), side * width / 2]
        i, j, *_ = _body_point_px(scene, k, p, size)
        assert _is_tire(frame[i, j]), (k, ang, frame[i, j])
    # on the spokes (frame_a x and y axes, which turn with phi_roll): rim grey
    for p in ([0.6 * radius, 0, side * radius / 6], [0, -0.6 * radius, side * radius / 6]):
        i, j, *_ = _body_point_px(scene, k, p, size)
        assert _is_grey(frame[i, j]), (k, p, frame[i, j])
    # outside the tire, 1.3 radii from the centre in the wheel plane: no tire colour
    i, j, *_ = _body_point_px(scene, k, [1.3 * radius * np.cos(0.3), 1.3 * radius * np.sin(0.3), 0], size)
    assert not _is_tire(frame[i, j])


def test_color_and_radius_come_from_the_parameters(run):
    ds = run.copy()
    params = json.loads(ds.attrs["parameters"])
    params["joint.color"] = [0.0, 0.2, 1.0, 1.0]
    ds.attrs["parameters"] = json.dumps(params)
    scene = wheel_scene(ds)
    assert wheel_parameters(ds)["color"] == [0.0, 0.2, 1.0, 1.0]
    frame = render_frame(scene, 0.0, size=(320, 240), forces=False)
    i, j, *_ = _body_point_px(scene, 0, [0.2, 0.2, 0.02], (320, 240))
    assert _is_tire(frame[i, j], color=(0, 0.2, 1)), frame[i, j]
    params["joint.render"] = False  # the spec's render switch: nothing of the wheel is drawn
    ds.attrs["parameters"] = json.dumps(params)
    frame = render_frame(wheel_scene(ds), 0.0, size=(320, 240), forces=False)
    assert not _is_tire(frame[i, j], color=(0, 0.2, 1))


def test_scene_of_several_bodies(run):
    """Scenes are lists of bodies (a vehicle adds its wheels and a chassis): a blue box beside the wheel."""
    wheel = wheel_scene(run)
    t = wheel.times[:2]
    box = RigidBody(
        [box_mesh([-0.3, 0, 0], [1, 0, 0], 0.6, 0.3, 0.3, (0, 0, 1))],
        t,
        np.array([[1.0, 0.5, 0.2]] * 2),
        np.stack([np.eye(3)] * 2),
        name="chassis",
    )
    scene = Scene(t, [wheel.bodies[0], box], length_scale=0.3)
    assert scene.centre(t[0]) == pytest.approx((wheel.bodies[0].r_0[0] + [1.0, 0.5, 0.2]) / 2)
    cam = follow_camera(scene, t[0], size=(320, 240))
    frame = render_frame(scene, t[0], cam)
    col, row, _ = cam.project(np.array([1.0, 0.5 + 0.15, 0.2]))  # top face of the box
    assert _is_tire(frame[int(row), int(col)], color=(0, 0, 1)), frame[int(row), int(col)]
    r_0, R = wheel.bodies[0].pose(t[0])
    col, row, _ = cam.project(r_0 + R.T @ np.array([0.16, 0.16, np.sign((cam.eye - r_0) @ R[2]) * 0.0175]))
    assert _is_tire(frame[int(row), int(col)])


def test_two_wheels_in_one_scene(run):
    other = run.copy()
    other["z"] = other["z"] + 1.0  # a second wheel 1 m beside the first
    other["r_road_0"] = other["r_road_0"] + np.array([0.0, 0.0, 1.0])
    scene = combine_scenes(wheel_scene(run), wheel_scene(other))
    assert len(scene.bodies) == 2 and len(scene.tracks) == 2 and len(scene.arrows) == 4
    cam = follow_camera(scene, 0.0, size=(320, 240), distance=4.0)
    frame = render_frame(scene, 0.0, cam, forces=False)
    for body in scene.bodies:
        r_0, R = body.pose(0.0)
        side = np.sign((cam.eye - r_0) @ R[2])
        col, row, _ = cam.project(r_0 + R.T @ np.array([0.16, 0.16, side * 0.0175]))
        assert _is_tire(frame[int(row), int(col)])
    with pytest.raises(ValueError, match="different sample times"):
        combine_scenes(scene, wheel_scene(run.isel(time=slice(0, 10))))


def test_scene_drops_samples_after_an_early_stop(run):
    ds = run.copy()
    ds["t_end"] = xr.DataArray(0.5)
    x = ds["x"].values.copy()
    x[ds.time.values > 0.5] = np.nan
    ds["x"] = ("time", x)
    ds["status"] = xr.DataArray(np.int32(jw.Status.wheel_lying_flat))
    ds.attrs["status_message"] = jw.Status.wheel_lying_flat.message
    scene = wheel_scene(ds)
    assert scene.t1 <= 0.5 and np.all(np.isfinite(scene.bodies[0].r_0))
    # the last frame says why the animation ends there
    assert frame_label(scene, scene.t1).endswith(f"stopped: {jw.Status.wheel_lying_flat.message}")
    assert frame_label(scene, 0.2, speed=0.25) == "t =  0.200 s   x0.25"
    frames = list(render_frames(scene, frame_times(0.4, scene.t1, 10), size=(64, 48)))
    assert len(frames) == 2 and frames[-1].shape == (48, 64, 3)


def test_frame_times_follow_playback_speed():
    np.testing.assert_allclose(frame_times(0.0, 1.0, fps=10), np.linspace(0, 1, 11))
    assert len(frame_times(0.0, 1.0, fps=10, speed=0.5)) == 21
    assert len(frame_times(0.0, 1.0, fps=30, speed=2.0)) == 16


def _gif_delays(path):
    from PIL import ImageSequence

    with Image.open(path) as im:
        return [f.info["duration"] for f in ImageSequence.Iterator(im)]


@pytest.mark.filterwarnings("ignore:os.fork")  # the test's imageio reader starts ffmpeg with a Python fork
def test_mp4_and_gif_have_the_right_frames(run, tmp_path):
    size = (160, 120)
    scene = wheel_scene(run)
    # no force arrows: they are drawn on top and may cover the probed point
    with warnings.catch_warnings(record=True) as caught:  # JAX is initialised in this process
        warnings.simplefilter("always")
        out = viz.render_animation(run, tmp_path / "wheel.mp4", fps=10, t_range=(0.2, 0.5), size=size, forces=False)
    assert not [w for w in caught if "os.fork" in str(w.message)]  # the writer forks no Python
    reader = iio.get_reader(out)
    frames = [f for f in reader]
    assert reader.get_meta_data()["fps"] == 10  # 0.1 s of simulation per 0.1 s of video: real time
    reader.close()
    times = frame_times(0.2, 0.5, 10)
    assert len(frames) == len(times) == 4 and frames[0].shape == (120, 160, 3)
    gif = viz.render_animation(
        run, tmp_path / "wheel.gif", fps=10, t_range=(0.2, 0.5), size=size, speed=0.5, forces=False
    )
    g = iio.mimread(gif)
    assert len(g) == 7 and g[0].shape[:2] == (120, 160)  # half speed: twice the frames
    assert _gif_delays(gif) == [100] * 7  # ms per frame at 10 fps
    assert not list(tmp_path.glob("*.partial*"))
    # the (lossy) video frame k still shows the tire where the trajectory puts it
    for k in (0, 3):
        t = times[k]
        cam = follow_camera(scene, t, size=size)
        r_0, R = scene.bodies[0].pose(t)
        side = np.sign((cam.eye - r_0) @ R[2])
        col, row, _ = cam.project(r_0 + R.T @ np.array([0.16, 0.16, side * 0.0175]))
        assert _is_tire(frames[k][int(row), int(col)]), frames[k][int(row), int(col)]
        assert _is_tire(g[2 * k][int(row), int(col)][:3])


@pytest.mark.parametrize("fps", [30.0, 24.0, 7.0, 60.0])
def test_gifs_play_at_the_requested_rate(run, tmp_path, fps):
    """GIF delays are whole centiseconds: they alternate (30 fps: 3, 4, 3 cs) so the clip lasts frames / fps."""
    delays = gif_delays(40, fps)
    assert set(delays) <= {math.floor(100 / fps), math.ceil(100 / fps)}
    assert all(abs(sum(delays[:k]) - 100 * k / fps) <= 0.5 for k in range(1, 41))  # never drifts
    scene = wheel_scene(run)
    gif = write_video(render_frames(scene, frame_times(0.0, 0.5, fps), size=(32, 24)), tmp_path / "a.gif", fps)
    written = _gif_delays(gif)
    n = len(frame_times(0.0, 0.5, fps))
    assert len(written) == n and abs(sum(written) / 1000 - n / fps) <= 0.01  # within one centisecond
    assert gif_delays(3, 30.0) == [3, 4, 3]


def test_html_viewer_is_self_contained_and_carries_the_trajectory(run, tmp_path):
    out = viz.write_html(run, tmp_path / "view.html")
    text = out.read_text()
    assert "<canvas" in text and 'type="range"' in text
    assert not re.search(r"https?://", text) and not re.search(r"\b(src|href)\s*=", text)
    assert not re.search(r"\b(fetch|XMLHttpRequest|import)\s*\(", text)
    data = read_html_data(out)
    np.testing.assert_allclose(data["times"], run.time.values)
    body = data["bodies"][0]
    np.testing.assert_allclose(np.array(body["r_0"]), np.stack([run.x, run.y, run.z], -1))
    np.testing.assert_allclose(np.array(body["R"]).reshape(-1, 3, 3), run.R.values)
    np.testing.assert_allclose(data["tracks"][0], run.r_road_0.values)
    assert body["meshes"][0]["color"] == [1.0, 0.0, 0.0] and len(body["meshes"]) == 3
    # the tire mesh (subdivided for the page's painter's algorithm) spans exactly the radius and width
    tire = np.array(body["meshes"][0]["vertices"])
    assert np.hypot(tire[:, 0], tire[:, 1]).max() == pytest.approx(0.3) and np.ptp(tire[:, 2]) == pytest.approx(0.035)


def test_subdivision_keeps_the_surface():
    for m in wheel_meshes(0.3, 0.035, (1, 0, 0)):
        f = subdivide(m, 0.05)
        tri = f.vertices[f.faces]
        assert np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=-1).max() <= 0.05 + 1e-12

        def volume(mesh):
            t = mesh.vertices[mesh.faces]
            return np.sum(np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2]))) / 6

        assert volume(f) == pytest.approx(volume(m), rel=1e-12) and len(f.faces) > 4 * len(m.faces)


@pytest.mark.skipif(shutil.which("node") is None, reason="node.js not installed")
def test_html_script_runs(run, tmp_path):
    """The page's script, run by node with a stub canvas: it draws, the slider moves the time."""
    out = viz.write_html(run, tmp_path / "view.html")
    text = out.read_text()
    data = text.split('id="jaxwheel-data">', 1)[1].split("</script>", 1)[0]
    script = text.rsplit("<script>", 1)[1].split("</script>", 1)[0]
    stub = """
const calls = {fill: 0};
const CTX = new Proxy({}, {get: (o, k) => (k in o ? o[k] : (k === "fill" ? () => calls.fill++ : () => {})),
                           set: (o, k, v) => { o[k] = v; return true; }});
const ELS = {};
function EL(id) { if (!ELS[id]) ELS[id] = {value: "1", max: "0", checked: true, width: 320, height: 240,
  textContent: id === "jaxwheel-data" ? DATA : "", getContext: () => CTX,
  addEventListener: (ev, f) => { ELS[id]["on" + ev] = f; }}; return ELS[id]; }
const document = {getElementById: EL};
const window = {addEventListener: () => {}};
function requestAnimationFrame(f) {}
"""
    tail = """
const first = calls.fill;
EL("slider").value = "100"; EL("slider").oninput();
console.log(JSON.stringify({max: EL("slider").max, first, label: EL("time").textContent}));
"""
    js = tmp_path / "run.js"
    js.write_text("const DATA = " + json.dumps(data) + ";\n" + stub + script + tail)
    res = subprocess.run(["node", str(js)], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout.strip().splitlines()[-1])
    assert int(out["max"]) == run.sizes["time"] - 1
    assert out["first"] > 300  # ground tiles and wheel faces were filled
    assert out["label"].startswith(f"t = {run.time.values[100]:.3f} s")


# ----------------------------------------------------------------------------- CLI and loading


@pytest.mark.filterwarnings("ignore:os.fork")
def test_cli_render_and_plot(run_file, tmp_path, capsys):
    assert main(["render", str(run_file), "-o", str(tmp_path / "f.png"), "--size", "160x120", "--t0", "0.5"]) == 0
    (w, h), img = _png_size(tmp_path / "f.png")
    assert (w, h) == (160, 120)
    assert (
        main(
            [
                "render",
                str(run_file),
                "-o",
                str(tmp_path / "v.gif"),
                "--size",
                "96x64",
                "--fps",
                "10",
                "--t1",
                "0.2",
                "--no-forces",
            ]
        )
        == 0
    )
    assert len(iio.mimread(tmp_path / "v.gif")) == 3
    assert main(["render", str(run_file), "-o", str(tmp_path / "v.html")]) == 0
    assert read_html_data(tmp_path / "v.html")["times"][-1] == pytest.approx(1.0)
    assert main(["plot", str(run_file), "-o", str(tmp_path / "mu.png"), "--kind", "slip-curve"]) == 0
    sweep = tmp_path / "sweep.nc"
    _sweep().to_netcdf(sweep, engine="h5netcdf")
    assert main(["plot", str(sweep), "--var", "distance", "-o", str(tmp_path / "sw.png")]) == 0
    assert (
        main(
            [
                "plot",
                str(sweep),
                "--var",
                "speed",
                "--select",
                "case=5",
                "--x",
                "time",
                "--reduce",
                "",
                "-o",
                str(tmp_path / "sw5.png"),
            ]
        )
        == 0
    )
    assert (tmp_path / "sw5.png").stat().st_size > 3000


def test_cli_errors_name_the_file(run_file, tmp_path, capsys):
    missing = tmp_path / "nope.nc"
    assert main(["render", str(missing), "-o", str(tmp_path / "a.mp4")]) == 2
    assert f"jaxwheel: error: {missing}: no such file" in capsys.readouterr().err
    bad = tmp_path / "bad.nc"
    bad.write_text("not netcdf")
    assert main(["plot", str(bad)]) == 2
    err = capsys.readouterr().err
    assert f"{bad}: cannot read it" in err and "Traceback" not in err
    assert main(["render", str(run_file), "-o", str(tmp_path / "a.avi")]) == 2
    assert "must end in .mp4, .gif, .png" in capsys.readouterr().err
    sweep = tmp_path / "sweep.nc"
    _sweep().to_netcdf(sweep, engine="h5netcdf")
    assert main(["render", str(sweep), "-o", str(tmp_path / "a.png")]) == 2
    assert "not a wheel trajectory" in capsys.readouterr().err
    assert main(["plot", str(sweep), "--select", "run=1"]) == 2
    assert "cannot select run=1" in capsys.readouterr().err


def test_a_sweep_member_renders_with_its_swept_radius(run):
    # a sweep store holding trajectories along `case`, with the radius swept as a coordinate
    members = xr.concat([run, run], dim="case").assign_coords({"joint.radius": ("case", [0.3, 0.25])})
    members.attrs["base_parameters"] = members.attrs.pop("parameters")
    one = viz.select_members(members, {"case": 1})
    assert wheel_parameters(one)["radius"] == 0.25
    assert viz.slip_parameters(one)["mu_A"] == 0.95
    scene = wheel_scene(one)
    np.testing.assert_allclose(np.hypot(*scene.bodies[0].meshes[0].vertices[:-2, :2].T), 0.25)


def test_plot_reads_a_zarr_sweep(tmp_path):
    pytest.importorskip("zarr")
    store = tmp_path / "sweep.zarr"
    _sweep().to_zarr(store, consolidated=False)
    ds = viz.load_result(store)
    assert ds.sizes["case"] == 12 and "joint.mu_A" in ds.coords
    assert main(["plot", str(store), "--var", "distance", "-o", str(tmp_path / "z.png")]) == 0
    with Image.open(tmp_path / "z.png") as im:
        assert im.size[0] > 300


def test_cli_mp4_render_prints_no_fork_warning(run_file, tmp_path):
    """`jaxwheel render x.mp4` reads NetCDF and draws with NumPy: no JAX, and ffmpeg starts without a
    Python-level fork, so JAX's "os.fork() was called" warning cannot appear."""
    res = subprocess.run(
        [
            sys.executable,
            "-W",
            "always",
            "-m",
            "jaxwheel.cli",
            "render",
            str(run_file),
            "-o",
            str(tmp_path / "w.mp4"),
            "--size",
            "64x48",
            "--t1",
            "0.2",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert res.returncode == 0, res.stderr
    assert "os.fork()" not in res.stderr and "Warning" not in res.stderr, res.stderr
    assert "rendering" in res.stderr and "/7 " in res.stderr, res.stderr  # the frame bar: 0.2 s at 30 fps
    assert (tmp_path / "w.mp4").stat().st_size > 500 and not list(tmp_path.glob("*.partial*"))


def test_the_core_and_the_renderer_do_not_import_the_plotting_stack():
    code = (
        "import sys, jaxwheel, jaxwheel.storage, jaxwheel.viz.video, jaxwheel.viz.html; "
        "print(sorted(m for m in ('matplotlib', 'PIL', 'imageio') if m in sys.modules))"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "[]"


def test_slip_curve_zooms_on_the_adhesion_peak_with_a_full_range_inset(run, run_file, tmp_path):
    # the default run skids at up to 7.5 m/s: the main axis shows a few vSlide, an inset all of it
    fig = viz.plot(run, None, kind="slip-curve")
    main = fig.axes[0]
    fastest = float(np.nanmax(0.3 * np.abs(run["w_roll"].values)))
    vs = max(0.15, 0.12 * round(fastest, 3))  # vSlide at the fastest rolling speed (sSlide 0.12, radius 0.3)
    assert main.get_xlim() == pytest.approx((0.0, viz.plots.ZOOM_VSLIDE * vs))
    (inset,) = main.child_axes
    v_max = float(np.nanmax(run["v_slip"].values))
    assert inset.get_xlim() == pytest.approx((0.0, 1.05 * v_max)) and v_max > 2 * main.get_xlim()[1]
    assert len(inset.collections[-1].get_offsets()) == run.sizes["time"]  # every sample, also the fast ones
    # the adhesion peak at rest (vAdhesion_min = 0.05 m/s) is resolved: 20+ curve points below 0.1 m/s
    rest = next(ln for ln in main.get_lines() if len(ln.get_xdata()) > 10)
    assert (rest.get_xdata() < 0.1).sum() > 20 and rest.get_ydata().max() == pytest.approx(0.95, abs=2e-3)
    # and the command draws it: the zoom window is shaded grey in the inset, upper right
    out = tmp_path / "mu.png"
    done = subprocess.run(
        [sys.executable, "-m", "jaxwheel", "plot", str(run_file), "--kind", "slip-curve", "-o", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0 and f"wrote {out}" in done.stdout, done.stderr
    _, img = _png_size(out)
    h, w, _ = img.shape
    shade = np.all((img >= 233) & (img <= 239), axis=-1)
    assert shade[: h // 2, w // 2 :].sum() > 2000 and shade[h // 2 :, : w // 2].sum() < 200


def test_a_stored_car_trajectory_gets_the_car_dashboard():
    # the variables a car's file holds (vehicle_dataset), synthetic: `plot` picks the car dashboard
    t = np.linspace(0.0, 1.0, 11)
    wheels = ["front-left", "front-right", "rear-left", "rear-right"]
    per_wheel = {
        k: (("time", "wheel"), np.outer(t, [1.0, 2.0, 3.0, 4.0]))
        for k in ("f_n", "travel", "w_roll", "v_slip_long", "v_slip_lat")
    }
    xyz = {k: (("time", "xyz"), np.stack([t, 0 * t, -t], 1)) for k in ("r", "v", "omega", "angles")}
    ds = xr.Dataset({**per_wheel, **xyz}, coords={"time": t, "wheel": wheels}, attrs={"model": "vehicle"})
    assert viz.is_vehicle_trajectory(ds) and not viz.is_trajectory(ds)
    fig = viz.plot(ds, None)
    titles = [a.get_title() for a in fig.axes]
    assert titles == [
        "path of the mass centre",
        "chassis",
        "normal forces",
        "suspension travel (+: extension)",
        "wheel spin about frame_a z",
        "contact-point slip",
    ]
    np.testing.assert_allclose(fig.axes[2].get_lines()[3].get_ydata(), 4.0 * t)  # f_n of the rear-right wheel
    with pytest.raises(ValueError, match="kind slip-curve is drawn for a wheel trajectory"):
        viz.plot(ds, None, kind="slip-curve")


def test_the_car_dashboard_draws_the_tire_moments_where_the_law_gives_them():
    t = np.linspace(0.0, 1.0, 11)
    wheels = ["front-left", "front-right", "rear-left", "rear-right"]
    per_wheel = {
        k: (("time", "wheel"), np.outer(t, [1.0, 2.0, 3.0, 4.0]))
        for k in ("f_n", "travel", "w_roll", "v_slip_long", "v_slip_lat", "Mx", "My")
    }
    per_wheel["Mz"] = (("time", "wheel"), np.outer(t, [5.0, 6.0, 7.0, 8.0]))
    xyz = {k: (("time", "xyz"), np.stack([t, 0 * t, -t], 1)) for k in ("r", "v", "omega", "angles")}
    ds = xr.Dataset({**per_wheel, **xyz}, coords={"time": t, "wheel": wheels}, attrs={"model": "vehicle"})
    titles = [a.get_title() for a in viz.plot(ds, None).axes]
    assert titles[6:] == [
        "aligning moments (outputs: no steering compliance)",
        "overturning moments",
        "rolling resistance moments",
    ]
    fig = viz.plot(ds, None)
    np.testing.assert_allclose(fig.axes[6].get_lines()[1].get_ydata(), 6.0 * t)  # Mz of the front-right wheel
    # the triple-S law has no moments (NaN): no moment row
    ds["Mz"] = ds["Mz"] * np.nan
    assert len(viz.plot(ds, None).axes) == 6

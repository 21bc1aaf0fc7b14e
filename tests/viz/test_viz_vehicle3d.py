"""Rendering vehicle trajectories (jaxwheel/viz/vehicle3d.py): the car and the quarter car.

One short split-mu braking run (the shipped config, 1.2 s, 13 samples: the brakes ramp up
from 0.5 s) and one short quarter-car shaker run are simulated once for the module and
written as `jaxwheel simulate` writes them; every test reads those files.
"""

import subprocess
import sys
import warnings

import jax.numpy as jnp
import numpy as np
import pytest
import xarray as xr

import jaxwheel as jw
from jaxwheel import viz
from jaxwheel.config.vehicle import load_vehicle_config
from jaxwheel.storage.netcdf import save_vehicle_trajectory, vehicle_dataset
from jaxwheel.viz import vehicle3d
from jaxwheel.viz.camera import Camera, camera_kind, chase_camera, heading
from jaxwheel.viz.raster import render_frame
from jaxwheel.viz.vehicle3d import scene_of
from jaxwheel.viz.video import frame_times, render_animation
from jaxwheel.viz.html import read_html_data

PIL = pytest.importorskip("PIL")
iio = pytest.importorskip("imageio.v2")

T1, N_SAVE = 1.2, 13


def _simulate(config, tmp_path_factory, t1, n):
    cfg = load_vehicle_config(config)
    traj = jw.simulate_vehicle(cfg.model, cfg.state0(), jnp.linspace(0.0, t1, n), rtol=cfg.rtol, atol=cfg.atol)
    path = tmp_path_factory.mktemp("vehicle") / "run.nc"
    return save_vehicle_trajectory(path, traj, cfg.model.wheel_names, config_text=cfg.source)


@pytest.fixture(scope="module")
def car_file(tmp_path_factory):
    return _simulate("configs/car_split_mu_braking.toml", tmp_path_factory, T1, N_SAVE)


@pytest.fixture(scope="module")
def car(car_file):
    return viz.load_result(car_file)


@pytest.fixture(scope="module")
def scene(car):
    return scene_of(car)


def _is(px, color):
    """px (uint8 RGB) shows `color` (RGB in [0, 1]) under some shading: its dominant channel leads."""
    px = np.asarray(px, float)
    main = int(np.argmax(color))
    return px[main] > 90 and all(px[i] < 0.6 * px[main] for i in range(3) if color[i] < 0.5 * color[main])


def _is_grey(px):
    px = np.asarray(px, float)
    return px.min() > 75 and np.ptp(px) < 25  # the rim grey, also on a face in the shade (ambient 0.45)


def _side_camera(scene, t, side, size=(320, 240)):
    """A camera 9 m beside the chassis (side +1: its right, -1: its left), 1.2 m up, looking at it."""
    r, R = scene.bodies[0].pose(t)  # R: world -> chassis, so R[2] is chassis z (right) in the world
    return Camera(r + 9.0 * side * R[2] + [0.0, 1.2, 0.0], r, width=size[0], height=size[1])


def _px(cam, p):
    col, row, _ = cam.project(np.asarray(p, float))
    return int(row), int(col)


def test_scene_is_the_cars_kinematics(car, scene):
    """Chassis pose from the file; wheel frames R Rot_y(steer) Rot_z(spin_angle) reproduce e_axis_0 and r_0."""
    chassis, wheels = scene.bodies[0], scene.bodies[1:]
    assert chassis.name == "chassis" and [w.name for w in wheels] == [
        "front-left",
        "front-right",
        "rear-left",
        "rear-right",
    ]
    np.testing.assert_allclose(chassis.r_0, car.r.values)
    np.testing.assert_allclose(np.swapaxes(chassis.R, -1, -2), car.R.values)
    for i, w in enumerate(wheels):
        np.testing.assert_allclose(w.r_0, car.r_0.values[:, i])
        np.testing.assert_allclose(w.R[:, 2], car.e_axis_0.values[:, i], atol=1e-12)  # frame_a z = the axle
        # the spokes (frame_a x) turn by spin_angle about the axle, relative to the (unsteered) chassis
        x_a = np.einsum("tji,tj->ti", car.R.values, w.R[:, 0])  # frame_a x in chassis axes
        np.testing.assert_allclose(
            np.arctan2(x_a[:, 1], x_a[:, 0]), np.angle(np.exp(1j * car.spin_angle.values[:, i])), atol=1e-9
        )
    # the tire is the config's radius 0.3, recovered from the contact geometry |delta_0| + pen
    tire = wheels[0].meshes[0]
    assert np.hypot(*tire.vertices[:-2, :2].T) == pytest.approx(0.3, abs=1e-12)
    assert len(scene.tracks) == 4 and len(scene.arrows) == 8


@pytest.mark.parametrize("k", [0, N_SAVE - 1])
@pytest.mark.parametrize("side", [1, -1])
def test_tires_spokes_and_chassis_where_the_trajectory_puts_them(scene, k, side):
    t = float(scene.times[k])
    cam = _side_camera(scene, t, side)
    frame = render_frame(scene, t, cam, forces=False)
    radius = 0.3
    tire_color = scene.bodies[1].meshes[0].color
    near = [
        w
        for w in scene.bodies[1:]
        if side * (w.pose(t)[0] - scene.bodies[0].pose(t)[0]) @ scene.bodies[0].pose(t)[1][2] > 0
    ]
    assert len(near) == 2  # the two wheels on the camera's side
    for w in near:
        r_0, R = w.pose(t)
        face = np.sign((cam.eye - r_0) @ R[2]) * 0.5 * np.ptp(w.meshes[0].vertices[:, 2])
        for ang in (45, 135, 225, 315):  # between the spokes, on the tire's outer face
            p = r_0 + R.T @ [0.75 * radius * np.cos(np.radians(ang)), 0.75 * radius * np.sin(np.radians(ang)), face]
            assert _is(frame[_px(cam, p)], tire_color), (w.name, ang, frame[_px(cam, p)])
        for p_a in ([0.6 * radius, 0, np.sign(face) * radius / 6], [0, -0.6 * radius, np.sign(face) * radius / 6]):
            assert _is_grey(frame[_px(cam, r_0 + R.T @ p_a)]), (w.name, p_a)  # the spokes, turned by spin_angle
    r, R = scene.bodies[0].pose(t)
    mid = r + R.T @ [0.0, 0.1, 0.0] + side * 0.7 * R[2]  # the chassis side facing the camera
    assert _is(frame[_px(cam, mid)], vehicle3d.CHASSIS_COLOR), frame[_px(cam, mid)]
    f = frame.astype(float)
    blue = (f[..., 2] > 60) & (f[..., 2] > 2 * f[..., 0]) & (f[..., 2] > 1.6 * f[..., 1])
    assert blue.sum() > 2000  # the chassis is a large part of the picture


def test_split_mu_zones_and_force_arrows(car, scene):
    t = float(scene.times[-1])
    cam = chase_camera(scene, t, size=(320, 240))
    frame = render_frame(scene, t, cam, forces=False)
    c, h = scene.centre(t), heading(scene, t)
    c[1] = float(car.r_road_0.values[-1, :, 1].mean())
    # the config: z < 0 dry (factor 1, asphalt grey), z >= 0 ice (factor 0.2, blue); ground points ahead
    seen = []
    for p in [c + 7.0 * h + s * np.cross(h, [0.0, 1.0, 0.0]) for s in np.linspace(-4, 4, 17)]:
        row, col = _px(cam, p)
        if abs(p[2]) > 0.3 and 0 <= row < 240 and 0 <= col < 320:
            px = frame[row, col].astype(float)
            assert (px[2] > px[0] + 40) == (p[2] >= 0), (p, px)
            seen.append(p[2] >= 0)
    assert seen.count(True) >= 3 and seen.count(False) >= 3  # both zones probed
    # arrows: f_n e_n_0 and friction, whose sum is the spec's f_wheel_0, on one scale
    normal, friction = scene.arrows[0::2], scene.arrows[1::2]
    scale = np.linalg.norm(normal[0].vector[0]) / car.f_n.values[0, 0]
    for i in range(4):
        np.testing.assert_allclose(normal[i].vector + friction[i].vector, scale * car.f_wheel_0.values[:, i], atol=1e-9)
        np.testing.assert_allclose(normal[i].origin, car.r_road_0.values[:, i])
        assert friction[i].vector[-1] @ car.v.values[-1] < 0  # braking: the friction points backwards
    green = lambda f: ((f[..., 1] > 110) & (f[..., 0] < 60) & (f[..., 2] < 60)).sum()  # noqa: E731
    assert green(render_frame(scene, t, cam)) > 50 and green(frame) == 0  # --no-forces draws none


def test_road_paint_agrees_with_the_road_module():
    """The renderer paints from the [road] table without JAX; the defaults and the bump phase are jaxwheel.road's."""
    import dataclasses

    for cls, defaults in ((jw.SplitMuRoad, vehicle3d.SPLIT_MU_DEFAULTS), (jw.BumpRoad, vehicle3d.BUMP_DEFAULTS)):
        fields = {f.name: f.default for f in dataclasses.fields(cls) if f.name in defaults}
        assert fields == defaults
    table = {"type": "bumps", "amplitude": 0.02, "wavelength": 1.3, "azimuth": 0.4, "phase": 0.7}
    road = jw.BumpRoad(**{k: v for k, v in table.items() if k != "type"})
    rng = np.random.default_rng(0)
    x, z = rng.uniform(-5, 5, 200), rng.uniform(-5, 5, 200)
    grey = np.full((200, 3), 0.5)
    shade = vehicle3d.road_paint(table)(x, z, 0.0, grey)[:, 0] / 0.5 - 1
    np.testing.assert_allclose(shade, 0.18 * np.asarray(road.height(x, z, 0.0)) / 0.02, atol=1e-12)  # crests lighter
    split = vehicle3d.road_paint({"type": "split_mu", "factor_high": 0.0, "boundary": 1.0, "base": table})
    rgb = split(x, z, 0.0, grey)
    factor = np.asarray(jw.SplitMuRoad(base=road, factor_high=0.0, boundary=1.0).mu_factor(x, z))
    assert np.all((rgb[:, 2] > rgb[:, 0] + 0.1) == (factor == 0))  # ice where the road's mu_factor is 0
    assert vehicle3d.road_paint({"type": "flat"}) is None and vehicle3d.road_paint(None) is None


def test_cameras(scene):
    t = float(scene.times[-1])
    c = scene.centre(t)
    v = (scene.centre(scene.t1) - scene.centre(scene.t1 - 0.1)) / 0.1
    h = heading(scene, t)
    assert h[1] == 0 and h @ v / np.linalg.norm(v) > 0.98  # along the path (the car yaws while it skids)
    cam = chase_camera(scene, t)
    assert (cam.eye - c) @ h < 0 and cam.eye[1] > c[1]  # behind and above
    fixed = camera_kind("fixed", scene, (320, 240))
    assert fixed(scene, 0.0) is fixed(scene, t)
    for s in scene.times:  # the whole path is in view
        col, row, depth = fixed(scene, s).project(scene.centre(float(s)))
        assert 0 < col < 320 and 0 < row < 240 and depth > 0
    with pytest.raises(ValueError, match="chase, follow, fixed"):
        camera_kind("orbit", scene, (320, 240))


def test_html_viewer_carries_the_car(car, tmp_path):
    data = read_html_data(viz.write_html(car, tmp_path / "car.html"))
    names = [b["name"] for b in data["bodies"]]
    assert names == ["chassis", "front-left", "front-right", "rear-left", "rear-right"]
    np.testing.assert_allclose(data["bodies"][0]["r_0"], car.r.values)
    np.testing.assert_allclose(
        np.array(data["bodies"][1]["R"]).reshape(-1, 3, 3)[:, 2], car.e_axis_0.values[:, 0], atol=1e-12
    )
    assert data["bodies"][0]["meshes"][0]["color"] == list(vehicle3d.CHASSIS_COLOR)
    assert len(data["tracks"]) == 4 and len(data["arrows"]) == 8
    assert data["ground_height"] == pytest.approx(float(car.r_road_0.values[0, :, 1].mean()))


def test_a_sweep_of_cars_needs_a_member(car):
    both = xr.concat([car, car], dim="case")
    with pytest.raises(ValueError, match="select one member first, e.g. --select case=0"):
        scene_of(both)
    assert len(scene_of(viz.select_members(both, {"case": 1})).bodies) == 5


def test_mp4_written_in_a_jax_process_forks_no_python(scene, tmp_path):
    """ffmpeg starts without a Python-level fork, so JAX (initialised here) has nothing to warn about."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = render_animation(scene, tmp_path / "car.mp4", fps=10, size=(96, 64), t_range=(0.0, 0.3))
    assert not [w for w in caught if "os.fork" in str(w.message)]
    assert out.stat().st_size > 1000


def _cli(*args, check_jax=False):
    code = (
        "import sys; from jaxwheel.cli import main; rc = main(sys.argv[1:]); "
        "print('jax imported' if 'jax' in sys.modules else 'no jax'); sys.exit(rc)"
    )
    return subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=300)


def test_cli_renders_a_car(car_file, tmp_path):
    """mp4, gif, png and html of a vehicle file from the command line, without JAX (and its fork warning)."""
    mp4, gif = tmp_path / "car.mp4", tmp_path / "car.gif"
    res = _cli("render", str(car_file), "-o", str(mp4), "--fps", "10", "--size", "160x120", "--quiet")
    assert res.returncode == 0, res.stderr
    # --quiet: not even the frame bar, so any warning would be all there is
    assert "os.fork()" not in res.stderr and res.stderr.strip() == ""
    assert "no jax" in res.stdout  # reading a NetCDF file and drawing it needs no JAX
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the reader's own ffmpeg does fork from Python
        reader = iio.get_reader(mp4)
        frames = [f for f in reader]
        fps = reader.get_meta_data()["fps"]
        reader.close()
    assert fps == 10 and len(frames) == len(frame_times(0.0, T1, 10)) == 13
    res = _cli(
        "render",
        str(car_file),
        "-o",
        str(gif),
        "--fps",
        "20",
        "--speed",
        "2",
        "--size",
        "96x64",
        "--t0",
        "0.5",
        "--no-forces",
        "--camera",
        "fixed",
        "--supersample",
        "2",
    )
    assert res.returncode == 0, res.stderr
    from PIL import Image, ImageSequence

    with Image.open(gif) as im:
        delays = [f.info["duration"] for f in ImageSequence.Iterator(im)]
        assert im.size == (96, 64)
    assert len(delays) == len(frame_times(0.5, T1, 20, 2.0)) == 8 and delays == [50] * 8
    res = _cli("render", str(car_file), "-o", str(tmp_path / "car.png"), "--size", "160x120", "--t0", "1.0")
    assert res.returncode == 0 and (tmp_path / "car.png").stat().st_size > 3000, res.stderr
    res = _cli("render", str(car_file), "-o", str(tmp_path / "car.html"))
    assert res.returncode == 0 and len(read_html_data(tmp_path / "car.html")["bodies"]) == 5, res.stderr


@pytest.fixture(scope="module")
def quarter_car():
    """The shaker run of tests/vehicle/test_vehicle_quarter.py (same model and times: one compiled solver)."""
    from vehicle.cars import N, shaker, steady_state

    qc = shaker(1e-3, 1.2)
    traj = jw.simulate_vehicle(qc, steady_state(qc, 1e-3, 1.2)[1], jnp.linspace(0, 3, N), rtol=1e-10, atol=1e-12)
    return vehicle_dataset(traj, qc.wheel_names)


def test_quarter_car_body_over_its_wheel(quarter_car):
    scene = scene_of(quarter_car)
    body, wheel = scene.bodies
    assert body.name == "chassis" and wheel.name == "wheel"
    np.testing.assert_allclose(body.r_0, quarter_car.r.values)
    np.testing.assert_allclose(wheel.r_0, quarter_car.r_0.values[:, 0])
    t = float(scene.times[60])
    r_w = wheel.pose(t)[0]
    cam = Camera(r_w + [0.5, 0.6, 4.0], r_w + [0.0, 0.3, 0.0], width=240, height=240)
    frame = render_frame(scene, t, cam, forces=False)
    box_top = body.pose(t)[0] + [0.0, 1.25 * 0.3 + 0.3, 0.0]  # the box above the wheel, its top face
    assert _is(frame[_px(cam, box_top)], vehicle3d.CHASSIS_COLOR)
    R = wheel.pose(t)[1]
    p = r_w + R.T @ [0.75 * 0.3 * np.cos(np.pi / 4), 0.75 * 0.3 * np.sin(np.pi / 4), 0.5 * 0.075]
    assert _is(frame[_px(cam, p)], wheel.meshes[0].color)

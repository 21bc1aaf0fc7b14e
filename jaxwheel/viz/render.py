"""3D animation of trajectories: a small deterministic software renderer.

The scene is what the spec's `Renderable` draws (spec `tire_shape`, `rim1_shape`,
`rim2_shape`): a tire cylinder centred on frame_a with its axis along frame_a z,
length `width`, diameter `2 radius`, colour `color`, and two thin rim spokes
(diameter radius/3) along frame_a x and frame_a y, colour (0.8, 0.8, 0.8), that
turn with the wheel. Around it: the ground y = 0 (checkerboard), the contact
track r_road_0, optional contact-force arrows and a time label.

Everything is drawn by a pinhole `Camera` and a NumPy z-buffer rasteriser
(flat-shaded triangles, the ground ray-cast per pixel), so a frame is a pure
function of the trajectory and the camera: tests project a body point with the
same `Camera.project` and look at the pixel. Text, the track and the arrows go
through Pillow; videos through imageio (`.mp4` with the ffmpeg binary shipped in
the imageio-ffmpeg wheel, `.gif` with Pillow). Nothing here imports matplotlib.

A scene is a list of `RigidBody`s, each a list of `Mesh`es in its body frame and
a pose per sample, over a `Ground`: a plane per sample (the road under the bodies)
that is ray-cast per pixel and may be painted by a function of the hit point (the
friction zones of a split-mu road, the crests of bumps). A wheel is one body over
y = 0 (`wheel_scene`); a vehicle is its chassis and wheels over its road
(`jaxwheel.viz.vehicle_render.vehicle_scene`); `scene_of` picks one for a Dataset.

Videos are written without a Python-level fork: ffmpeg is started with
`subprocess.Popen(..., process_group=0)`, which forks and execs in C without running
Python's at-fork handlers (imageio-ffmpeg's writer passes `preexec_fn=os.setpgrp`,
whose Python-level fork trips JAX's "os.fork() was called" warning when JAX is loaded).
GIF frame delays are whole centiseconds; they alternate so their sum follows the frame
rate (30 fps: 3, 3, 4 cs).
"""

import dataclasses
import json
import math
import subprocess
import tempfile
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

import numpy as np

RIM_COLOR = (0.8, 0.8, 0.8)
"""Colour of the rim spokes (spec `rim1_shape`, `rim2_shape`)."""
SKY_COLOR = np.array([0.93, 0.95, 0.98])
GROUND_COLORS = (np.array([0.78, 0.80, 0.76]), np.array([0.70, 0.72, 0.68]))
TRACK_COLOR = (40, 40, 40)
NORMAL_FORCE_COLOR = (0, 140, 0)
FRICTION_FORCE_COLOR = (20, 60, 220)
LIGHT_DIR = np.array([0.35, 0.85, 0.40]) / np.linalg.norm([0.35, 0.85, 0.40])


# ----------------------------------------------------------------------------- meshes


@dataclasses.dataclass(frozen=True)
class Mesh:
    """Triangles in a body frame with one colour.

    `vertices` (n, 3) [m] in the body frame, `faces` (m, 3) vertex indices ordered
    counter-clockwise seen from outside (outward normals), `color` RGB in [0, 1],
    `specular` the highlight strength (the spec's specular_coefficient).
    """

    vertices: np.ndarray
    faces: np.ndarray
    color: tuple[float, float, float]
    specular: float = 0.0
    name: str = ""


def _perpendicular_basis(axis: np.ndarray, width_direction: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    a = axis / np.linalg.norm(axis)
    w = np.asarray(width_direction, float)
    w = w - a * (w @ a)
    if np.linalg.norm(w) < 1e-9:  # width_direction parallel to the axis: any perpendicular
        w = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
    w = w / np.linalg.norm(w)
    return w, np.cross(a, w)


def cylinder_mesh(
    r_shape: Sequence[float],
    length_direction: Sequence[float],
    length: float,
    width: float,
    height: float,
    color: Sequence[float],
    *,
    width_direction: Sequence[float] = (0.0, 1.0, 0.0),
    specular: float = 0.0,
    segments: int = 32,
    name: str = "cylinder",
) -> Mesh:
    """A closed cylinder as Multibody.jl's `CylinderShape` describes it.

    It starts at `r_shape` and extends `length` along `length_direction`; its
    cross-section is an ellipse of diameters `width` (along `width_direction`
    made perpendicular to the axis) and `height`. All in the body frame.
    """
    axis = np.asarray(length_direction, float)
    axis = axis / np.linalg.norm(axis)
    u, v = _perpendicular_basis(axis, width_direction)
    phi = 2 * np.pi * np.arange(segments) / segments
    ring = np.cos(phi)[:, None] * (0.5 * width) * u + np.sin(phi)[:, None] * (0.5 * height) * v
    start = np.asarray(r_shape, float)
    end = start + length * axis
    verts = np.concatenate([start + ring, end + ring, [start, end]])
    i = np.arange(segments)
    j = (i + 1) % segments
    c0, c1 = 2 * segments, 2 * segments + 1
    # ring goes counter-clockwise about +axis, so these windings face outward
    side = np.concatenate([np.stack([i, j, segments + j], 1), np.stack([i, segments + j, segments + i], 1)])
    cap0 = np.stack([np.full(segments, c0), j, i], 1)
    cap1 = np.stack([np.full(segments, c1), segments + i, segments + j], 1)
    faces = np.concatenate([side, cap0, cap1])
    return Mesh(verts, faces, tuple(float(c) for c in color[:3]), float(specular), name)


def box_mesh(
    r_shape: Sequence[float],
    length_direction: Sequence[float],
    length: float,
    width: float,
    height: float,
    color: Sequence[float],
    *,
    width_direction: Sequence[float] = (0.0, 1.0, 0.0),
    specular: float = 0.0,
    name: str = "box",
) -> Mesh:
    """A box as Multibody.jl's `BoxShape` (e.g. a chassis): from `r_shape` along
    `length_direction`, centred across, `width` along `width_direction`."""
    a = np.asarray(length_direction, float)
    a = a / np.linalg.norm(a)
    u, v = _perpendicular_basis(a, width_direction)
    start = np.asarray(r_shape, float)
    corners = np.array([[i, j, k] for i in (0, 1) for j in (-0.5, 0.5) for k in (-0.5, 0.5)])
    verts = start + corners[:, :1] * length * a + corners[:, 1:2] * width * u + corners[:, 2:3] * height * v
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    faces = []
    centre = verts.mean(0)
    for q in quads:
        t1, t2 = (q[0], q[1], q[2]), (q[0], q[2], q[3])
        for t in (t1, t2):
            n = np.cross(verts[t[1]] - verts[t[0]], verts[t[2]] - verts[t[0]])
            faces.append(t if n @ (verts[t[0]] - centre) > 0 else (t[0], t[2], t[1]))
    return Mesh(verts, np.array(faces), tuple(float(c) for c in color[:3]), float(specular), name)


def subdivide(mesh: Mesh, max_edge: float) -> Mesh:
    """The same surface in triangles no longer than `max_edge` (each pass halves the
    longest edge of every longer triangle; windings kept).

    A z-buffer does not need it; a painter's algorithm (the HTML viewer) does:
    sorting long slivers of interpenetrating parts (spokes through the tire) by
    their centroid depth draws them in the wrong order, small triangles do not.
    """
    verts = [tuple(float(x) for x in v) for v in np.asarray(mesh.vertices, float)]
    faces = [tuple(int(i) for i in f) for f in mesh.faces]
    mid: dict[tuple[int, int], int] = {}
    limit = max_edge * max_edge
    for _ in range(32):
        out, split = [], False
        for f in faces:
            best, k = -1.0, 0
            for e in range(3):  # plain floats: this runs once per triangle and pass
                p, q = verts[f[e]], verts[f[(e + 1) % 3]]
                d2 = (p[0] - q[0]) ** 2 + (p[1] - q[1]) ** 2 + (p[2] - q[2]) ** 2
                if d2 > best:
                    best, k = d2, e
            if best <= limit:
                out.append(f)
                continue
            split = True
            a, b, c = f[k], f[(k + 1) % 3], f[(k + 2) % 3]
            key = (min(a, b), max(a, b))
            if key not in mid:
                mid[key] = len(verts)
                pa, pb = verts[a], verts[b]
                verts.append((0.5 * (pa[0] + pb[0]), 0.5 * (pa[1] + pb[1]), 0.5 * (pa[2] + pb[2])))
            m = mid[key]
            out += [(a, m, c), (m, b, c)]
        faces = out
        if not split:
            break
    return dataclasses.replace(mesh, vertices=np.array(verts), faces=np.array(faces))


def wheel_meshes(radius: float, width: float, color: Sequence[float], specular_coefficient: float = 1.5,
                 *, segments: int = 48) -> list[Mesh]:
    """The spec's tire_shape, rim1_shape and rim2_shape in frame_a."""
    tire = cylinder_mesh([0, 0, -width / 2], [0, 0, 1], width, 2 * radius, 2 * radius, color,
                         specular=specular_coefficient, segments=segments, name="tire")
    rim1 = cylinder_mesh([-radius, 0, 0], [1, 0, 0], 2 * radius, radius / 3, radius / 3, RIM_COLOR,
                         specular=specular_coefficient, segments=12, name="rim1")
    rim2 = cylinder_mesh([0, -radius, 0], [0, 1, 0], 2 * radius, radius / 3, radius / 3, RIM_COLOR,
                         specular=specular_coefficient, segments=12, name="rim2")
    return [tire, rim1, rim2]


# ----------------------------------------------------------------------------- bodies and scene


def _valid_samples(times: np.ndarray, *arrays: np.ndarray) -> np.ndarray:
    ok = np.isfinite(times)
    for a in arrays:
        ok &= np.all(np.isfinite(a.reshape(len(times), -1)), axis=1)
    return ok


def _orthonormalize(M: np.ndarray) -> np.ndarray:
    u, _, vt = np.linalg.svd(M)
    return u @ vt


@dataclasses.dataclass(frozen=True)
class RigidBody:
    """Meshes moving with a frame: body point p sits at r_0 + R.T @ p.

    `R` (T, 3, 3) maps world vectors into the body frame, like the spec's
    frame_a.R, so its transpose is the spec's shape `R = transpose(frame_a.R)`.
    """

    meshes: list[Mesh]
    times: np.ndarray
    r_0: np.ndarray
    R: np.ndarray
    name: str = "body"

    def pose(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(r_0, R) at time t, linear in r_0 and in R (re-orthonormalised) between samples."""
        r, R = _interp(self.times, self.r_0, t), _interp(self.times, self.R, t)
        return r, _orthonormalize(R)

    def world_vertices(self, mesh: Mesh, t: float) -> np.ndarray:
        r, R = self.pose(t)
        return r + mesh.vertices @ R  # (R.T @ p).T == p.T @ R


def _interp(times: np.ndarray, values: np.ndarray, t: float) -> np.ndarray:
    k = int(np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 1))
    if k == len(times) - 1 or times[k + 1] == times[k]:
        return values[k]
    a = (t - times[k]) / (times[k + 1] - times[k])
    return (1 - a) * values[k] + a * values[k + 1]


@dataclasses.dataclass(frozen=True)
class Arrow:
    """A force arrow drawn from `origin` (T, 3) along `vector` (T, 3) * scale."""

    origin: np.ndarray
    vector: np.ndarray
    color: tuple[int, int, int]
    label: str


@dataclasses.dataclass(frozen=True)
class Ground:
    """The road under a scene: per sample a plane through `point` (T, 3) [m] with unit
    normal `normal` (T, 3), onto which the ground is ray-cast, and an optional
    `paint(x, z, t, rgb) -> rgb` that recolours the checkerboard at the hit points
    (arrays of world x, z [m] and (n, 3) colours in [0, 1]).

    A plane per sample is exact for flat, inclined and oscillating roads; on bumps it
    is the mean plane under the wheels and `paint` shades the crests."""

    point: np.ndarray
    normal: np.ndarray
    paint: Callable[[np.ndarray, np.ndarray, float, np.ndarray], np.ndarray] | None = None


@dataclasses.dataclass(frozen=True)
class Scene:
    """Bodies, contact tracks and arrows sampled at `times` (valid samples only)."""

    times: np.ndarray
    bodies: list[RigidBody]
    tracks: list[np.ndarray] = dataclasses.field(default_factory=list)
    arrows: list[Arrow] = dataclasses.field(default_factory=list)
    ground_height: float = 0.0
    """Height of the ground plane y = ground_height [m] when there is no `ground`."""
    ground: Ground | None = None
    """The road under the bodies (default: the plane y = ground_height)."""
    tile: float = 0.5
    title: str = ""
    length_scale: float = 0.3
    """Typical body size [m] (the wheel radius): sets the camera distance."""
    ended_early: str = ""
    """Status message when the integration stopped before the last output time (shown on the last frame)."""

    @property
    def t0(self) -> float:
        return float(self.times[0])

    @property
    def t1(self) -> float:
        return float(self.times[-1])

    def centre(self, t: float) -> np.ndarray:
        """Mean position of the bodies: what the follow camera looks at."""
        return np.mean([b.pose(t)[0] for b in self.bodies], axis=0) if self.bodies else np.zeros(3)

    def ground_plane(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(a point, the unit normal) of the ground plane at time t."""
        if self.ground is None:
            return np.array([0.0, self.ground_height, 0.0]), np.array([0.0, 1.0, 0.0])
        n = _interp(self.times, self.ground.normal, t)
        return _interp(self.times, self.ground.point, t), n / np.linalg.norm(n)


def wheel_parameters(ds) -> dict:
    """radius, width, color, specular_coefficient, render of the wheel in a Dataset.

    Read from the `parameters` attribute (JSON) that `jaxwheel.storage.netcdf.to_dataset`
    writes (a sweep store's `base_parameters`); a scalar coordinate or variable named like the parameter
    (`joint.radius` or `radius`, e.g. a swept coordinate of a sweep store) wins.
    """
    params = json.loads(ds.attrs.get("parameters") or ds.attrs.get("base_parameters") or "{}")
    out = {"radius": 0.3, "width": 0.035, "color": [1.0, 0.0, 0.0, 1.0], "specular_coefficient": 1.5, "render": True}
    for key in out:
        for name in (f"joint.{key}", key):
            if name in params:
                out[key] = params[name]
            if name in getattr(ds, "variables", {}) and np.ndim(ds[name]) == 0 and key != "color":
                out[key] = ds[name].item()
    out["radius"] = float(out["radius"])
    out["width"] = float(out["width"])
    out["color"] = [float(c) for c in np.ravel(out["color"])]
    out["specular_coefficient"] = float(out["specular_coefficient"])
    out["render"] = bool(out["render"])
    return out


_REQUIRED = ("x", "y", "z", "R")


def wheel_scene(ds, *, forces: bool = True, tile: float | None = None) -> Scene:
    """A Scene of one wheel from a trajectory Dataset (`jaxwheel.storage.netcdf.to_dataset` /
    `load_trajectory`, or one member selected from a sweep store).

    Only samples up to t_end with finite values are used (after an early stop the
    trajectory holds NaN). With `forces`, arrows show the normal force f_n e_n_0
    (green) and the friction force -f_lat e_lat_0 - f_long e_long_0 (blue) at the
    contact point, scaled so the largest f_n is 1.5 radius long.
    """
    missing = [k for k in _REQUIRED if k not in ds.variables]
    if missing:
        raise ValueError(f"not a wheel trajectory: variables {missing} are missing (have {sorted(ds.data_vars)[:12]}...)")
    extra = [d for d in ds["x"].dims if d != "time"]
    if extra:
        raise ValueError(f"the trajectory has extra dimensions {extra} (a sweep?): select one member first, "
                         f"e.g. --select {extra[0]}=0")
    p = wheel_parameters(ds)
    t = np.asarray(ds["time"].values, float)
    r_0 = np.stack([ds[k].values for k in ("x", "y", "z")], -1).astype(float)
    R = np.asarray(ds["R"].values, float)
    ok = _valid_samples(t, r_0, R)
    if "t_end" in ds.variables:
        ok &= t <= float(ds["t_end"].values) + 1e-12
    if ok.sum() < 1:
        raise ValueError("the trajectory has no valid samples to render")
    t, r_0, R = t[ok], r_0[ok], R[ok]
    meshes = wheel_meshes(p["radius"], p["width"], p["color"], p["specular_coefficient"]) if p["render"] else []
    tracks = [np.asarray(ds["r_road_0"].values, float)[ok]] if "r_road_0" in ds.variables else []
    arrows = []
    if forces and all(k in ds.variables for k in ("f_n", "e_n_0", "f_lat", "e_lat_0", "f_long", "e_long_0", "r_road_0")):
        f_n = np.asarray(ds["f_n"].values, float)[ok]
        scale = 1.5 * p["radius"] / max(float(np.nanmax(np.abs(f_n), initial=0.0)), 1e-12)
        origin = tracks[0]
        normal = f_n[:, None] * ds["e_n_0"].values[ok]
        friction = -(np.asarray(ds["f_lat"].values)[ok, None] * ds["e_lat_0"].values[ok]
                     + np.asarray(ds["f_long"].values)[ok, None] * ds["e_long_0"].values[ok])
        # a sample with a finite pose but no force (not expected) draws no arrow rather than NaN
        arrows = [Arrow(origin, np.nan_to_num(scale * normal), NORMAL_FORCE_COLOR, "f_n"),
                  Arrow(origin, np.nan_to_num(scale * friction), FRICTION_FORCE_COLOR, "friction")]
    status = int(ds["status"].values) if "status" in ds.variables else 0
    return Scene(t, [RigidBody(meshes, t, r_0, R, name="wheel")], tracks, arrows,
                 tile=tile if tile is not None else max(2 * p["radius"], 0.1), length_scale=p["radius"],
                 title=ds.attrs.get("status_message", ""),
                 ended_early=ds.attrs.get("status_message", f"status {status}") if status != 0 else "")


def combine_scenes(*scenes: Scene) -> Scene:
    """One scene holding the bodies, tracks and arrows of several (several wheels,
    e.g. the members of a sweep side by side, or a vehicle's wheels plus a chassis
    body). They must share the sample times; the follow camera looks at their mean."""
    if not scenes:
        raise ValueError("combine_scenes: no scenes")
    first = scenes[0]
    for sc in scenes[1:]:
        if sc.times.shape != first.times.shape or not np.allclose(sc.times, first.times):
            raise ValueError("combine_scenes: the scenes have different sample times (resample them first)")
    return dataclasses.replace(
        first,
        bodies=[b for sc in scenes for b in sc.bodies],
        tracks=[t for sc in scenes for t in sc.tracks],
        arrows=[a for sc in scenes for a in sc.arrows],
        length_scale=max(sc.length_scale for sc in scenes),
        ended_early="; ".join(sc.ended_early for sc in scenes if sc.ended_early),
    )


# ----------------------------------------------------------------------------- camera


@dataclasses.dataclass(frozen=True)
class Camera:
    """A pinhole camera: `eye` looks at `target`, vertical field of view `fov_y` [deg],
    image `width` x `height` pixels. Pixel (row i, column j) covers
    [j, j+1) x [i, i+1) of the image plane; rows grow downward."""

    eye: np.ndarray
    target: np.ndarray
    width: int = 640
    height: int = 480
    fov_y: float = 40.0
    up: tuple[float, float, float] = (0.0, 1.0, 0.0)

    def basis(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(right, up, forward) unit vectors in the world."""
        f = np.asarray(self.target, float) - np.asarray(self.eye, float)
        f = f / np.linalg.norm(f)
        r = np.cross(f, self.up)
        r = r / np.linalg.norm(r)
        return r, np.cross(r, f), f

    @property
    def focal(self) -> float:
        return 0.5 * self.height / math.tan(math.radians(self.fov_y) / 2)

    def to_view(self, points: np.ndarray) -> np.ndarray:
        """World points (..., 3) -> camera coordinates (right, up, depth)."""
        r, u, f = self.basis()
        d = np.asarray(points, float) - np.asarray(self.eye, float)
        return np.stack([d @ r, d @ u, d @ f], -1)

    def project(self, points: np.ndarray) -> np.ndarray:
        """World points (..., 3) -> (column, row, depth): continuous pixel coordinates
        (the pixel is (int(row), int(column))) and the depth along the view axis [m]."""
        v = self.to_view(points)
        z = v[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            col = 0.5 * self.width + self.focal * v[..., 0] / z
            row = 0.5 * self.height - self.focal * v[..., 1] / z
        return np.stack([col, row, z], -1)


def follow_camera(scene: Scene, t: float, *, size: tuple[int, int] = (640, 480), azimuth: float = 35.0,
                  elevation: float = 20.0, distance: float | None = None, fov_y: float = 40.0) -> Camera:
    """A camera at a fixed offset from the bodies' centre at time t: it follows the wheel.

    `azimuth` [deg] turns the view from the world +z side (looking at the wheel's
    initial axis) toward +x; `elevation` [deg] above the ground; `distance`
    defaults to 7 body sizes (radius).
    """
    c = scene.centre(t)
    d = distance if distance is not None else 7.0 * scene.length_scale
    az, el = math.radians(azimuth), math.radians(elevation)
    offset = d * np.array([math.sin(az) * math.cos(el), math.sin(el), math.cos(az) * math.cos(el)])
    return Camera(c + offset, c, width=size[0], height=size[1], fov_y=fov_y)


def heading(scene: Scene, t: float, *, window: float = 0.1) -> np.ndarray:
    """The horizontal direction the chase camera looks along at time t: the velocity
    of the bodies' centre (a central difference over `window` [s]) plus half a metre per
    second along the first body's x axis (a car's chassis points forward), so a car
    spinning out is seen along its path, and a car at rest from behind."""
    a, b = max(scene.t0, t - window / 2), min(scene.t1, t + window / 2)
    v = (scene.centre(b) - scene.centre(a)) / (b - a) if b > a else np.zeros(3)
    x_body = scene.bodies[0].pose(t)[1][0] if scene.bodies else np.array([1.0, 0.0, 0.0])
    d = v + 0.5 * x_body
    d[1] = 0.0
    n = np.linalg.norm(d)
    return d / n if n > 1e-9 else np.array([1.0, 0.0, 0.0])


def chase_camera(scene: Scene, t: float, *, size: tuple[int, int] = (640, 480), azimuth: float = 30.0,
                 elevation: float = 18.0, distance: float | None = None, fov_y: float = 40.0) -> Camera:
    """A camera behind the bodies along their `heading`, turned by `azimuth` [deg] toward
    their right (+z of a car) and `elevation` [deg] above the ground; `distance`
    defaults to 7 body sizes (`Scene.length_scale`)."""
    c = scene.centre(t)
    d = distance if distance is not None else 7.0 * scene.length_scale
    h = heading(scene, t)
    right = np.cross(h, [0.0, 1.0, 0.0])
    az, el = math.radians(azimuth), math.radians(elevation)
    back = -math.cos(az) * h + math.sin(az) * right
    offset = d * (math.cos(el) * back + math.sin(el) * np.array([0.0, 1.0, 0.0]))
    return Camera(c + offset, c, width=size[0], height=size[1], fov_y=fov_y)


def fixed_camera(scene: Scene, *, size: tuple[int, int] = (640, 480), azimuth: float = 35.0,
                 elevation: float = 35.0, fov_y: float = 40.0) -> Camera:
    """One camera for the whole animation: it looks at the middle of the bodies' path
    from `azimuth` (as in `follow_camera`) and `elevation` [deg], far enough to see all of it."""
    cs = np.array([scene.centre(float(t)) for t in scene.times])
    lo, hi = cs.min(0), cs.max(0)
    c = 0.5 * (lo + hi)
    half = 0.5 * float(np.linalg.norm(hi - lo)) + 1.5 * scene.length_scale
    tan_half = math.tan(math.radians(fov_y) / 2) * min(1.0, size[0] / size[1])  # the narrower of the two fields
    d = max(half / tan_half, 7.0 * scene.length_scale)
    az, el = math.radians(azimuth), math.radians(elevation)
    offset = d * np.array([math.sin(az) * math.cos(el), math.sin(el), math.cos(az) * math.cos(el)])
    return Camera(c + offset, c, width=size[0], height=size[1], fov_y=fov_y)


CAMERAS = ("chase", "follow", "fixed")
"""Camera kinds: `chase` (behind, along the path), `follow` (a fixed world direction,
moving with the bodies), `fixed` (one camera seeing the whole path)."""


def camera_kind(kind: str, scene: Scene, size: tuple[int, int]) -> Callable[[Scene, float], Camera]:
    """`(scene, t) -> Camera` for a kind in CAMERAS."""
    if kind == "chase":
        return lambda sc, t: chase_camera(sc, t, size=size)
    if kind == "follow":
        return lambda sc, t: follow_camera(sc, t, size=size)
    if kind == "fixed":
        cam = fixed_camera(scene, size=size)
        return lambda sc, t: cam
    raise ValueError(f"camera {kind!r}: must be one of {', '.join(CAMERAS)}")


# ----------------------------------------------------------------------------- rasteriser


def _shade(color: np.ndarray, normals: np.ndarray, view_dirs: np.ndarray, specular: float) -> np.ndarray:
    """Flat Blinn-Phong: ambient + diffuse from LIGHT_DIR + white highlight of
    strength 0.25 * specular (the spec's specular_coefficient)."""
    lam = np.clip(normals @ LIGHT_DIR, 0.0, 1.0)
    h = LIGHT_DIR - view_dirs
    h = h / np.linalg.norm(h, axis=-1, keepdims=True)
    spec = 0.25 * specular * np.clip(np.sum(normals * h, -1), 0.0, 1.0) ** 24
    rgb = color[None, :] * (0.45 + 0.55 * lam[:, None]) + spec[:, None]
    return np.clip(rgb, 0.0, 1.0)


def _raster_triangles(img: np.ndarray, zbuf: np.ndarray, tri: np.ndarray, colors: np.ndarray) -> None:
    """Fill triangles tri (n, 3, 3) of (column, row, depth) into img/zbuf (z-test,
    pixel centres sampled, depth interpolated as 1/z)."""
    H, W = zbuf.shape
    for (p0, p1, p2), c in zip(tri, colors):
        x0 = max(int(math.floor(min(p0[0], p1[0], p2[0]))), 0)
        x1 = min(int(math.ceil(max(p0[0], p1[0], p2[0]))), W)
        y0 = max(int(math.floor(min(p0[1], p1[1], p2[1]))), 0)
        y1 = min(int(math.ceil(max(p0[1], p1[1], p2[1]))), H)
        if x0 >= x1 or y0 >= y1:
            continue
        area = (p1[0] - p0[0]) * (p2[1] - p0[1]) - (p1[1] - p0[1]) * (p2[0] - p0[0])
        if abs(area) < 1e-12:
            continue
        xs = np.arange(x0, x1) + 0.5
        ys = (np.arange(y0, y1) + 0.5)[:, None]
        w0 = ((p1[0] - xs) * (p2[1] - ys) - (p1[1] - ys) * (p2[0] - xs)) / area
        w1 = ((p2[0] - xs) * (p0[1] - ys) - (p2[1] - ys) * (p0[0] - xs)) / area
        w2 = 1.0 - w0 - w1
        inside = (w0 >= 0) & (w1 >= 0) & (w2 >= 0)
        if not inside.any():
            continue
        z = 1.0 / (w0 / p0[2] + w1 / p1[2] + w2 / p2[2])
        zb = zbuf[y0:y1, x0:x1]
        m = inside & (z < zb)
        zb[m] = z[m]
        img[y0:y1, x0:x1][m] = c


def _ground(cam: Camera, scene: Scene, H: int, W: int, t: float) -> tuple[np.ndarray, np.ndarray]:
    """Ray-cast the checkerboard ground plane at time t (`Scene.ground_plane`), painted
    by `Ground.paint`; sky above the horizon. Returns the image and the depth of each pixel."""
    r, u, f = (b.astype(np.float32) for b in cam.basis())
    cols = ((np.arange(W) + 0.5 - 0.5 * W) / cam.focal).astype(np.float32)[None, :]
    rows = ((0.5 * H - (np.arange(H) + 0.5)) / cam.focal).astype(np.float32)[:, None]
    eye = np.asarray(cam.eye, float)
    p0, n = scene.ground_plane(t)
    # the ray through a pixel is eye + s (f + rows u + cols r): forward component 1, so s is the depth
    dn = np.float32(f @ n) + rows * np.float32(u @ n) + cols * np.float32(r @ n)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.float32((p0 - eye) @ n) / dn
    hit = (dn < 0) & (s > 0)
    s = np.where(hit, s, np.float32(np.inf))
    sh = np.where(hit, s, np.float32(0))  # whole-image arrays: cheaper than gathering the hit pixels
    x = np.float32(eye[0]) + sh * (f[0] + rows * u[0] + cols * r[0])
    z = np.float32(eye[2]) + sh * (f[2] + rows * u[2] + cols * r[2])
    inv = np.float32(1 / scene.tile)
    checker = ((np.floor(x * inv) + np.floor(z * inv)) % 2).astype(np.intp)
    rgb = np.stack(GROUND_COLORS).astype(np.float32)[checker]
    if scene.ground is not None and scene.ground.paint is not None:
        rgb = np.asarray(scene.ground.paint(x.ravel(), z.ravel(), t, rgb.reshape(-1, 3)), np.float32).reshape(H, W, 3)
    # fade the far ground into the sky so the checkerboard does not alias there (beyond what the camera looks at)
    near = max(12 * scene.tile, 1.2 * float(np.linalg.norm(np.asarray(cam.target, float) - eye)))
    fog = np.clip((s - near) / (60 * scene.tile), 0, 1)[..., None]  # 1 above the horizon (s = inf)
    img = rgb + fog * (SKY_COLOR.astype(np.float32) - rgb)
    return img, s


def _polyline_px(cam: Camera, pts: np.ndarray, near: float) -> list[tuple[float, float]]:
    p = cam.project(pts)
    keep = p[:, 2] > near
    return [(float(a), float(b)) for a, b in p[keep, :2]]


def render_frame(scene: Scene, t: float, camera: Camera | None = None, *, size: tuple[int, int] = (640, 480),
                 forces: bool = True, label: str | None = None, near: float = 0.05,
                 supersample: int = 1) -> np.ndarray:
    """One frame at time t as an (height, width, 3) uint8 array.

    **Arguments:**

    - `scene`: from `wheel_scene`.
    - `t`: time [s], clipped to the scene's samples.
    - `camera`: default `follow_camera(scene, t, size=size)`.
    - `forces`: draw the scene's force arrows.
    - `label`: text in the top-left corner (default `t = ... s`).
    - `supersample`: anti-aliasing factor (2 renders 4x the pixels and averages).
    """
    from PIL import Image, ImageDraw

    t = float(np.clip(t, scene.t0, scene.t1))
    cam = camera if camera is not None else follow_camera(scene, t, size=size)
    if supersample > 1:  # render s times larger with the same view, then average s x s blocks
        s = int(supersample)
        big = dataclasses.replace(cam, width=cam.width * s, height=cam.height * s)
        frame = render_frame(scene, t, big, forces=forces, label=label, near=near).astype(np.float32)
        frame = frame.reshape(cam.height, s, cam.width, s, 3).mean(axis=(1, 3))
        return (frame + 0.5).astype(np.uint8)
    W, H = cam.width, cam.height
    ground, zbuf = _ground(cam, scene, H, W, t)
    img = Image.fromarray((ground * 255).astype(np.uint8))
    draw = ImageDraw.Draw(img)
    lw = max(1, round(H / 240))
    for track in scene.tracks:  # the track lies on the ground: drawn before the bodies, which occlude it
        upto = track[: np.searchsorted(scene.times, t, side="right")]
        line = _polyline_px(cam, upto, near)
        if len(line) >= 2:
            draw.line(line, fill=TRACK_COLOR, width=lw, joint="curve")
    rgb = np.asarray(img, dtype=np.float64) / 255.0
    r_cam, u_cam, f_cam = cam.basis()
    for body in scene.bodies:
        for mesh in body.meshes:
            v = body.world_vertices(mesh, t)
            tri_w = v[mesh.faces]
            n = np.cross(tri_w[:, 1] - tri_w[:, 0], tri_w[:, 2] - tri_w[:, 0])
            n = n / np.linalg.norm(n, axis=-1, keepdims=True)
            cen = tri_w.mean(1)
            view = cen - np.asarray(cam.eye)
            view = view / np.linalg.norm(view, axis=-1, keepdims=True)
            front = np.sum(n * view, -1) < 0  # back faces of a closed mesh are hidden anyway
            proj = cam.project(v)[mesh.faces]
            front &= np.all(proj[..., 2] > near, axis=1)
            if not front.any():
                continue
            cols = _shade(np.asarray(mesh.color), n[front], view[front], mesh.specular)
            _raster_triangles(rgb, zbuf, proj[front], cols)
    img = Image.fromarray((rgb * 255 + 0.5).astype(np.uint8))
    draw = ImageDraw.Draw(img)
    if forces and scene.arrows:
        for arrow in scene.arrows:
            o, vec = _interp(scene.times, arrow.origin, t), _interp(scene.times, arrow.vector, t)
            _draw_arrow(draw, cam, o, o + vec, arrow.color, 2 * lw, near)
    font = _font(max(10, H // 26))
    text = label if label is not None else frame_label(scene, t)
    draw.text((8, 6), text, fill=(0, 0, 0), font=font)
    if forces and scene.arrows:
        step = H // 26 + 4
        legend = list({(a.label, a.color): a for a in scene.arrows}.values())  # one entry per kind of arrow
        y = H - 8 - len(legend) * step
        for arrow in legend:
            draw.line([(8, y + step // 2), (8 + 2 * step, y + step // 2)], fill=arrow.color, width=2 * lw)
            draw.text((12 + 2 * step, y), arrow.label, fill=arrow.color, font=font)
            y += step
    return np.asarray(img)


def _font(size: int):
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1 has one bitmap size only
        return ImageFont.load_default()


def _draw_arrow(draw, cam: Camera, a: np.ndarray, b: np.ndarray, color, width: int, near: float) -> None:
    pa, pb = cam.project(np.stack([a, b]))
    if pa[2] <= near or pb[2] <= near:
        return
    d = pb[:2] - pa[:2]
    L = float(np.hypot(*d))
    if L < 2:
        return
    draw.line([tuple(pa[:2]), tuple(pb[:2])], fill=color, width=width)
    e = d / L
    n = np.array([-e[1], e[0]])
    head = min(0.3 * L, 6.0 * width)
    tip = pb[:2]
    draw.polygon([tuple(tip), tuple(tip - head * e + 0.5 * head * n), tuple(tip - head * e - 0.5 * head * n)], fill=color)


# ----------------------------------------------------------------------------- animation


def frame_label(scene: Scene, t: float, speed: float = 1.0) -> str:
    """The time label: `t = ... s`, the playback speed unless real time, and on the
    last frame of a trajectory that stopped early, why (its status)."""
    text = f"t = {t:6.3f} s" + (f"   x{speed:g}" if speed != 1 else "")
    if scene.ended_early and t >= scene.t1 - 1e-9:
        text += f"   stopped: {scene.ended_early}"
    return text


def frame_times(t0: float, t1: float, fps: float = 30.0, speed: float = 1.0) -> np.ndarray:
    """Simulation times of the frames: playback at `speed` times real time,
    `fps` frames per second of video, from t0 through t1 (last frame <= t1)."""
    if fps <= 0 or speed <= 0:
        raise ValueError(f"fps = {fps} and speed = {speed} must be > 0")
    n = int(math.floor((t1 - t0) * fps / speed + 1e-9)) + 1
    return t0 + np.arange(n) * (speed / fps)


def render_frames(scene: Scene, times: Sequence[float], *, size: tuple[int, int] = (640, 480),
                  forces: bool = True, camera: Callable[[Scene, float], Camera] | None = None,
                  speed: float | None = None, supersample: int = 1) -> Iterator[np.ndarray]:
    """Frames at the given times (a generator of (height, width, 3) uint8 arrays)."""
    for t in times:
        cam = camera(scene, t) if camera is not None else follow_camera(scene, t, size=size)
        label = frame_label(scene, t, 1.0 if speed is None else speed)
        yield render_frame(scene, t, cam, forces=forces, label=label, supersample=supersample)


def gif_delays(n: int, fps: float) -> list[int]:
    """Frame delays [cs] of an n-frame GIF at `fps`: whole centiseconds (the format's unit)
    that alternate so frame k ends at round(100 (k + 1) / fps) cs, so the total stays
    within half a centisecond of n / fps s (30 fps: 3, 3, 4, 3, 3, 4, ...)."""
    ends = np.round(100.0 * np.arange(1, n + 1) / fps).astype(int)
    return np.diff(ends, prepend=0).clip(min=1).tolist()  # a zero delay would mean "as fast as possible"


def _ffmpeg_command(path: Path, size: tuple[int, int], fps: float) -> list[str]:
    from fractions import Fraction

    import imageio_ffmpeg

    rate = Fraction(fps).limit_denominator(1001)
    return [imageio_ffmpeg.get_ffmpeg_exe(), "-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgb24",
            "-s", f"{size[0]}x{size[1]}", "-r", str(rate), "-i", "-", "-an", "-c:v", "libx264",
            "-pix_fmt", "yuv420p", "-preset", "veryfast", "-crf", "18", "-r", str(rate), str(path)]


def _write_mp4(frames, path: Path, tmp: Path, fps: float) -> int:
    n, proc, log = 0, None, None
    try:
        for frame in frames:
            frame = np.ascontiguousarray(frame, dtype=np.uint8)
            if proc is None:
                if frame.shape[0] % 2 or frame.shape[1] % 2:
                    raise ValueError(f"{path}: H.264 needs an even frame size, got {frame.shape[1]}x{frame.shape[0]}")
                size = (frame.shape[1], frame.shape[0])
                log = tempfile.TemporaryFile()
                # process_group=0: ffmpeg gets its own process group (Ctrl-C reaches only us, and we stop it)
                # without a preexec_fn, so no Python code runs between fork and exec (see the module docstring)
                proc = subprocess.Popen(_ffmpeg_command(tmp, size, fps), stdin=subprocess.PIPE,
                                        stdout=subprocess.DEVNULL, stderr=log, process_group=0)
            elif (frame.shape[1], frame.shape[0]) != size:
                raise ValueError(f"{path}: frame {n} is {frame.shape[1]}x{frame.shape[0]}, the first was {size[0]}x{size[1]}")
            proc.stdin.write(frame.tobytes())
            n += 1
        if proc is not None:
            proc.stdin.close()
            if proc.wait() != 0:
                log.seek(0)
                raise ValueError(f"{path}: ffmpeg failed: {log.read().decode(errors='replace').strip()}")
    except BaseException:
        if proc is not None and proc.poll() is None:
            proc.kill()
            proc.wait()
        raise
    finally:
        if log is not None:
            log.close()
    return n


def _write_gif(frames, tmp: Path, fps: float) -> int:
    from PIL import Image

    # GIF frames are palette images: one byte per pixel held until the file is written
    images = [Image.fromarray(np.asarray(f, np.uint8)).convert("P", palette=Image.Palette.ADAPTIVE) for f in frames]
    if images:
        images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:], loop=0,
                       duration=[10 * d for d in gif_delays(len(images), fps)])  # Pillow takes ms
    return len(images)


def write_video(frames, path: str | Path, fps: float = 30.0) -> Path:
    """Write frames to .mp4 (H.264 through the ffmpeg binary of imageio-ffmpeg) or .gif (Pillow).

    Returns the path; the file is written under a temporary name and renamed, and a
    failed or interrupted write leaves no file behind.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".mp4", ".gif"):
        raise ValueError(f"{path}: video format must be .mp4 or .gif")
    try:
        import PIL  # noqa: F401

        if suffix == ".mp4":
            import imageio_ffmpeg  # noqa: F401
    except ImportError:
        raise ImportError("video output needs Pillow and imageio-ffmpeg: pip install 'jaxwheel[viz]'") from None
    if not fps > 0:
        raise ValueError(f"fps = {fps}: must be > 0")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.stem + ".partial" + path.suffix)
    try:
        n = _write_mp4(frames, path, tmp, fps) if suffix == ".mp4" else _write_gif(frames, tmp, fps)
        if n == 0:
            raise ValueError(f"{path}: no frames to write")
        tmp.replace(path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def scene_of(ds, *, forces: bool = True) -> Scene:
    """The Scene of a trajectory Dataset: a vehicle's (`vehicle_render.vehicle_scene`, a car or a
    quarter car) or a wheel's (`wheel_scene`)."""
    from . import vehicle_render

    if vehicle_render.is_vehicle(ds):
        return vehicle_render.vehicle_scene(ds, forces=forces)
    if "x" not in ds.variables and "r" not in ds.variables:
        raise ValueError(f"not a wheel trajectory (x, y, z, R) nor a vehicle trajectory (r, R, r_0 per wheel): "
                         f"it has {sorted(map(str, ds.data_vars))[:12]}; a sweep store holds trajectories only "
                         f"for the variables its [outputs] trajectories names")
    return wheel_scene(ds, forces=forces)


def render_animation(ds_or_scene, path: str | Path, *, fps: float = 30.0, speed: float = 1.0,
                     size: tuple[int, int] = (640, 480), forces: bool = True,
                     t_range: tuple[float | None, float | None] = (None, None),
                     camera: str | Callable[[Scene, float], Camera] | None = None, supersample: int = 1,
                     progress: bool = False) -> Path:
    """Animate a trajectory to `path` (.mp4 or .gif; .png writes the first frame).

    **Arguments:**

    - `ds_or_scene`: a trajectory Dataset (a wheel's or a vehicle's) or a `Scene`.
    - `fps`: video frames per second; `speed`: simulated seconds per real second
      (1 = real time, 0.25 = slow motion).
    - `size`: (width, height) in pixels.
    - `forces`: draw the contact-force arrows.
    - `t_range`: (start, stop) simulation times, None for the trajectory's ends.
    - `camera`: a kind in `CAMERAS` or `(scene, t) -> Camera`; default: `chase` for a
      vehicle, `follow` for a wheel.
    - `supersample`: anti-aliasing factor (2: four times the work per frame).
    - `progress`: a progress bar over the frames on stderr.

    **Returns:** the path written.
    """
    scene = ds_or_scene if isinstance(ds_or_scene, Scene) else scene_of(ds_or_scene, forces=forces)
    t0 = scene.t0 if t_range[0] is None else max(scene.t0, float(t_range[0]))
    t1 = scene.t1 if t_range[1] is None else min(scene.t1, float(t_range[1]))
    if t1 < t0:
        raise ValueError(f"empty time range {t0}..{t1} (the trajectory covers {scene.t0}..{scene.t1} s)")
    times = frame_times(t0, t1, fps, speed)
    if camera is None:
        camera = "chase" if scene.bodies and scene.bodies[0].name == "chassis" else "follow"
    if isinstance(camera, str):
        camera = camera_kind(camera, scene, size)
    path = Path(path)
    if path.suffix.lower() == ".png":
        from PIL import Image

        path.parent.mkdir(parents=True, exist_ok=True)
        frame = render_frame(scene, t0, camera(scene, t0), size=size, forces=forces, supersample=supersample)
        Image.fromarray(frame).save(path)
        return path
    frames = render_frames(scene, times, size=size, forces=forces, camera=camera, speed=speed, supersample=supersample)
    if progress:
        from tqdm import tqdm

        frames = tqdm(frames, total=len(times), desc="rendering", unit="frame", leave=False)
    return write_video(frames, path, fps)

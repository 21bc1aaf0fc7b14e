"""The scene model of the 3D renderer: meshes in body frames, rigid bodies with a pose per sample, the
ground, force arrows, and the `Scene` that holds them (no drawing here; `raster` draws a scene).

The scene is what the spec's `Renderable` draws (spec `tire_shape`, `rim1_shape`, `rim2_shape`):
a tire cylinder centred on frame_a with its axis along frame_a z, length `width`, diameter
`2 radius`, colour `color`, and two thin rim spokes (diameter radius/3) along frame_a x and frame_a
y, colour `RIM_COLOR`, that turn with the wheel (`wheel_meshes`).

A scene is a list of `RigidBody`s, each a list of `Mesh`es in its body frame and a pose per sample,
over a `Ground`: a plane per sample (the road under the bodies) that is ray-cast per pixel and may
be painted by a function of the hit point (the friction zones of a split-mu road, the crests of
bumps). A wheel is one body over y = 0 (`jaxwheel.viz.wheel3d`); a vehicle is its chassis and
wheels over its road (`jaxwheel.viz.vehicle3d`).
"""

import dataclasses
from collections.abc import Callable, Sequence

import numpy as np

RIM_COLOR = (0.8, 0.8, 0.8)
"""Colour of the rim spokes (spec `rim1_shape`, `rim2_shape`)."""
GROUND_COLORS = (np.array([0.78, 0.80, 0.76]), np.array([0.70, 0.72, 0.68]))
"""The two colours of the ground's checkerboard."""
NORMAL_FORCE_COLOR = (0, 140, 0)
FRICTION_FORCE_COLOR = (20, 60, 220)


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


def wheel_meshes(
    radius: float, width: float, color: Sequence[float], specular_coefficient: float = 1.5, *, segments: int = 48
) -> list[Mesh]:
    """The spec's tire_shape, rim1_shape and rim2_shape in frame_a."""
    tire = cylinder_mesh(
        [0, 0, -width / 2],
        [0, 0, 1],
        width,
        2 * radius,
        2 * radius,
        color,
        specular=specular_coefficient,
        segments=segments,
        name="tire",
    )
    rim1 = cylinder_mesh(
        [-radius, 0, 0],
        [1, 0, 0],
        2 * radius,
        radius / 3,
        radius / 3,
        RIM_COLOR,
        specular=specular_coefficient,
        segments=12,
        name="rim1",
    )
    rim2 = cylinder_mesh(
        [0, -radius, 0],
        [0, 1, 0],
        2 * radius,
        radius / 3,
        radius / 3,
        RIM_COLOR,
        specular=specular_coefficient,
        segments=12,
        name="rim2",
    )
    return [tire, rim1, rim2]


# ----------------------------------------------------------------------------- bodies and scene


def valid_samples(times: np.ndarray, *arrays: np.ndarray) -> np.ndarray:
    """The samples at which the time and every array (leading axis: time) are finite."""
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
        r, R = interpolate(self.times, self.r_0, t), interpolate(self.times, self.R, t)
        return r, _orthonormalize(R)

    def world_vertices(self, mesh: Mesh, t: float) -> np.ndarray:
        r, R = self.pose(t)
        return r + mesh.vertices @ R  # (R.T @ p).T == p.T @ R


def interpolate(times: np.ndarray, values: np.ndarray, t: float) -> np.ndarray:
    """`values` (leading axis: `times`) at time t, linear between samples, held beyond the ends."""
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
        n = interpolate(self.times, self.ground.normal, t)
        return interpolate(self.times, self.ground.point, t), n / np.linalg.norm(n)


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

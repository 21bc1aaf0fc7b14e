"""Cameras of the 3D renderer: a pinhole `Camera`, and the cameras that follow a scene (`follow_camera`,
`chase_camera`) or see all of it (`fixed_camera`); `camera_kind` picks one by name (`CAMERAS`)."""

import dataclasses
import math
from collections.abc import Callable

import numpy as np

from .scene import Scene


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


def follow_camera(
    scene: Scene,
    t: float,
    *,
    size: tuple[int, int] = (640, 480),
    azimuth: float = 35.0,
    elevation: float = 20.0,
    distance: float | None = None,
    fov_y: float = 40.0,
) -> Camera:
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


def chase_camera(
    scene: Scene,
    t: float,
    *,
    size: tuple[int, int] = (640, 480),
    azimuth: float = 30.0,
    elevation: float = 18.0,
    distance: float | None = None,
    fov_y: float = 40.0,
) -> Camera:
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


def fixed_camera(
    scene: Scene,
    *,
    size: tuple[int, int] = (640, 480),
    azimuth: float = 35.0,
    elevation: float = 35.0,
    fov_y: float = 40.0,
) -> Camera:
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

"""The rasteriser of the 3D renderer: one frame of a scene as an image (`render_frame`).

Everything is drawn by a pinhole `Camera` (`jaxwheel.viz.camera`) and a NumPy z-buffer rasteriser
(flat-shaded triangles, the ground ray-cast per pixel), so a frame is a pure function of the scene
and the camera: tests project a body point with the same `Camera.project` and look at the pixel.
Text (the time label, the legend), the contact tracks and the arrows go through Pillow. Nothing
here imports matplotlib or JAX.
"""

import dataclasses
import math

import numpy as np

from .camera import Camera, follow_camera
from .scene import GROUND_COLORS, Scene, interpolate

SKY_COLOR = np.array([0.93, 0.95, 0.98])
TRACK_COLOR = (40, 40, 40)
LIGHT_DIR = np.array([0.35, 0.85, 0.40]) / np.linalg.norm([0.35, 0.85, 0.40])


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


def render_frame(
    scene: Scene,
    t: float,
    camera: Camera | None = None,
    *,
    size: tuple[int, int] = (640, 480),
    forces: bool = True,
    label: str | None = None,
    near: float = 0.05,
    supersample: int = 1,
) -> np.ndarray:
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
            o, vec = interpolate(scene.times, arrow.origin, t), interpolate(scene.times, arrow.vector, t)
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
    draw.polygon(
        [tuple(tip), tuple(tip - head * e + 0.5 * head * n), tuple(tip - head * e - 0.5 * head * n)], fill=color
    )


def frame_label(scene: Scene, t: float, speed: float = 1.0) -> str:
    """The time label: `t = ... s`, the playback speed unless real time, and on the
    last frame of a trajectory that stopped early, why (its status)."""
    text = f"t = {t:6.3f} s" + (f"   x{speed:g}" if speed != 1 else "")
    if scene.ended_early and t >= scene.t1 - 1e-9:
        text += f"   stopped: {scene.ended_early}"
    return text

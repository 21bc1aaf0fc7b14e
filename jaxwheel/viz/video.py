"""Animations of the 3D renderer: the frames of a scene over time, written to .mp4 or .gif
(`write_video`), and `render_animation`, which does both for a trajectory Dataset or a Scene.

Videos go through imageio's ffmpeg binary (`.mp4`, shipped in the imageio-ffmpeg wheel) or Pillow
(`.gif`), without a Python-level fork: ffmpeg is started with `subprocess.Popen(...,
process_group=0)`, which forks and execs in C without running Python's at-fork handlers
(imageio-ffmpeg's writer passes `preexec_fn=os.setpgrp`, whose Python-level fork trips JAX's
"os.fork() was called" warning when JAX is loaded). GIF frame delays are whole centiseconds; they
alternate so their sum follows the frame rate (30 fps: 3, 3, 4 cs).
"""

import math
import subprocess
import tempfile
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

import numpy as np

from .camera import Camera, camera_kind, follow_camera
from .raster import frame_label, render_frame
from .scene import Scene
from .vehicle3d import scene_of


def frame_times(t0: float, t1: float, fps: float = 30.0, speed: float = 1.0) -> np.ndarray:
    """Simulation times of the frames: playback at `speed` times real time,
    `fps` frames per second of video, from t0 through t1 (last frame <= t1)."""
    if fps <= 0 or speed <= 0:
        raise ValueError(f"fps = {fps} and speed = {speed} must be > 0")
    n = int(math.floor((t1 - t0) * fps / speed + 1e-9)) + 1
    return t0 + np.arange(n) * (speed / fps)


def render_frames(
    scene: Scene,
    times: Sequence[float],
    *,
    size: tuple[int, int] = (640, 480),
    forces: bool = True,
    camera: Callable[[Scene, float], Camera] | None = None,
    speed: float | None = None,
    supersample: int = 1,
) -> Iterator[np.ndarray]:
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
    return [
        imageio_ffmpeg.get_ffmpeg_exe(),
        "-y",
        "-loglevel",
        "error",
        "-f",
        "rawvideo",
        "-pix_fmt",
        "rgb24",
        "-s",
        f"{size[0]}x{size[1]}",
        "-r",
        str(rate),
        "-i",
        "-",
        "-an",
        "-c:v",
        "libx264",
        "-pix_fmt",
        "yuv420p",
        "-preset",
        "veryfast",
        "-crf",
        "18",
        "-r",
        str(rate),
        str(path),
    ]


def _write_mp4(frames, path: Path, tmp: Path, fps: float) -> int:
    n = 0
    proc: subprocess.Popen | None = None
    log = None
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
                proc = subprocess.Popen(
                    _ffmpeg_command(tmp, size, fps),
                    stdin=subprocess.PIPE,
                    stdout=subprocess.DEVNULL,
                    stderr=log,
                    process_group=0,
                )
            elif (frame.shape[1], frame.shape[0]) != size:
                raise ValueError(
                    f"{path}: frame {n} is {frame.shape[1]}x{frame.shape[0]}, the first was {size[0]}x{size[1]}"
                )
            proc.stdin.write(frame.tobytes())  # type: ignore[union-attr]  # stdin=PIPE
            n += 1
        if proc is not None:
            proc.stdin.close()  # type: ignore[union-attr]  # stdin=PIPE
            if proc.wait() != 0:
                assert log is not None  # opened with proc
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
        images[0].save(
            tmp,
            format="GIF",
            save_all=True,
            append_images=images[1:],
            loop=0,
            duration=[10 * d for d in gif_delays(len(images), fps)],
        )  # Pillow takes ms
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


def render_animation(
    ds_or_scene,
    path: str | Path,
    *,
    fps: float = 30.0,
    speed: float = 1.0,
    size: tuple[int, int] = (640, 480),
    forces: bool = True,
    t_range: tuple[float | None, float | None] = (None, None),
    camera: str | Callable[[Scene, float], Camera] | None = None,
    supersample: int = 1,
    progress: bool = False,
) -> Path:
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

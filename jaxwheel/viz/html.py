"""A self-contained interactive 3D view of a trajectory: one HTML file.

The page carries the scene as JSON (meshes in the body frame, the pose r_0, R of
every body at every valid sample, the contact track and the force arrows) and a
few hundred lines of inline JavaScript that draw it on a <canvas> with the same
follow camera as `jaxwheel.viz.camera` (flat-shaded faces, painter's algorithm):
a time slider, play/pause at a chosen speed, force arrows on/off, drag to orbit,
scroll to zoom. Nothing is fetched: it opens from disk without a server.
"""

import json
from pathlib import Path

import numpy as np

from .scene import Scene, subdivide
from .vehicle3d import scene_of

DATA_ID = "jaxwheel-data"


def scene_json(scene: Scene, *, max_edge: float | None = None) -> dict:
    """The scene as plain lists (what the page embeds); meshes subdivided to
    triangles no longer than `max_edge` (default radius/4) for the page's painter's algorithm."""
    max_edge = max_edge if max_edge is not None else 0.25 * scene.length_scale

    def lst(a):
        return np.asarray(a, float).tolist()

    return {
        "times": lst(scene.times),
        "bodies": [
            {
                "name": b.name,
                "r_0": lst(b.r_0),
                "R": lst(b.R.reshape(len(b.times), 9)),
                "meshes": [
                    {
                        "name": m.name,
                        "vertices": lst(m.vertices),
                        "faces": np.asarray(m.faces).tolist(),
                        "color": list(m.color),
                        "specular": m.specular,
                    }
                    for m in (subdivide(m0, max_edge) for m0 in b.meshes)
                ],
            }
            for b in scene.bodies
        ],
        "tracks": [lst(tr) for tr in scene.tracks],
        "arrows": [
            {"label": a.label, "color": list(a.color), "origin": lst(a.origin), "vector": lst(a.vector)}
            for a in scene.arrows
        ],
        "tile": scene.tile,
        "ground_height": scene.ground_height,
        "length_scale": scene.length_scale,
        "title": scene.title,
    }


def write_html(
    ds_or_scene, path: str | Path, *, size: tuple[int, int] = (640, 480), speed: float = 1.0, title: str | None = None
) -> Path:
    """Write the interactive viewer of a trajectory Dataset (or Scene) to `path`.

    **Arguments:**

    - `ds_or_scene`: a trajectory Dataset (a wheel's or a vehicle's) or a `jaxwheel.viz.scene.Scene`.
    - `size`: canvas (width, height) in pixels.
    - `speed`: initial playback speed (simulated seconds per second).
    - `title`: page title (default: the scene's status text).

    **Returns:** the path written.
    """
    scene = ds_or_scene if isinstance(ds_or_scene, Scene) else scene_of(ds_or_scene)
    data = scene_json(scene)
    # "</" inside a <script> element would end it; JSON allows the escaped form.
    blob = json.dumps(data, separators=(",", ":"), allow_nan=False).replace("</", "<\\/")
    page_title = title or f"jaxwheel: {scene.title}" if (title or scene.title) else "jaxwheel"
    html = (
        _PAGE.replace("@TITLE@", _escape(page_title))
        .replace("@W@", str(int(size[0])))
        .replace("@H@", str(int(size[1])))
        .replace("@SPEED@", repr(float(speed)))
        .replace("@DATA_ID@", DATA_ID)
        .replace("@DATA@", blob)
    )
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(html, encoding="utf-8")
    return path


def read_html_data(path: str | Path) -> dict:
    """The scene JSON embedded in a page written by `write_html`."""
    text = Path(path).read_text(encoding="utf-8")
    start = text.index(f'<script type="application/json" id="{DATA_ID}">') + len(
        f'<script type="application/json" id="{DATA_ID}">'
    )
    end = text.index("</script>", start)
    return json.loads(text[start:end].replace("<\\/", "</"))


def _escape(s: str) -> str:
    return s.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


_PAGE = r"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>@TITLE@</title>
<style>
body { font-family: sans-serif; margin: 12px; color: #222; }
#controls { margin-top: 6px; display: flex; gap: 10px; align-items: center; }
#slider { width: 360px; }
canvas { border: 1px solid #bbb; cursor: grab; }
</style>
</head>
<body>
<div>@TITLE@</div>
<canvas id="view" width="@W@" height="@H@"></canvas>
<div id="controls">
  <button id="play">play</button>
  <input id="slider" type="range" min="0" max="0" value="0" step="1">
  <span id="time"></span>
  <label>speed <select id="speed"><option>0.1</option><option>0.25</option><option>0.5</option>
    <option selected>1</option><option>2</option></select></label>
  <label><input id="forces" type="checkbox" checked> forces</label>
</div>
<div style="font-size: 12px; color: #666">drag: orbit, scroll: zoom, keys: left/right step</div>
<script type="application/json" id="@DATA_ID@">@DATA@</script>
<script>
"use strict";
const D = JSON.parse(document.getElementById("@DATA_ID@").textContent);
const canvas = document.getElementById("view"), ctx = canvas.getContext("2d");
const slider = document.getElementById("slider"), label = document.getElementById("time");
const W = canvas.width, H = canvas.height, N = D.times.length;
const LIGHT = norm([0.35, 0.85, 0.40]);
let az = 35 * Math.PI / 180, el = 20 * Math.PI / 180, dist = 7 * D.length_scale, fov = 40;
let playing = false, simTime = D.times[0], last = null;
slider.max = N - 1;
document.getElementById("speed").value = String(@SPEED@);

function sub(a, b) { return [a[0] - b[0], a[1] - b[1], a[2] - b[2]]; }
function add(a, b) { return [a[0] + b[0], a[1] + b[1], a[2] + b[2]]; }
function scale(a, s) { return [a[0] * s, a[1] * s, a[2] * s]; }
function dot(a, b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
function cross(a, b) { return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]; }
function norm(a) { const n = Math.hypot(a[0], a[1], a[2]); return [a[0] / n, a[1] / n, a[2] / n]; }

function camera(k) {  // the follow camera of jaxwheel.viz.camera.follow_camera
  let c = [0, 0, 0];
  for (const b of D.bodies) c = add(c, scale(b.r_0[k], 1 / D.bodies.length));
  const eye = add(c, scale([Math.sin(az) * Math.cos(el), Math.sin(el), Math.cos(az) * Math.cos(el)], dist));
  const f = norm(sub(c, eye)), r = norm(cross(f, [0, 1, 0])), u = cross(r, f);
  const focal = 0.5 * H / Math.tan(fov * Math.PI / 360);
  return {eye, f, r, u, focal};
}
function project(cam, p) {
  const d = sub(p, cam.eye), z = dot(d, cam.f);
  return [0.5 * W + cam.focal * dot(d, cam.r) / z, 0.5 * H - cam.focal * dot(d, cam.u) / z, z];
}
function rgb(c, s) { return "rgb(" + c.map(v => Math.round(255 * Math.min(1, Math.max(0, v * s[0] + s[1])))).join(",") + ")"; }
function poly(pts, fill) {
  ctx.beginPath(); ctx.moveTo(pts[0][0], pts[0][1]);
  for (let i = 1; i < pts.length; i++) ctx.lineTo(pts[i][0], pts[i][1]);
  ctx.closePath(); ctx.fillStyle = fill; ctx.fill();
}
function arrow(cam, a, b, color) {
  const pa = project(cam, a), pb = project(cam, b);
  if (pa[2] < 0.05 || pb[2] < 0.05) return;
  const dx = pb[0] - pa[0], dy = pb[1] - pa[1], L = Math.hypot(dx, dy);
  if (L < 2) return;
  ctx.strokeStyle = color; ctx.lineWidth = 3; ctx.beginPath(); ctx.moveTo(pa[0], pa[1]); ctx.lineTo(pb[0], pb[1]); ctx.stroke();
  const ex = dx / L, ey = dy / L, h = Math.min(0.3 * L, 14);
  poly([[pb[0], pb[1]], [pb[0] - h * ex - 0.5 * h * ey, pb[1] - h * ey + 0.5 * h * ex],
        [pb[0] - h * ex + 0.5 * h * ey, pb[1] - h * ey - 0.5 * h * ex]], color);
}
function frameIndex(t) {  // last sample at or before t
  let lo = 0, hi = N - 1;
  while (lo < hi) { const m = (lo + hi + 1) >> 1; if (D.times[m] <= t) lo = m; else hi = m - 1; }
  return lo;
}
function draw(k) {
  const cam = camera(k);
  ctx.fillStyle = "rgb(237,242,250)"; ctx.fillRect(0, 0, W, H);
  // ground tiles around the centre (drawn first: everything else is above the ground)
  const T = D.tile, c = D.bodies.length ? D.bodies[0].r_0[k] : [0, 0, 0], n = 14, gy = D.ground_height;
  const i0 = Math.floor(c[0] / T) - n, j0 = Math.floor(c[2] / T) - n;
  const tiles = [];
  for (let i = i0; i < i0 + 2 * n; i++) for (let j = j0; j < j0 + 2 * n; j++) {
    const q = [[i * T, gy, j * T], [(i + 1) * T, gy, j * T], [(i + 1) * T, gy, (j + 1) * T], [i * T, gy, (j + 1) * T]].map(p => project(cam, p));
    if (q.some(p => p[2] < 0.05)) continue;
    tiles.push([q, ((i + j) % 2 + 2) % 2, q.reduce((s, p) => s + p[2], 0)]);
  }
  tiles.sort((a, b) => b[2] - a[2]);
  for (const [q, odd] of tiles) poly(q, odd ? "rgb(179,184,173)" : "rgb(199,204,194)");
  // contact tracks up to this sample
  ctx.strokeStyle = "rgb(40,40,40)"; ctx.lineWidth = 2;
  for (const tr of D.tracks) {
    ctx.beginPath(); let started = false;
    for (let s = 0; s <= k; s++) {
      const p = project(cam, tr[s]);
      if (p[2] < 0.05) { started = false; continue; }
      if (!started) { ctx.moveTo(p[0], p[1]); started = true; } else ctx.lineTo(p[0], p[1]);
    }
    ctx.stroke();
  }
  // bodies: world point = r_0 + R^T p, faces culled, sorted far to near
  const faces = [];
  for (const b of D.bodies) {
    const r = b.r_0[k], R = b.R[k];
    for (const m of b.meshes) {
      const wv = m.vertices.map(p => [r[0] + R[0] * p[0] + R[3] * p[1] + R[6] * p[2],
                                      r[1] + R[1] * p[0] + R[4] * p[1] + R[7] * p[2],
                                      r[2] + R[2] * p[0] + R[5] * p[1] + R[8] * p[2]]);
      const pv = wv.map(p => project(cam, p));
      for (const f of m.faces) {
        const a = wv[f[0]], b2 = wv[f[1]], c2 = wv[f[2]];
        const nrm = norm(cross(sub(b2, a), sub(c2, a)));
        const cen = scale(add(add(a, b2), c2), 1 / 3), view = norm(sub(cen, cam.eye));
        if (dot(nrm, view) >= 0) continue;
        const q = [pv[f[0]], pv[f[1]], pv[f[2]]];
        if (q.some(p => p[2] < 0.05)) continue;
        const lam = Math.max(0, dot(nrm, LIGHT));
        const h = norm(sub(LIGHT, view)), spec = 0.25 * m.specular * Math.pow(Math.max(0, dot(nrm, h)), 24);
        faces.push([q, rgb(m.color, [0.45 + 0.55 * lam, spec]), (q[0][2] + q[1][2] + q[2][2]) / 3]);
      }
    }
  }
  faces.sort((a, b) => b[2] - a[2]);
  for (const [q, col] of faces) { poly(q, col); ctx.strokeStyle = col; ctx.lineWidth = 0.5; ctx.stroke(); }
  if (document.getElementById("forces").checked)
    for (const a of D.arrows) arrow(cam, a.origin[k], add(a.origin[k], a.vector[k]), "rgb(" + a.color.join(",") + ")");
  ctx.fillStyle = "#000"; ctx.font = Math.max(10, Math.floor(H / 26)) + "px sans-serif";
  ctx.fillText("t = " + D.times[k].toFixed(3) + " s", 8, 6 + Math.floor(H / 26));
  label.textContent = "t = " + D.times[k].toFixed(3) + " s of " + D.times[N - 1].toFixed(3) + " s";
}
function show(k) { slider.value = k; draw(k); }
slider.addEventListener("input", () => { simTime = D.times[+slider.value]; draw(+slider.value); });
document.getElementById("forces").addEventListener("change", () => draw(+slider.value));
document.getElementById("play").addEventListener("click", () => {
  playing = !playing; last = null;
  document.getElementById("play").textContent = playing ? "pause" : "play";
  if (playing) { if (+slider.value >= N - 1) simTime = D.times[0]; requestAnimationFrame(tick); }
});
function tick(now) {
  if (!playing) return;
  if (last !== null) simTime += (now - last) / 1000 * parseFloat(document.getElementById("speed").value);
  last = now;
  if (simTime >= D.times[N - 1]) { simTime = D.times[N - 1]; playing = false; document.getElementById("play").textContent = "play"; }
  show(frameIndex(simTime));
  if (playing) requestAnimationFrame(tick);
}
let drag = null;
canvas.addEventListener("mousedown", e => { drag = [e.clientX, e.clientY]; });
window.addEventListener("mouseup", () => { drag = null; });
window.addEventListener("mousemove", e => {
  if (!drag) return;
  az -= (e.clientX - drag[0]) * 0.01; el = Math.min(1.5, Math.max(0.02, el + (e.clientY - drag[1]) * 0.01));
  drag = [e.clientX, e.clientY]; draw(+slider.value);
});
canvas.addEventListener("wheel", e => { e.preventDefault(); dist *= Math.exp(e.deltaY * 0.001); draw(+slider.value); });
window.addEventListener("keydown", e => {
  if (e.key === "ArrowRight") show(Math.min(N - 1, +slider.value + 1));
  if (e.key === "ArrowLeft") show(Math.max(0, +slider.value - 1));
});
show(0);
</script>
</body>
</html>
"""

"""The 3D scene of a vehicle trajectory: chassis, four steered, spinning wheels, the road.

Everything comes from the NetCDF file that `jaxwheel simulate` writes for a vehicle
config (`jaxwheel.storage.netcdf.vehicle_dataset`), read with NumPy only (no JAX):

- the chassis pose: `r`, `R` (chassis to world, columns x forward, y up, z right);
- each wheel's frame_a: centre `r_0`, orientation R Rot_y(steer) Rot_z(spin_angle) (the
  kinematics of `jaxwheel.vehicle.car`: steering about chassis y, spin about the axle, so
  frame_a z is `e_axis_0` and the spokes turn with `spin_angle`);
- the tire radius |delta_0| + pen (the contact geometry), width and colour from the
  config's [tire] table (the spec's defaults otherwise);
- the contact track `r_road_0` of each wheel and its force arrows f_n e_n_0 and the
  friction -f_lat e_lat_0 - f_long e_long_0;
- the road: the plane under the four contacts (mean r_road_0 and e_n_0) per sample,
  painted from the config's [road] table: a split-mu road's zones by their friction
  factor (1: asphalt grey, towards 0: ice blue), bumps darker in the troughs and lighter
  on the crests.

The chassis box spans the wheel mounts (from the wheel centres at the first sample, in
chassis axes) with overhangs of one tire radius and a cabin on top; a quarter car (one
wheel) is a body box above its wheel.

`scene_of` picks a vehicle's scene or a wheel's (`jaxwheel.viz.wheel3d`) for a Dataset.
"""

import json
import math
import tomllib

import numpy as np

from .scene import (
    FRICTION_FORCE_COLOR,
    GROUND_COLORS,
    NORMAL_FORCE_COLOR,
    Arrow,
    Ground,
    RigidBody,
    Scene,
    box_mesh,
    valid_samples,
    wheel_meshes,
)
from .wheel3d import wheel_scene

CHASSIS_COLOR = (0.15, 0.35, 0.80)
"""Colour of the chassis box (blue, apart from the spec's red tires)."""
ICE_COLOR = np.array([0.60, 0.80, 0.97])
"""Ground colour of a friction factor of 0 (a factor of 1 is the asphalt checkerboard)."""
TIRE_DEFAULTS = {"color": [1.0, 0.0, 0.0, 1.0], "specular_coefficient": 1.5, "render": True}
"""The spec's SlipWheelJoint defaults for what the file does not say. The width, which only
affects the drawing, defaults to radius/4 rather than the spec's 0.035 m disc: wide enough to
read as a car tire, narrower than the spokes (diameter radius/3), which stay visible."""
SPLIT_MU_DEFAULTS = {"factor_low": 1.0, "factor_high": 0.3, "boundary": 0.0}
"""`jaxwheel.road.SplitMuRoad`'s defaults (a test holds them equal)."""
BUMP_DEFAULTS = {"amplitude": 0.01, "wavelength": 2.0, "azimuth": 0.0, "phase": 0.0}
"""`jaxwheel.road.BumpRoad`'s defaults (a test holds them equal)."""

_REQUIRED = ("r", "R", "r_0", "steer", "spin_angle", "delta_0", "pen")


def is_vehicle(ds) -> bool:
    """True for a vehicle trajectory (a car or a quarter car): per-wheel variables along `wheel`."""
    return ds.attrs.get("model") == "vehicle" or ("wheel" in ds.dims and "r_0" in ds.variables)


def vehicle_config(ds) -> dict:
    """The config TOML stored in the file's `config` attribute ({} if there is none)."""
    text = ds.attrs.get("config") or ds.attrs.get("base_config") or ""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError:
        return {}


def tire_parameters(ds, config: dict, radius: float) -> dict:
    """radius [m] (given), width [m], color, specular_coefficient, render of the tires."""
    tire = config.get("tire", {}) if isinstance(config.get("tire"), dict) else {}
    params = json.loads(ds.attrs.get("parameters") or "{}")  # a vehicle file has none today; a sweep may
    out = {"radius": radius}
    for key, default in dict(TIRE_DEFAULTS, width=radius / 4).items():
        out[key] = tire.get(key, params.get(f"tire.{key}", default))
    out["width"] = float(out["width"])
    out["color"] = [float(c) for c in np.ravel(out["color"])]
    out["specular_coefficient"] = float(out["specular_coefficient"])
    out["render"] = bool(out["render"])
    return out


def road_paint(road: dict | None):
    """`Ground.paint` for a [road] table: split-mu zones and bump crests (None: the plain checkerboard)."""
    if not isinstance(road, dict):
        return None
    kind = road.get("type")
    if kind == "split_mu":
        base = road.get("base", {"type": "flat"})
        p = {k: float(road.get(k, v)) for k, v in SPLIT_MU_DEFAULTS.items()}
        inner = road_paint(base)

        def split(x, z, t, rgb):
            factor = np.where(z < p["boundary"], p["factor_low"], p["factor_high"])
            mix = np.clip(factor, 0.0, 1.0)[:, None].astype(np.float32)
            # the checker's light/dark contrast kept on the ice as well
            light = rgb / np.float32(GROUND_COLORS[0].mean())
            rgb = mix * rgb + (1 - mix) * np.clip(ICE_COLOR * light, 0, 1)
            return inner(x, z, t, rgb) if inner is not None else rgb

        return split
    if kind == "bumps":
        p = {k: float(road.get(k, v)) for k, v in BUMP_DEFAULTS.items()}
        c, s = math.cos(p["azimuth"]), math.sin(p["azimuth"])

        def bumps(x, z, t, rgb):
            # h / amplitude = sin(2 pi u / wavelength + phase): the troughs darker, the crests lighter
            wave = np.sin(2 * np.pi * (x * c + z * s) / p["wavelength"] + p["phase"])
            return np.clip(rgb * (1 + 0.18 * np.sign(p["amplitude"]) * wave)[:, None], 0, 1)

        return bumps
    return None


def _rot_y(a):
    c, s = np.cos(a), np.sin(a)
    o, i = np.zeros_like(a), np.ones_like(a)
    return np.stack([np.stack([c, o, s], -1), np.stack([o, i, o], -1), np.stack([-s, o, c], -1)], -2)


def _rot_z(a):
    c, s = np.cos(a), np.sin(a)
    o, i = np.zeros_like(a), np.ones_like(a)
    return np.stack([np.stack([c, -s, o], -1), np.stack([s, c, o], -1), np.stack([o, o, i], -1)], -2)


def wheel_orientations(R: np.ndarray, steer: np.ndarray, spin_angle: np.ndarray) -> np.ndarray:
    """frame_a to world of every wheel, (T, n, 3, 3): R Rot_y(steer) Rot_z(spin_angle)."""
    return R[:, None] @ _rot_y(steer) @ _rot_z(spin_angle)


def chassis_meshes(mounts: np.ndarray, radius: float, width: float) -> list:
    """A box over the wheel mounts (chassis-frame wheel centres (n, 3)) and a cabin on top,
    in chassis axes (x forward, y up, z right); for one wheel (a quarter car), a body
    box above the wheel."""
    if len(mounts) == 1:
        centre = mounts[0] + np.array([0.0, 1.25 * radius + 0.15, 0.0])
        return [box_mesh(centre - [0.4, 0, 0], [1, 0, 0], 0.8, 0.3, 0.6, CHASSIS_COLOR, name="body")]
    x0, x1 = mounts[:, 0].min() - radius, mounts[:, 0].max() + radius
    # inside the tires and the spokes, which reach radius/6 beyond the wheel plane
    half = max(np.abs(mounts[:, 2]).min() - max(width / 2, radius / 6) - 0.03, 0.2)
    y0 = mounts[:, 1].mean() - 0.15 * radius
    height = max(0.6, 0.35 * (x1 - x0) / 2)
    body = box_mesh([x0, y0 + height / 2, 0], [1, 0, 0], x1 - x0, height, 2 * half, CHASSIS_COLOR, name="chassis")
    length = 0.5 * (x1 - x0)
    cabin = box_mesh(
        [x0 + 0.2 * (x1 - x0), y0 + height + 0.2, 0], [1, 0, 0], length, 0.4, 1.7 * half, CHASSIS_COLOR, name="cabin"
    )
    return [body, cabin]


def vehicle_scene(ds, *, forces: bool = True, tile: float | None = None) -> Scene:
    """A Scene of a vehicle trajectory Dataset (see the module docstring).

    Only samples up to t_end with finite values are used. With `forces`, each wheel
    gets arrows for f_n e_n_0 (green) and the friction force (blue) at its contact
    point, scaled so the largest f_n is 2.5 tire radii long.
    """
    missing = [k for k in _REQUIRED if k not in ds.variables]
    if missing:
        raise ValueError(f"not a vehicle trajectory: variables {missing} are missing")
    extra = [d for d in ds["r"].dims if d not in ("time", "xyz")]
    if extra:
        raise ValueError(
            f"the trajectory has extra dimensions {extra} (a sweep?): select one member first, "
            f"e.g. --select {extra[0]}=0"
        )

    def arr(name):
        return np.asarray(ds[name].values, float)

    t = arr("time")
    r, R, r_0 = arr("r"), arr("R"), arr("r_0")
    steer, spin = arr("steer"), arr("spin_angle")
    ok = valid_samples(t, r, R, r_0, steer, spin)
    if "t_end" in ds.variables:
        ok &= t <= float(ds["t_end"].values) + 1e-12
    if ok.sum() < 1:
        raise ValueError("the trajectory has no valid samples to render")
    t, r, R, r_0, steer, spin = t[ok], r[ok], R[ok], r_0[ok], steer[ok], spin[ok]
    n_w = r_0.shape[1]
    names = [str(w) for w in ds["wheel"].values] if "wheel" in ds.coords else [f"wheel {i}" for i in range(n_w)]
    # the spec's contact geometry: |delta_0| = lam = radius - pen
    radius = float(np.median(np.linalg.norm(arr("delta_0")[ok], axis=-1) + arr("pen")[ok]))
    config = vehicle_config(ds)
    tire = tire_parameters(ds, config, radius)
    mounts = np.einsum("ji,nj->ni", R[0], r_0[0] - r[0])  # wheel centres in chassis axes
    chassis = RigidBody(chassis_meshes(mounts, radius, tire["width"]), t, r, np.swapaxes(R, -1, -2), name="chassis")
    frames = wheel_orientations(R, steer, spin)
    meshes = wheel_meshes(radius, tire["width"], tire["color"], tire["specular_coefficient"]) if tire["render"] else []
    wheels = [RigidBody(meshes, t, r_0[:, i], np.swapaxes(frames[:, i], -1, -2), name=names[i]) for i in range(n_w)]
    tracks, arrows, ground = [], [], None
    if "r_road_0" in ds.variables:
        contact = arr("r_road_0")[ok]
        tracks = [contact[:, i] for i in range(n_w)]
        normal = arr("e_n_0")[ok].mean(1) if "e_n_0" in ds.variables else np.tile([0.0, 1.0, 0.0], (len(t), 1))
        point, normal = np.nan_to_num(contact.mean(1)), np.nan_to_num(normal)
        normal[np.linalg.norm(normal, axis=-1) < 1e-9] = [0.0, 1.0, 0.0]
        ground = Ground(point, normal, road_paint(config.get("road")))
        if forces and all(k in ds.variables for k in ("f_n", "e_n_0", "f_lat", "e_lat_0", "f_long", "e_long_0")):
            f_n = arr("f_n")[ok]
            scale = 2.5 * radius / max(float(np.nanmax(np.abs(f_n), initial=0.0)), 1e-12)
            normal_force = f_n[..., None] * arr("e_n_0")[ok]
            friction = -(
                arr("f_lat")[ok][..., None] * arr("e_lat_0")[ok] + arr("f_long")[ok][..., None] * arr("e_long_0")[ok]
            )
            for i in range(n_w):
                arrows += [
                    Arrow(contact[:, i], np.nan_to_num(scale * normal_force[:, i]), NORMAL_FORCE_COLOR, "f_n"),
                    Arrow(contact[:, i], np.nan_to_num(scale * friction[:, i]), FRICTION_FORCE_COLOR, "friction"),
                ]
    size = float(np.ptp(mounts[:, 0])) if n_w > 1 else 0.0
    status = int(ds["status"].values) if "status" in ds.variables else 0
    message = ds.attrs.get("status_message", "")
    return Scene(
        t,
        [chassis] + wheels,
        tracks,
        arrows,
        ground_height=float(ground.point[0, 1]) if ground else 0.0,
        ground=ground,
        tile=tile if tile is not None else 1.0,
        length_scale=max(0.55 * size, 3 * radius),
        title=message,
        ended_early=message or f"status {status}" if status != 0 else "",
    )


def scene_of(ds, *, forces: bool = True) -> Scene:
    """The Scene of a trajectory Dataset: a vehicle's (`vehicle_scene`, a car or a quarter car) or a
    wheel's (`jaxwheel.viz.wheel3d.wheel_scene`)."""
    if is_vehicle(ds):
        return vehicle_scene(ds, forces=forces)
    if "x" not in ds.variables and "r" not in ds.variables:
        raise ValueError(
            f"not a wheel trajectory (x, y, z, R) nor a vehicle trajectory (r, R, r_0 per wheel): "
            f"it has {sorted(map(str, ds.data_vars))[:12]}; a sweep store holds trajectories only "
            f"for the variables its [output] trajectories names"
        )
    return wheel_scene(ds, forces=forces)

"""The scene of one wheel from a trajectory Dataset (`wheel_scene`): the spec's tire and rims
(`jaxwheel.viz.scene.wheel_meshes`) on the wheel's pose, its contact track, and the contact-force
arrows, over the ground y = 0."""

import json

import numpy as np

from .scene import FRICTION_FORCE_COLOR, NORMAL_FORCE_COLOR, Arrow, RigidBody, Scene, valid_samples, wheel_meshes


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
        raise ValueError(
            f"not a wheel trajectory: variables {missing} are missing (have {sorted(ds.data_vars)[:12]}...)"
        )
    extra = [d for d in ds["x"].dims if d != "time"]
    if extra:
        raise ValueError(
            f"the trajectory has extra dimensions {extra} (a sweep?): select one member first, "
            f"e.g. --select {extra[0]}=0"
        )
    p = wheel_parameters(ds)
    t = np.asarray(ds["time"].values, float)
    r_0 = np.stack([ds[k].values for k in ("x", "y", "z")], -1).astype(float)
    R = np.asarray(ds["R"].values, float)
    ok = valid_samples(t, r_0, R)
    if "t_end" in ds.variables:
        ok &= t <= float(ds["t_end"].values) + 1e-12
    if ok.sum() < 1:
        raise ValueError("the trajectory has no valid samples to render")
    t, r_0, R = t[ok], r_0[ok], R[ok]
    meshes = wheel_meshes(p["radius"], p["width"], p["color"], p["specular_coefficient"]) if p["render"] else []
    tracks = [np.asarray(ds["r_road_0"].values, float)[ok]] if "r_road_0" in ds.variables else []
    arrows = []
    if forces and all(
        k in ds.variables for k in ("f_n", "e_n_0", "f_lat", "e_lat_0", "f_long", "e_long_0", "r_road_0")
    ):
        f_n = np.asarray(ds["f_n"].values, float)[ok]
        scale = 1.5 * p["radius"] / max(float(np.nanmax(np.abs(f_n), initial=0.0)), 1e-12)
        origin = tracks[0]
        normal = f_n[:, None] * ds["e_n_0"].values[ok]
        friction = -(
            np.asarray(ds["f_lat"].values)[ok, None] * ds["e_lat_0"].values[ok]
            + np.asarray(ds["f_long"].values)[ok, None] * ds["e_long_0"].values[ok]
        )
        # a sample with a finite pose but no force (not expected) draws no arrow rather than NaN
        arrows = [
            Arrow(origin, np.nan_to_num(scale * normal), NORMAL_FORCE_COLOR, "f_n"),
            Arrow(origin, np.nan_to_num(scale * friction), FRICTION_FORCE_COLOR, "friction"),
        ]
    status = int(ds["status"].values) if "status" in ds.variables else 0
    return Scene(
        t,
        [RigidBody(meshes, t, r_0, R, name="wheel")],
        tracks,
        arrows,
        tile=tile if tile is not None else max(2 * p["radius"], 0.1),
        length_scale=p["radius"],
        title=ds.attrs.get("status_message", ""),
        ended_early=ds.attrs.get("status_message", f"status {status}") if status != 0 else "",
    )

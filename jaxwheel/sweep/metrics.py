"""The sweep metrics: the catalogue (name, unit, meaning) and their computation, together.

Each metric is a scalar per case computed from the saved samples (NaN samples after an
early stop are ignored). `jaxwheel simulate` prints some of them for its one run.
"""

import jax.numpy as jnp
import numpy as np

from ..status import Status

METRICS: dict[str, tuple[str, str]] = {
    "status": ("1", "jaxwheel Status code (" + ", ".join(f"{int(s)} {s.name}" for s in Status) + ")"),
    "t_end": ("s", "time the integration reached"),
    "num_steps": ("1", "solver steps (accepted and rejected)"),
    "final_speed": ("m/s", "|v_0| at the last simulated output time"),
    "final_w_axis": ("rad/s", "spin about the wheel axis at the last simulated output time"),
    "distance": ("m", "path length of the wheel centre in the ground plane (x, z) over the simulated output times"),
    "time_to_rolling": (
        "s",
        "first output time from which v_slip < vAdhesion holds to the end (NaN: not rolling at the end)",
    ),
    "braking_distance": (
        "m",
        "path length of the wheel centre in the ground plane until time_to_rolling: "
        "the skid (NaN: not rolling at the end)",
    ),
    "peak_f_long": ("N", "max |f_long| over the output times"),
    "max_slip_ratio": ("1", "max |slip_ratio| over the output times"),
    "min_f_n": ("N", "min f_n over the output times"),
    "energy_dissipated": ("J", "energy at the first minus at the last simulated output time"),
}
"""Scalar metrics per case, computed from the saved samples (NaN samples after an
early stop are ignored)."""

DEFAULT_METRICS = tuple(METRICS)


def _path_length(x, z, upto=None):
    d = jnp.hypot(jnp.diff(x, axis=-1), jnp.diff(z, axis=-1))
    if upto is not None:  # segments that end at or before index `upto`
        idx = jnp.arange(1, x.shape[-1])
        d = jnp.where(idx[None, :] <= upto[:, None], d, 0.0)
    return jnp.nansum(d, axis=-1)


def compute(tr, ts) -> dict:
    """The scalar metrics of `METRICS` for a batched trajectory (batch, times)."""
    valid = jnp.isfinite(tr.x)
    n_valid = jnp.sum(valid, axis=-1)
    last = jnp.maximum(n_valid - 1, 0)  # samples stop early, never start late
    at_last = lambda a: jnp.take_along_axis(a, last[:, None], axis=1)[:, 0]
    none = n_valid == 0
    nan_if_none = lambda a: jnp.where(none, jnp.nan, a)
    speed = jnp.linalg.norm(tr.v_0, axis=-1)
    rolling = valid & (tr.v_slip < tr.vAdhesion)
    idx = jnp.arange(ts.shape[0])
    # first index from which every simulated sample is rolling
    last_not = jnp.max(jnp.where(valid & ~rolling, idx[None, :], -1), axis=-1)
    rolls = at_last(rolling) & ~none
    i_roll = jnp.where(rolls, last_not + 1, 0)
    ignore_nan_max = lambda a: jnp.where(none, jnp.nan, jnp.max(jnp.where(valid, a, -jnp.inf), axis=-1))
    return dict(
        status=tr.status,
        t_end=tr.t_end,
        num_steps=tr.num_steps,
        final_speed=nan_if_none(at_last(speed)),
        final_w_axis=nan_if_none(at_last(tr.w_axis)),
        distance=nan_if_none(_path_length(tr.x, tr.z)),
        time_to_rolling=jnp.where(rolls, ts[i_roll], jnp.nan),
        braking_distance=jnp.where(rolls, _path_length(tr.x, tr.z, i_roll), jnp.nan),
        peak_f_long=ignore_nan_max(jnp.abs(tr.f_long)),
        max_slip_ratio=ignore_nan_max(jnp.abs(tr.slip_ratio)),
        min_f_n=-ignore_nan_max(-tr.f_n),
        energy_dissipated=nan_if_none(tr.energy[:, 0] - at_last(tr.energy)),
    )


def of_trajectory(traj) -> dict:
    """The metrics of one unbatched `Trajectory`, as Python floats and ints."""
    import jax

    batched = jax.tree_util.tree_map(lambda a: jnp.asarray(a)[None], traj)
    out = jax.jit(compute)(batched, jnp.asarray(traj.ts))  # one program, not dozens of eager ops
    return {k: np.asarray(v)[0].item() for k, v in out.items()}

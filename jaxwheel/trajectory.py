"""The trajectory a solve returns: the spec's variables at the output times."""

import equinox as eqx
import numpy as np

from ._types import Array, Bool, Float, Int
from .status import Status


class Trajectory(eqx.Module):
    """The spec's variables at the output times, with the trajectory's status.

    Per-time arrays have shape (*batch, times, ...). Samples after an early stop
    (see `t_end`, `status`) are NaN: they were not simulated. Variables left out
    by the `outputs` argument of `simulate`/`simulate_batch` are None.
    """

    ts: Float[Array, " times"]
    """Output times [s]."""
    status: Int[Array, "*b"]
    """A `Status` code per trajectory."""
    t_end: Float[Array, "*b"]
    """Time the integration reached [s]."""
    num_steps: Int[Array, "*b"]
    """Solver steps taken (accepted and rejected)."""
    num_accepted_steps: Int[Array, "*b"]
    """Accepted solver steps."""
    liftoff_impulse: Float[Array, "*b"]
    """Integral of max(0, -f_n) dt [N*s]; > 0 means status negative_normal_force."""
    x: Float[Array, "*b times"] | None = None
    """x-position of the wheel axis [m]."""
    y: Float[Array, "*b times"] | None = None
    """y-position of the wheel axis [m]."""
    z: Float[Array, "*b times"] | None = None
    """z-position of the wheel axis [m]."""
    angles: Float[Array, "*b times 3"] | None = None
    """Cardan angles in the joint's sequence that rotate the world frame into frame_a [rad];
    continued from the initial angles (they accumulate rather than wrap)."""
    der_angles: Float[Array, "*b times 3"] | None = None
    """Time derivatives of angles [rad/s] (unbounded at gimbal lock, as in the spec)."""
    phi_roll: Float[Array, "*b times"] | None = None
    """Wheel rolling angle angles[2] [rad]."""
    w_roll: Float[Array, "*b times"] | None = None
    """Wheel rolling angular velocity der(angles[2]) [rad/s]. Equals the axial spin
    w_axis for an upright wheel; differs (dips to 0) for a leaning one."""
    w_axis: Float[Array, "*b times"] | None = None
    """Spin about the wheel axis, w_0 . e_axis_0 [rad/s] (not a spec variable)."""
    R: Float[Array, "*b times 3 3"] | None = None
    """frame_a.R: maps world vectors to frame_a (the spec's Rleaf = Rroot)."""
    r_road_0: Float[Array, "*b times 3"] | None = None
    """Position of the contact point on the road [m]."""
    f_wheel_0: Float[Array, "*b times 3"] | None = None
    """Force on the wheel at the contact point [N]."""
    f_n: Float[Array, "*b times"] | None = None
    """Normal contact force on the wheel [N]."""
    f_lat: Float[Array, "*b times"] | None = None
    """Lateral contact force [N]."""
    f_long: Float[Array, "*b times"] | None = None
    """Longitudinal contact force [N]."""
    Mx: Float[Array, "*b times"] | None = None
    """The slip law's overturning moment at the contact (TYDEX/ISO-W) [N*m]; NaN for a law without moments."""
    My: Float[Array, "*b times"] | None = None
    """The slip law's rolling resistance moment (< 0 rolling forward) [N*m]; NaN for a law without moments."""
    Mz: Float[Array, "*b times"] | None = None
    """The slip law's aligning moment about the contact normal [N*m]; NaN for a law without moments."""
    e_axis_0: Float[Array, "*b times 3"] | None = None
    """Unit vector along the wheel axis."""
    delta_0: Float[Array, "*b times 3"] | None = None
    """Vector from wheel centre to contact point [m]."""
    pen: Float[Array, "*b times"] | None = None
    """Tire penetration depth [m] (0 for rigid contact)."""
    e_n_0: Float[Array, "*b times 3"] | None = None
    """Road normal at the contact point."""
    e_lat_0: Float[Array, "*b times 3"] | None = None
    """Lateral unit vector of the contact frame."""
    e_long_0: Float[Array, "*b times 3"] | None = None
    """Longitudinal unit vector of the contact frame."""
    e_s_0: Float[Array, "*b times 3"] | None = None
    """Road heading."""
    s: Float[Array, "*b times"] | None = None
    """Road surface parameter 1 (contact point x) [m]."""
    w: Float[Array, "*b times"] | None = None
    """Road surface parameter 2 (contact point z) [m]."""
    v_0: Float[Array, "*b times 3"] | None = None
    """Velocity of the wheel centre [m/s]."""
    w_0: Float[Array, "*b times 3"] | None = None
    """Angular velocity of the wheel [rad/s]."""
    vContact_0: Float[Array, "*b times 3"] | None = None
    """Velocity of the wheel's material point at the contact [m/s]."""
    aux: Float[Array, "*b times 3"] | None = None
    """Auxiliary vector e_n_0 x e_axis_0."""
    v_slip_long: Float[Array, "*b times"] | None = None
    """Longitudinal slip velocity [m/s]."""
    v_slip_lat: Float[Array, "*b times"] | None = None
    """Lateral slip velocity [m/s]."""
    v_slip: Float[Array, "*b times"] | None = None
    """Slip velocity magnitude plus v_small [m/s]."""
    slip_ratio: Float[Array, "*b times"] | None = None
    """v_slip_long / (v_0 . e_long_0), denominator replaced by v_small below v_small."""
    u_long: Float[Array, "*b times"] | None = None
    """Longitudinal contact deflection of the transient slip (a joint with `relaxation`): der(u_long) =
    -v_slip_long - V u_long / sigma_kappa [m]; NaN without relaxation."""
    u_lat: Float[Array, "*b times"] | None = None
    """Lateral contact deflection of the transient slip: der(u_lat) = -v_slip_lat - V u_lat / sigma_alpha [m];
    NaN without relaxation."""
    v_slip_long_lag: Float[Array, "*b times"] | None = None
    """The lagged longitudinal slip velocity the slip law sees, -V u_long / sigma_kappa [m/s]; NaN without
    relaxation (the law sees v_slip_long)."""
    v_slip_lat_lag: Float[Array, "*b times"] | None = None
    """The lagged lateral slip velocity the slip law sees, -V u_lat / sigma_alpha [m/s]; NaN without relaxation."""
    f: Float[Array, "*b times"] | None = None
    """Total traction force f_n * mu(v_slip) [N]."""
    vAdhesion: Float[Array, "*b times"] | None = None
    """Slip velocity of the adhesion peak [m/s]."""
    vSlide: Float[Array, "*b times"] | None = None
    """Slip velocity where the sliding plateau starts [m/s]."""
    tau: Float[Array, "*b times"] | None = None
    """Applied axle torque on the wheel about e_axis_0 [N*m]; its reaction -tau acts on the axle carrier."""
    energy: Float[Array, "*b times"] | None = None
    """Kinetic plus potential energy of the wheel [J] (the axle torque's work not included)."""

    @property
    def Rleaf(self):
        return self.R

    @property
    def Rroot(self):
        return self.R

    @property
    def ok(self) -> Bool[Array, "*b"]:
        return self.status == Status.success

    def messages(self) -> list[str]:
        """Readable status of every trajectory (flattened over batch axes)."""
        return [Status(int(c)).message for c in np.ravel(np.asarray(self.status))]

    # `status` stays an integer array (so that a Trajectory can be vmapped, jitted and stacked);
    # these read it.
    @property
    def result(self) -> "Status | np.ndarray":
        """The `Status` of one trajectory (`Status.success`, ...); for a batch, an array of `Status`
        members in the batch's shape."""
        codes = np.asarray(self.status)
        if codes.ndim == 0:
            return Status(int(codes))
        return np.vectorize(Status, otypes=[object])(codes)

    @property
    def status_names(self) -> "str | np.ndarray":
        """The status name of one trajectory ('success', ...); for a batch, an array of names in the
        batch's shape."""
        codes = np.asarray(self.status)
        if codes.ndim == 0:
            return Status(int(codes)).name
        return np.vectorize(lambda c: Status(c).name, otypes=[object])(codes)

    def __repr__(self) -> str:
        """A summary (the arrays are `traj.x`, ...): the status, the time span and the solver steps;
        for a batch, how many trajectories ended with each status."""
        codes = np.asarray(self.status)
        ts = np.asarray(self.ts)
        span = f"t = {ts[0]:.4g} .. {ts[-1]:.4g} s, {ts.size} times"
        if codes.ndim == 0:
            ended = "" if int(codes) == Status.success else f", ended at t = {float(np.asarray(self.t_end)):.4g} s"
            return f"Trajectory({Status(int(codes)).name}, {span}{ended}, {int(np.asarray(self.num_steps))} steps)"
        counts = ", ".join(f"{int((codes == s).sum())} {s.name}" for s in Status if (codes == s).any())
        return f"Trajectory(batch {codes.shape}: {counts}; {span})"


OUTPUTS = tuple(
    name
    for name in Trajectory.__dataclass_fields__
    if name not in {"ts", "status", "t_end", "num_steps", "num_accepted_steps", "liftoff_impulse"}
)
"""Names of the per-time variables a Trajectory can carry (the `outputs` choices)."""


VARIABLES: dict[str, tuple[str, str]] = {
    "x": ("m", "x-position of the wheel axis"),
    "y": ("m", "y-position of the wheel axis"),
    "z": ("m", "z-position of the wheel axis"),
    "angles": ("rad", "Cardan angles that rotate the world frame into frame_a"),
    "der_angles": ("rad/s", "time derivatives of angles"),
    "phi_roll": ("rad", "wheel rolling angle angles[2]"),
    "w_roll": ("rad/s", "wheel rolling angular velocity der(angles[2])"),
    "w_axis": ("rad/s", "spin about the wheel axis, w_0 . e_axis_0"),
    "R": ("1", "frame_a.R: world to frame_a rotation (Rleaf = Rroot)"),
    "r_road_0": ("m", "contact point on the road"),
    "f_wheel_0": ("N", "force on the wheel at the contact point"),
    "f_n": ("N", "normal contact force"),
    "f_lat": ("N", "lateral contact force"),
    "f_long": ("N", "longitudinal contact force"),
    "Mx": ("N*m", "the slip law's overturning moment (NaN without one)"),
    "My": ("N*m", "the slip law's rolling resistance moment, < 0 rolling forward (NaN without one)"),
    "Mz": ("N*m", "the slip law's aligning moment (NaN without one)"),
    "e_axis_0": ("1", "unit vector along the wheel axis"),
    "delta_0": ("m", "wheel centre to contact point"),
    "pen": ("m", "tire penetration depth"),
    "e_n_0": ("1", "road normal at the contact point"),
    "e_lat_0": ("1", "lateral unit vector of the contact frame"),
    "e_long_0": ("1", "longitudinal unit vector of the contact frame"),
    "e_s_0": ("1", "road heading"),
    "s": ("m", "road surface parameter 1"),
    "w": ("m", "road surface parameter 2"),
    "v_0": ("m/s", "velocity of the wheel centre"),
    "w_0": ("rad/s", "angular velocity of the wheel"),
    "vContact_0": ("m/s", "velocity of the contact point"),
    "aux": ("1", "auxiliary vector e_n_0 x e_axis_0"),
    "v_slip_long": ("m/s", "longitudinal slip velocity"),
    "v_slip_lat": ("m/s", "lateral slip velocity"),
    "v_slip": ("m/s", "slip velocity magnitude plus v_small"),
    "slip_ratio": ("1", "v_slip_long / (v_0 . e_long_0)"),
    "u_long": ("m", "longitudinal contact deflection of the transient slip (NaN without relaxation)"),
    "u_lat": ("m", "lateral contact deflection of the transient slip (NaN without relaxation)"),
    "v_slip_long_lag": ("m/s", "lagged longitudinal slip velocity the law sees (NaN without relaxation)"),
    "v_slip_lat_lag": ("m/s", "lagged lateral slip velocity the law sees (NaN without relaxation)"),
    "f": ("N", "total traction force"),
    "vAdhesion": ("m/s", "slip velocity of the adhesion peak"),
    "vSlide": ("m/s", "slip velocity where the sliding plateau starts"),
    "tau": ("N*m", "applied axle torque on the wheel about e_axis_0"),
    "energy": ("J", "kinetic plus potential energy"),
}
"""Every per-time output of `Trajectory` with its unit and a short description (stored with results)."""

PER_RUN: dict[str, tuple[str, str]] = {
    "status": ("1", "jaxwheel Status code"),
    "t_end": ("s", "time the integration reached"),
    "num_steps": ("1", "solver steps"),
    "num_accepted_steps": ("1", "accepted solver steps"),
    "liftoff_impulse": ("N*s", "integral of max(0, -f_n) dt"),
}
"""The per-trajectory summaries of `Trajectory` with units."""

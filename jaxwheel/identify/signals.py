"""The names of what can be measured and fitted: a wheel's signals and a car's, with their units.

The first stage of identification, below the data files (`data`, `curves`) that hold these signals
and the solves that predict them (`observe`). A wheel's signals are the trajectory fields of
`jaxwheel.simulate` (the spec's names); a vector field's components are separate signals,
`v_0_x`, `v_0_y`, `v_0_z`, ... (`angles_1`, `angles_2`, `angles_3` for the Cardan angles and their
rates). A car's signals are what a test car's instruments measure (`VEHICLE_SIGNALS`).
"""

VECTOR_SIGNALS = {
    "v_0": 3,
    "w_0": 3,
    "r_road_0": 3,
    "f_wheel_0": 3,
    "vContact_0": 3,
    "e_axis_0": 3,
    "angles": 3,
    "der_angles": 3,
}
"""Vector trajectory fields of a wheel: component k is the signal `NAME_x`, `NAME_y`, `NAME_z`
(`angles_1`, `angles_2`, `angles_3` for the Cardan angles and their rates)."""
SCALAR_SIGNALS = (
    "x",
    "y",
    "z",
    "phi_roll",
    "w_roll",
    "w_axis",
    "f_n",
    "f_lat",
    "f_long",
    "pen",
    "s",
    "w",
    "v_slip_long",
    "v_slip_lat",
    "v_slip",
    "slip_ratio",
    "f",
    "vAdhesion",
    "vSlide",
    "tau",
    "energy",
)


def components(name: str) -> tuple[str, str, str]:
    """The component suffixes of a vector signal: ('1', '2', '3') for the angles, else ('x', 'y', 'z')."""
    return ("1", "2", "3") if name in ("angles", "der_angles") else ("x", "y", "z")


WHEEL_SIGNALS = SCALAR_SIGNALS + tuple(f"{v}_{c}" for v in VECTOR_SIGNALS for c in components(v))
"""Every signal of a wheel run (the spec's names)."""


def split_signal(name: str) -> tuple[str, int | None]:
    """'v_0_x' -> ('v_0', 0); 'w_roll' -> ('w_roll', None)."""
    if name in SCALAR_SIGNALS:
        return name, None
    base, _, comp = name.rpartition("_")
    if base in VECTOR_SIGNALS and comp in components(base):
        return base, components(base).index(comp)
    raise ValueError(f"unknown signal {name!r}; known: {', '.join(WHEEL_SIGNALS)}")


WHEELS = ("FL", "FR", "RL", "RR")
"""A car's wheels, in the order of its corners."""
VEHICLE_SIGNALS = {
    "speed": ("m/s", "chassis mass-centre speed |v|"),
    "v_body_x": ("m/s", "mass-centre velocity along the chassis x axis (forward)"),
    "v_body_z": ("m/s", "mass-centre velocity along the chassis z axis (to the right)"),
    "accel_body_x": ("m/s^2", "mass-centre acceleration along the chassis x axis (longitudinal)"),
    "accel_body_z": ("m/s^2", "mass-centre acceleration along the chassis z axis (lateral, to the right)"),
    "omega_body_y": ("rad/s", "chassis angular velocity about its y axis: the yaw rate (positive: turning left)"),
    "heading": ("rad", "chassis heading (the first Cardan angle, sequence [2, 3, 1], continuous)"),
    **{
        f"spin_rate_{w}": ("rad/s", f"{w} wheel spin rate relative to its carrier (negative rolling forward)")
        for w in WHEELS
    },
}
"""Signals of a vehicle run: {name: (unit, meaning)}. Chassis axes: x forward, y up, z right."""

SIGNALS = WHEEL_SIGNALS + tuple(VEHICLE_SIGNALS)
"""Every signal a measurement file may hold: a wheel's and a car's."""

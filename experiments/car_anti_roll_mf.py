"""The anti-roll-bar understeer study with the Magic Formula tire and with the spec's triple-S law.

The car of tests/vehicle/test_vehicle_car.py (Vehicle.from_geometry defaults, 60 kN m/rad of bar on the
front or the rear axle, or none) in a steady turn: steering 0.03 rad at 10 m/s (a_y about 1.1 m/s^2,
the linear range) and 0.04 rad at 20 m/s (a_y about 6 m/s^2). The understeer gradient is
K = (delta - L r / v) / a_y [rad/(m/s^2)] from the yaw rate r, speed v and lateral acceleration a_y after
3 s. The MF tire is configs/tires/passenger_mf52.tir: its friction falls with load (PDY2 < 0) and its
cornering stiffness saturates (PKY2), which is what makes the load transfer to the stiffer axle cost it
grip. Prints the table of docs/vehicles.md.

    python experiments/car_anti_roll_mf.py
"""

from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
BARS = {"front": (60000.0, 0.0), "none": (0.0, 0.0), "rear": (0.0, 60000.0)}
CASES = ((10.0, 0.03), (20.0, 0.04))
L = 2.6


def car(law, bars, steer):
    import jaxwheel as jw

    c = lambda v: jw.ConstantTorque(jnp.asarray(v, dtype=jnp.float64))
    model = jw.Vehicle.from_geometry(
        joint=jw.vehicle_joint(law=law),
        drive=[c(0.0)] * 4,
        brake=[c(0.0)] * 4,
        steering=c(steer),
        roll_stiffness=(0.0, 0.0),
    )
    # the bars as arrays, so that every case reuses one compiled solve
    return eqx.tree_at(lambda m: m.anti_roll, model, jnp.asarray(bars, dtype=jnp.float64) / np.array([1.56, 1.56]) ** 2)


def understeer(tr, steer):
    """(K [rad/(m/s^2)], yaw rate [rad/s], a_y [m/s^2]) at the end of a steady turn."""
    R = np.asarray(tr.R[-1])
    a_y = -float(np.asarray(tr.accel[-1]) @ R[:, 2])
    r = float(tr.omega_body[-1, 1])
    v = float(np.linalg.norm(np.asarray(tr.v[-1])))
    return (steer - L * r / v) / a_y, r, a_y


def study(law_name):
    import jaxwheel as jw
    from jaxwheel.tire.magic_formula import from_tir

    law = from_tir(ROOT / "configs" / "tires" / "passenger_mf52.tir") if law_name == "magic_formula" else None
    out = {}
    for speed, steer in CASES:
        for name, bars in BARS.items():
            model = car(law, bars, steer)
            tr = jw.simulate_vehicle(model, jw.vehicle_initial_state(model, speed=speed), jnp.linspace(0.0, 3.0, 31))
            assert tr.messages() == ["success"], tr.messages()
            out[speed, name] = understeer(tr, steer)
    return out


if __name__ == "__main__":
    jax.config.update("jax_enable_x64", True)
    print("| tire | speed, steer | K front bar | K no bar | K rear bar | K front - K rear | yaw rate front / rear |")
    print("|---|---|---|---|---|---|---|")
    for law in ("triple_s", "magic_formula"):
        res = study(law)
        for speed, steer in CASES:
            k = {n: res[speed, n][0] for n in BARS}
            r = {n: res[speed, n][1] for n in BARS}
            a = res[speed, "none"][2]
            print(
                f"| {law} | {speed:g} m/s, {steer:g} rad (a_y {a:.2f} m/s^2) | {k['front'] * 1e3:.3f} | "
                f"{k['none'] * 1e3:.3f} | {k['rear'] * 1e3:.3f} | {(k['front'] - k['rear']) * 1e3:+.3f} | "
                f"{r['front']:.4f} / {r['rear']:.4f} |"
            )
    print("K in mrad/(m/s^2)")

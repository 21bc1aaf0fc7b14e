"""The runs whose every output the slip-law interface must leave bitwise unchanged.

`python tests/tire/golden.py` wrote tests/tire/golden_triple_s.npz with the code before the
interface existed (commit 9815f4b, jax 0.6.2, default XLA:CPU runtime); test_tire_interface.py
reruns the same cases and compares with ==. The car's arrays were written again with the restructured
vehicle (Vehicles III, commit 052b2fe, still without the interface), which rounds differently (3e-12
relative): the interface leaves that car bitwise unchanged too.
"""

from pathlib import Path

import numpy as np

GOLDEN = Path(__file__).with_name("golden_triple_s.npz")


def cases():
    """{name: (kind, model, state0, ts)}: a leaning rigid wheel, an elastic wheel on bumps, a steered car."""
    import jax.numpy as jnp

    import jaxwheel as jw

    ts = np.linspace(0.0, 0.6, 31)
    rigid = jw.SlippingWheel(tau=jw.ConstantTorque(3.0))
    s_rigid = jw.initial_state(rigid, angles=(0.0, 0.0, 0.1), der_angles=(0.2, 22.0, 0.0), vz=-7.0)
    elastic = jw.SlippingWheel(
        joint=jw.SlipWheelJoint(elastic_contact=True, surface=True),
        road=jw.BumpRoad(amplitude=0.004, wavelength=3.0),
        tau=jw.ConstantTorque(-4.0),
    )
    s_elastic = jw.initial_state(elastic, y="static", der_angles=(0.0, 30.0, 0.0), vx=0.5, vz=-8.5)
    c = lambda v: jw.ConstantTorque(jnp.asarray(v, dtype=jnp.float64))
    car = jw.Vehicle.from_geometry(
        drive=[c(0.0), c(0.0), c(150.0), c(150.0)], brake=[c(0.0) for _ in range(4)], steering=c(0.05)
    )
    s_car = jw.vehicle_initial_state(car, speed=12.0)
    return {
        "rigid": ("wheel", rigid, s_rigid, ts),
        "elastic": ("wheel", elastic, s_elastic, ts),
        "car": ("vehicle", car, s_car, np.linspace(0.0, 0.5, 26)),
    }


def run(kind, model, state0, ts) -> dict:
    """{output name: array} of one case."""
    import jax

    import jaxwheel as jw

    traj = jw.simulate(model, state0, ts) if kind == "wheel" else jw.simulate_vehicle(model, state0, ts)
    out = {}
    for path, leaf in jax.tree_util.tree_leaves_with_path(traj):
        a = np.asarray(leaf)
        if a.dtype.kind == "f":
            out[jax.tree_util.keystr(path)] = a
    return out


if __name__ == "__main__":
    import jax

    jax.config.update("jax_enable_x64", True)
    arrays = {}
    for name, case in cases().items():
        for key, a in run(*case).items():
            arrays[f"{name}|{key}"] = a
    np.savez_compressed(GOLDEN, **arrays)
    print(len(arrays), "arrays", GOLDEN.stat().st_size, "bytes")

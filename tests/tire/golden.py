"""The runs whose every output the slip-law interface must leave bitwise unchanged.

`direct_tire_force` is `contact.tire_force` as it was before the interface (commit 9815f4b): the
spec's triple-S law written inline on the joint's fields. test_tire_interface.py runs each case
through the interface and through that direct path in one process and compares with ==.

`python tests/tire/golden.py` wrote tests/tire/golden_triple_s.npz with the code before the
interface existed (commit 9815f4b, jax 0.6.2, default XLA:CPU runtime, a machine with AVX-512: issue 30). The
car's arrays were written again with the restructured vehicle (Vehicles III, commit 052b2fe, still
without the interface), which rounds differently (3e-12 relative). XLA's code for another
instruction set rounds differently again (AVX2: 162 of the car's 234 values of R differ, by up to
2.4e-16), so on other machines the stored arrays hold within the solver's tolerance, not bitwise.
`python tests/tire/golden.py --compare` says how far this machine's runs are from them (on one machine,
before and after a refactor: bitwise or not).
"""

from pathlib import Path

import numpy as np

GOLDEN = Path(__file__).with_name("golden_triple_s.npz")


def cases(law=None):
    """{name: (kind, model, state0, ts)}: a leaning rigid wheel, an elastic wheel on bumps, a steered car;
    `law`: every joint's `law` (None: the spec's triple-S law on the joint's fields)."""
    import jax.numpy as jnp

    import jaxwheel as jw

    ts = np.linspace(0.0, 0.6, 31)
    rigid = jw.SlippingWheel(joint=jw.SlipWheelJoint(law=law), tau=jw.ConstantTorque(3.0))
    s_rigid = jw.initial_state(rigid, angles=(0.0, 0.0, 0.1), der_angles=(0.2, 22.0, 0.0), vz=-7.0)
    elastic = jw.SlippingWheel(
        joint=jw.SlipWheelJoint(elastic_contact=True, surface=True, law=law),
        road=jw.BumpRoad(amplitude=0.004, wavelength=3.0),
        tau=jw.ConstantTorque(-4.0),
    )
    s_elastic = jw.initial_state(elastic, y="static", der_angles=(0.0, 30.0, 0.0), vx=0.5, vz=-8.5)
    c = lambda v: jw.ConstantTorque(jnp.asarray(v, dtype=jnp.float64))
    car = jw.Vehicle.from_geometry(
        joint=jw.vehicle_joint(law=law),
        drive=[c(0.0), c(0.0), c(150.0), c(150.0)],
        brake=[c(0.0) for _ in range(4)],
        steering=c(0.05),
    )
    s_car = jw.vehicle_initial_state(car, speed=12.0)
    return {
        "rigid": ("wheel", rigid, s_rigid, ts),
        "elastic": ("wheel", elastic, s_elastic, ts),
        "car": ("vehicle", car, s_car, np.linspace(0.0, 0.5, 26)),
    }


def run(kind, model, state0, ts, **tolerances) -> dict:
    """{output name: array} of one case (`tolerances`: rtol, atol; default `simulate`'s)."""
    import jax

    import jaxwheel as jw

    simulate = jw.simulate if kind == "wheel" else jw.simulate_vehicle
    traj = simulate(model, state0, ts, **tolerances)
    out = {}
    for path, leaf in jax.tree_util.tree_leaves_with_path(traj):
        a = np.asarray(leaf)
        if a.dtype.kind == "f":
            out[jax.tree_util.keystr(path)] = a
    return out


def direct_tire_force(
    joint, cp, v_0, w_0, w_roll, mu_factor=1.0, *, f_n=None, e_axis=None, moments=False, deflection=None
):
    """`contact.tire_force` before the slip-law interface (commit 9815f4b): the triple-S law inline on the
    joint's own fields, with no `AbstractSlipLaw`, `ContactSlip` or `SlipResponse` (`f_n` and `e_axis`, which
    the interface added for other laws, are unused; so are `moments`: the triple-S law has none, NaN as the
    interface gives them since issue 34; and `deflection`, the transient slip's states, which a joint without a
    relaxation does not have: None). The force direction is the slip velocity itself."""
    import jax.numpy as jnp

    assert deflection is None, "the direct path has no transient slip"

    from jaxwheel.contact import TireForce
    from jaxwheel.friction import limit_S_triple

    v_contact = v_0 + w_0.cross(cp.delta_0)
    v_slip_long = v_contact.dot(cp.e_long_0)
    v_slip_lat = v_contact.dot(cp.e_lat_0)
    sq = v_slip_long * v_slip_long + v_slip_lat * v_slip_lat
    v_slip = jnp.where(sq > 0, jnp.sqrt(jnp.where(sq > 0, sq, 1.0)), 0.0) + joint.v_small
    rolling = jnp.abs(joint.radius * w_roll)
    vAdhesion = jnp.maximum(joint.vAdhesion_min, joint.sAdhesion * rolling)
    vSlide = jnp.maximum(joint.vSlide_min, joint.sSlide * rolling)
    mu = limit_S_triple(vAdhesion, vSlide, joint.mu_A * mu_factor, joint.mu_S * mu_factor, v_slip)
    mu_per_v = mu / v_slip
    u = cp.e_n_0 - (cp.e_lat_0 * v_slip_lat + cp.e_long_0 * v_slip_long) * mu_per_v
    nan = jnp.full_like(mu, jnp.nan)
    return TireForce(
        u,
        v_contact,
        v_slip_long,
        v_slip_lat,
        v_slip,
        vAdhesion,
        vSlide,
        mu,
        v_slip_long,
        v_slip_lat,
        v_slip,
        nan,
        nan,
        nan,
    )


if __name__ == "__main__":
    import sys

    import jax

    jax.config.update("jax_enable_x64", True)
    if sys.argv[1:] == ["--compare"]:  # this machine's runs against the stored ones (a refactor, before and after)
        golden = np.load(GOLDEN)
        for name, case in cases().items():
            got = run(*case)
            differ = [k for k in got if not np.array_equal(got[k], golden[f"{name}|{k}"], equal_nan=True)]
            worst = max((np.nanmax(np.abs(got[k] - golden[f"{name}|{k}"])) for k in differ), default=0.0)
            print(f"{name}: {len(differ)} of {len(got)} arrays differ from the stored ones, by up to {worst:.3g}")
        sys.exit()
    arrays = {}
    for name, case in cases().items():
        for key, a in run(*case).items():
            arrays[f"{name}|{key}"] = a
    np.savez_compressed(GOLDEN, **arrays)
    print(len(arrays), "arrays", GOLDEN.stat().st_size, "bytes")

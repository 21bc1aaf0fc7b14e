"""The cost of transient slip (relaxation lengths, issue 34): the free wheel's vector field and one solve with
the two deflection states against the same wheel without them.

Run on demand (not a test):

    python benchmarks/tire_transient.py [--n 4096] [--repeats 100]

Rows, all in this process (the ratios are comparable under the machine's load, printed):

- per evaluation: the vector field of a 1 kg elastic wheel on MF 6.1 tires (configs/tires/passenger_mf61.tir
  with FNOMIN = 10 N), vmapped over `--n` random states, the best of `--repeats` interleaved calls;
- per solve: `simulate` of that wheel braked and skewed at 6 m/s for 0.5 s (after its compilation), the best
  of 5, with the solver's step count (the deflections are a fast mode when sigma / V is short);
- the applied moments: the same vector field (relaxation off) with the law's My and Mz applied (now) against
  the law with its `moments` method hidden (what the vector field computed before they were applied).
"""

import argparse
import dataclasses
import os
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=4096)
    ap.add_argument("--repeats", type=int, default=100)
    args = ap.parse_args()
    import jaxwheel as jw
    from jaxwheel import dynamics

    print(f"load before: {os.getloadavg()[0]:.2f} (1-min average), {os.cpu_count()} cores, {jax.devices()[0]}")
    law = jw.MagicFormula.from_tir(ROOT / "configs/tires/passenger_mf61.tir", FNOMIN=10.0)
    relax = jw.SlipRelaxation(sigma_kappa=0.2, sigma_alpha=0.35)
    wheels = {
        "off": jw.SlippingWheel(joint=jw.SlipWheelJoint(elastic_contact=True, law=law)),
        "on": jw.SlippingWheel(joint=jw.SlipWheelJoint(elastic_contact=True, law=law, relaxation=relax)),
    }

    class ForcesOnly(jw.MagicFormula):
        moments = None  # the contact then applies no moments: the vector field of before part 2

    law_forces = ForcesOnly(**{f.name: getattr(law, f.name) for f in dataclasses.fields(law)})
    wheels["moments not applied"] = jw.SlippingWheel(joint=jw.SlipWheelJoint(elastic_contact=True, law=law_forces))
    rng = np.random.default_rng(0)
    n = args.n
    fields, states = {}, {}
    for name, w in wheels.items():
        s0 = jw.initial_state(
            w,
            y="static",
            vx=rng.uniform(2.0, 9.0, n),
            vz=rng.uniform(-0.5, 0.5, n),
            der_angles=np.stack([np.zeros(n), -rng.uniform(5.0, 30.0, n), np.zeros(n)], -1),
        )
        y = jax.vmap(lambda s, w=w: dynamics.pack(w, s))(s0)
        if name == "on":
            y = y.at[:, 13:].set(jnp.asarray(rng.uniform(-0.01, 0.01, (n, 2))))
        states[name] = y
        fields[name] = jax.jit(jax.vmap(lambda y, w=w: dynamics.vector_field(0.0, y, w)))
        jax.block_until_ready(fields[name](y))
    best = dict.fromkeys(fields, float("inf"))
    for _ in range(args.repeats):
        for name in fields:
            t = time.perf_counter()
            jax.block_until_ready(fields[name](states[name]))
            best[name] = min(best[name], time.perf_counter() - t)
    print("| row | off | on | on / off |")
    print("|---|---|---|---|")
    per = {k: v / n * 1e9 for k, v in best.items()}
    print(
        f"| vector field, per evaluation [ns] ({n} states per call) | {per['off']:.0f} | {per['on']:.0f} | "
        f"{per['on'] / per['off']:.2f}x |"
    )
    print(
        f"| vector field, moments applied (off) / not applied [ns] | {per['moments not applied']:.0f} | "
        f"{per['off']:.0f} | {per['off'] / per['moments not applied']:.2f}x |"
    )
    ts = jnp.linspace(0.0, 0.5, 6)
    solve, steps = {}, {}
    for name in ("off", "on"):
        w = wheels[name]
        s0 = jw.initial_state(w, y="static", vx=6.0, vz=-0.3, der_angles=(0.0, -18.0, 0.0))
        tr = jw.simulate(w, s0, ts)  # compiles
        steps[name] = int(tr.num_steps)
        t_best = float("inf")
        for _ in range(5):
            t = time.perf_counter()
            jax.block_until_ready(jw.simulate(w, s0, ts).v_0)
            t_best = min(t_best, time.perf_counter() - t)
        solve[name] = t_best
    print(
        f"| one solve, 0.5 s [ms] | {solve['off'] * 1e3:.1f} | {solve['on'] * 1e3:.1f} | "
        f"{solve['on'] / solve['off']:.2f}x |"
    )
    print(f"| solver steps | {steps['off']} | {steps['on']} | {steps['on'] / steps['off']:.2f}x |")
    print(f"load after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()

"""Magic Formula cost per evaluation: MF 6.1 against MF 5.2 (issue 34).

Run on demand (not a test):

    python benchmarks/tire_mf61.py [--n 10000] [--repeats 200]

Each row evaluates the law's forces (Fx, Fy) at `--n` random operating points (slip ratio, slip angle,
load, camber) in one jitted call, the best of `--repeats` interleaved rounds once compiled, per point:

- MF 5.2 before issue 34: the law as it was at commit e425c04 (read with `git show`, skipped without git),
  with configs/tires/passenger_mf52.tir;
- MF 5.2 now: FITTYP 6 with the same file (the MF 6.1 terms present at their neutral values);
- MF 6.1: configs/tires/passenger_mf61.tir (FITTYP 61, pressure, camber stiffness, RBX3/RBY4);
- MF 6.1 with the moments: Fx, Fy, Mx, My, Mz.

The ratio MF 6.1 / MF 5.2 (target <= 1.3x) is printed against both 5.2 rows. All rows run in this process,
one after the other, so the ratios are comparable under the machine's load (printed).
"""

import argparse
import importlib.util
import os
import subprocess
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
BEFORE = "e425c04"
"""The commit before issue 34's Magic Formula (MF 5.2 forces only)."""


def law_before(coefficients):
    """The MagicFormula class of commit BEFORE, loaded as a module of jaxwheel.tire, or None."""
    try:
        src = subprocess.run(
            ["git", "show", f"{BEFORE}:jaxwheel/tire/magic_formula.py"], cwd=ROOT, capture_output=True, text=True
        )
    except OSError:
        return None
    if src.returncode != 0:
        return None
    spec = importlib.util.spec_from_loader("jaxwheel.tire._magic_formula_before", loader=None)
    module = importlib.util.module_from_spec(spec)
    module.__package__ = "jaxwheel.tire"
    exec(compile(src.stdout, f"{BEFORE}:magic_formula.py", "exec"), module.__dict__)
    cls = module.MagicFormula
    names = [f for f in cls.__dataclass_fields__ if f in coefficients]
    return cls(**{k: coefficients[k] for k in names})


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=10000)
    ap.add_argument("--repeats", type=int, default=200)
    args = ap.parse_args()
    from jaxwheel.tire import tir
    from jaxwheel.tire.magic_formula import MagicFormula

    print(f"load before: {os.getloadavg()[0]:.2f} (1-min average), {os.cpu_count()} cores, {jax.devices()[0]}")
    rng = np.random.default_rng(0)
    n = args.n
    k, a = jnp.asarray(rng.uniform(-0.3, 0.3, n)), jnp.asarray(rng.uniform(-0.25, 0.25, n))
    fz, g = jnp.asarray(rng.uniform(1500.0, 8000.0, n)), jnp.asarray(rng.uniform(-0.06, 0.06, n))
    c52 = tir.law_coefficients(tir.read_tir(ROOT / "configs/tires/passenger_mf52.tir"))
    c61 = tir.law_coefficients(tir.read_tir(ROOT / "configs/tires/passenger_mf61.tir"))
    forces = jax.jit(lambda law: law.forces(k, a, fz, g))
    everything = jax.jit(lambda law: law.evaluate(k, a, fz, g, 1.0, 20.0))
    rows = []
    before = law_before(c52)
    if before is not None:
        rows.append((f"MF 5.2 before issue 34 ({BEFORE}), forces", forces, before))
    rows += [
        ("MF 5.2 now (FITTYP 6), forces", forces, MagicFormula(**c52)),
        ("MF 6.1 (FITTYP 61), forces", forces, MagicFormula(**c61)),
        ("MF 6.1, forces and moments", everything, MagicFormula(**c61)),
    ]
    first = {}
    for name, fn, law in rows:
        t = time.perf_counter()
        jax.block_until_ready(fn(law))
        first[name] = time.perf_counter() - t
    # interleaved rounds, the best of each row: the machine's load changes alike for every row
    best = dict.fromkeys(first, float("inf"))
    for _ in range(args.repeats):
        for name, fn, law in rows:
            t = time.perf_counter()
            jax.block_until_ready(fn(law))
            best[name] = min(best[name], time.perf_counter() - t)
    times = {name: best[name] / n for name in best}
    print(f"| evaluation ({n} points per call) | first call [s] | per point [ns] |")
    print("|---|---|---|")
    for name in best:
        print(f"| {name} | {first[name]:.2f} | {times[name] * 1e9:.1f} |")
    mf61 = times["MF 6.1 (FITTYP 61), forces"]
    for name in [r[0] for r in rows[:-2]]:
        ratio = mf61 / times[name]
        print(f"| MF 6.1 / {name} | | {ratio:.2f}x (target <= 1.3x: {'met' if ratio <= 1.3 else 'MISSED'}) |")
    print(f"load after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()

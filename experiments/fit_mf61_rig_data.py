"""Write configs/fit_mf61_rig_data/rig.csv: the rig tables of configs/fit_mf61_rig.toml, from a known MF 6.1 tire.

The tire is configs/tires/passenger_mf61.tir (its coefficients are the fit's [truth]). At two inflation
pressures (180 and 260 kPa, either side of its NOMPRES of 220 kPa) and two loads (2.5 and 5.5 kN) the table
has an Fx sweep over slip ratio -0.25..0.25 and a cornering sweep over slip angle -0.2..0.2 rad (21 points
each) whose rows measure Fy and the aligning moment Mz. Gaussian noise of 40 N (1 % of FNOMIN) is on every
force and of 1 N m on every moment (seed 0). The pressure column lets the fit tell PPX1 and PPY1 (the slip
stiffnesses' pressure sensitivity) apart from PKX1 and PKY1; the Mz column carries QBZ1, QCZ1 and QDZ1 (the
pneumatic trail's stiffness, shape and peak). tests/identify/test_identify_rig_mf61.py regenerates it and
compares.

    python experiments/fit_mf61_rig_data.py
"""

from pathlib import Path

import jax
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
TIR = ROOT / "configs" / "tires" / "passenger_mf61.tir"
LOADS = (2500.0, 5500.0)
PRESSURES = (180000.0, 260000.0)
SLIP_RATIOS = np.linspace(-0.25, 0.25, 21)
SLIP_ANGLES = np.linspace(-0.2, 0.2, 21)
NOISE_F, NOISE_MZ, SEED = 40.0, 1.0, 0
"""The noise standard deviations [N], [N m] and the generator's seed."""


def rig(noise: bool = True):
    """The rig table (`jaxwheel.identify.rig.RigTable`): the law's closed form (`MagicFormula.evaluate`) at
    each row's pressure, plus the noise unless `noise` is False."""
    import equinox as eqx

    from jaxwheel.identify.rig import RIG_SPEED, RigTable
    from jaxwheel.tire.magic_formula import from_tir

    truth = from_tir(TIR)
    k, a = SLIP_RATIOS, SLIP_ANGLES
    z_k, z_a = np.zeros_like(k), np.zeros_like(a)
    cols: dict = {c: [] for c in ("slip_ratio", "slip_angle", "f_n", "pressure", "f_long", "f_lat", "Mz")}
    evaluate = jax.jit(lambda m, *x: m.evaluate(*x))
    for p in PRESSURES:
        law = eqx.tree_at(lambda m: m.INFLPRES, truth, p)
        for fz in LOADS:
            kappa, alpha = np.concatenate([k, z_a]), np.concatenate([z_k, a])
            out = evaluate(law, kappa, alpha, np.full(kappa.shape, fz), 0.0, 1.0, RIG_SPEED)
            is_x = np.arange(kappa.size) < k.size
            cols["slip_ratio"].append(kappa)
            cols["slip_angle"].append(alpha)
            cols["f_n"].append(np.full(kappa.shape, fz))
            cols["pressure"].append(np.full(kappa.shape, p))
            cols["f_long"].append(np.where(is_x, np.asarray(out.Fx), np.nan))
            cols["f_lat"].append(np.where(is_x, np.nan, np.asarray(out.Fy)))
            cols["Mz"].append(np.where(is_x, np.nan, np.asarray(out.Mz)))
    c = {name: np.concatenate(v) for name, v in cols.items()}
    if noise:
        rng = np.random.default_rng(SEED)
        for name, sd in (("f_long", NOISE_F), ("f_lat", NOISE_F), ("Mz", NOISE_MZ)):
            c[name] = c[name] + sd * rng.standard_normal(c[name].size)  # NaN stays NaN: not measured there
    return RigTable(
        "rig",
        c["slip_ratio"],
        c["slip_angle"],
        c["f_n"],
        np.zeros_like(c["f_n"]),
        {s: c[s] for s in ("f_long", "f_lat", "Mz")},
        ("f_long", "f_lat", "Mz"),
        {"f_long": NOISE_F, "f_lat": NOISE_F, "Mz": NOISE_MZ} if noise else {},
        pressure=c["pressure"],
    )


if __name__ == "__main__":
    jax.config.update("jax_enable_x64", True)
    from jaxwheel.identify.rig import write_rig_csv

    out = ROOT / "configs" / "fit_mf61_rig_data" / "rig.csv"
    out.parent.mkdir(exist_ok=True)
    write_rig_csv(rig(), out)
    print("wrote", out)

"""Write configs/fit_mf_rig_data/rig.csv: the rig tables of configs/fit_mf_rig.toml, from a known tire.

The tire is configs/tires/passenger_mf52.tir (its coefficients are the fit's [truth]); the table has
an Fx sweep over slip ratio -0.3..0.3 and an Fy sweep over slip angle -0.25..0.25 rad (31 points each)
at 2, 4 and 6 kN, with Gaussian noise of 1 % of the nominal load (40 N) on every force (seed 0).
tests/identify/test_identify_rig.py regenerates it and compares.

    python experiments/fit_mf_rig_data.py
"""

from pathlib import Path

import jax
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
LOADS = (2000.0, 4000.0, 6000.0)
SLIP_RATIOS = np.linspace(-0.3, 0.3, 31)
SLIP_ANGLES = np.linspace(-0.25, 0.25, 31)
NOISE, SEED = 0.01, 0


def rig(noise=NOISE):
    from jaxwheel.identify.rig import synthetic_rig
    from jaxwheel.tire.magic_formula import from_tir

    truth = from_tir(ROOT / "configs" / "tires" / "passenger_mf52.tir")
    return synthetic_rig(truth, LOADS, SLIP_RATIOS, SLIP_ANGLES, noise=noise, seed=SEED)


if __name__ == "__main__":
    jax.config.update("jax_enable_x64", True)
    from jaxwheel.identify.rig import write_rig_csv

    out = ROOT / "configs" / "fit_mf_rig_data" / "rig.csv"
    out.parent.mkdir(exist_ok=True)
    write_rig_csv(rig(), out)
    print("wrote", out)

"""A car's Magic Formula tires identified per axle from vehicle tests: the example data of
configs/fit_car_mf.toml.

    python experiments/identify_car_mf.py --write-example   # regenerate configs/fit_car_mf_data/*.csv
    python experiments/identify_car_mf.py                   # identifiability per run, then the fit

The data: the runs of configs/fit_car_mf.toml (a straight braking test and a step steer of the car
of configs/car_split_mu_braking.toml on configs/tires/passenger_mf52.tir), sampled at 50 Hz over
the fit's window (0 .. 1.2 s), simulated with the coefficients of its [truth]
(`jaxwheel.identify.synthetic.vehicle_example_runs`), with Gaussian noise of 1 % of each signal's
standard deviation over its run (seed 7). The identifiability table and the fit are those of
experiments/identify_car.py, on this config.
"""

from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

from jaxwheel.identify import synthetic as syn  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "fit_car_mf.toml"
TIMES = np.round(np.arange(0.0, 1.2 + 1e-9, 0.02), 10)
"""50 Hz over the window: the brakes ramp up (0.5 .. 0.7 s) and the wheels steer (0.5 .. 0.6 s)."""
NOISE, SEED = 0.01, 7


def example_runs(noise=NOISE, seed=SEED):
    # the forward solve alone (starts=0): the fit's eight-direction Jacobian of the Magic Formula car is
    # a far larger program to compile (docs/performance.md)
    return syn.vehicle_example_runs(CONFIG, {"braking": TIMES, "step_steer": TIMES}, noise=noise, seed=seed, starts=0)


def main():
    import identify_car

    identify_car.main(CONFIG, example_runs, "fit_car_mf_data", __doc__)


if __name__ == "__main__":
    main()

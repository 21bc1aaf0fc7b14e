"""A car's tires identified from vehicle tests: the example data of configs/fit_car.toml, and
which parameters each test identifies.

    python experiments/identify_car.py --write-example   # regenerate configs/fit_car_data/*.csv
    python experiments/identify_car.py                   # identifiability per run, then the fit

The data: the runs of configs/fit_car.toml (a split-mu braking test and a step steer of the car
of configs/car_split_mu_braking.toml), sampled at 50 Hz from 0 to 2 s, simulated with the tire
parameters of its [truth] (`jaxwheel.identify.synthetic.vehicle_example_runs`), with Gaussian
noise of 1 % of each signal's standard deviation over its run (seed 7).

Identifiability: the Gauss-Newton standard errors at the truth (known noise) of each run alone
and of both together, with the reasons `jaxwheel.identify.uncertainty` gives for a parameter it
cannot determine; then `jaxwheel fit`'s own path (`report.run_fit`) on the written files.
"""

import argparse
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

from jaxwheel.identify import synthetic as syn  # noqa: E402
from jaxwheel.identify.data import write_csv  # noqa: E402
from jaxwheel.identify.problem import Problem, batch_linearise  # noqa: E402
from jaxwheel.identify.uncertainty import uncertainty  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "fit_car.toml"
TIMES = np.round(np.arange(0.0, 2.0 + 1e-9, 0.02), 10)
"""50 Hz for 2 s: the brakes ramp up (0.5 .. 0.7 s) and the wheel steers (0.5 .. 0.6 s) early in it."""
NOISE, SEED = 0.01, 7


def example_runs(noise=NOISE, seed=SEED):
    return syn.vehicle_example_runs(CONFIG, {"split_mu_braking": TIMES, "step_steer": TIMES}, noise=noise, seed=seed)


def identifiability(runs, param, truth):
    """Relative standard errors at the truth per run and for all runs; prints a table."""
    theta = param.unconstrained(truth)
    cases = [(r.name, [r]) for r in runs] + [("both", runs)]
    print(f"{'runs':<18}" + "".join(f"{n:>18}" for n in param.names))
    for label, rs in cases:
        pb = Problem.build(None, rs, param, rtol=1e-6, atol=1e-8, max_steps=262144)
        # the fits' own linearisation (one start), which `fit` hands to `uncertainty` as well
        r, J = batch_linearise(pb, theta[None])
        u = uncertainty(pb, theta, known_noise=True, jac=np.asarray(J)[0], res=np.asarray(r)[0])
        cells = [
            f"{100 * se / v:>16.3g} %" if ok else f"{'not identifiable':>18}"
            for se, v, ok in zip(u.se, u.values, u.identifiable)
        ]
        print(f"{label:<18}" + "".join(cells))
        for n, ok, why in zip(u.names, u.identifiable, u.reasons):
            if not ok:
                print(f"{'':<18}{n}: {why}")


def main(config=CONFIG, example_runs=example_runs, data_dir="fit_car_data", doc=__doc__):
    """`--write-example`: the example data of `config` into configs/`data_dir`; else the identifiability
    table of its runs and the fit (shared by experiments/identify_car_mf.py)."""
    ap = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--write-example", action="store_true", help=f"write configs/{data_dir}/*.csv and stop")
    args = ap.parse_args()
    t = time.perf_counter()
    runs, param, truth = example_runs()
    print(f"simulated {len(runs)} runs in {time.perf_counter() - t:.1f} s (compilation included)")
    if args.write_example:
        for r in runs:
            print("wrote", write_csv(config.parent / data_dir / f"{r.name}.csv", r.data.times, r.data.signals))
        return
    identifiability(runs, param, truth)
    from jaxwheel.config.fit import load_fit_config
    from jaxwheel.identify.report import run_fit, summary, table

    cfg = load_fit_config(config)
    _, res = run_fit(cfg, progress=False)
    print("\n".join(summary(res)))
    print(table(res, cfg.truth))


if __name__ == "__main__":
    main()

"""Fit the example datasets of each kind and write the figures of docs/identification.md.

    python experiments/identify_examples.py --write-data   # regenerate the slip-curve tables
    python experiments/identify_examples.py                # fit configs/fit_example.toml (time series),
                                                           # fit_slip_curve.toml (rig tables) and
                                                           # fit_mixed.toml (both), figures to docs/

The time-series data (configs/fit_example_data/{burnout,braking,drive_ramp,sideslip}.csv) come
from `experiments/identify_synthetic.py --write-example`. Each fit runs as `jaxwheel fit` does
(`jaxwheel.identify.report`), and its table and times are printed.
"""

import argparse
import shutil
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

from jaxwheel.identify import synthetic as syn  # noqa: E402
from jaxwheel.config.fit import load_fit_config  # noqa: E402
from jaxwheel.identify.curves import write_slip_curve  # noqa: E402
from jaxwheel.identify.report import run_fit, summary, table, write_outputs  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "configs" / "fit_example_data"
CONFIGS = ("fit_example.toml", "fit_slip_curve.toml", "fit_mixed.toml")


def write_data():
    # a rig at four rolling speeds (0.5 m/s: the minimum thresholds act; 3, 6 m/s: the fractions), 1 % noise
    t = syn.slip_curve_table((0.5, 1.5, 3.0, 6.0), noise=0.01, seed=7, name="rig")
    print("wrote", write_slip_curve(DATA / "rig_slip_curves.csv", t.v_slip_long, t.w_roll, t.f_n, t.values))
    # two speeds for the mixed fit, noise sigma 0.2 N (the config weights f_long by 1 / 0.2^2)
    import numpy as np

    t = syn.slip_curve_table((1.0, 3.0), seed=8, name="rig")
    f = t.values["f_long"] + np.random.default_rng(8).normal(0.0, 0.2, t.v_slip_long.size)
    print("wrote", write_slip_curve(DATA / "rig_two_speeds.csv", t.v_slip_long, t.w_roll, t.f_n, {"f_long": f}))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--write-data", action="store_true")
    ap.add_argument("--out", default=str(ROOT / "docs"))
    args = ap.parse_args()
    if args.write_data:
        write_data()
        return
    docs = Path(args.out)
    docs.mkdir(parents=True, exist_ok=True)
    for name in CONFIGS:
        cfg = load_fit_config(ROOT / "configs" / name)
        t = time.perf_counter()
        problem, res = run_fit(cfg, progress=False)
        print(f"{name}: {time.perf_counter() - t:.1f} s")
        print("\n".join(summary(res)))
        print(table(res, cfg.truth))
        files = write_outputs(cfg, problem, res, cfg.output_directory)
        for f in files:
            if f.suffix == ".png" and ("rig" in f.name or "burnout" in f.name):
                shutil.copy(f, docs / f.name)
                print("  figure", docs / f.name)


if __name__ == "__main__":
    main()

"""Tire identification on synthetic data: recovery error per parameter, fit time, converged starts.

Generates the four manoeuvres of issue 4 (burnout from rest, braking with a ramped
brake torque until the wheel locks, a drive-torque ramp from rest, a sideslip run;
`jaxwheel.identify.synthetic`) with known parameters, adds 0 %, 1 % and 5 % noise,
fits the slip-curve parameters from random starts and tabulates the results.

    python experiments/identify_synthetic.py                 # table + docs/fit_slip_curve.png
    python experiments/identify_synthetic.py --write-example # regenerate configs/fit_example_data/*.csv

The optimiser comparison and the cost of the derivatives are benchmarks/identify.py.
"""

import argparse
import json
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

from jaxwheel import identify as idf  # noqa: E402
from jaxwheel.identify import synthetic as syn  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
NAMES = ("mu_A", "mu_S", "sAdhesion", "sSlide")


def run_case(noise, *, names, optimizer, starts, steps, seed, duration, n_samples, spread):
    runs = syn.generate(noise=noise, duration=duration, n_samples=n_samples, seed=seed)
    base = syn.reference_wheel(**{k: 1.0 * v for k, v in syn.TRUTH.items()})
    truth = {k: syn.TRUTH[k] for k in names}
    bounds = {k: (v / spread, v * spread) for k, v in truth.items()}
    param = idf.Parametrisation(names, idf.base_values(base), bounds=bounds)
    problem = idf.Problem.build(base, runs, param)
    # the first start 30 % off in every parameter, the others a shifted Halton sample of the box
    first = param.unconstrained({k: v * 1.3 for k, v in truth.items()}, margin=idf.params.START_MARGIN)
    theta0s = np.concatenate([first[None], param.sample(starts - 1, seed + 1)])
    res = idf.fit(problem, theta0s, optimizer=optimizer, steps=steps, known_noise=False)
    converged = int(
        np.sum(np.all(np.abs(res.fitted_all / np.array([truth[k] for k in names]) - 1) < max(0.01, 5 * noise), axis=1))
    )
    return problem, res, truth, converged


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--optimizer", default="lm")
    ap.add_argument("--starts", type=int, default=8)
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--noise", type=float, nargs="*", default=[0.0, 0.01, 0.05])
    ap.add_argument("--params", nargs="*", default=list(NAMES))
    ap.add_argument("--duration", type=float, default=1.0)
    ap.add_argument("--samples", type=int, default=101)
    ap.add_argument("--spread", type=float, default=1.6, help="starts log-uniform in truth/spread .. truth*spread")
    ap.add_argument("--write-example", action="store_true")
    ap.add_argument("--out", default=str(ROOT / "docs"))
    args = ap.parse_args()
    names = tuple(args.params)

    if args.write_example:
        runs = syn.generate(noise=0.01, duration=1.0, n_samples=101, seed=42)
        for r in runs:
            print(
                "wrote",
                idf.write_csv(ROOT / "configs" / "fit_example_data" / f"{r.name}.csv", r.data.times, r.data.signals),
            )
        return

    rows, summary = [], {}
    last = None
    for noise in args.noise:
        problem, res, truth, converged = run_case(
            noise,
            names=names,
            optimizer=args.optimizer,
            starts=args.starts,
            steps=args.steps,
            seed=0,
            duration=args.duration,
            n_samples=args.samples,
            spread=args.spread,
        )
        # later noise levels reuse the compiled fit (same shapes): their time is the fit itself
        u = res.uncertainty
        for k, n in enumerate(names):
            err = 100 * (res.fitted[n] - truth[n]) / truth[n]
            flag = "" if u.identifiable[k] else " (not identifiable)"
            rows.append(
                (
                    f"{100 * noise:g} %",
                    n,
                    truth[n],
                    res.fitted[n],
                    err,
                    u.se[k],
                    abs(res.fitted[n] - truth[n]) / u.se[k] if u.se[k] > 0 else np.nan,
                    flag,
                )
            )
        summary[noise] = dict(
            wall=res.wall_time, agree=res.agree, converged=converged, starts=args.starts, loss=res.loss
        )
        print(
            f"noise {100 * noise:g} %: best loss {res.loss:.4g}, {res.agree}/{args.starts} starts agree, "
            f"{converged} within tolerance of the truth, {res.wall_time:.1f} s",
            flush=True,
        )
        last = (problem, res)

    lines = [
        "| noise | parameter | truth | fitted | error % | std err | abs(err)/SE |",
        "|---|---|---|---|---|---|---|",
    ]
    for noise, n, tv, fv, err, se, z, flag in rows:
        lines.append(f"| {noise} | {n}{flag} | {tv:.4g} | {fv:.5g} | {err:+.3f} | {se:.2g} | {z:.2f} |")
    lines += [
        "",
        "| noise | fit wall time (s; the first includes compilation) | starts agreeing with best | starts within tolerance of truth |",
        "|---|---|---|---|",
    ]
    for noise, s in summary.items():
        lines.append(
            f"| {100 * noise:g} % | {s['wall']:.1f} | {s['agree']}/{s['starts']} | {s['converged']}/{s['starts']} |"
        )
    _, res = last
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    from jaxwheel import viz

    true = {**syn.TRUTH}
    fitted = {**syn.TRUTH, **res.fitted}
    viz.plot_slip_curve(
        [true, fitted],
        out / "fit_slip_curve.png",
        rolling_speed=[0.0, 3.0],
        labels=["true, r|w|=0", "true, r|w|=3 m/s", "fitted, r|w|=0", "fitted, r|w|=3 m/s"],
        title=f"slip curve: true vs fitted ({100 * args.noise[-1]:g} % noise)",
    )
    text = "\n".join(lines)
    print(text)
    (out / "fit_synthetic_table.md").write_text(text + "\n")
    (out / "fit_synthetic.json").write_text(json.dumps({str(k): v for k, v in summary.items()}, indent=2))
    print("wrote", out / "fit_synthetic_table.md", out / "fit_slip_curve.png")


if __name__ == "__main__":
    main()

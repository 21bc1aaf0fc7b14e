"""Synthetic identification data: manoeuvres simulated with known parameters, plus noise.

The four manoeuvres of issue 4 (signs as in `jaxwheel.torque`: an upright wheel
rolling toward +x spins about -z, a drive torque on it is negative, a brake
torque positive):

- `burnout`: spun up on the ground from rest, der_angles = (0, 25, 0);
- `braking`: rolling at 3 m/s, a brake torque ramped up until the wheel locks;
- `drive_ramp`: from rest, a drive torque ramped until the wheel spins;
- `sideslip`: rolling at 3 m/s, launched 0.3 rad off its heading.
"""

import dataclasses

import jax
import numpy as np

from ..simulate import simulate_batch
from ..state import initial_state
from ..torque import ConstantTorque, PiecewiseLinearTorque
from ..wheel import SlippingWheel, SlipWheelJoint, WheelBody
from .curves import SlipCurve
from .data import Measurements, Run
from .problem import torque_table
from .signals import split_signal

TRUTH = dict(mu_A=0.9, mu_S=0.6, sAdhesion=0.05, sSlide=0.15, vAdhesion_min=0.05, vSlide_min=0.15)
"""Slip-law parameters the synthetic data are generated with."""
SIGNALS = ("w_axis", "v_0_x", "v_0_z", "f_long", "f_lat")
"""Measured signals: spin rate (w_axis = w_roll for these upright wheels, without the angle
continuation), centre velocity and contact forces."""


def reference_wheel(**joint) -> SlippingWheel:
    """The reference body (radius 0.3, m 2, I_axis 0.06, I_long 0.12) with the given joint values."""
    return SlippingWheel(SlipWheelJoint(**{**TRUTH, **joint}), WheelBody(m=2.0, I_axis=0.06, I_long=0.12))


def manoeuvres(duration: float = 1.0) -> dict:
    """{name: (initial-state kwargs, torque, signals)} of the four manoeuvres, `duration` seconds each."""
    T = duration
    return {
        "burnout": (dict(der_angles=(0.0, 25.0, 0.0)), ConstantTorque(0.0), ("w_axis", "v_0_x", "f_long")),
        # the brake torque passes the adhesion limit mu_A f_n radius (5.3 N m) near 0.75 T; locked near 0.9 T
        "braking": (
            dict(vx=3.0, der_angles=(0.0, -10.0, 0.0)),
            PiecewiseLinearTorque((0.0, T), (0.0, 7.0)),
            ("w_axis", "v_0_x", "f_long"),
        ),
        "drive_ramp": (dict(), PiecewiseLinearTorque((0.0, T), (0.0, -8.0)), ("w_axis", "v_0_x", "f_long")),
        # f_long is left out here: it is a small difference (|v_slip_long| << v_slip) dominated by solver error
        "sideslip": (
            dict(vx=3.0, angles=(0.3, 0.0, 0.0), der_angles=(0.0, -10.0 * np.cos(0.3), 0.0)),
            ConstantTorque(0.0),
            ("w_axis", "v_0_x", "v_0_z", "f_lat"),
        ),
    }


def slow_launches(duration: float = 1.0) -> dict:
    """Sliding launches without spin at 0.5-0.8 m/s: the rolling speed radius*|w_roll| stays below
    0.8 m/s, so vAdhesion = vAdhesion_min and vSlide = vSlide_min throughout, and the data
    cannot tell sAdhesion or sSlide (they never enter the friction law)."""
    return {
        "launch_0.5": (dict(vx=0.5), ConstantTorque(0.0), ("w_axis", "v_0_x", "f_long")),
        "launch_0.6": (dict(vx=0.6), ConstantTorque(0.0), ("w_axis", "v_0_x", "f_long")),
        "launch_0.7": (dict(vx=0.7), ConstantTorque(0.0), ("w_axis", "v_0_x", "f_long")),
        # (a slow sideways launch would topple: no spin to keep it upright; v_0_z, f_lat stay 0)
        "launch_0.8": (dict(vx=0.8), ConstantTorque(0.0), ("w_axis", "v_0_x", "f_long", "v_0_z", "f_lat")),
    }


def generate(
    names=None,
    *,
    truth=None,
    duration: float = 1.0,
    n_samples: int = 101,
    noise: float = 0.0,
    seed: int = 0,
    wheel: SlippingWheel | None = None,
    table: dict | None = None,
    rtol: float = 1e-10,
    atol: float = 1e-10,
    solver=None,
) -> list[Run]:
    """Simulate the named manoeuvres (of `table`, default `manoeuvres(duration)`) with `truth`
    and return them as `Run`s, solved at `rtol`, `atol` by `solver` (default Tsit5, as the fits;
    another diffrax solver, e.g. `diffrax.Dopri8()`, makes data the fits' own method did not).

    Noise: Gaussian, standard deviation `noise` times the standard deviation of
    each signal over its run (so 0.01 is "1 % noise"); the runs carry that sigma,
    so the default weights are 1/sigma^2 (see `add_noise`).
    """
    wheel = wheel if wheel is not None else reference_wheel(**(truth or {}))
    table = table if table is not None else manoeuvres(duration)
    names = list(names or table)
    ts = np.linspace(0.0, duration, n_samples)
    # all manoeuvres in one batched solve: their torques as piecewise-linear tables of one
    # length (a constant becomes a flat table whose points lie after the run), and only the
    # measured variables kept
    n = max(2, *(np.size(getattr(table[k][1], "times", ())) for k in names))
    tabs = [torque_table(table[k][1], duration, n) for k in names]
    tau = PiecewiseLinearTorque(np.stack([a for a, _ in tabs]), np.stack([b for _, b in tabs]))
    w = SlippingWheel(wheel.joint, wheel.body, wheel.g, wheel.n, tau=tau)
    states = [initial_state(wheel, **table[k][0]) for k in names]
    state0 = jax.tree_util.tree_map(lambda *a: np.stack([np.asarray(x) for x in a]), *states)
    outputs = tuple(dict.fromkeys(split_signal(sig)[0] for k in names for sig in table[k][2]))
    tr = simulate_batch(w, state0, ts, rtol=rtol, atol=atol, outputs=outputs, solver=solver)
    runs = []
    for i, name in enumerate(names):
        if int(tr.status[i]) != 0:
            raise RuntimeError(f"manoeuvre {name}: {tr.messages()[i]}")
        init, tau_i, signals = table[name]
        data = {}
        for sig in signals:
            base, comp = split_signal(sig)
            v = np.asarray(getattr(tr, base))[i]
            data[sig] = v if comp is None else v[:, comp]
        runs.append(
            Run(name=name, data=Measurements(ts, data, f"synthetic:{name}"), initial=init, tau=tau_i, signals=signals)
        )
    return add_noise(runs, noise, seed)


def add_noise(runs: list[Run], noise: float, seed: int = 0) -> list[Run]:
    """The runs with Gaussian noise of `noise` times each signal's standard deviation over its
    run added (a new realisation per seed, without simulating again), and that sigma set as
    the known noise; a signal that stays constant (0) gets no noise and weight 1."""
    rng = np.random.default_rng(seed)
    out = []
    for r in runs:
        data, sigma, weights = {}, {}, {}
        for sig in r.signals:
            v = np.asarray(r.data.signals[sig])
            sd = float(np.std(v))
            if sd > 1e-9 * (1.0 + float(np.max(np.abs(v)))):
                if noise > 0:
                    sigma[sig] = noise * sd
            else:  # no variance to weight by, no noise to add
                sd = 0.0
                weights[sig] = 1.0
            data[sig] = v + rng.normal(0.0, 1.0, v.shape) * noise * sd
        out.append(
            dataclasses.replace(r, data=Measurements(r.data.times, data, r.data.source), sigma=sigma, weights=weights)
        )
    return out


def slip_curve_table(
    speeds=(0.5, 1.5, 3.0, 6.0),
    *,
    truth=None,
    wheel: SlippingWheel | None = None,
    slips=None,
    f_n: float = 19.62,
    noise: float = 0.0,
    seed: int = 0,
    signal: str = "f_long",
    name: str = "rig",
) -> SlipCurve:
    """A steady-state slip-curve table as a tire rig measures it: at each rolling speed radius*|w_roll|
    in `speeds` [m/s], the friction at the slip velocities `slips` (default 24 from 2 mm/s to 2 m/s,
    log-spaced, both signs) and load `f_n`, from the steady-state law of `jaxwheel.identify.curves`
    with `truth`. Noise: Gaussian, `noise` times the signal's standard deviation over the table."""
    from .curves import steady_f_long

    wheel = wheel if wheel is not None else reference_wheel(**(truth or {}))
    j = wheel.joint
    joint = {
        k: float(np.asarray(getattr(j, k)))
        for k in ("mu_A", "mu_S", "sAdhesion", "sSlide", "vAdhesion_min", "vSlide_min", "radius", "v_small")
    }
    s = np.geomspace(2e-3, 2.0, 12) if slips is None else np.asarray(slips, float)
    s = np.concatenate([-s[::-1], s]) if slips is None else s
    V = np.repeat(np.asarray(speeds, float), s.size)
    v = np.tile(s, len(speeds))
    w = -V / joint["radius"]  # rolling toward +x spins about -z (sign does not enter: |w_roll|)
    fn = np.full(v.size, float(f_n))
    f = np.asarray(steady_f_long(joint, v, w, fn))
    value = f / fn if signal == "mu" else f
    rng = np.random.default_rng(seed)
    sd = float(np.std(value))
    value = value + rng.normal(0.0, 1.0, value.shape) * noise * sd
    return SlipCurve(
        name=name,
        v_slip_long=v,
        w_roll=w,
        f_n=fn,
        values={signal: value},
        signals=(signal,),
        sigma={signal: noise * sd} if noise > 0 else {},
        source=f"synthetic:{name}",
    )


# ---------------------------------------------------------------------- vehicle tests


def model_signals(problem, values: dict, starts: int = 1) -> np.ndarray:
    """The model's signals (runs, signals, samples) at physical `values` of the problem's fitted
    parameters, NaN where the problem has no data. Evaluated through the fits' own compiled
    linearisation (`batch_linearise` with `starts` copies of the point), so generating data for a
    fit of `starts` starts compiles nothing the fit would not compile anyway; `starts = 0`: through
    the residuals alone (`problem.residuals`, no tangents: a far smaller program to compile)."""
    from .problem import batch_linearise, residuals

    theta = problem.param.unconstrained(values)
    if starts:
        r = np.asarray(batch_linearise(problem, np.tile(theta, (starts, 1)))[0])[0]
    else:
        r = np.asarray(residuals(problem, theta))
    w, meas = np.asarray(problem.sqrtw), np.asarray(problem.meas)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(w > 0, meas + r[: w.size].reshape(w.shape) / w, np.nan)


def vehicle_runs(
    runs: list[Run],
    param,
    truth: dict,
    *,
    noise: float = 0.0,
    seed: int = 0,
    rtol: float = 1e-6,
    atol: float = 1e-8,
    max_steps: int = 262144,
    starts: int = 1,
) -> list[Run]:
    """Synthetic data for vehicle runs: each run's signals at its sample times simulated with the
    tire parameters `truth` (values of `param`'s fitted paths; the rest as the runs' cars have
    them), plus noise as `add_noise` (`noise` times each signal's standard deviation over its run,
    that sigma set as the known noise). `runs` give the cars, signals and sample times; their data
    values are not used. `starts`: as for `model_signals` (0: the forward solve alone)."""
    from .problem import Problem

    blank = [
        dataclasses.replace(
            r,
            data=Measurements(r.data.times, {s: np.zeros(r.data.times.shape) for s in r.signals}, r.data.source),
            weights={s: 1.0 for s in r.signals},
            sigma={},
        )
        for r in runs
    ]
    problem = Problem.build(None, blank, param, rtol=rtol, atol=atol, max_steps=max_steps)
    pred = model_signals(problem, truth, starts)
    out = []
    ts = np.asarray(problem.ts)
    for i, r in enumerate(blank):
        t = r.sample_times()
        idx = np.searchsorted(ts[i], t)
        keep = r.in_window()
        data = {}
        for s in r.signals:
            v = np.full(r.data.times.shape, np.nan)
            v[keep] = pred[i, problem.signals.index(s), idx]
            if not np.all(np.isfinite(v[keep])):
                raise RuntimeError(f"run {r.name!r}: the simulation with {truth} failed")
            data[s] = v
        out.append(dataclasses.replace(r, data=Measurements(r.data.times, data, f"synthetic:{r.name}"), weights={}))
    return add_noise(out, noise, seed)


def vehicle_example_runs(config_path, times: dict, **kwargs) -> tuple[list[Run], object, dict]:
    """The vehicle runs of a fit config (its [[runs]] with their vehicle configs, signals and
    windows) with synthetic data at `times` {run name: sample times} from its [truth]:
    (runs, parametrisation, truth). What `experiments/identify_car.py --write-example` writes to
    the config's data files; `kwargs` as for `vehicle_runs`."""
    import tomllib
    from pathlib import Path

    from ..config import fit as fitconfig
    from .params import Parametrisation, base_values, model_law

    path = Path(config_path)
    raw = tomllib.loads(path.read_text())
    cars = fitconfig.vehicle_configs(str(path), raw["runs"], path.parent)
    fit = raw["fit"]
    param = Parametrisation(
        tuple(fit["parameters"]),
        base_values(cars[0][1].model),
        tuple(fit.get("mu_S_ratio", (0.2, 1.0))),
        {k: tuple(v) for k, v in fit.get("bounds", {}).items()},
        model_law(cars[0][1].model),
    )
    runs = []
    for r, (name, vcfg) in zip(raw["runs"], cars):
        t = np.asarray(times[name], float)
        runs.append(
            Run(
                name=name,
                data=Measurements(t, {s: np.zeros(t.shape) for s in r["signals"]}, str(path)),
                initial=dict(vcfg.initial),
                tau=None,
                signals=tuple(r["signals"]),
                window=tuple(r["window"]) if "window" in r else None,
                t_initial=float(vcfg.initial["t0"]),
                vehicle=vcfg.model,
            )
        )
    truth = {k: float(v) for k, v in raw["truth"].items()}
    solver = raw.get("solver", {})
    kwargs = {"rtol": solver.get("rtol", cars[0][1].rtol), "atol": solver.get("atol", cars[0][1].atol), **kwargs}
    return vehicle_runs(runs, param, truth, **kwargs), param, truth

"""The fit config (TOML): fitted parameters, optimiser, starts, runs, and the fixed wheel.

    description = "..."
    [fit]      parameters (list), optimizer ('lm', 'gauss-newton', 'adam', 'lbfgs'), steps,
               seed, mu_S_ratio = [lo, hi], learning_rate, gradient ('forward', 'reverse': how
               adam and lbfgs differentiate), known_noise, rel_se_max,
               global_samples (points of the space-filling sample of the feasible set, 0: none),
               global_best (local fits start from this many of its best points),
               starts = [{name = value, ...}, ...]   explicit starts (every fitted parameter),
               continuation = [0.25] (LM first on these fractions of every run's time span, [] none),
               continuation_steps (iterations on each), tolerance (LM's termination test, default
               1e-5: tighten it for noise-free data, whose residuals are far below 1), law (with [tire]:
               a fit of that law's coefficients)
    [fit.start]   {name = value}: the guess, a start of its own (default: the fixed sections'
                  values, when they are feasible); must satisfy every constraint
    [fit.bounds]  {name = [lo, hi]}: the feasible box (default `params.default_box`: the law's FIT_BOUNDS, else a factor 2)
    [fit.posterior]  draws, warmup, chains, seed: sample the posterior by NUTS after the fit
                  (`jaxwheel.identify.posterior`; also `jaxwheel fit --posterior`)
    [fit.prior]   {name = "uniform" | {normal = [mean, sd]} | {lognormal = [median, sigma_log]}}
    [truth]    {name = value}: true values, when known (shown in the report)
    [joint], [body], [world], [solver]   as in simulation configs (`jaxwheel.config`)
    [output]   directory (relative to the working directory, as for every command), name, plot
    [[runs]]   name, kind ('time_series', the default, or 'slip_curve'), file (relative to the
               config file), signals, weights = {signal = w}, sigma = {signal = noise std},
               and for time series: window = [t0, t1], t_initial, [runs.initial], [runs.tau]
    [runs.initial]  x, z, angles, der_angles, vx, vz   (see `jaxwheel.initial_state`)
    [runs.tau]      value  or  times, values

A vehicle fit (a car's tires from vehicle tests) is one whose runs name a vehicle config:

    [[runs]]   name, vehicle (a vehicle config, relative to the fit config: the car, its tires,
               road, steering, drive and brake inputs, initial speed and t0), set = {"section.key" =
               value} (overrides of that config, as `--set`), file, signals (`jaxwheel.identify.signals.VEHICLE_SIGNALS`:
               speed, v_body_x, v_body_z, accel_body_x, accel_body_z, omega_body_y, heading,
               spin_rate_FL, ...), weights, sigma, window
    [fit] parameters   tire paths (`params.vehicle_fittable`): tire.mu_A (all four tires) or
               front.tire.mu_A and rear.tire.mu_A (per axle), likewise mu_S, sAdhesion, sSlide,
               vAdhesion_min, vSlide_min (or the [tire] law's coefficients), and where the cars' [tire]
               has a relaxation tire.relaxation.sigma_kappa, front.tire.relaxation.sigma_alpha, ...;
               [fit.start], [fit.bounds], [truth] use the same paths
    The runs' cars must have the same tires (the values of the parameters not fitted); [joint],
    [body] and [world] do not apply; [solver] rtol, atol, max_steps default to the first run's
    vehicle config.

Unknown sections and keys are errors naming the file and the key; a guess or start that breaks
a constraint is an error naming the constraint.
"""

import dataclasses
from pathlib import Path

import numpy as np

from ..identify.data import Run, read_measurements
from ..identify.optimisers import OPTIMIZERS
from ..identify.posterior import PosteriorSettings, parse_prior
from ..identify.params import Parametrisation, base_values, canonical, model_law
from ..identify.problem import GRADIENTS
from ..torque import parse_torque
from ..wheel import SlippingWheel, SlipWheelJoint, WheelBody
from . import toml
from .simulation import SCHEMA, check_value

FIT_KEYS: dict[str, object] = {
    "parameters": None,
    "optimizer": "lm",
    "steps": 40,
    "starts": [],
    "seed": 0,
    "mu_S_ratio": [0.2, 1.0],
    "learning_rate": 0.05,
    "gradient": "forward",
    "known_noise": False,
    "rel_se_max": 0.5,
    "start": {},
    "bounds": {},
    "global_samples": 256,
    "global_best": 3,
    "continuation": [0.25],
    "continuation_steps": 15,
    "posterior": None,
    "prior": {},
    "law": "triple_s",
    "tolerance": 1e-5,
}
RUN_KEYS = ("name", "kind", "file", "signals", "weights", "sigma", "window", "t_initial", "initial", "tau", "weight")
VEHICLE_RUN_KEYS = ("name", "vehicle", "set", "file", "signals", "weights", "sigma", "window")
CURVE_KEYS = ("name", "kind", "file", "signals", "weights", "sigma", "weight")
KINDS = ("time_series", "slip_curve")
OUTPUT_KEYS = {"directory": "out", "name": "fit", "plot": True}
SECTIONS = ("fit", "truth", "joint", "body", "world", "solver", "output", "runs", "tire")
"""The sections of a fit config ([[runs]] is an array of tables; `description` is a top-level key; [tire]: the
fixed coefficients of a rig fit with [fit] law = "magic_formula", `jaxwheel.config.tire`)."""


@dataclasses.dataclass(frozen=True)
class FitConfig:
    wheel: SlippingWheel
    runs: list
    param: Parametrisation
    optimizer: str
    steps: int
    starts: list
    """Explicit starts {name: value} (every fitted parameter), feasible."""
    seed: int
    learning_rate: float
    gradient: str
    known_noise: bool
    rel_se_max: float
    start: dict | None
    """The guess {name: value} (feasible), or None when there is none."""
    bounds: dict
    truth: dict
    rtol: float
    atol: float
    max_steps: int
    output_directory: Path
    output_name: str
    plots: bool
    source: str
    description: str = ""
    global_samples: int = 256
    global_best: int = 3
    curves: list = dataclasses.field(default_factory=list)
    """Slip-curve tables (`kind = "slip_curve"` runs)."""
    guess_from: str = "[fit.start]"
    """'[fit.start]', 'the fixed sections' or '' (no guess)."""
    posterior: PosteriorSettings | None = None
    """`[fit.posterior]` (None: no posterior unless the command line asks for one)."""
    prior: dict = dataclasses.field(default_factory=dict)
    """{name: Prior} of `[fit.prior]`."""
    continuation: tuple = (0.25,)
    """Fractions of every run's time span LM fits first (`jaxwheel.identify.fit.fit`)."""
    continuation_steps: int = 15
    tolerance: float = 1e-5
    """LM's termination test ([fit] tolerance): theta and every weighted residual moved by less than
    tolerance (1 + |value|) in a step (`jaxwheel.identify.fit.fit`'s rtol and atol)."""
    law: str = "triple_s"
    """The wheel's slip law ([fit] law; [tire] its fixed coefficients)."""
    template: object = None
    """The [tire] .tir file (`jaxwheel.tire.tir.TirFile`) of a law fit: the template of OUTDIR/NAME.tir."""


def _number(where, name, v) -> float:
    return toml.number(where, name, v, finite=True)


def _window(rw, window):
    """A run's window = [t0, t1] with t0 < t1, as a tuple (None when not given)."""
    if window is None:
        return None
    if not (
        isinstance(window, list)
        and len(window) == 2
        and _number(rw, "window", window[0]) < _number(rw, "window", window[1])
    ):
        raise ValueError(f"{rw}: window = {window!r}: must be [t0, t1] with t0 < t1")
    return tuple(window)


def _weights(rw, r) -> dict:
    """A run's weights = {signal = w} and sigma = {signal = noise std}, as `Run` takes them."""
    return {key: {k: _number(rw, f"{key}.{k}", v) for k, v in r.get(key, {}).items()} for key in ("weights", "sigma")}


def parse_fit_config(
    text: str, where: str = "<fit config>", base_dir: Path | None = None, overrides: dict | None = None
) -> FitConfig:
    """Parse a fit config; data files are read (and checked) now; `overrides` maps 'section.key' to values."""
    base_dir = Path(base_dir or ".")
    raw = toml.apply_overrides(toml.loads(text, where), overrides, "fit.steps")
    toml.check_sections(where, raw, SECTIONS, top_level=("description", "runs"))
    runs_raw = raw.get("runs")
    vehicle_mode = isinstance(runs_raw, list) and any(isinstance(r, dict) and "vehicle" in r for r in runs_raw)
    from .tire import check_law_fit, is_law_fit

    if is_law_fit(raw):  # its sections as the schema reads them ([tire], rig tables, the wheel for time series)
        check_law_fit(raw, where, base_dir)
    if vehicle_mode:
        for sec in ("joint", "body", "world"):
            if sec in raw:
                raise ValueError(
                    f"{where}: [{sec}] does not apply to a vehicle fit (its runs name vehicle configs, "
                    "which hold the car and its tires)"
                )
    for sec in ("joint", "body", "world", "solver"):
        for k, v in toml.table(where, sec, raw.get(sec, {}), SCHEMA[sec]).items():
            check_value(where, k, v, sec)
    fit = raw.get("fit")
    if fit is None:
        raise ValueError(f"{where}: missing [fit] section (parameters = [...] at least)")
    toml.table(where, "fit", fit, FIT_KEYS)
    fit = {**FIT_KEYS, **fit}
    params = fit["parameters"]
    cars = vehicle_configs(where, runs_raw, base_dir) if vehicle_mode else None
    law = fit.get("law", "triple_s")
    wheel = None if vehicle_mode else _wheel(where, raw, law, base_dir)
    model = cars[0][1].model if cars else wheel
    fittable = list(base_values(model))
    if not (isinstance(params, list) and params and all(isinstance(p, str) for p in params)):
        raise ValueError(
            f"{where}: [fit] parameters = {params!r}: a non-empty list of names from {', '.join(fittable)}"
        )
    # a wheel's registry paths (joint.mu_A, body.m, tire.PDX1) are its fields' names
    params = [canonical(p, vehicle_mode) for p in params]
    fit = {
        **fit,
        **{
            k: {canonical(n, vehicle_mode): v for n, v in fit[k].items()}
            for k in ("start", "bounds", "prior")
            if isinstance(fit[k], dict)
        },
    }
    if isinstance(fit["starts"], list):
        fit["starts"] = [
            {canonical(n, vehicle_mode): v for n, v in st.items()} if isinstance(st, dict) else st
            for st in fit["starts"]
        ]
    from .. import parameters as registry
    from ..identify.params import RELAXATION

    for p in params:  # a relaxation length of tires without transient slip: say what is missing
        relax = registry.is_relaxation(p) if vehicle_mode else p in RELAXATION
        if relax and p not in fittable:
            shown = p if vehicle_mode else registry.RELAXATION + p
            raise ValueError(f"{where}: [fit] parameters: {registry.no_relaxation(shown)}")
    bad = [p for p in params if p not in fittable]
    if bad:
        kind = "a vehicle fit (its runs name vehicle configs)" if vehicle_mode else "a wheel fit"
        raise ValueError(
            f"{where}: [fit] parameters: {bad} cannot be fitted in {kind}; choose from {', '.join(fittable)}"
        )
    if fit["optimizer"] not in OPTIMIZERS:
        raise ValueError(f"{where}: [fit] optimizer = {fit['optimizer']!r}: choose one of {', '.join(OPTIMIZERS)}")
    if fit["gradient"] not in GRADIENTS:
        raise ValueError(f"{where}: [fit] gradient = {fit['gradient']!r}: choose one of {', '.join(GRADIENTS)}")
    cont = fit["continuation"]
    if not (
        isinstance(cont, list)
        and all(isinstance(f, (int, float)) and not isinstance(f, bool) and 0 < f < 1 for f in cont)
        and cont == sorted(cont)
    ):
        raise ValueError(
            f"{where}: [fit] continuation = {cont!r}: a list of increasing fractions of the runs' "
            "time span, each in (0, 1) (e.g. [0.25]; [] fits the whole runs at once)"
        )
    for k, least in (("steps", 1), ("seed", 0), ("global_samples", 0), ("global_best", 0), ("continuation_steps", 1)):
        toml.integer(where, f"[fit] {k}", fit[k], least)
    if fit["global_samples"] and fit["global_best"] > fit["global_samples"]:
        raise ValueError(
            f"{where}: [fit] global_best = {fit['global_best']} is more than global_samples = {fit['global_samples']}"
        )
    if not isinstance(fit["starts"], list):
        raise ValueError(
            f"{where}: [fit] starts = {fit['starts']!r}: must be a list of tables "
            "[{mu_A = ..., ...}, ...] (explicit starts); the number of starts taken from the global "
            "sample is [fit] global_best"
        )
    for k in ("learning_rate", "rel_se_max", "tolerance"):
        if _number(where, f"[fit] {k}", fit[k]) <= 0:
            raise ValueError(f"{where}: [fit] {k} = {fit[k]!r}: must be > 0")
    toml.boolean(where, "[fit] known_noise", fit["known_noise"])
    ratio = fit["mu_S_ratio"]
    if not (isinstance(ratio, list) and len(ratio) == 2):
        raise ValueError(f"{where}: [fit] mu_S_ratio = {ratio!r}: must be [lo, hi]")
    prior = {k: parse_prior(where, k, v) for k, v in toml.table(where, "fit.prior", fit["prior"], params).items()}
    posterior = None
    if fit["posterior"] is not None:
        post = toml.table(where, "fit.posterior", fit["posterior"], ("draws", "warmup", "chains", "seed", "method"))
        try:
            posterior = PosteriorSettings(**post, priors=prior)
        except (ValueError, TypeError) as e:
            raise ValueError(f"{where}: {e}") from None
    elif prior:
        try:
            PosteriorSettings(priors=prior)
        except ValueError as e:
            raise ValueError(f"{where}: {e}") from None
    start = {
        k: _number(where, f"[fit.start] {k}", v)
        for k, v in toml.table(where, "fit.start", fit["start"], params).items()
    }
    starts = []
    for i, st in enumerate(fit["starts"], 1):
        st = {
            k: _number(where, f"[fit] starts #{i} {k}", v)
            for k, v in toml.table(where, "fit", st, params, f" starts #{i}").items()
        }
        missing = [k for k in params if k not in st]
        if missing:
            raise ValueError(f"{where}: [fit] starts #{i} lacks {', '.join(missing)}: give every fitted parameter")
        starts.append(st)
    bounds = {}
    for k, v in toml.table(where, "fit.bounds", fit["bounds"], params).items():
        if not (isinstance(v, list) and len(v) == 2) or not _number(where, f"[fit.bounds] {k}", v[0]) < _number(
            where, f"[fit.bounds] {k}", v[1]
        ):
            raise ValueError(f"{where}: [fit.bounds] {k} = {v!r}: must be [lo, hi] with lo < hi")
        bounds[k] = (float(v[0]), float(v[1]))
    truth_raw = {canonical(k, vehicle_mode): v for k, v in raw.get("truth", {}).items()}
    truth = {k: _number(where, f"[truth] {k}", v) for k, v in toml.table(where, "truth", truth_raw, fittable).items()}
    out = raw.get("output", {})
    toml.table(where, "output", out, OUTPUT_KEYS)
    out = {**OUTPUT_KEYS, **out}
    solver = {**{k: v for k, v in SCHEMA["solver"].items()}, "rtol": 1e-8, "atol": 1e-8, **raw.get("solver", {})}
    if solver["method"] not in ("unrolled_tsit5", "tsit5"):
        # the fits' forward-mode Jacobians go through the explicit solver only
        raise ValueError(
            f"{where}: [solver] method = {solver['method']!r}: fits support only 'unrolled_tsit5' and 'tsit5'"
        )
    if not (isinstance(runs_raw, list) and runs_raw):
        raise ValueError(f"{where}: no [[runs]]: give at least one run with a data file")
    try:
        if vehicle_mode:
            fixed = base_values(cars[0][1].model)
            if "rtol" not in raw.get("solver", {}):
                solver["rtol"] = cars[0][1].rtol
            if "atol" not in raw.get("solver", {}):
                solver["atol"] = cars[0][1].atol
            if "max_steps" not in raw.get("solver", {}):
                solver["max_steps"] = cars[0][1].max_steps
        else:
            fixed = base_values(wheel)
        param = Parametrisation(tuple(params), fixed, tuple(float(x) for x in ratio), bounds, model_law(model))
    except ValueError as e:
        raise ValueError(f"{where}: {e}") from None
    # the guess and the explicit starts must be feasible: an error naming the constraint, before any solve
    guess = {**{k: v for k, v in fixed.items() if k in params}, **start}
    why = param.violation(guess)
    guess_from = "[fit.start]" if start else "the fixed sections"
    if why is not None:
        if start:
            raise ValueError(f"{where}: [fit.start] {why}")
        guess, guess_from = None, ""  # the fixed sections' values are only a default guess
    for i, st in enumerate(starts, 1):
        why = param.violation(st)
        if why is not None:
            raise ValueError(f"{where}: [fit] starts #{i}: {why}")
    runs, curves = [], []
    for i, r in enumerate(runs_raw, start=1):
        if not isinstance(r, dict):
            raise ValueError(f"{where}: [[runs]] #{i} must be a table")
        if vehicle_mode:
            runs.append(_vehicle_run(where, i, r, cars[i - 1], base_dir))
            continue
        kind = r.get("kind", "time_series" if law == "triple_s" else "slip_curve")  # a law fit's: rig tables
        if kind not in KINDS:
            raise ValueError(f"{where}: [[runs]] #{i}: kind = {kind!r}: choose one of {', '.join(KINDS)}")
        name = r.get("name", f"run{i}")
        if kind == "slip_curve":
            toml.table(where, f"[runs] #{i} (slip_curve)", r, CURVE_KEYS)
            curves.append(_slip_curve(where, name, r, base_dir))
            continue
        toml.table(where, f"[runs] #{i}", r, RUN_KEYS)
        run = series_run(where, name, r, base_dir)
        weight = _number(where, f"[runs] #{i} weight", r.get("weight", 1.0))
        if not weight > 0:
            raise ValueError(f"{where}: [[runs]] #{i} weight = {weight!r}: must be a number > 0")
        if weight != 1.0:
            run = dataclasses.replace(run, weights={s: weight * run.weight(s) for s in run.signals}, sigma={})
        runs.append(run)
    out_dir = Path(out["directory"])
    return FitConfig(
        wheel=wheel,
        runs=runs,
        param=param,
        optimizer=fit["optimizer"],
        steps=fit["steps"],
        starts=starts,
        seed=fit["seed"],
        learning_rate=float(fit["learning_rate"]),
        gradient=fit["gradient"],
        known_noise=fit["known_noise"],
        rel_se_max=float(fit["rel_se_max"]),
        start=guess,
        tolerance=float(fit["tolerance"]),
        bounds=bounds,
        truth=truth,
        rtol=float(solver["rtol"]),
        atol=float(solver["atol"]),
        max_steps=int(solver["max_steps"]),
        output_directory=out_dir,  # relative to the working directory, as every command's outputs
        output_name=str(out["name"]),
        plots=bool(out["plot"]),
        source=text,
        description=str(raw.get("description", "")),
        global_samples=fit["global_samples"],
        global_best=fit["global_best"],
        curves=curves,
        guess_from=guess_from,
        continuation=tuple(float(f) for f in cont),
        continuation_steps=fit["continuation_steps"],
        posterior=posterior,
        prior=prior,
        law=law,
        template=_template(raw, law, base_dir),
    )


def _wheel(where: str, raw: dict, law: str = "triple_s", base_dir: Path | None = None) -> SlippingWheel:
    """The fixed wheel of a wheel fit: [joint], [body], [world], and with [fit] law its slip law of [tire]
    (elastic contact unless [joint] says otherwise: a load-sensitive law needs it)."""
    from .tire import tire_relaxation

    joint = dict(raw.get("joint", {}))
    relaxation = tire_relaxation(raw.get("tire", {}), where, base_dir)  # transient slip: [tire] relaxation
    if relaxation is not None:
        joint["relaxation"] = relaxation
    if law != "triple_s":
        from .tire import tire_law

        joint = {
            "elastic_contact": True,
            **joint,
            "law": tire_law({**raw.get("tire", {}), "law": law}, where, base_dir),
        }
    try:
        return SlippingWheel(SlipWheelJoint(**joint), WheelBody(**raw.get("body", {})), **raw.get("world", {}))
    except ValueError as e:
        raise ValueError(f"{where}: {e}") from None


def _template(raw: dict, law: str, base_dir: Path):
    """The [tire] .tir file of a law fit (the template of the written one), None without one."""
    tire = raw.get("tire", {})
    if law == "triple_s" or "tir" not in tire:
        return None
    from ..tire import tir

    p = Path(tire["tir"])
    return tir.read_tir(p if p.is_absolute() else base_dir / p)


def series_run(where: str, name: str, r: dict, base_dir: Path) -> Run:
    """A wheel's measured time series from its [[runs]] table (its data file read and checked now)."""
    rw = f"{where}: run {name!r}"
    if "file" not in r or "signals" not in r:
        raise ValueError(f"{rw}: needs 'file' and 'signals'")
    init = toml.table(where, f"runs.initial ({name})", r.get("initial", {}), SCHEMA["initial"])
    for k, v in init.items():
        check_value(rw, k, v, "initial")
    tau_t = toml.table(where, f"runs.tau ({name})", r.get("tau", {}), SCHEMA["tau"])
    for k, v in tau_t.items():
        check_value(rw, k, v, "tau")
    window = _window(rw, r.get("window"))
    path = Path(r["file"])
    path = path if path.is_absolute() else base_dir / path
    try:
        data = read_measurements(path)
        return Run(
            name=name,
            data=data,
            initial=init,
            tau=parse_torque(tau_t, rw),
            signals=tuple(r["signals"]),
            window=window,
            t_initial=_number(rw, "t_initial", r.get("t_initial", 0.0)),
            **_weights(rw, r),
        )
    except ValueError as e:
        msg = str(e)
        if not (msg.startswith(str(path)) or msg.startswith(where)):
            # a Run's own message already names the run (and its file): add only the config
            msg = f"{where}: {msg}" if msg.startswith(f"run {name!r}") else f"{rw}: {msg}"
        raise ValueError(msg) from None


def vehicle_configs(where, runs_raw, base_dir):
    """(name, VehicleConfig) of every vehicle run, read now; their tires must agree."""
    from ..vehicle.car import Vehicle
    from .vehicle import load_vehicle_config

    out = []
    for i, r in enumerate(runs_raw, start=1):
        if not isinstance(r, dict):
            raise ValueError(f"{where}: [[runs]] #{i} must be a table")
        name = r.get("name", f"run{i}")
        toml.table(where, f"[runs] #{i}", r, VEHICLE_RUN_KEYS)
        rw = f"{where}: run {name!r}"
        if not isinstance(r.get("vehicle"), str):
            raise ValueError(
                f"{rw}: vehicle = {r.get('vehicle')!r}: every run of a vehicle fit names its vehicle "
                "config (a file name)"
            )
        overrides = r.get("set", {})
        if not isinstance(overrides, dict):
            raise ValueError(f'{rw}: set must be a table {{"section.key" = value}}')
        path = Path(r["vehicle"])
        path = path if path.is_absolute() else base_dir / path
        try:
            vcfg = load_vehicle_config(path, overrides)
        except OSError as e:
            raise ValueError(f"{rw}: vehicle = {r['vehicle']!r}: cannot read {path}: {e.strerror}") from None
        except ValueError as e:
            raise ValueError(f"{rw}: {e}") from None
        if not isinstance(vcfg.model, Vehicle):
            raise ValueError(f"{rw}: {path} is a quarter car; vehicle fits take a four-wheel car ([vehicle])")
        out.append((name, vcfg))
    first = base_values(out[0][1].model)
    for name, vcfg in out[1:]:
        other = base_values(vcfg.model)
        diff = [k for k in first if not np.isclose(first[k], other[k], rtol=1e-12, atol=0.0)]
        if diff:
            k = diff[0]
            raise ValueError(
                f"{where}: run {name!r}: its car's tires differ from run {out[0][0]!r}'s ({k} = "
                f"{other[k]:g}, not {first[k]:g}): the runs of a vehicle fit test one car"
            )
    return out


def _vehicle_run(where, i, r, named, base_dir):
    name, vcfg = named
    rw = f"{where}: run {name!r}"
    if "file" not in r or "signals" not in r:
        raise ValueError(f"{rw}: needs 'file' and 'signals'")
    window = _window(rw, r.get("window"))
    path = Path(r["file"])
    path = path if path.is_absolute() else base_dir / path
    try:
        data = read_measurements(path)
        return Run(
            name=name,
            data=data,
            initial=dict(vcfg.initial),
            tau=None,
            signals=tuple(r["signals"]),
            window=window,
            t_initial=float(vcfg.initial["t0"]),
            vehicle=vcfg.model,
            **_weights(rw, r),
        )
    except ValueError as e:
        msg = str(e)
        raise ValueError(msg if msg.startswith(str(path)) or msg.startswith(where) else f"{rw}: {msg}") from None


def _slip_curve(where, name, r, base_dir):
    """A `kind = "slip_curve"` run, read now: a rig table (columns slip_ratio, slip_angle, f_n, f_long, f_lat:
    `jaxwheel.identify.rig`) or a slip curve (v_slip_long or slip_ratio with v_0_x, w_roll, f_n, f_long, mu:
    `jaxwheel.identify.curves`), told apart by their columns; `weight` multiplies its weights."""
    from ..identify.curves import read_slip_curve
    from ..identify.rig import read_rig_table

    rw = f"{where}: run {name!r}"
    if "file" not in r:
        raise ValueError(f"{rw}: needs 'file'")
    path = Path(r["file"])
    path = path if path.is_absolute() else base_dir / path
    weight = _number(rw, "weight", r.get("weight", 1.0))
    if not weight > 0:
        raise ValueError(f"{rw}: weight = {weight!r}: must be a number > 0")
    try:
        with path.open(encoding="utf-8") as fh:
            header = fh.readline()
    except OSError as e:
        raise ValueError(f"{rw}: cannot read {path}: {e.strerror}") from None
    signals = tuple(r["signals"]) if "signals" in r else None
    try:
        if "slip_angle" in [h.strip() for h in header.split(",")]:
            if r.get("weights"):
                raise ValueError("a rig table takes sigma = {signal = N} and weight (a factor), not weights")
            return read_rig_table(path, name, signals, _weights(rw, r)["sigma"], weight)
        c = read_slip_curve(path, name=name, signals=signals, **_weights(rw, r))
        return c if weight == 1.0 else dataclasses.replace(c, weights={s: weight * c.weight(s) for s in c.signals})
    except ValueError as e:
        msg = str(e)
        raise ValueError(msg if msg.startswith(str(path)) else f"{rw}: {msg}") from None


def load_fit_config(path: str | Path, overrides: dict | None = None) -> FitConfig:
    """Read and parse a fit config file; its relative paths are relative to its folder."""
    path = Path(path)
    return parse_fit_config(toml.read(path), str(path), path.parent, overrides)

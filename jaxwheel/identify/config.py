"""The fit config (TOML): fitted parameters, optimiser, starts, runs, and the fixed wheel.

    description = "..."
    [fit]      parameters (list), optimizer ('lm', 'gauss-newton', 'adam', 'lbfgs'), steps,
               seed, mu_S_ratio = [lo, hi], learning_rate, gradient ('forward', 'reverse': how
               adam and lbfgs differentiate), known_noise, rel_se_max,
               global_samples (points of the space-filling sample of the feasible set, 0: none),
               global_best (local fits start from this many of its best points),
               starts = [{name = value, ...}, ...]   explicit starts (every fitted parameter)
    [fit.start]   {name = value}: the guess, a start of its own (default: the fixed sections'
                  values, when they are feasible); must satisfy every constraint
    [fit.bounds]  {name = [lo, hi]}: the feasible box (default `params.DEFAULT_BOUNDS`)
    [truth]    {name = value}: true values, when known (shown in the report)
    [joint], [body], [world], [solver]   as in simulation configs (`jaxwheel.config`)
    [output]   directory (relative to the config file), name, plots
    [[runs]]   name, kind ('time_series', the default, or 'slip_curve'), file (relative to the
               config file), signals, weights = {signal = w}, sigma = {signal = noise std},
               and for time series: window = [t0, t1], t_initial, [runs.initial], [runs.tau]
    [runs.initial]  x, z, angles, der_angles, vx, vz   (see `jaxwheel.initial_state`)
    [runs.tau]      value  or  times, values

Unknown sections and keys are errors naming the file and the key; a guess or start that breaks
a constraint is an error naming the constraint.
"""

import dataclasses
import tomllib
from pathlib import Path

import numpy as np

from .. import config as simconfig
from ..torque import parse_torque
from ..wheel import SlippingWheel, SlipWheelJoint, WheelBody
from .data import Run, read_measurements
from .optimisers import OPTIMIZERS
from .problem import GRADIENTS
from .params import FITTABLE, Parametrisation, base_values

FIT_KEYS = {"parameters": None, "optimizer": "lm", "steps": 40, "starts": [], "seed": 0, "mu_S_ratio": [0.2, 1.0],
            "learning_rate": 0.05, "gradient": "forward", "known_noise": False, "rel_se_max": 0.5, "start": {},
            "bounds": {}, "global_samples": 256, "global_best": 3}
RUN_KEYS = ("name", "kind", "file", "signals", "weights", "sigma", "window", "t_initial", "initial", "tau")
CURVE_KEYS = ("name", "kind", "file", "signals", "weights", "sigma")
KINDS = ("time_series", "slip_curve")
OUTPUT_KEYS = {"directory": "out", "name": "fit", "plots": True}
SECTIONS = ("description", "fit", "truth", "joint", "body", "world", "solver", "output", "runs")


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


def _number(where, key, v):
    if not isinstance(v, (int, float)) or isinstance(v, bool) or not np.isfinite(v):
        raise ValueError(f"{where}: {key} = {v!r}: must be a finite number")
    return float(v)


def _names(where, key, v, allowed):
    if not isinstance(v, dict):
        raise ValueError(f"{where}: {key} must be a table {{name = ...}}")
    for k in v:
        if k not in allowed:
            raise ValueError(f"{where}: unknown key {k!r} in {key}; allowed: {', '.join(allowed)}")
    return v


def _check_keys(where, section, table, allowed):
    if not isinstance(table, dict):
        raise ValueError(f"{where}: [{section}] must be a table")
    for k in table:
        if k not in allowed:
            raise ValueError(f"{where}: unknown key {k!r} in [{section}]; allowed: {', '.join(allowed)}")


def parse_fit_config(text: str, where: str = "<fit config>", base_dir: Path | None = None) -> FitConfig:
    """Parse a fit config; data files are read (and checked) now."""
    base_dir = Path(base_dir or ".")
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ValueError(f"{where}: not valid TOML: {e}") from None
    for k in raw:
        if k not in SECTIONS:
            raise ValueError(f"{where}: unknown section or key {k!r}; allowed: {', '.join(SECTIONS)}")
    for sec in ("joint", "body", "world", "solver"):
        table = raw.get(sec, {})
        _check_keys(where, sec, table, simconfig.SCHEMA[sec])
        for k, v in table.items():
            simconfig.check_value(where, k, v, sec)
    fit = raw.get("fit")
    if fit is None:
        raise ValueError(f"{where}: missing [fit] section (parameters = [...] at least)")
    _check_keys(where, "fit", fit, FIT_KEYS)
    fit = {**FIT_KEYS, **fit}
    params = fit["parameters"]
    if not (isinstance(params, list) and params and all(isinstance(p, str) for p in params)):
        raise ValueError(f"{where}: [fit] parameters = {params!r}: a non-empty list of names from {', '.join(FITTABLE)}")
    if fit["optimizer"] not in OPTIMIZERS:
        raise ValueError(f"{where}: [fit] optimizer = {fit['optimizer']!r}: choose one of {', '.join(OPTIMIZERS)}")
    if fit["gradient"] not in GRADIENTS:
        raise ValueError(f"{where}: [fit] gradient = {fit['gradient']!r}: choose one of {', '.join(GRADIENTS)}")
    for k, least in (("steps", 1), ("seed", 0), ("global_samples", 0), ("global_best", 0)):
        v = fit[k]
        if not isinstance(v, int) or isinstance(v, bool) or v < least:
            raise ValueError(f"{where}: [fit] {k} = {v!r}: must be an integer >= {least}")
    if fit["global_samples"] and fit["global_best"] > fit["global_samples"]:
        raise ValueError(f"{where}: [fit] global_best = {fit['global_best']} is more than global_samples = "
                         f"{fit['global_samples']}")
    if not isinstance(fit["starts"], list):
        raise ValueError(f"{where}: [fit] starts = {fit['starts']!r}: must be a list of tables "
                         "[{mu_A = ..., ...}, ...] (explicit starts); the number of starts taken from the global "
                         "sample is [fit] global_best")
    for k in ("learning_rate", "rel_se_max"):
        if _number(where, f"[fit] {k}", fit[k]) <= 0:
            raise ValueError(f"{where}: [fit] {k} = {fit[k]!r}: must be > 0")
    if not isinstance(fit["known_noise"], bool):
        raise ValueError(f"{where}: [fit] known_noise = {fit['known_noise']!r}: must be true or false")
    ratio = fit["mu_S_ratio"]
    if not (isinstance(ratio, list) and len(ratio) == 2):
        raise ValueError(f"{where}: [fit] mu_S_ratio = {ratio!r}: must be [lo, hi]")
    start = {k: _number(where, f"[fit.start] {k}", v) for k, v in _names(where, "[fit.start]", fit["start"], params).items()}
    starts = []
    for i, st in enumerate(fit["starts"], 1):
        st = {k: _number(where, f"[fit] starts #{i} {k}", v) for k, v in _names(where, f"[fit] starts #{i}", st, params).items()}
        missing = [k for k in params if k not in st]
        if missing:
            raise ValueError(f"{where}: [fit] starts #{i} lacks {', '.join(missing)}: give every fitted parameter")
        starts.append(st)
    bounds = {}
    for k, v in _names(where, "[fit.bounds]", fit["bounds"], params).items():
        if not (isinstance(v, list) and len(v) == 2) or not 0 < _number(where, f"[fit.bounds] {k}", v[0]) < _number(where, f"[fit.bounds] {k}", v[1]):
            raise ValueError(f"{where}: [fit.bounds] {k} = {v!r}: must be [lo, hi] with 0 < lo < hi")
        bounds[k] = (float(v[0]), float(v[1]))
    truth = {k: _number(where, f"[truth] {k}", v) for k, v in _names(where, "[truth]", raw.get("truth", {}), FITTABLE).items()}
    out = raw.get("output", {})
    _check_keys(where, "output", out, OUTPUT_KEYS)
    out = {**OUTPUT_KEYS, **out}
    solver = {**{k: v for k, v in simconfig.SCHEMA["solver"].items()}, "rtol": 1e-8, "atol": 1e-8, **raw.get("solver", {})}
    if solver["method"] not in ("unrolled_tsit5", "tsit5"):
        # the fits' forward-mode Jacobians go through the explicit solver only
        raise ValueError(f"{where}: [solver] method = {solver['method']!r}: fits support only 'unrolled_tsit5' and 'tsit5'")
    try:
        wheel = SlippingWheel(SlipWheelJoint(**raw.get("joint", {})), WheelBody(**raw.get("body", {})), **raw.get("world", {}))
        param = Parametrisation(tuple(params), base_values(wheel), tuple(float(x) for x in ratio), bounds)
    except ValueError as e:
        raise ValueError(f"{where}: {e}") from None
    # the guess and the explicit starts must be feasible: an error naming the constraint, before any solve
    guess = {**{k: v for k, v in base_values(wheel).items() if k in params}, **start}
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
    runs_raw = raw.get("runs")
    if not (isinstance(runs_raw, list) and runs_raw):
        raise ValueError(f"{where}: no [[runs]]: give at least one run with a data file")
    runs, curves = [], []
    for i, r in enumerate(runs_raw, start=1):
        if not isinstance(r, dict):
            raise ValueError(f"{where}: [[runs]] #{i} must be a table")
        kind = r.get("kind", "time_series")
        if kind not in KINDS:
            raise ValueError(f"{where}: [[runs]] #{i}: kind = {kind!r}: choose one of {', '.join(KINDS)}")
        name = r.get("name", f"run{i}")
        if kind == "slip_curve":
            _check_keys(where, f"[runs] #{i} (slip_curve)", r, CURVE_KEYS)
            curves.append(_slip_curve(where, name, r, base_dir))
            continue
        _check_keys(where, f"[runs] #{i}", r, RUN_KEYS)
        rw = f"{where}: run {name!r}"
        if "file" not in r or "signals" not in r:
            raise ValueError(f"{rw}: needs 'file' and 'signals'")
        init = r.get("initial", {})
        _check_keys(where, f"runs.initial ({name})", init, simconfig.SCHEMA["initial"])
        for k, v in init.items():
            simconfig.check_value(rw, k, v, "initial")
        tau_t = r.get("tau", {})
        _check_keys(where, f"runs.tau ({name})", tau_t, simconfig.SCHEMA["tau"])
        for k, v in tau_t.items():
            simconfig.check_value(rw, k, v, "tau")
        window = r.get("window")
        if window is not None and not (isinstance(window, list) and len(window) == 2 and _number(rw, "window", window[0]) < _number(rw, "window", window[1])):
            raise ValueError(f"{rw}: window = {window!r}: must be [t0, t1] with t0 < t1")
        path = Path(r["file"])
        path = path if path.is_absolute() else base_dir / path
        try:
            data = read_measurements(path)
            runs.append(Run(name=name, data=data, initial=init, tau=parse_torque(tau_t, rw), signals=tuple(r["signals"]),
                            weights={k: _number(rw, f"weights.{k}", v) for k, v in r.get("weights", {}).items()},
                            sigma={k: _number(rw, f"sigma.{k}", v) for k, v in r.get("sigma", {}).items()},
                            window=tuple(window) if window else None,
                            t_initial=_number(rw, "t_initial", r.get("t_initial", 0.0))))
        except ValueError as e:
            msg = str(e)
            if not (msg.startswith(str(path)) or msg.startswith(where)):
                # a Run's own message already names the run (and its file): add only the config
                msg = f"{where}: {msg}" if msg.startswith(f"run {name!r}") else f"{rw}: {msg}"
            raise ValueError(msg) from None
    out_dir = Path(out["directory"])
    return FitConfig(wheel=wheel, runs=runs, param=param, optimizer=fit["optimizer"], steps=fit["steps"],
                     starts=starts, seed=fit["seed"], learning_rate=float(fit["learning_rate"]),
                     gradient=fit["gradient"],
                     known_noise=fit["known_noise"], rel_se_max=float(fit["rel_se_max"]), start=guess,
                     bounds=bounds, truth=truth, rtol=float(solver["rtol"]), atol=float(solver["atol"]),
                     max_steps=int(solver["max_steps"]),
                     output_directory=out_dir if out_dir.is_absolute() else base_dir / out_dir,
                     output_name=str(out["name"]), plots=bool(out["plots"]), source=text,
                     description=str(raw.get("description", "")), global_samples=fit["global_samples"],
                     global_best=fit["global_best"], curves=curves, guess_from=guess_from)


def _slip_curve(where, name, r, base_dir):
    """A `kind = "slip_curve"` run: a steady-state table read now (`jaxwheel.identify.curves`)."""
    from .curves import read_slip_curve

    rw = f"{where}: run {name!r}"
    if "file" not in r:
        raise ValueError(f"{rw}: needs 'file'")
    path = Path(r["file"])
    path = path if path.is_absolute() else base_dir / path
    try:
        return read_slip_curve(path, name=name, signals=tuple(r["signals"]) if "signals" in r else None,
                               weights={k: _number(rw, f"weights.{k}", v) for k, v in r.get("weights", {}).items()},
                               sigma={k: _number(rw, f"sigma.{k}", v) for k, v in r.get("sigma", {}).items()})
    except ValueError as e:
        msg = str(e)
        raise ValueError(msg if msg.startswith(str(path)) else f"{rw}: {msg}") from None


def load_fit_config(path: str | Path) -> FitConfig:
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as e:
        raise ValueError(f"{path}: cannot read config: {e.strerror}") from None
    return parse_fit_config(text, str(path), path.parent)

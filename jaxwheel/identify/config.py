"""The fit config (TOML): fitted parameters, optimiser, starts, runs, and the fixed wheel.

    description = "..."
    [fit]      parameters (list), optimizer ('lm', 'gauss-newton', 'adam', 'lbfgs'), steps,
               starts, seed, mu_S_ratio = [lo, hi], learning_rate, gradient ('forward',
               'reverse': how adam and lbfgs differentiate), known_noise, rel_se_max
    [fit.start]   {name = value}: centre of the random starts (default: the fixed sections)
    [fit.bounds]  {name = [lo, hi]}: range the starts are drawn from (log-uniform)
    [truth]    {name = value}: true values, when known (shown in the report)
    [joint], [body], [world], [solver]   as in simulation configs (`jaxwheel.config`)
    [output]   directory, name, plots
    [[runs]]   name, file (relative to the config file), signals, weights = {signal = w},
               sigma = {signal = noise std}, window = [t0, t1], t_initial
    [runs.initial]  x, z, angles, der_angles, vx, vz   (see `jaxwheel.initial_state`)
    [runs.tau]      value  or  times, values

Unknown sections and keys are errors naming the file and the key.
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

FIT_KEYS = {"parameters": None, "optimizer": "lm", "steps": 40, "starts": 8, "seed": 0, "mu_S_ratio": [0.2, 1.0],
            "learning_rate": 0.05, "gradient": "forward", "known_noise": False, "rel_se_max": 0.5, "start": {}, "bounds": {}}
RUN_KEYS = ("name", "file", "signals", "weights", "sigma", "window", "t_initial", "initial", "tau")
OUTPUT_KEYS = {"directory": "out", "name": "fit", "plots": True}
SECTIONS = ("description", "fit", "truth", "joint", "body", "world", "solver", "output", "runs")


@dataclasses.dataclass(frozen=True)
class FitConfig:
    wheel: SlippingWheel
    runs: list
    param: Parametrisation
    optimizer: str
    steps: int
    starts: int
    seed: int
    learning_rate: float
    gradient: str
    known_noise: bool
    rel_se_max: float
    start: dict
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
            simconfig._type_check(where, k, v, sec)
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
    for k in ("steps", "starts", "seed"):
        v = fit[k]
        if not isinstance(v, int) or isinstance(v, bool) or v < (0 if k == "seed" else 1):
            raise ValueError(f"{where}: [fit] {k} = {v!r}: must be an integer >= {0 if k == 'seed' else 1}")
    for k in ("learning_rate", "rel_se_max"):
        if _number(where, f"[fit] {k}", fit[k]) <= 0:
            raise ValueError(f"{where}: [fit] {k} = {fit[k]!r}: must be > 0")
    if not isinstance(fit["known_noise"], bool):
        raise ValueError(f"{where}: [fit] known_noise = {fit['known_noise']!r}: must be true or false")
    ratio = fit["mu_S_ratio"]
    if not (isinstance(ratio, list) and len(ratio) == 2):
        raise ValueError(f"{where}: [fit] mu_S_ratio = {ratio!r}: must be [lo, hi]")
    start = {k: _number(where, f"[fit.start] {k}", v) for k, v in _names(where, "[fit.start]", fit["start"], params).items()}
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
    if solver["method"] != "tsit5":
        # the fits' forward-mode Jacobians go through the explicit solver only
        raise ValueError(f"{where}: [solver] method = {solver['method']!r}: fits support only 'tsit5'")
    try:
        wheel = SlippingWheel(SlipWheelJoint(**raw.get("joint", {})), WheelBody(**raw.get("body", {})), **raw.get("world", {}))
        param = Parametrisation(tuple(params), base_values(wheel), tuple(float(x) for x in ratio))
    except ValueError as e:
        raise ValueError(f"{where}: {e}") from None
    runs_raw = raw.get("runs")
    if not (isinstance(runs_raw, list) and runs_raw):
        raise ValueError(f"{where}: no [[runs]]: give at least one run with a data file")
    runs = []
    for i, r in enumerate(runs_raw, start=1):
        rw = f"{where}: [[runs]] #{i}"
        _check_keys(where, f"[runs] #{i}", r, RUN_KEYS)
        name = r.get("name", f"run{i}")
        rw = f"{where}: run {name!r}"
        if "file" not in r or "signals" not in r:
            raise ValueError(f"{rw}: needs 'file' and 'signals'")
        init = r.get("initial", {})
        _check_keys(where, f"runs.initial ({name})", init, simconfig.SCHEMA["initial"])
        for k, v in init.items():
            simconfig._type_check(rw, k, v, "initial")
        tau_t = r.get("tau", {})
        _check_keys(where, f"runs.tau ({name})", tau_t, simconfig.SCHEMA["tau"])
        for k, v in tau_t.items():
            simconfig._type_check(rw, k, v, "tau")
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
            raise ValueError(msg if msg.startswith(str(path)) or msg.startswith(where) else f"{rw}: {msg}") from None
    centre = {**{k: v for k, v in base_values(wheel).items() if k in params}, **start}
    return FitConfig(wheel=wheel, runs=runs, param=param, optimizer=fit["optimizer"], steps=fit["steps"],
                     starts=fit["starts"], seed=fit["seed"], learning_rate=float(fit["learning_rate"]),
                     gradient=fit["gradient"],
                     known_noise=fit["known_noise"], rel_se_max=float(fit["rel_se_max"]), start=centre,
                     bounds=bounds, truth=truth, rtol=float(solver["rtol"]), atol=float(solver["atol"]),
                     max_steps=int(solver["max_steps"]), output_directory=Path(out["directory"]),
                     output_name=str(out["name"]), plots=bool(out["plots"]), source=text,
                     description=str(raw.get("description", "")))


def load_fit_config(path: str | Path) -> FitConfig:
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as e:
        raise ValueError(f"{path}: cannot read config: {e.strerror}") from None
    return parse_fit_config(text, str(path), path.parent)

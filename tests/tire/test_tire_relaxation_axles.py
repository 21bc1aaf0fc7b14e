"""Per-axle transient slip on a car (issue 34): `[tire.front]` / `[tire.rear]` take `relaxation` (each axle's
"tir" its own file's lengths, or a table), bad values are refused before JAX naming the key and its bound, and
`jaxwheel sweep` over tire.relaxation.sigma_alpha on such a car sets all four tires and shows the lag's physics.

The sweep's car: 20 m/s, the front wheels turned by 0.02 rad from t = 0, 0.06 s. With only the front axle's
force and a constant slip angle the yaw rate is r(t) = K (t - tau (1 - exp(-t / tau))), tau = sigma_alpha / V
(the integral of the first-order lag's force); the car's rear tires and its own motion change that by a few %.
"""

import sys
from pathlib import Path

import numpy as np
import pytest

from jaxwheel.tire.transient import SlipRelaxation

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))

from cli_run import cli_env, jaxwheel  # noqa: E402

TIR = ROOT / "configs" / "tires" / "passenger_mf61.tir"
SPEED, STEER, T1 = 20.0, 0.02, 0.06
SIGMAS = (0.1, 0.4, 0.8)  # sigma_alpha / V = 5, 20, 40 ms
REAR = "relaxation = {sigma_kappa = 0.25, sigma_alpha = 0.5}"


def car(front='relaxation = "tir"', rear=REAR, base="") -> str:
    """configs/car_step_steer.toml on MF 6.1 tires per axle (the same file: one FITTYP), steered from t = 0."""
    text = (ROOT / "configs" / "car_step_steer.toml").read_text().split("[output]")[0]
    text = text.replace(
        "[steering]\ntimes = [0.5, 0.6]\nvalues = [0.0, 0.03]             # rad, front wheel angle",
        f"[steering]\nvalue = {STEER}",
    )
    text = text.replace("t1 = 4.0\nn_save = 401", f"t1 = {T1}\nn_save = 31")
    axles = f'[tire.front]\ntir = "{TIR}"\n{front}\n[tire.rear]\ntir = "{TIR}"\nPKY1 = -12.0\n{rear}\n\n'
    text = text.replace("[tire]\n", f'[tire]\nlaw = "magic_formula"\n{base}', 1)
    assert "[steering]\nvalue" in text and f"t1 = {T1}" in text
    return text.replace("[wheel]", axles + "[wheel]", 1)


SWEEP = f"""
[sweep]
chunk_size = 3
batch_size = 3
[sweep.parameters]
"tire.relaxation.sigma_alpha" = {{ values = {list(SIGMAS)} }}
[output]
directory = "out"
name = "relax_car"
metrics = ["status", "peak_yaw_rate", "final_heading", "lateral_offset"]
"""


def lengths(model):
    return [(float(c.joint.relaxation.sigma_kappa), float(c.joint.relaxation.sigma_alpha)) for c in model.corners]


def test_each_axle_takes_its_own_relaxation():
    from jaxwheel.config.vehicle import parse_vehicle_config

    tir = SlipRelaxation.from_tir(TIR)
    file = (float(tir.sigma_kappa), float(tir.sigma_alpha))
    model = parse_vehicle_config(car(), "car.toml", base_dir=ROOT / "configs").model
    assert lengths(model) == [file, file, (0.25, 0.5), (0.25, 0.5)]  # FL, FR: the file's; RL, RR: the table's
    assert [float(c.joint.law.PKY1) for c in model.corners][2:] == [-12.0, -12.0]  # the rear law is its own
    # [tire]'s relaxation applies to an axle that does not replace it; false turns both off (bitwise the off car)
    model = parse_vehicle_config(
        car(front="", base="relaxation = {sigma_kappa = 0.2, sigma_alpha = 0.3, v_low = 2.0}\n"),
        "car.toml",
        base_dir=ROOT / "configs",
    ).model
    assert lengths(model) == [(0.2, 0.3), (0.2, 0.3), (0.25, 0.5), (0.25, 0.5)]
    assert [float(c.joint.relaxation.v_low) for c in model.corners] == [2.0, 2.0, 1.0, 1.0]
    off = parse_vehicle_config(car("relaxation = false", "relaxation = false"), "car.toml", base_dir=ROOT / "configs")
    none = parse_vehicle_config(car("", ""), "car.toml", base_dir=ROOT / "configs")
    assert all(c.joint.relaxation is None for m in (off.model, none.model) for c in m.corners)
    from jaxwheel.config.tire import tire_relaxation

    assert tire_relaxation({"relaxation": False}, "w.toml", None) is None  # a wheel's [tire] too


@pytest.mark.parametrize(
    "rear, message",
    [
        (
            "relaxation = {sigma_kappa = 0.25, sigma_alpha = nan}",
            "[tire.rear] relaxation sigma_alpha = nan: must be > 0 [m] and finite",
        ),
        (
            "relaxation = {sigma_kappa = 0.25, sigma_alpha = inf}",
            "[tire.rear] relaxation sigma_alpha = inf: must be > 0 [m] and finite",
        ),
        (
            "relaxation = {sigma_kappa = 0.0, sigma_alpha = 0.5}",
            "[tire.rear] relaxation sigma_kappa = 0.0: must be > 0 [m]",
        ),
        (
            "relaxation = {sigma_kappa = -0.1, sigma_alpha = 0.5}",
            "[tire.rear] relaxation sigma_kappa = -0.1: must be > 0 [m]",
        ),
        (
            "relaxation = {sigma_kappa = 0.25, sigma_alpha = 0.5, v_low = -1.0}",
            "[tire.rear] relaxation v_low = -1.0: must be > 0 [m/s]",
        ),
        (
            'relaxation = {sigma_kappa = "0.25", sigma_alpha = 0.5}',
            "[tire.rear] relaxation sigma_kappa = '0.25': must be a number [m]",
        ),
        (
            "relaxation = {sigma_kappa = true, sigma_alpha = 0.5}",
            "[tire.rear] relaxation sigma_kappa = True: must be a number [m]",
        ),
        ("relaxation = {sigma_kappa = 0.25}", "gives no sigma_alpha: a table gives both lengths [m]"),
        ("relaxation = {sigma_alpha = 0.5, length = 1.0}", "[tire.rear] relaxation: unknown key(s) length"),
        ("relaxation = true", "[tire.rear] relaxation = True: must be 'tir'"),
        ("relaxation = false", "the front tires have a relaxation (transient slip) and the rear tires none"),
        ("relaxation_length = 0.5", "[tire.rear] relaxation_length: an axle's table takes the law keys"),
    ],
)
def test_bad_per_axle_relaxation_is_refused_before_jax(rear, message):
    """The no-JAX check of a vehicle config (what `jaxwheel simulate` runs before JAX starts)."""
    from jaxwheel.config import schema, toml

    raw = toml.loads(car(rear=rear), "car.toml")
    with pytest.raises(ValueError) as e:
        schema.check_vehicle(raw, "car.toml", base_dir=ROOT / "configs")
    assert message in str(e.value)


def test_the_commands_refuse_a_bad_axle_relaxation_before_jax(tmp_path):
    env = cli_env(tmp_path / "cache")
    (tmp_path / "car.toml").write_text(car(rear="relaxation = {sigma_kappa = 0.25, sigma_alpha = nan}"))
    r = jaxwheel(env, "simulate", tmp_path / "car.toml", "--output-dir", tmp_path / "o")
    assert r.returncode != 0 and "Traceback" not in r.stderr
    assert "[tire.rear] relaxation sigma_alpha = nan: must be > 0 [m] and finite" in r.stderr
    assert "starting JAX" not in r.stderr and not (tmp_path / "o").exists()
    # a sweep value no case can take: refused before anything compiles, naming the path and the bound
    (tmp_path / "sweep.toml").write_text(car() + SWEEP.replace(str(list(SIGMAS)), "[0.4, -0.2]"))
    r = jaxwheel(env, "sweep", tmp_path / "sweep.toml", "--output-dir", tmp_path / "o")
    assert r.returncode != 0 and "Traceback" not in r.stderr
    assert "tire.relaxation.sigma_alpha = -0.2: must be > 0 [m] and finite" in r.stderr
    assert "starting JAX" not in r.stderr and not (tmp_path / "o").exists()
    # the path needs a relaxation on both axles ("all four tires")
    (tmp_path / "sweep.toml").write_text(car("", "") + SWEEP)
    r = jaxwheel(env, "sweep", tmp_path / "sweep.toml", "--output-dir", tmp_path / "o")
    assert r.returncode != 0 and "tire.relaxation.sigma_alpha: the tires have no transient slip" in r.stderr


def test_a_car_sweep_over_sigma_alpha_delays_the_yaw_response(tmp_path):
    """`jaxwheel sweep` of a per-axle relaxed car over tire.relaxation.sigma_alpha: each case's four tires take
    the value (the front's sigma_kappa stays its file's, the rear's its table's), and the longer the length the
    slower the front force and so the yaw rate build up: at t = 60 ms the yaw rates stand to each other as the
    front-axle closed form's t - tau (1 - exp(-t / tau)) within 5 %."""
    from jaxwheel.sweep import open_sweep
    from jaxwheel.sweep.spec import parse_sweep
    from jaxwheel.sweep.vehicle import case_config

    text = car() + SWEEP
    spec = parse_sweep(text, "sweep.toml", ROOT / "configs")
    sk = float(SlipRelaxation.from_tir(TIR).sigma_kappa)
    for row, sigma in zip(spec.cases, SIGMAS):
        assert lengths(case_config(spec, row).model) == [(sk, sigma)] * 2 + [(0.25, sigma)] * 2

    (tmp_path / "sweep.toml").write_text(text)
    r = jaxwheel(cli_env(tmp_path / "cache"), "sweep", tmp_path / "sweep.toml", "--output-dir", tmp_path / "out")
    assert r.returncode == 0, r.stderr
    ds = open_sweep(tmp_path / "out" / "relax_car.zarr").load()
    assert (ds.status.values == 0).all()
    np.testing.assert_allclose(ds["tire.relaxation.sigma_alpha"].values, SIGMAS)
    yaw, heading, offset = ds.peak_yaw_rate.values, ds.final_heading.values, ds.lateral_offset.values
    # a left turn (+ heading, -z), weaker and later with every longer length
    assert np.all(yaw > 0) and np.all(heading > 0) and np.all(offset < 0)
    assert np.all(np.diff(yaw) < 0) and np.all(np.diff(heading) < 0) and np.all(np.diff(offset) > 0)
    tau = np.asarray(SIGMAS) / SPEED
    closed = T1 - tau * (1 - np.exp(-T1 / tau))
    np.testing.assert_allclose(yaw[1:] / yaw[0], closed[1:] / closed[0], rtol=0.05)


def test_a_law_fit_says_v_low_is_swept_not_fitted():
    """A rig/time-series fit naming tire.relaxation.v_low: the message says why (it named a law coefficient)."""
    from jaxwheel.config import schema, toml

    text = (
        '[fit]\nlaw = "magic_formula"\nparameters = ["tire.relaxation.sigma_kappa", "tire.relaxation.v_low"]\n'
        "[tire]\nFNOMIN = 981.0\nrelaxation = {sigma_kappa = 0.3, sigma_alpha = 0.5}\n[joint]\nelastic_contact = true\n"
        '[[runs]]\nname = "brake"\nkind = "time_series"\nfile = "brake.csv"\n'
    )
    with pytest.raises(ValueError, match=r"tire.relaxation.v_low: the floor of the relaxation's rate is swept, not"):
        schema.check_fit(toml.loads(text, "fit.toml"), "fit.toml")

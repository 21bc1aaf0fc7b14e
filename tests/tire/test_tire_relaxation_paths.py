"""The relaxation lengths as parameters (issue 34): `tire.relaxation.sigma_kappa`, ... in the one registry, swept
and fitted through the commands, and refused before anything compiles where the tires have no transient slip.

The wheel of the commands is heavy (100 kg on a 981 N tire, I_axis = m r^2) and runs at 20 m/s with a slip
ratio of -0.03 (braked) and, for the fit, a slip angle of 0.05 rad: its kinematics change slowly against the
lag's time constant sigma / V (5-20 ms), so the force is the Magic Formula's at the lagged slip
kappa0 (1 - exp(-V t / sigma_kappa)), the closed form of the first-order lag.
"""

import json
import sys
from pathlib import Path

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest

import jaxwheel as jw
from jaxwheel import parameters as P
from jaxwheel.tire.magic_formula import MagicFormula
from jaxwheel.tire.transient import SlipRelaxation

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))

from cli_run import cli_env, jaxwheel  # noqa: E402

V, KAPPA0, FZ = 20.0, -0.03, 981.0
R_LOADED = 0.3 - FZ / 250000.0  # the radius at the static sag of the default c_z
SPIN = -(V * (1 + KAPPA0)) / R_LOADED  # der_angles[2] of a braked wheel heading +x (slip velocity 0.6 m/s)
HEAD = 'description = "a heavy braked wheel over the relaxation length"\n'
WHEEL = f"""
[joint]
elastic_contact = true
[body]
m = 100.0
I_axis = {100.0 * R_LOADED**2!r}
I_long = 6.0
[tire]
law = "magic_formula"
FNOMIN = {FZ}
"""
RELAXED = WHEEL + "relaxation = {sigma_kappa = 0.3, sigma_alpha = 0.5}\n"
SIGMAS = (0.002, 0.1, 0.2, 0.4)
SWEEP = f"""
[initial]
y = {R_LOADED!r}
vx = {V}
der_angles = [0.0, {SPIN!r}, 0.0]
[time]
t1 = 0.02
n_save = 41
[sweep]
chunk_size = 4
batch_size = 4
[sweep.parameters]
"tire.relaxation.sigma_kappa" = {{values = {list(SIGMAS)}}}
[output]
directory = "out"
name = "relax"
metrics = ["status"]
trajectories = ["f_long", "u_long", "v_slip_long", "v_0"]
"""


def test_the_registry_names_the_relaxation_lengths_with_units_and_bounds():
    sk, sa, vl = (P.lookup(f"tire.relaxation.{k}") for k in ("sigma_kappa", "sigma_alpha", "v_low"))
    assert (sk.unit, sa.unit, vl.unit) == ("m", "m", "m/s")
    assert sk.bounds == ("sigma_kappa > 0",) and sa.bounds == ("sigma_alpha > 0",) and vl.bounds == ("v_low > 0",)
    assert sk.fittable and sa.fittable and not vl.fittable  # v_low, the floor of the rate, is only swept
    assert {"tire.relaxation.sigma_kappa", "tire.relaxation.sigma_alpha"} <= set(P.fittable())
    law = MagicFormula(FNOMIN=FZ)
    w = jw.SlippingWheel(jw.SlipWheelJoint(elastic_contact=True, law=law, relaxation=SlipRelaxation()))
    w2 = P.with_values(w, {"tire.relaxation.sigma_kappa": jnp.array([0.1, 0.2]), "tire.PDX1": 1.1})
    np.testing.assert_array_equal(w2.joint.relaxation.sigma_kappa, [0.1, 0.2])
    assert float(w2.joint.law.PDX1) == 1.1 and float(w2.joint.relaxation.sigma_alpha) == 0.5
    flat = P.flat_parameters(w)  # the results' metadata: the lengths by their paths
    assert flat["tire.relaxation.type"] == "SlipRelaxation" and flat["tire.relaxation.sigma_kappa"] == 0.3
    with pytest.raises(ValueError, match=r"tire.relaxation.sigma_kappa: the tires have no transient slip"):
        P.with_values(eqx.tree_at(lambda w: w.joint.relaxation, w, None), {"tire.relaxation.sigma_kappa": 0.2})

    # a car's sweep paths (all four tires) and fit paths (all four, or per axle)
    from jaxwheel.config.vehicle import parse_vehicle_config
    from jaxwheel.identify.params import Parametrisation, apply, base_values
    from jaxwheel.sweep import vehicle as sv

    assert sv.registry()["tire.relaxation.sigma_alpha"][0] == "m"
    car = (ROOT / "configs" / "car_step_steer.toml").read_text()
    car = car.replace(
        "[tire]", '[tire]\nlaw = "magic_formula"\ntir = "tires/passenger_mf61.tir"\nrelaxation = "tir"', 1
    )
    model = parse_vehicle_config(car, "car.toml", base_dir=ROOT / "configs").model
    base = base_values(model)
    tir_sk = float(SlipRelaxation.from_tir(ROOT / "configs" / "tires" / "passenger_mf61.tir").sigma_kappa)
    for prefix in ("tire.", "front.tire.", "rear.tire."):
        assert base[prefix + "relaxation.sigma_kappa"] == pytest.approx(tir_sk, rel=1e-15)
    m2 = apply(model, {"front.tire.relaxation.sigma_alpha": 0.11, "rear.tire.relaxation.sigma_kappa": 0.22})
    assert [float(c.joint.relaxation.sigma_alpha) for c in m2.corners][:2] == [0.11, 0.11]
    assert [float(c.joint.relaxation.sigma_kappa) for c in m2.corners] == [tir_sk, tir_sk, 0.22, 0.22]
    with pytest.raises(ValueError, match=r"shared by all four tires\) with a per-axle relaxation.sigma_kappa"):
        Parametrisation(("tire.relaxation.sigma_kappa", "front.tire.relaxation.sigma_kappa"), base)
    p = Parametrisation(("front.tire.relaxation.sigma_kappa",), base)
    assert p.box["front.tire.relaxation.sigma_kappa"] == pytest.approx((tir_sk / 2, 2 * tir_sk))
    # a case's [tire] relaxation = "tir" becomes the file's lengths with the swept one replaced
    tables = {"tire": {"tir": "tires/passenger_mf61.tir", "relaxation": "tir"}}
    sv.set_value(tables, "tire.relaxation.sigma_alpha", 0.7, ROOT / "configs")
    assert tables["tire"]["relaxation"] == {"sigma_kappa": tir_sk, "sigma_alpha": 0.7}


CAR_SWEEP = """
[sweep]
chunk_size = 2
batch_size = 2
[sweep.parameters]
"tire.relaxation.sigma_alpha" = { values = [0.2, 0.6] }
[output]
directory = "out"
name = "car"
"""


def test_a_car_sweep_builds_each_case_with_its_length_and_refuses_one_without_relaxation(tmp_path):
    """The cases of a car sweep over tire.relaxation.sigma_alpha are the configs they stand for (all four tires;
    the base's "tir" lengths with the swept one replaced); without [tire] relaxation the command refuses the
    path before JAX starts."""
    from jaxwheel.sweep.spec import parse_sweep
    from jaxwheel.sweep.vehicle import case_config

    car = (ROOT / "configs" / "car_step_steer.toml").read_text().split("[output]")[0]
    tir = ROOT / "configs" / "tires" / "passenger_mf61.tir"
    relaxed = car.replace("[tire]", f'[tire]\nlaw = "magic_formula"\ntir = "{tir}"\nrelaxation = "tir"', 1)
    spec = parse_sweep(relaxed + CAR_SWEEP, "car_sweep.toml", ROOT / "configs")
    assert spec.kind == "vehicle" and spec.unit("tire.relaxation.sigma_alpha") == "m"
    sk = float(SlipRelaxation.from_tir(tir).sigma_kappa)
    for row, want in zip(spec.cases, (0.2, 0.6)):
        model = case_config(spec, row).model
        assert [float(c.joint.relaxation.sigma_alpha) for c in model.corners] == [want] * 4
        assert all(float(c.joint.relaxation.sigma_kappa) == pytest.approx(sk, rel=1e-15) for c in model.corners)
    plain = car.replace("[tire]", f'[tire]\nlaw = "magic_formula"\ntir = "{tir}"', 1)
    (tmp_path / "car_sweep.toml").write_text(plain + CAR_SWEEP)
    r = jaxwheel(cli_env(tmp_path / "cache"), "sweep", tmp_path / "car_sweep.toml", "--output-dir", tmp_path / "o")
    assert r.returncode != 0 and "Traceback" not in r.stderr
    assert "tire.relaxation.sigma_alpha: the tires have no transient slip (relaxation lengths) to set" in r.stderr
    assert "starting JAX" not in r.stderr and not (tmp_path / "o").exists()


def test_a_car_fit_takes_per_axle_relaxation_lengths():
    """configs/fit_car_mf.toml's runs with a [tire] relaxation: the fit config parses with per-axle lengths
    (their fixed values the configs', the box a factor 2 around them); without relaxation the paths are refused."""
    import re

    from jaxwheel.config.fit import parse_fit_config
    from jaxwheel.identify.params import apply

    text = (ROOT / "configs" / "fit_car_mf.toml").read_text()
    text = re.sub(r"\[fit\.start\].*?\[solver\]", "[solver]", text, flags=re.S)
    names = '["front.tire.relaxation.sigma_alpha", "rear.tire.relaxation.sigma_kappa"]'
    text = re.sub(r"parameters = \[.*?\]", f"parameters = {names}", text, count=1, flags=re.S)
    relaxed = text.replace(
        '"tire.tir" = "tires/passenger_mf52.tir"',
        '"tire.tir" = "tires/passenger_mf52.tir", "tire.relaxation" = {sigma_kappa = 0.3, sigma_alpha = 0.5}',
    )
    cfg = parse_fit_config(relaxed, "fit_car.toml", ROOT / "configs")
    want = SlipRelaxation(sigma_kappa=0.3, sigma_alpha=0.5)
    fixed = cfg.param.fixed_values
    assert fixed["front.tire.relaxation.sigma_alpha"] == pytest.approx(float(want.sigma_alpha), rel=1e-15)
    assert fixed["rear.tire.relaxation.sigma_kappa"] == pytest.approx(float(want.sigma_kappa), rel=1e-15)
    lo, hi = cfg.param.box["rear.tire.relaxation.sigma_kappa"]
    assert (lo, hi) == pytest.approx((float(want.sigma_kappa) / 2, 2 * float(want.sigma_kappa)))
    car = apply(cfg.runs[1].vehicle, {"front.tire.relaxation.sigma_alpha": 0.25})
    assert [float(c.joint.relaxation.sigma_alpha) for c in car.corners] == [0.25, 0.25] + [float(want.sigma_alpha)] * 2
    with pytest.raises(ValueError, match=r"front.tire.relaxation.sigma_alpha: the tires have no transient slip"):
        parse_fit_config(text, "fit_car.toml", ROOT / "configs")


def _lag_closed_form(sigma, t):
    """f_long of the wheel: the Magic Formula's -Fx at the lagged slip ratio kappa0 (1 - exp(-V t / sigma))."""
    Fx, _ = MagicFormula(FNOMIN=FZ).forces(KAPPA0 * (1 - np.exp(-V * t / sigma)), 0 * t, FZ + 0 * t)
    return -np.asarray(Fx)


def test_a_sweep_over_sigma_kappa_builds_the_force_up_over_sigma_over_v(tmp_path):
    """`jaxwheel sweep` over tire.relaxation.sigma_kappa: the longer the length, the slower the braking force
    builds up, at the first-order lag's closed form; the shortest (2 mm: sigma / V = 0.1 ms) is the steady law."""
    from jaxwheel.sweep import open_sweep

    (tmp_path / "sweep.toml").write_text(HEAD + RELAXED + SWEEP)
    r = jaxwheel(cli_env(tmp_path / "cache"), "sweep", tmp_path / "sweep.toml", "--output-dir", tmp_path / "out")
    assert r.returncode == 0, r.stderr
    ds = open_sweep(tmp_path / "out" / "relax.zarr").load()
    assert (ds.status.values == 0).all()
    np.testing.assert_allclose(ds["tire.relaxation.sigma_kappa"].values, SIGMAS)
    t, f = ds.time.values, ds.f_long.values
    assert f[0, 0] == 0.0 and np.all(f[:, 1:] > 0)  # no deflection at t = 0; a braking force after
    # longer length, slower build-up: over the first 5 ms (sigma / V of the 0.1 m length) the force falls with
    # sigma_kappa at every time (later the short lengths' larger forces have spun the wheel up, and cross)
    assert np.all(np.diff(f[:, 1:11], axis=0) < 0)
    # the first ms (sigma / V = 5-20 ms): the Magic Formula at the lagged slip, to 0.1 % (the rest is the
    # wheel's own slow change: its slip and its load drift by that much in a ms)
    for i, sigma in enumerate(SIGMAS[1:], 1):
        np.testing.assert_allclose(f[i, 1:3], _lag_closed_form(sigma, t[1:3]), rtol=1e-3)
    # the deflection output: u_long rises towards -sigma v_slip_long / V (the steady state)
    u = ds.u_long.values
    assert u[0, 0] == 0.0 and np.all(np.diff(np.abs(u[3, :5])) > 0)
    v_slip, v_long = ds.v_slip_long.values, ds.v_0.values[..., 0]
    assert v_slip[0, 0] == pytest.approx(-KAPPA0 * V, rel=1e-6)  # 0.6 m/s at t = 0, then it decays
    np.testing.assert_allclose(u[0, 10:], -SIGMAS[0] * v_slip[0, 10:] / v_long[0, 10:], rtol=5e-3)
    # the steady-state limit: with 2 mm the force is the steady law's at the wheel's slip of the moment
    kappa = -v_slip[0, 10:] / v_long[0, 10:]
    steady = -np.asarray(MagicFormula(FNOMIN=FZ).forces(kappa, 0 * kappa, FZ + 0 * kappa)[0])
    np.testing.assert_allclose(f[0, 10:], steady, rtol=5e-3)


def test_relaxation_paths_without_relaxation_fail_before_jax(tmp_path):
    env = cli_env(tmp_path / "cache")
    (tmp_path / "sweep.toml").write_text(HEAD + WHEEL + SWEEP)
    r = jaxwheel(env, "sweep", tmp_path / "sweep.toml", "--output-dir", tmp_path / "out")
    assert r.returncode != 0
    assert "tire.relaxation.sigma_kappa: the tires have no transient slip (relaxation lengths) to set" in r.stderr
    assert "[tire] relaxation" in r.stderr and "Traceback" not in r.stderr
    assert "starting JAX" not in r.stderr and not (tmp_path / "out").exists()
    (tmp_path / "fit.toml").write_text(_fit_config(tmp_path, relaxation=False))
    r = jaxwheel(env, "fit", tmp_path / "fit.toml", "--output-dir", tmp_path / "out")
    assert r.returncode != 0
    assert "[fit] parameters: tire.relaxation.sigma_kappa: the tires have no transient slip" in r.stderr
    assert "starting JAX" not in r.stderr and not (tmp_path / "out").exists()


def test_the_command_stores_the_deflections_and_lagged_slip_with_units(tmp_path):
    """`jaxwheel simulate` of the relaxed wheel: u_long, u_lat [m] and v_slip_long_lag, v_slip_lat_lag [m/s] in
    the NetCDF file, from 0 at the start, the lagged slip -V u / sigma, and the lengths in its parameters."""
    import xarray as xr

    run = f"[initial]\ny = {R_LOADED!r}\nvx = {V}\nvz = 1.0\nder_angles = [0.0, {SPIN!r}, 0.0]\n"
    run += '[time]\nt1 = 0.05\nn_save = 11\n[output]\nname = "relaxed"\nplot = false\n'
    (tmp_path / "w.toml").write_text(HEAD + RELAXED + run)
    r = jaxwheel(cli_env(tmp_path / "cache"), "simulate", tmp_path / "w.toml", "--output-dir", tmp_path / "out")
    assert r.returncode == 0, r.stderr
    with xr.open_dataset(tmp_path / "out" / "relaxed.nc") as ds:
        units = {k: ds[k].attrs["units"] for k in ("u_long", "u_lat", "v_slip_long_lag", "v_slip_lat_lag")}
        assert units == {"u_long": "m", "u_lat": "m", "v_slip_long_lag": "m/s", "v_slip_lat_lag": "m/s"}
        u_long, u_lat = ds.u_long.values, ds.u_lat.values
        lag_long, lag_lat = ds.v_slip_long_lag.values, ds.v_slip_lat_lag.values
        v_long = np.sum(ds.v_0.values * ds.e_long_0.values, axis=-1)
        v_slip_lat = ds.v_slip_lat.values
        params = json.loads(ds.attrs["parameters"])
    assert u_long[0] == u_lat[0] == lag_long[0] == lag_lat[0] == 0.0
    np.testing.assert_allclose(lag_long, -v_long * u_long / 0.3, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(lag_lat, -v_long * u_lat / 0.5, rtol=1e-12, atol=1e-15)
    # the lagged lateral slip follows the kinematic one (-1 m/s at the start) from 0, more slowly than it moves
    assert v_slip_lat[0] == pytest.approx(-1.0, abs=1e-9)
    assert np.all(np.diff(lag_lat[:6]) < 0) and np.all(np.abs(lag_lat[1:6]) < np.abs(v_slip_lat[1:6]))
    assert params["tire.relaxation.sigma_kappa"] == 0.3 and params["tire.relaxation.sigma_alpha"] == 0.5


TRUTH = {"sigma_kappa": 0.2, "sigma_alpha": 0.35}
NOISE = 4.0
"""The measured forces' noise standard deviation [N] (the peak forces are about 550 N)."""
RUN = {"y": "static", "vx": V, "vz": 1.0, "der_angles": [0.0, SPIN, 0.0]}  # slip angle atan(1 / 20)


def _fit_config(d: Path, relaxation: bool = True) -> str:
    toml = lambda v: (
        json.dumps(v) if not isinstance(v, dict) else "{" + ", ".join(f"{k} = {toml(x)}" for k, x in v.items()) + "}"
    )
    return (
        '[fit]\nlaw = "magic_formula"\nparameters = ["tire.relaxation.sigma_kappa", "tire.relaxation.sigma_alpha"]\n'
        "steps = 40\nknown_noise = true\nglobal_samples = 0\nglobal_best = 0\ncontinuation = []\n"
        "[truth]\n"
        + "".join(f'"tire.relaxation.{k}" = {v}\n' for k, v in TRUTH.items())
        + (RELAXED if relaxation else WHEEL)
        + "[solver]\nrtol = 1e-9\natol = 1e-9\n"
        + '[output]\nname = "relax"\n[[runs]]\nname = "brake"\nkind = "time_series"\nfile = "brake.csv"\n'
        f'signals = ["f_long", "f_lat"]\nsigma = {{f_long = {NOISE}, f_lat = {NOISE}}}\ninitial = {toml(RUN)}\n'
    )


def test_the_fit_recovers_the_relaxation_lengths_within_their_standard_errors(tmp_path):
    """`jaxwheel fit` of both lengths from a noisy run of the wheel (sigma / V = 10 and 17.5 ms, 41 samples
    over 40 ms): the fitted lengths lie within 3 standard errors of the truth, from the [tire] values 50 %
    and 43 % off."""
    from jaxwheel.identify.data import write_csv

    law = MagicFormula(FNOMIN=jnp.float64(FZ))
    joint = jw.SlipWheelJoint(elastic_contact=True, law=law, relaxation=SlipRelaxation(**TRUTH))
    wheel = jw.SlippingWheel(joint, jw.WheelBody(m=100.0, I_axis=100.0 * R_LOADED**2, I_long=6.0))
    ts = np.linspace(0.0, 0.04, 41)
    tr = jw.simulate(wheel, jw.initial_state(wheel, **RUN), ts, rtol=1e-11, atol=1e-11)
    assert tr.messages() == ["success"]
    rng = np.random.default_rng(3)
    noisy = {k: np.asarray(getattr(tr, k)) + NOISE * rng.standard_normal(ts.size) for k in ("f_long", "f_lat")}
    assert np.max(np.abs(noisy["f_lat"])) > 300.0 and np.max(noisy["f_long"]) > 300.0
    write_csv(tmp_path / "brake.csv", ts, noisy, digits=17)
    (tmp_path / "fit.toml").write_text(_fit_config(tmp_path))
    r = jaxwheel(
        cli_env(tmp_path / "cache"), "fit", tmp_path / "fit.toml", "--output-dir", tmp_path / "out", "--no-plot"
    )
    assert r.returncode == 0, r.stderr
    assert "converged" in r.stdout and "sigma_kappa" in r.stdout
    doc = json.loads((tmp_path / "out" / "relax.json").read_text())
    for k, v in TRUTH.items():
        p = doc["parameters"][k]
        assert p["true"] == v and p["start"] == {"sigma_kappa": 0.3, "sigma_alpha": 0.5}[k]
        assert 0 < p["std_err"] < 0.05 * v, (k, p)
        assert abs(p["fitted"] - v) < 3 * p["std_err"], (k, p)
    # chi^2 per degree of freedom near 1: the standard errors are the noise's
    assert 2 * doc["loss"] / (2 * 40 - 2) == pytest.approx(1.0, abs=0.35)

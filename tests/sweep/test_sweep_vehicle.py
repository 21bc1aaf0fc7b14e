"""Vehicle sweeps (jaxwheel.sweep.vehicle): a car's config as the base, car metrics per case.

The default run checks what needs no compilation (names, cases, CLI errors); the
sweeps that solve cars are `slow` (each process compiles the car's batched solver).
"""

import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import xarray as xr

import jaxwheel as jw
from jaxwheel.config.vehicle import parse_vehicle_config
from jaxwheel.sweep import open_sweep, run_sweep
from jaxwheel.sweep import vehicle as vs
from jaxwheel.sweep.spec import parse_sweep
from jaxwheel.storage.zarr import completed_chunks

G = 9.80665
BASE = """
description = "vehicle test sweep"
[vehicle]
m = 1400.0
[tire]
mu_A = 1.0
mu_S = 0.8
[road]
type = "split_mu"
boundary = 0.0
factor_low = 1.0
factor_high = 1.0
[brake]
value = 800.0
share = [1.0, 1.0, 0.5, 0.5]
[initial]
speed = 8.0
[time]
t1 = 2.5
n_save = 126
"""
TINY = (
    BASE
    + """
[sweep]
chunk_size = 2
batch_size = 2
[sweep.parameters]
"road.factor_high" = { values = [1.0, 0.3] }
"brake.value" = { values = [800.0, 3000.0] }
[output]
directory = "out"
name = "car"
"""
)


def jaxwheel_cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "jaxwheel.cli", *args], capture_output=True, text=True, cwd=cwd)


def test_vehicle_cases_are_the_configs_they_stand_for():
    spec = parse_sweep(
        TINY.replace(
            '"brake.value" = { values = [800.0, 3000.0] }',
            '"vehicle.stiffness[2]" = { values = [20000.0, 40000.0] }\n'
            '"tire.mu_A" = { values = [0.9] }\n"brake.share[3]" = { values = [0.7] }',
        )
    )
    assert spec.kind == "vehicle" and spec.n_cases == 4 and spec.metrics == vs.DEFAULT_METRICS
    assert (
        spec.unit("vehicle.stiffness[2]") == "N/m"
        and spec.unit("tire.mu_A") == "1"
        and spec.unit("brake.value") == "N*m"
    )
    cfg = vs.case_config(spec, spec.cases[3])  # factor_high 0.3, rear stiffness 40000
    car = cfg.model
    assert float(car.road.factor_high) == 0.3
    assert [float(c.suspension.stiffness) for c in car.corners] == [32000.0, 32000.0, 40000.0, 40000.0]
    assert [float(c.joint.mu_A) for c in car.corners] == [0.9] * 4
    assert [float(c.brake.value) for c in car.corners] == [800.0, 800.0, 560.0, 400.0]
    # the same car as the config written out by hand
    text = BASE.replace("factor_high = 1.0", "factor_high = 0.3").replace("mu_A = 1.0", "mu_A = 0.9")
    text = text.replace("[vehicle]\n", "[vehicle]\nstiffness = [32000.0, 40000.0]\n")
    text = text.replace("share = [1.0, 1.0, 0.5, 0.5]", "share = [1.0, 1.0, 0.7, 0.5]")
    ref = parse_vehicle_config(text).model
    for a, b in zip(jax.tree_util.tree_leaves(car), jax.tree_util.tree_leaves(ref)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_vehicle_sweep_errors_name_the_parameter(tmp_path):
    cfg = tmp_path / "car.toml"
    cfg.write_text(TINY.replace('"brake.value"', '"tire.muA"'))
    res = jaxwheel_cli("sweep", str(cfg), "--no-progress")
    assert res.returncode == 2
    assert res.stderr.startswith(
        f"jaxwheel: error: {cfg}: [sweep.parameters]: unknown vehicle-sweep parameter "
        "'tire.muA'; did you mean 'tire.mu_A'"
    ), res.stderr
    assert "--list-parameters" in res.stderr and "Traceback" not in res.stderr
    # the same checks, in process: each names the nearest parameter or the reason
    with pytest.raises(ValueError, match=r"did you mean 'vehicle.stiffness\[1\]'"):
        parse_sweep(TINY.replace('"brake.value"', '"vehicle.stifness[1]"'))
    with pytest.raises(ValueError, match=r"brake.value can be swept only with a constant brake"):
        parse_sweep(TINY.replace("value = 800.0", "times = [0.0, 0.2]\nvalues = [0.0, 800.0]"))
    with pytest.raises(ValueError, match=r"road.amplitude can be swept only when the base config's \[road\] has it"):
        parse_sweep(TINY.replace('"brake.value"', '"road.amplitude"'))
    with pytest.raises(ValueError, match=r"\[output\] trajectories: a vehicle sweep stores metrics only"):
        parse_sweep(TINY + 'trajectories = ["x"]\n')
    with pytest.raises(ValueError, match=r"\[output\] metrics: unknown name 'braking_distance'"):
        parse_sweep(TINY + 'metrics = ["braking_distance"]\n')
    res = jaxwheel_cli("sweep", "--list-parameters")
    assert res.returncode == 0
    for line in (
        "vehicle.m                      [kg]",
        "tire.mu_A",
        "vehicle.roll_stiffness[1]      [N*m/rad]",
        "road.factor_high",
        "brake.value                    [N*m]",
        "initial.speed",
    ):
        assert line in res.stdout, line


@pytest.fixture(scope="module")
def tiny_store(tmp_path_factory):
    """The tiny sweep, interrupted after its first chunk and resumed (in this process)."""
    tmp = tmp_path_factory.mktemp("car_sweep")
    spec = parse_sweep(TINY)
    store = tmp / "car.zarr"
    first = run_sweep(spec, store=store, devices=jax.devices()[:1], _interrupt_after=1)
    assert first.interrupted and not first.complete and completed_chunks(store).tolist() == [True, False]
    assert open_sweep(store).sizes["case"] == 2  # readers see the complete chunk only
    again = run_sweep(spec, store=store, resume=True)
    assert again.complete and again.computed_cases == 2 and again.status_counts == {"success": 4}
    return spec, store


@pytest.mark.slow  # compiles the car's batched solver and the single-car solver
def test_vehicle_sweep_metrics_equal_direct_runs_and_textbook_stops(tiny_store):
    spec, store = tiny_store
    ds = open_sweep(store).load()
    assert ds.lock_time.dims == ("case", "wheel") and list(ds.wheel.values) == ["FL", "FR", "RL", "RR"]
    err = {}
    for i, (factor, brake) in enumerate(spec.cases):
        cfg = parse_vehicle_config(BASE, overrides={"road.factor_high": factor, "brake.value": brake})
        tr = jw.simulate_vehicle(cfg.model, cfg.state0(), cfg.ts, rtol=cfg.rtol, atol=cfg.atol)
        direct = jax.jit(vs.compute)(jax.tree_util.tree_map(lambda a: jnp.asarray(a)[None], tr), jnp.asarray(cfg.ts))
        # equal up to roundoff: vmapped arithmetic fuses differently, and where a locked wheel
        # makes a step decision marginal one more step may be taken (seen: 5710 against 5709),
        # which moves the solution within the solver's tolerance (rtol 1e-6)
        for name in spec.metrics:
            a, b = ds[name].values[i], np.asarray(direct[name])[0]
            if name == "num_steps":
                assert abs(int(a) - int(b)) <= 2, (a, b)
            else:
                np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-6, err_msg=name)
            err[name] = max(err.get(name, 0.0), float(np.nanmax(np.abs(a - b) / np.maximum(np.abs(b), 1e-300))))
    print("max relative differences, sweep vs direct", err)
    v, g = 8.0, G
    d = ds.stopping_distance.values
    print("stopping distances", d, ds.time_to_stop.values, ds.final_heading.values, ds.lock_time.values)
    # uniform road (cases 0, 1). Weak brake (800 N m front, 400 rear): no wheel locks, the
    # brakes' force sum(T) / lam decelerates the car, its wheels and their spin inertia,
    # lam = radius - pen the loaded radius (the contact's lever arm; pen ~ (m g / 4 + m_u g) / c_z):
    # d = v^2 / (2 a), a = (2400 / lam) / (1400 + 4 * 40 + 4 * 1.0 / lam^2)
    assert np.all(np.isnan(ds.lock_time.values[0]))
    lam = 0.3 - (1400.0 * G / 4 + 40.0 * G) / 250000.0
    a = (2400.0 / lam) / (1400.0 + 160.0 + 4 / lam**2)
    np.testing.assert_allclose(d[0], v**2 / (2 * a), rtol=2e-2)
    # strong brake (3000 front, 1500 rear): every wheel locks and slides, the car stops
    # between the sliding and the peak friction bounds (mu_S = 0.8, mu_A = 1.0)
    assert np.all(np.isfinite(ds.lock_time.values[1]))
    assert v**2 / (2 * 1.0 * g) < d[1] < 1.02 * v**2 / (2 * 0.8 * g)
    # split mu (0.3 on the right): the car yaws toward the grippy (left) side, more with the strong brake
    assert d[3] > d[1] and abs(ds.final_heading.values[3]) > abs(ds.final_heading.values[2]) > 1e-3
    assert np.all(np.abs(ds.final_heading.values[:2]) < 1e-9)  # uniform road: straight


@pytest.mark.slow  # a second process compiles the car's solver again
def test_cli_vehicle_sweep_writes_the_same_store(tiny_store, tmp_path):
    spec, store = tiny_store
    cfg = tmp_path / "car.toml"
    cfg.write_text(TINY)
    res = jaxwheel_cli("sweep", str(cfg), "--output-dir", str(tmp_path), "--no-progress", "--devices", "2")
    assert res.returncode == 0, res.stderr
    assert "4 cases in 2 chunks of 2, swept road.factor_high, brake.value" in res.stdout
    assert "status          success 4" in res.stdout
    a, b = open_sweep(tmp_path / "car.zarr").load(), open_sweep(store).load()
    xr.testing.assert_identical(a.drop_attrs(), b.drop_attrs())
    res = jaxwheel_cli("sweep", str(cfg), "--output-dir", str(tmp_path), "--no-progress", "--resume")
    assert res.returncode == 0 and "nothing: the store was already complete" in res.stdout

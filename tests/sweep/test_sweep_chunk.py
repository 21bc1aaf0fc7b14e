"""Solving a chunk (jaxwheel.sweep.chunk, metrics): every parameter applies, each case equals a single run, bad cases stay alone."""

import jax
import numpy as np
import pytest
import xarray as xr

import jaxwheel as jw
from jaxwheel.parameters import names as names_all
from jaxwheel.sweep import open_sweep, run_sweep
from jaxwheel.sweep.spec import parse_sweep

from sweeps import full_run, grid_spec, table_sweep  # noqa: F401  (fixtures)


def test_every_sweepable_parameter_applies(grid_spec):
    from jaxwheel.sweep.chunk import batched_inputs

    # initial.y, initial.vy: elastic contact only; road.*: fields of a base road, tire.*: of a slip law other
    # than the spec's (the joint's own fields), which this base wheel lacks
    names = tuple(
        n for n in names_all() if n not in ("initial.y", "initial.vy") and not n.startswith(("road.", "tire."))
    )
    values = np.full((2, len(names)), 0.25)
    values[:, names.index("joint.vSlide_min")] = 0.5
    wheel, s0 = batched_inputs(names, grid_spec.base.wheel, {}, jax.numpy.asarray(values))
    assert float(wheel.joint.mu_A[0]) == 0.25 and float(wheel.body.I_long[1]) == 0.25 and float(wheel.g[0]) == 0.25
    np.testing.assert_allclose(s0.angles, 0.25)
    np.testing.assert_allclose(s0.r_0[:, [0, 2]], 0.25)


def test_every_coefficient_of_a_slip_law_applies(grid_spec):
    """A base wheel with the Magic Formula: every tire.<coefficient> path sets that field of its law."""
    from jaxwheel.sweep.chunk import batched_inputs
    from jaxwheel.tire.magic_formula import MagicFormula

    base = grid_spec.base.wheel
    base = jw.SlippingWheel(jw.SlipWheelJoint(elastic_contact=True, law=MagicFormula()), base.body, tau=base.tau)
    names = tuple(n for n in names_all() if n.startswith("tire.") and not n.startswith("tire.relaxation."))
    assert "tire.PDX1" in names and "tire.FNOMIN" in names
    values = 1.0 + np.arange(2 * len(names), dtype=float).reshape(2, len(names)) / 100
    wheel, _ = batched_inputs(names, base, {}, jax.numpy.asarray(values))
    for j, n in enumerate(names):
        np.testing.assert_array_equal(np.asarray(getattr(wheel.joint.law, n.removeprefix("tire."))), values[:, j])
    # and the transient slip's fields, tire.relaxation.*, set the joint's relaxation (a base that has one)
    from jaxwheel.tire.transient import SlipRelaxation

    relax = tuple(n for n in names_all() if n.startswith("tire.relaxation."))
    assert relax == ("tire.relaxation.sigma_kappa", "tire.relaxation.sigma_alpha", "tire.relaxation.v_low")
    base = jw.SlippingWheel(
        jw.SlipWheelJoint(elastic_contact=True, law=MagicFormula(), relaxation=SlipRelaxation()),
        base.body,
        tau=base.tau,
    )
    values = np.array([[0.1, 0.2, 0.5], [0.3, 0.4, 2.0]])
    wheel, _ = batched_inputs(relax, base, {}, jax.numpy.asarray(values))
    for j, n in enumerate(relax):
        np.testing.assert_array_equal(np.asarray(getattr(wheel.joint.relaxation, n.rpartition(".")[2])), values[:, j])


def test_each_case_equals_an_unbatched_simulation(grid_spec, full_run):
    _, ds = full_run
    cfg = grid_spec.base
    for k in (0, 7, 13, 17):  # cases from different chunks and lockstep groups (ordered by cost)
        mu_A, mu_S, vx, tilt = grid_spec.cases[k]
        wheel = jw.SlippingWheel(jw.SlipWheelJoint(mu_A=mu_A, mu_S=mu_S, sAdhesion=0.04), jw.WheelBody(m=2.0))
        tr = jw.simulate(
            wheel,
            jw.initial_state(wheel, x=0.5, vx=vx, angles=[0, 0, tilt]),
            cfg.ts,
            rtol=cfg.rtol,
            atol=cfg.atol,
            max_steps=cfg.max_steps,
        )
        case = ds.sel(case=k)
        assert float(case["joint.mu_A"]) == mu_A and float(case["initial.vx"]) == vx
        assert int(case.status) == int(tr.status) == 0
        np.testing.assert_allclose(case.x, tr.x, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(case.v_0, tr.v_0, rtol=1e-9, atol=1e-10)
        np.testing.assert_allclose(case.f_long, tr.f_long, rtol=1e-7, atol=1e-6)
        # the metrics, recomputed in NumPy from the single run
        ts, vs, va = np.asarray(tr.ts), np.asarray(tr.v_slip), np.asarray(tr.vAdhesion)
        not_rolling = np.flatnonzero(vs >= va)
        i_roll = not_rolling[-1] + 1 if not_rolling.size else 0
        assert float(case.time_to_rolling) == pytest.approx(ts[i_roll])
        dist = np.hypot(np.diff(tr.x), np.diff(tr.z))
        assert float(case.braking_distance) == pytest.approx(dist[:i_roll].sum(), rel=1e-9)
        assert float(case.distance) == pytest.approx(dist.sum(), rel=1e-9)
        assert float(case.final_speed) == pytest.approx(np.linalg.norm(tr.v_0[-1]), rel=1e-9)
        assert float(case.peak_f_long) == pytest.approx(np.max(np.abs(tr.f_long)), rel=1e-7)
        assert float(case.max_slip_ratio) == pytest.approx(np.max(np.abs(tr.slip_ratio)), rel=1e-7)
        assert float(case.energy_dissipated) == pytest.approx(float(tr.energy[0] - tr.energy[-1]), rel=1e-7, abs=1e-9)
        assert int(case.num_steps) == int(tr.num_steps)


def test_launched_disc_physics(full_run):
    # A disc launched sliding without spin ends rolling at 0.75 v0 (docs/model.md), here k = 3.
    _, ds = full_run
    rolled = ds.where(ds.time_to_rolling < 0.5, drop=True)
    assert rolled.sizes["case"] >= 8
    np.testing.assert_allclose(rolled.final_speed, 0.75 * rolled["initial.vx"], rtol=1e-4)


def test_invalid_and_failing_cases_do_not_spoil_the_others(tmp_path):
    rows = [
        (0.8, 0.6, 2.0, 0.0),  # fine
        (-1.0, 0.6, 2.0, 0.0),  # invalid: mu_A < 0
        (0.8, 0.6, 0.0, 1.4),  # tipped 80 degrees, at rest: falls flat
        (1e4, 0.6, 2.0, 0.0),  # absurdly stiff slip law: max_steps
        (0.8, 0.6, 3.0, 0.0),  # fine
        (0.8, 0.6, 2.0, 0.0),  # same as the first
    ]
    spec = parse_sweep(table_sweep(rows))
    result = run_sweep(spec, store=tmp_path / "bad.zarr", devices=jax.devices()[:1])
    ds = open_sweep(result.store).load()
    S = jw.Status
    assert ds.status.values.tolist() == [
        S.success,
        S.invalid_parameters,
        S.wheel_lying_flat,
        S.max_steps_reached,
        S.success,
        S.success,
    ]
    assert result.status_counts == {
        "success": 3,
        "wheel_lying_flat": 1,
        "max_steps_reached": 1,
        "invalid_parameters": 1,
    }
    assert np.all(np.isnan(ds.x.sel(case=1))) and np.isnan(ds.final_speed[1])
    assert float(ds.t_end[2]) < 0.6 and float(ds.t_end[3]) < 0.6
    xr.testing.assert_identical(ds.sel(case=0).drop_vars("case"), ds.sel(case=5).drop_vars("case"))
    for k in (0, 4):  # the good cases are what a sweep of only good cases gives
        assert np.all(np.isfinite(ds.x.sel(case=k))) and 0.74 < ds.final_speed[k] / ds["initial.vx"][k] < 0.76

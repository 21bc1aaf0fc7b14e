"""Analytic physics of the free slipping wheel on flat ground."""

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest

import jaxwheel as jw

from jaxwheel.simulate import batched_solve
from conftest import grid

G = 9.80665
R_, M_, IA_ = 0.3, 2.0, 0.06
K = M_ * R_**2 / IA_  # = 3


def wheel_with(**joint):
    return jw.SlippingWheel(jw.SlipWheelJoint(**joint), jw.WheelBody(m=M_, I_axis=IA_, I_long=0.12))


FRICTION_LAWS = [
    dict(),
    dict(mu_A=0.95, mu_S=0.5),
    dict(mu_A=1.2, mu_S=1.0, sAdhesion=0.1, sSlide=0.3, vAdhesion_min=0.1, vSlide_min=0.4),
]


@pytest.mark.parametrize("law", FRICTION_LAWS)
def test_spun_up_wheel_ends_rolling_whatever_the_law(law):
    wheel = wheel_with(**law)
    tr = jw.simulate(wheel, jw.initial_state(wheel, der_angles=(0, 25, 0)), grid(4.0), rtol=1e-10, atol=1e-10)
    assert tr.status == jw.Status.success
    v_end = R_ * 25 * IA_ / (IA_ + M_ * R_**2)  # 1.875 m/s toward -x
    np.testing.assert_allclose(tr.v_0[-1], [-v_end, 0, 0], atol=1e-8)
    np.testing.assert_allclose(tr.w_0[-1], [0, 0, 6.25], atol=1e-7)
    # Upright wheel: stays upright, on the ground, with f_n = m g.
    np.testing.assert_allclose(tr.e_axis_0, np.broadcast_to([0, 0, 1], tr.e_axis_0.shape), atol=1e-12)
    np.testing.assert_allclose(tr.y, R_, atol=1e-14)
    np.testing.assert_allclose(tr.f_n, M_ * G, rtol=1e-12)
    np.testing.assert_allclose(tr.z, 0.0, atol=1e-12)
    # While sliding (|v_slip| > vSlide) the force is mu_S f_n v_long / (v_long + v_small),
    # so the slip velocity u obeys du/dt = -c u / (u + v_small), c = mu_S g (1 + k):
    # u + v_small ln(u) = u0 + v_small ln(u0) - c t (nearly linear decay).
    mu_S, eps = law.get("mu_S", 0.6), 1e-5
    i = int(np.searchsorted(np.asarray(tr.ts), 0.05))
    rhs = 7.5 + eps * np.log(7.5) - mu_S * G * (1 + K) * float(tr.ts[i])
    u = rhs
    for _ in range(5):
        u = rhs - eps * np.log(u)
    assert float(tr.v_slip_long[i]) == pytest.approx(u, rel=1e-9)
    sliding = slice(0, i + 1)
    expected_f = mu_S * M_ * G * tr.v_slip_long[sliding] / tr.v_slip[sliding]
    np.testing.assert_allclose(tr.f_long[sliding], expected_f, rtol=1e-12)
    # Pure rolling at the end: negligible tangential force, although f = f_n mu(v_small) > 0.
    assert abs(float(tr.f_long[-1])) < 1e-3
    assert float(tr.f[-1]) > 0


def test_sliding_launch_ends_at_three_quarters():
    wheel = wheel_with()
    tr = jw.simulate(wheel, jw.initial_state(wheel, vx=5.0), grid(3.0))
    v_end = 5.0 * M_ * R_**2 / (M_ * R_**2 + IA_)
    np.testing.assert_allclose(tr.v_0[-1], [v_end, 0, 0], atol=1e-5)
    # rolling forward along +x: der_angles[2] = -vx / radius
    assert float(tr.w_roll[-1]) == pytest.approx(-v_end / R_, rel=1e-5)
    assert float(tr.slip_ratio[-1]) == pytest.approx(0.0, abs=1e-5)
    assert float(tr.slip_ratio[0]) == pytest.approx(1.0, rel=1e-6)


def test_rolling_angle_accumulates_over_many_turns():
    wheel = wheel_with()
    v = 2.0
    s0 = jw.initial_state(wheel, vx=v, der_angles=(0, -v / R_, 0))
    tr = jw.simulate(wheel, s0, grid(3.0), rtol=1e-10, atol=1e-10)
    # Pure rolling from the start: phi_roll = -x / radius over 20 rad, through the
    # gimbal-lock orientations of the spec's [2, 3, 1] angles.
    np.testing.assert_allclose(tr.phi_roll, -tr.x / R_, atol=1e-7)
    np.testing.assert_allclose(tr.w_roll, -v / R_, rtol=1e-7)
    np.testing.assert_allclose(tr.w_axis, -v / R_, rtol=1e-7)
    np.testing.assert_allclose(tr.der_angles[:, [0, 2]], 0.0, atol=1e-6)
    np.testing.assert_allclose(tr.v_slip, 1e-5, atol=1e-8)


def tilted_spinning_state(wheel, tilt=0.3, spin=12.0, heading_rate=0.8, tilt_rate=0.4, v_forward=-3.24):
    der = (-spin * np.sin(tilt) + heading_rate, spin * np.cos(tilt), tilt_rate)
    return jw.initial_state(wheel, x=0.2, z=0.2, angles=(0.0, 0.0, tilt), der_angles=der, vx=v_forward)


def test_frictionless_conservation():
    wheel = wheel_with(mu_A=0.0, mu_S=0.0)
    s0 = tilted_spinning_state(wheel, tilt=0.4, spin=15.0, heading_rate=0.5, tilt_rate=0.2, v_forward=1.0)
    tr = jw.simulate(wheel, s0, grid(2.0), rtol=1e-11, atol=1e-11)
    assert tr.status == jw.Status.success
    assert float(jnp.min(tr.f_n)) > 0
    e = np.asarray(tr.energy)
    assert np.max(np.abs(e - e[0])) < 1e-9 * abs(e[0])
    # No horizontal force: horizontal momentum is conserved; no axial torque: axial spin too.
    np.testing.assert_allclose(tr.v_0[:, 0], tr.v_0[0, 0], atol=1e-11)
    np.testing.assert_allclose(tr.v_0[:, 2], tr.v_0[0, 2], atol=1e-11)
    np.testing.assert_allclose(tr.w_axis, tr.w_axis[0], rtol=1e-10)
    # The wheel really moves: it tilts, precesses and bounces on its rim.
    assert np.ptp(np.asarray(tr.y)) > 0.01 and np.ptp(np.asarray(tr.f_n)) > 10.0


@pytest.fixture(scope="module")
def precessing(reference_wheel):
    s0 = tilted_spinning_state(reference_wheel)
    return jw.simulate(reference_wheel, s0, grid(1.5), rtol=1e-10, atol=1e-10)


def test_energy_never_increases_with_friction(precessing):
    e = np.asarray(precessing.energy)
    assert e[-1] < e[0] - 0.01
    assert np.all(np.diff(e) <= 1e-9 * abs(e[0]))


def test_contact_geometry_relations(precessing):
    tr = precessing
    a = np.asarray(tr.e_axis_0)
    cos_camber = np.sqrt(1 - a[:, 1] ** 2)
    np.testing.assert_allclose(tr.y, R_ * cos_camber, atol=1e-13)
    assert np.ptp(cos_camber) > 0.01  # camber really changes
    d = np.asarray(tr.delta_0)
    np.testing.assert_allclose(np.einsum("ti,ti->t", d, a), 0.0, atol=1e-14)
    np.testing.assert_allclose(np.einsum("ti,ti->t", d, tr.e_long_0), 0.0, atol=1e-14)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), R_, atol=1e-14)
    np.testing.assert_allclose(tr.r_road_0[:, 1], 0.0, atol=1e-14)
    np.testing.assert_allclose(tr.s, tr.r_road_0[:, 0])
    np.testing.assert_allclose(tr.w, tr.r_road_0[:, 2])
    np.testing.assert_allclose(tr.pen, 0.0)
    frame = np.stack([tr.e_long_0, tr.e_lat_0, tr.e_n_0], axis=1)
    np.testing.assert_allclose(
        np.einsum("tij,tkj->tik", frame, frame), np.broadcast_to(np.eye(3), frame.shape), atol=1e-14
    )
    # Friction opposes the contact slip: the tangential force does negative work.
    power = np.einsum("ti,ti->t", tr.f_wheel_0, tr.vContact_0)
    assert np.all(power <= 1e-12)
    # f_wheel_0 decomposes as the spec writes it.
    recon = tr.f_n[:, None] * tr.e_n_0 - tr.f_lat[:, None] * tr.e_lat_0 - tr.f_long[:, None] * tr.e_long_0
    np.testing.assert_allclose(tr.f_wheel_0, recon, atol=1e-12)
    np.testing.assert_allclose(
        np.hypot(tr.f_long, tr.f_lat), tr.f * np.hypot(tr.v_slip_long, tr.v_slip_lat) / tr.v_slip, rtol=1e-12
    )


def test_upright_lateral_axis_is_minus_wheel_axis():
    wheel = wheel_with()
    # Launched along its heading: longitudinal slip only, so it stays upright.
    h = 0.7
    tr = jw.simulate(wheel, jw.initial_state(wheel, angles=(h, 0, 0), vx=np.cos(h), vz=-np.sin(h)), grid(1.0))
    assert float(jnp.max(jnp.abs(tr.v_slip_lat))) < 1e-12
    np.testing.assert_allclose(tr.e_lat_0, -tr.e_axis_0, atol=1e-12)


def test_wheel_falling_flat_stops_cleanly():
    wheel = wheel_with()
    tr = jw.simulate(wheel, jw.initial_state(wheel, angles=(0, 0, 0.3)), grid(3.0))
    assert tr.status == jw.Status.wheel_lying_flat
    assert 0.1 < float(tr.t_end) < 3.0
    done = np.asarray(tr.ts) <= float(tr.t_end)
    assert np.all(np.isfinite(np.asarray(tr.x)[done])) and np.all(np.isnan(np.asarray(tr.x)[~done]))
    assert float(np.max(np.abs(np.asarray(tr.e_axis_0)[done, 1]))) < 0.99


def test_negative_normal_force_is_reported():
    # A frictionless wheel thrown into strong nutation: the rigid contact would
    # have to pull the rim down, so the model is invalid there.
    wheel = wheel_with(mu_A=0.0, mu_S=0.0)
    s0 = jw.initial_state(wheel, angles=(0.3, 0.2, 0.4), der_angles=(0.0, 20.0, 0.0), vx=1.0)
    tr = jw.simulate(wheel, s0, grid(2.0))
    assert tr.status == jw.Status.negative_normal_force
    assert float(jnp.min(tr.f_n)) < 0 and float(tr.liftoff_impulse) > 0
    assert float(tr.t_end) == 2.0


def test_max_steps_status():
    wheel = wheel_with()
    tr = jw.simulate(wheel, jw.initial_state(wheel, der_angles=(0, 25, 0)), grid(3.0), max_steps=20)
    assert tr.status == jw.Status.max_steps_reached
    assert float(tr.t_end) < 3.0


def test_rolling_down_tilted_gravity():
    """Gravity tilted by theta in the x-y plane is an incline: a rolling wheel
    accelerates at g sin(theta) / (1 + I_axis / (m r^2)) with f_n = m g cos(theta)."""
    theta = np.radians(10.0)
    wheel = eqx.tree_at(lambda w: w.n, wheel_with(), np.array([np.sin(theta), -np.cos(theta), 0.0]))
    tr = jw.simulate(wheel, jw.initial_state(wheel), grid(2.0))
    a = G * np.sin(theta) / (1 + IA_ / (M_ * R_**2))
    i, j = 50, 200
    measured = float((tr.v_0[j, 0] - tr.v_0[i, 0]) / (tr.ts[j] - tr.ts[i]))
    assert measured == pytest.approx(a, rel=2e-3)  # the slip the friction law needs grows with speed
    np.testing.assert_allclose(tr.f_n, M_ * G * np.cos(theta), rtol=1e-12)
    assert float(jnp.max(jnp.abs(tr.v_slip))) < 0.01


def test_convergence_under_tighter_tolerances(reference_wheel):
    s0 = tilted_spinning_state(reference_wheel)
    ref = jw.simulate(reference_wheel, s0, grid(1.0), rtol=1e-12, atol=1e-12)
    errs = []
    for tol in (1e-5, 1e-7, 1e-9):
        tr = jw.simulate(reference_wheel, s0, grid(1.0), rtol=tol, atol=tol)
        errs.append(float(jnp.max(jnp.abs(tr.e_axis_0 - ref.e_axis_0)) + jnp.max(jnp.abs(tr.x - ref.x))))
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < 1e-6 and errs[0] < 1e-2


def test_no_recompilation_for_new_numbers(reference_wheel):
    ts = grid(0.5)
    jw.simulate(reference_wheel, jw.initial_state(reference_wheel, vx=1.0), ts)
    traces = lambda: eqx.debug.get_num_traces(batched_solve)
    before = traces()
    for mu_A, vx in ((0.9, 2.0), (1.1, -1.0)):
        wheel = wheel_with(mu_A=mu_A, sAdhesion=0.05)
        jw.simulate(wheel, jw.initial_state(wheel, vx=vx, angles=(0.1, 0.2, 0.3)), grid(0.7), rtol=1e-7)
    assert traces() == before


def test_batch_equals_single_runs_and_isolates_failures(reference_wheel):
    mu_A = np.array([0.8, 1.0, -1.0, 1.3])  # element 2 is invalid
    wheel = eqx.tree_at(lambda w: w.joint.mu_A, reference_wheel, mu_A)
    s0 = jw.initial_state(reference_wheel, der_angles=(0, 25, 0.1), x=0.2, z=0.2)
    tol = dict(rtol=1e-10, atol=1e-10)
    tb = jw.simulate_batch(wheel, s0, grid(1.0), **tol)
    assert tb.x.shape == (4, 201) and tb.e_axis_0.shape == (4, 201, 3)
    np.testing.assert_array_equal(tb.status, [0, 0, jw.Status.invalid_parameters, 0])
    assert np.all(np.isnan(np.asarray(tb.x[2])))
    for i in (0, 1, 3):
        single = jw.simulate(wheel_with(mu_A=mu_A[i]), s0, grid(1.0), **tol)
        # vmapped and unbatched code are compiled differently, so round-off can
        # flip a step acceptance; the trajectories then agree to the solver tolerance.
        for name in ("x", "z", "v_0", "w_0", "w_roll", "angles"):
            ref = np.asarray(getattr(single, name))
            np.testing.assert_allclose(getattr(tb, name)[i], ref, rtol=1e-7, atol=1e-8 * np.max(np.abs(ref)))
        # Near rolling f_long = f_n mu'(0) v_slip: the stiff damper (about 560 N per m/s
        # here) magnifies state round-off, so forces agree to 1e-6 of their range.
        ref = np.asarray(single.f_long)
        np.testing.assert_allclose(tb.f_long[i], ref, atol=1e-6 * np.max(np.abs(ref)))


def test_grouped_parallel_batch_equals_single_runs(reference_wheel):
    # a (3, 2) batch in lockstep groups of 4 on 2 threads: cost-sorted, the last group
    # padded, results put back in input order; element (1, 0) is invalid
    mu_A = np.array([[0.8], [-1.0], [1.2]])
    vx = np.array([[1.0, 4.0]])
    wheel = eqx.tree_at(lambda w: w.joint.mu_A, reference_wheel, mu_A)
    s0 = jw.initial_state(reference_wheel, der_angles=(0, 25, 0.1), x=0.2, z=0.2)
    s0 = eqx.tree_at(lambda s: s.v_0, s0, np.stack(np.broadcast_arrays(vx, 0.0 * vx, 0.0 * vx), -1))
    tol = dict(rtol=1e-10, atol=1e-10)
    tb = jw.simulate_batch(wheel, s0, grid(1.0), batch_size=4, workers=2, outputs=("x", "z", "w_roll", "v_0"), **tol)
    assert tb.x.shape == (3, 2, 201) and tb.v_0.shape == (3, 2, 201, 3)
    np.testing.assert_array_equal(tb.status, [[0, 0], [jw.Status.invalid_parameters] * 2, [0, 0]])
    assert np.all(np.isnan(np.asarray(tb.x[1])))
    for i, j in ((0, 0), (0, 1), (2, 0), (2, 1)):
        s0_ij = jw.initial_state(reference_wheel, der_angles=(0, 25, 0.1), x=0.2, z=0.2, vx=float(vx[0, j]))
        single = jw.simulate(wheel_with(mu_A=float(mu_A[i, 0])), s0_ij, grid(1.0), **tol)
        assert int(tb.num_steps[i, j]) == pytest.approx(int(single.num_steps), abs=2)
        for name in ("x", "z", "w_roll", "v_0"):
            ref = np.asarray(getattr(single, name))
            np.testing.assert_allclose(getattr(tb, name)[i, j], ref, rtol=1e-7, atol=1e-8 * np.max(np.abs(ref)))
    with pytest.raises(ValueError, match="workers = 0: must be a positive integer"):
        jw.simulate_batch(wheel, s0, grid(1.0), workers=0)


def test_selected_outputs_only(reference_wheel):
    s0 = jw.initial_state(reference_wheel, vx=2.0, angles=(0.2, 0.0, 0.1))
    full = jw.simulate(reference_wheel, s0, grid(1.0))
    part = jw.simulate(reference_wheel, s0, grid(1.0), outputs=("x", "f_n", "w_roll"))
    for name in ("x", "f_n", "w_roll"):  # same solve; post-processing fuses differently (last bits)
        np.testing.assert_allclose(getattr(part, name), getattr(full, name), rtol=1e-13, atol=1e-13)
    assert part.energy is None and part.R is None and part.v_0 is None
    assert int(part.status) == int(full.status) and int(part.num_steps) == int(full.num_steps)
    with pytest.raises(ValueError, match="unknown variable\\(s\\) \\['speed'\\]; choose from x, y, z"):
        jw.simulate(reference_wheel, s0, grid(1.0), outputs=("x", "speed"))


def test_implicit_solver_option_agrees_on_slow_rolling():
    """Kvaerno5 (offered for long, slow runs, where the slip law is stiff) matches Tsit5.

    Near rolling the slip decays at lambda = g (1.5 mu_A / vAdhesion)(1 + k) ~ 940/s,
    which caps Tsit5's step; the L-stable ESDIRK steps over it (benchmarks/compare.py
    measures the speed-up). Both must give the same motion to the solver tolerance.
    """
    import diffrax

    wheel = wheel_with()
    s0 = jw.initial_state(wheel, vx=0.2, der_angles=(0.0, -0.2 / R_ * 0.9, 0.0))
    ts = jnp.linspace(0.0, 4.0, 41)
    explicit = jw.simulate(wheel, s0, ts, rtol=1e-8, atol=1e-10)
    implicit = jw.simulate(wheel, s0, ts, rtol=1e-8, atol=1e-10, solver=diffrax.Kvaerno5())
    assert int(implicit.status) == 0 and int(implicit.num_steps) < int(explicit.num_steps) / 5
    np.testing.assert_allclose(implicit.x, explicit.x, atol=1e-7)
    np.testing.assert_allclose(implicit.w_roll, explicit.w_roll, atol=1e-6)
    # the end state is the rolling limit of conservation of angular momentum about the contact
    v_end = (M_ * R_ * 0.2 + IA_ * 0.2 / R_ * 0.9) / (M_ * R_ + IA_ / R_)
    np.testing.assert_allclose(float(implicit.v_0[-1, 0]), v_end, rtol=1e-6)


def test_both_batch_engines_take_the_same_steps_and_agree_to_roundoff(reference_wheel):
    """ "map" (one solve per element, the CPU default) and "vmap" (lockstep) integrate the same
    equations with the same controller: the same steps, statuses and, to round-off, states.
    They are not bitwise equal: XLA compiles a lockstep batch into vectorised kernels,
    which round differently from the scalar ones of one element (seen: 1e-13 m in x)."""
    rng = np.random.default_rng(0)
    mu_A = rng.uniform(0.7, 1.1, 6)
    wheel = eqx.tree_at(lambda w: (w.joint.mu_A, w.joint.mu_S), reference_wheel, (mu_A, 0.7 * mu_A))
    s0 = jw.initial_state(reference_wheel, der_angles=(0, 25, 0.1), x=0.2, z=0.2, vx=rng.uniform(-2, 2, 6))
    by_map = jw.simulate_batch(wheel, s0, grid(1.0), engine="map", workers=2)
    by_vmap = jw.simulate_batch(wheel, s0, grid(1.0), engine="vmap")
    np.testing.assert_array_equal(by_map.num_steps, by_vmap.num_steps)
    np.testing.assert_array_equal(by_map.status, by_vmap.status)
    np.testing.assert_array_equal(by_map.status, 0)
    for name in ("x", "z", "v_0", "w_0", "e_axis_0", "f_n"):
        a, b = np.asarray(getattr(by_map, name)), np.asarray(getattr(by_vmap, name))
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-9 * np.max(np.abs(b)))
    with pytest.raises(ValueError, match="engine = 'lockstep': must be None or one of 'map', 'vmap'"):
        jw.simulate_batch(wheel, s0, grid(1.0), engine="lockstep")


def engine_numbers() -> dict:
    """This process's runtime and `default_engine()` (JSON-able, for `runtimes.on_the_other_runtime`)."""
    from jaxwheel.runtime import cpu_runtime
    from jaxwheel.simulate import default_engine

    return {"runtime": cpu_runtime(), "engine": default_engine()}


def test_default_engine_follows_the_runtime():
    """One element after another on the legacy runtime, lockstep on the thunk runtime, whose
    per-kernel dispatch a lone scalar solve pays on every step (docs/performance.md): checked in
    this process and in a fresh one on the other runtime."""
    import sys
    from pathlib import Path

    from jaxwheel.runtime import legacy_supported

    sys.path.insert(0, str(Path(__file__).parent))
    from runtimes import on_the_other_runtime

    expected = {"legacy": "map", "thunk": "vmap"}
    here = engine_numbers()
    assert here["engine"] == expected[here["runtime"]]
    if legacy_supported():
        there = on_the_other_runtime(__file__, "engine_numbers", here["runtime"])
        assert there["engine"] == expected[there["runtime"]]

"""Transient slip (relaxation lengths): the first-order lag against its closed form, its steady state, and
"off" leaving the program as it was."""

from pathlib import Path

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxwheel as jw
from jaxwheel import dynamics
from jaxwheel.tire import tir
from jaxwheel.tire.magic_formula import MagicFormula
from jaxwheel.tire.transient import SlipRelaxation

ROOT = Path(__file__).resolve().parents[2]
TIR61 = ROOT / "configs" / "tires" / "passenger_mf61.tir"
LAW = MagicFormula(FNOMIN=10.0)
RELAX = SlipRelaxation(sigma_kappa=0.2, sigma_alpha=0.35)
A = lambda v: jnp.asarray(v, dtype=jnp.float64)


def wheel(relaxation, law=LAW, tau=0.0):
    joint = jw.SlipWheelJoint(elastic_contact=True, law=law, relaxation=relaxation)
    return jw.SlippingWheel(joint=joint, tau=jw.ConstantTorque(A(tau)))


def state(w):
    # braked (slip ratio -0.1) and skewed (slip angle about 0.05 rad) at 6 m/s, at its static sag
    return jw.initial_state(w, y="static", vx=6.0, vz=-0.3, der_angles=(0.0, 0.9 * 6.0 / 0.3, 0.0))


@pytest.fixture(scope="module")
def frozen():
    """The relaxed wheel's vector field and outputs with the mechanical state held fixed, as functions of the
    deflections (compiled once)."""
    w = wheel(RELAX)
    s_mech = dynamics.pack(w, state(w))[:13]
    field = jax.jit(lambda u: dynamics.mechanics(w, jnp.concatenate([s_mech, u]), 0.0, observe=False)["deriv"])
    observe = jax.jit(lambda u: dynamics.mechanics(w, jnp.concatenate([s_mech, u]), 0.0))
    off = dynamics.mechanics(wheel(None), s_mech, 0.0)
    return w, s_mech, field, observe, off


def test_the_deflections_lag_with_time_constant_sigma_over_v(frozen):
    w, s_mech, field, observe, off = frozen
    V = float(abs(off["v_0"][0]))  # the wheel heads along +x: v_long = vx
    v_long, v_lat = float(off["v_slip_long"]), float(off["v_slip_lat"])
    assert V > 1.0 and abs(v_long) > 0.1 and abs(v_lat) > 0.1
    sk, sa = float(RELAX.sigma_kappa), float(RELAX.sigma_alpha)
    # the rate is Pacejka's  du/dt = -v_slip - V u / sigma  (the mechanical rates do not depend on it here)
    u = jnp.array([0.01, -0.02])
    np.testing.assert_allclose(field(u)[13:], [-v_long - V * 0.01 / sk, -v_lat + V * 0.02 / sa], rtol=1e-13)
    # the step response from zero deflection, integrated on the real vector field, against the closed form
    ts = jnp.linspace(0.0, 5.0 * sa / V, 11)
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(lambda t, u, _: field(u)[13:]),
        diffrax.Tsit5(),
        0.0,
        ts[-1],
        None,
        jnp.zeros(2),
        saveat=diffrax.SaveAt(ts=ts),
        stepsize_controller=diffrax.PIDController(rtol=1e-11, atol=1e-14),
    )
    t = np.asarray(ts)
    closed = np.stack([-sk * v_long / V * (1 - np.exp(-V * t / sk)), -sa * v_lat / V * (1 - np.exp(-V * t / sa))], 1)
    np.testing.assert_allclose(np.asarray(sol.ys), closed, rtol=1e-8, atol=1e-12)
    # the law sees the lagged slip: the force is the Magic Formula's at kappa (1 - exp(-V t / sigma_kappa))
    Fz = float(off["f_n"])
    for k in (2, 6):
        out = observe(sol.ys[k])
        lag_k, lag_a = 1 - np.exp(-V * t[k] / sk), 1 - np.exp(-V * t[k] / sa)
        Fx, Fy = LAW.forces(-v_long * lag_k / V, np.arctan(v_lat * lag_a / V), Fz, 0.0, 1.0, V)
        np.testing.assert_allclose([out["f_long"], out["f_lat"]], [-Fx, -Fy], rtol=1e-7)


def test_the_long_time_limit_is_the_steady_state_law(frozen):
    w, s_mech, field, observe, off = frozen
    V = float(abs(off["v_0"][0]))
    u_ss = jnp.array([-RELAX.sigma_kappa * off["v_slip_long"] / V, -RELAX.sigma_alpha * off["v_slip_lat"] / V])
    np.testing.assert_allclose(field(u_ss)[13:], 0.0, atol=1e-14)  # the steady state is a rest point
    out = observe(u_ss)
    for name in ("f_long", "f_lat", "f_n", "Mz"):
        np.testing.assert_allclose(out[name], off[name], rtol=1e-13)
    np.testing.assert_allclose(field(u_ss)[:13], dynamics.vector_field(0.0, s_mech, wheel(None)), rtol=1e-12)


@pytest.mark.slow  # two more solver compilations (about 30 s); the closed-form tests above run by default
def test_short_relaxation_lengths_converge_to_the_steady_state_runs():
    # the deflections follow the slip within sigma / V: the trajectories differ by O(sigma), shrinking with it
    ts = jnp.linspace(0.0, 0.2, 3)
    w_off = wheel(None, tau=0.4)
    ref = jw.simulate(w_off, state(w_off), ts)
    gaps = []
    for sigma in (4e-3, 2e-3):
        w = wheel(SlipRelaxation(sigma_kappa=sigma, sigma_alpha=sigma), tau=0.4)
        tr = jw.simulate(w, state(w), ts)
        assert tr.messages() == ["success"]
        gaps.append(float(jnp.max(jnp.abs(tr.v_0[-1] - ref.v_0[-1]))))
    assert gaps[1] < 0.65 * gaps[0] and gaps[1] < 1e-3


def test_off_is_the_program_of_today():
    # no relaxation: no deflection states, and the same program (jaxpr) as a joint that never names one
    w_off, w_default = wheel(None), jw.SlippingWheel(joint=jw.SlipWheelJoint(elastic_contact=True, law=LAW))
    assert dynamics.state_size(w_off) == 13 and dynamics.state_size(wheel(RELAX)) == 15
    s = dynamics.pack(w_off, state(w_off))
    assert s.shape == (13,)
    jaxpr = lambda w: str(jax.make_jaxpr(lambda y, w: dynamics.vector_field(0.0, y, w))(s, w))
    assert jaxpr(w_off) == jaxpr(w_default)
    assert "relaxation" not in str(jax.tree_util.tree_structure(w_off)).replace("relaxation=None", "")
    # bitwise: a run of the default joint and one that says relaxation = None, in this process
    ts = jnp.linspace(0.0, 0.05, 11)  # the shape of test_tire_moments_applied.py's run: one compiled program
    a = jw.simulate(w_off, state(w_off), ts)
    b = jw.simulate(w_default, state(w_default), ts)
    for name in ("v_0", "w_0", "f_long", "f_lat"):
        np.testing.assert_array_equal(np.asarray(getattr(a, name)), np.asarray(getattr(b, name)))
    assert eqx.tree_equal(w_off, w_default)


def test_relaxation_lengths_from_the_tir_file_and_bad_values():
    t = tir.read_tir(TIR61)
    c = tir.coefficients(t)
    r = SlipRelaxation.from_tir(TIR61)
    R0 = c["UNLOADED_RADIUS"]
    # at the nominal load: sigma_kappa = PTX1 R0, sigma_alpha = PTY1 sin(2 atan(1 / PTY2)) R0
    ptx1 = tir.number(t, "LONGITUDINAL_COEFFICIENTS", "PTX1")
    pty1, pty2 = (tir.number(t, "LATERAL_COEFFICIENTS", k) for k in ("PTY1", "PTY2"))
    np.testing.assert_allclose(float(r.sigma_kappa), ptx1 * R0, rtol=1e-14)
    np.testing.assert_allclose(float(r.sigma_alpha), pty1 * np.sin(2 * np.arctan(1 / pty2)) * R0, rtol=1e-14)
    # twice the load: sigma_kappa grows as Fz (PTX1 + PTX2) exp(-PTX3), sigma_alpha as sin(2 atan(2 / PTY2))
    ptx2, ptx3 = (tir.number(t, "LONGITUDINAL_COEFFICIENTS", k) for k in ("PTX2", "PTX3"))
    sk2, sa2 = tir.relaxation_lengths(t, 2 * c["FNOMIN"], camber=0.1)
    np.testing.assert_allclose(sk2, 2 * (ptx1 + ptx2) * np.exp(-ptx3) * R0, rtol=1e-14)
    np.testing.assert_allclose(sa2, pty1 * np.sin(2 * np.arctan(2 / pty2)) * (1 - 0.1 * c["PKY3"]) * R0, rtol=1e-14)
    with pytest.raises(ValueError, match=r"SlipRelaxation: sigma_kappa = -0.1 violates sigma_kappa > 0"):
        SlipRelaxation(sigma_kappa=-0.1)
    with pytest.raises(ValueError, match=r"sigma_alpha = 0.0 violates sigma_alpha > 0"):
        SlipRelaxation(sigma_alpha=0.0)
    with pytest.raises(ValueError, match=r"SlipWheelJoint.relaxation must be"):
        jw.SlipWheelJoint(relaxation=0.3)


CONFIG = """
[joint]
elastic_contact = true
[tire]
law = "magic_formula"
tir = "tires/passenger_mf61.tir"
"""


def test_the_config_option():
    from jaxwheel.config.simulation import parse_config
    from jaxwheel.config.vehicle import parse_vehicle_config

    configs = ROOT / "configs"
    assert parse_config(CONFIG, "w.toml", base_dir=configs).wheel.joint.relaxation is None  # off by default
    r = parse_config(CONFIG + 'relaxation = "tir"\n', "w.toml", base_dir=configs).wheel.joint.relaxation
    assert eqx.tree_equal(r, SlipRelaxation.from_tir(TIR61))
    given = CONFIG + "relaxation = {sigma_kappa = 0.25, sigma_alpha = 0.4}\n"
    r = parse_config(given, "w.toml", base_dir=configs).wheel.joint.relaxation
    assert (float(r.sigma_kappa), float(r.sigma_alpha), float(r.v_low)) == (0.25, 0.4, 1.0)
    car = (configs / "car_step_steer.toml").read_text()
    car = car.replace(
        "[tire]", '[tire]\nlaw = "magic_formula"\ntir = "tires/passenger_mf61.tir"\nrelaxation = "tir"', 1
    )
    model = parse_vehicle_config(car, "car.toml", base_dir=configs).model
    assert all(eqx.tree_equal(c.joint.relaxation, SlipRelaxation.from_tir(TIR61)) for c in model.corners)
    for bad, match in (
        (
            "relaxation = {sigma_kappa = -0.3, sigma_alpha = 0.4}",
            r"\[tire\] relaxation sigma_kappa = -0.3: must be > 0",
        ),
        ("relaxation = {sigma_alpha = 0.4, length = 1.0}", r"\[tire\] relaxation: unknown key\(s\) length"),
        ("relaxation = 0.3", r"\[tire\] relaxation = 0.3: must be 'tir'"),
    ):
        with pytest.raises(ValueError, match=match):
            parse_config(CONFIG + bad + "\n", "w.toml", base_dir=configs)
    with pytest.raises(ValueError, match=r"relaxation = 'tir' takes the lengths of the .tir file"):
        parse_config('[joint]\nelastic_contact = true\n[tire]\nrelaxation = "tir"\n', "w.toml", base_dir=configs)


def test_the_vehicles_deflections_follow_the_same_law():
    # a quarter car (its carrier at a prescribed speed) with a wheel braked to slip ratio -0.1: the two extra
    # states per wheel after the liftoff integral, their rates Pacejka's, and their rest point the steady law
    from jaxwheel.vehicle import dynamics as vd
    from jaxwheel.vehicle.simulate import initial_array

    law = MagicFormula.from_tir(TIR61)
    relax = SlipRelaxation.from_tir(TIR61)
    on, off = (jw.QuarterCar(joint=jw.vehicle_joint(law=law, relaxation=r), speed=12.0) for r in (relax, None))
    y_off = np.array(initial_array(off, jw.vehicle_initial_state(off)))
    assert vd.state_size(on) == vd.state_size(off) + 2 == y_off.size + 2
    spin = off.n_q + off.n_u - 1  # the wheel's spin rate, the last generalized speed
    y_off[spin] *= 0.9
    obs = jax.jit(lambda m, y: vd.mechanics(m, y, 0.0))
    ref = obs(off, jnp.asarray(y_off))
    v_long, v_lat = float(ref["v_slip_long"][0]), float(ref["v_slip_lat"][0])
    V = 12.0
    assert abs(v_long) > 0.5
    u = np.array([0.004, -0.001])
    got = obs(on, jnp.concatenate([jnp.asarray(y_off), jnp.asarray(u)]))
    rate = np.asarray(got["deriv"][-2:])
    sk, sa = float(relax.sigma_kappa), float(relax.sigma_alpha)
    np.testing.assert_allclose(rate, [-v_long - V * u[0] / sk, -v_lat - V * u[1] / sa], rtol=1e-12, atol=1e-12)
    u_ss = np.array([-sk * v_long / V, -sa * v_lat / V])
    rest = obs(on, jnp.concatenate([jnp.asarray(y_off), jnp.asarray(u_ss)]))
    np.testing.assert_allclose(np.asarray(rest["deriv"][-2:]), 0.0, atol=1e-12)
    for name in ("f_long", "f_lat", "f_n"):
        np.testing.assert_allclose(rest[name], ref[name], rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(rest["deriv"][:-2], ref["deriv"], rtol=1e-12, atol=1e-9)


def test_the_command_refuses_a_bad_relaxation_length_before_jax(tmp_path):
    import sys

    sys.path.insert(0, str(ROOT / "tests"))
    from cli_run import cli_env, jaxwheel

    cfg = tmp_path / "wheel.toml"
    text = CONFIG.replace('"tires/', f'"{ROOT}/configs/tires/')
    cfg.write_text(text + "relaxation = {sigma_kappa = -0.3, sigma_alpha = 0.4}\n")
    r = jaxwheel(cli_env(tmp_path / "cache"), "simulate", cfg, "--output-dir", tmp_path / "out")
    assert r.returncode != 0
    assert "[tire] relaxation sigma_kappa = -0.3: must be > 0 [m]" in r.stderr
    assert not (tmp_path / "out").exists()

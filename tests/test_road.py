"""The free wheel on road surfaces (SlipWheelJoint(surface=True)): analytic results and the flat model."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxwheel as jw
from conftest import grid

G = 9.80665
R_, M_, IA_, IL_ = 0.3, 2.0, 0.06, 0.12
BODY = jw.WheelBody(m=M_, I_axis=IA_, I_long=IL_)
TIGHT = dict(rtol=1e-10, atol=1e-10)


def on_road(road, **joint):
    return jw.SlippingWheel(jw.SlipWheelJoint(surface=True, **joint), BODY, road=road)


# --- construction ---------------------------------------------------------------------------


def test_surface_and_road_must_agree():
    with pytest.raises(ValueError, match="surface = true needs a road"):
        jw.SlippingWheel(jw.SlipWheelJoint(surface=True), BODY)
    with pytest.raises(ValueError, match="road = BumpRoad.*joint.surface = false"):
        jw.SlippingWheel(jw.SlipWheelJoint(), BODY, road=jw.BumpRoad())
    with pytest.raises(ValueError, match="must be a jaxwheel road"):
        jw.SlippingWheel(jw.SlipWheelJoint(surface=True), BODY, road=lambda x, z, t: 0.0)


def test_height_map_construction_errors(tmp_path):
    with pytest.raises(ValueError, match=r"shape \(5,\).*nx >= 2 and nz >= 2"):
        jw.HeightMapRoad(np.zeros(5))
    with pytest.raises(ValueError, match=r"shape \(1, 4\)"):
        jw.HeightMapRoad(np.zeros((1, 4)))
    bad = np.zeros((3, 3))
    bad[1, 2] = np.nan
    with pytest.raises(ValueError, match=r"must be finite; heights\[1, 2\] = nan"):
        jw.HeightMapRoad(bad)
    with pytest.raises(ValueError, match="HeightMapRoad.dx = 0.0: must be > 0"):
        jw.HeightMapRoad(np.zeros((3, 3)), dx=0.0)
    with pytest.raises(ValueError, match="HeightMapRoad.dz = -0.1: must be > 0"):
        jw.HeightMapRoad(np.zeros((3, 3)), dz=-0.1)
    with pytest.raises(ValueError, match="cannot read"):
        jw.HeightMapRoad.from_file(tmp_path / "missing.npy")
    (tmp_path / "road.dat").write_text("1, 2\n")
    with pytest.raises(ValueError, match="use .npy or .csv"):
        jw.HeightMapRoad.from_file(tmp_path / "road.dat")
    (tmp_path / "text.csv").write_text("0, 1\n0, x\n")
    with pytest.raises(ValueError, match="text.csv"):
        jw.HeightMapRoad.from_file(tmp_path / "text.csv")
    with pytest.raises(ValueError, match="wavelength"):
        jw.BumpRoad(wavelength=0.0)


def test_height_map_interpolates_and_reads_files(tmp_path):
    rng = np.random.default_rng(1)
    h = rng.normal(0.0, 0.01, (7, 5))
    road = jw.HeightMapRoad(h, x0=-1.0, z0=2.0, dx=0.2, dz=0.3)
    X, Z = np.meshgrid(-1.0 + 0.2 * np.arange(7), 2.0 + 0.3 * np.arange(5), indexing="ij")
    np.testing.assert_allclose(np.asarray(road.height(X, Z, 0.0)), h, atol=1e-15)  # passes through the nodes
    # C1: the slope is continuous across a grid line (and exact for a linear road)
    slope = jax.jit(lambda x, z: road.slope(x, z, 0.0))
    hx = lambda x: float(slope(jnp.asarray(x), jnp.asarray(2.45))[0])
    x_line = -1.0 + 0.2 * 3
    assert abs(hx(x_line - 1e-9) - hx(x_line + 1e-9)) < 1e-6
    lin = jw.HeightMapRoad(0.1 * X - 0.2 * Z, x0=-1.0, z0=2.0, dx=0.2, dz=0.3)
    pts = (jnp.asarray(-0.47), jnp.asarray(2.61))
    assert float(lin.height(*pts, 0.0)) == pytest.approx(0.1 * -0.47 - 0.2 * 2.61, abs=1e-14)
    np.testing.assert_allclose(lin.slope(*pts, 0.0), (0.1, -0.2), atol=1e-13)
    # outside the grid: the height of the nearest edge point, level
    assert float(road.height(jnp.asarray(5.0), jnp.asarray(2.3), 0.0)) == pytest.approx(
        float(road.height(jnp.asarray(0.2), jnp.asarray(2.3), 0.0))
    )
    assert road.slope(jnp.asarray(5.0), jnp.asarray(2.3), 0.0)[0] == 0.0
    np.save(tmp_path / "h.npy", h)
    np.savetxt(tmp_path / "h.csv", h, delimiter=",")
    for name in ("h.npy", "h.csv"):
        again = jw.HeightMapRoad.from_file(tmp_path / name, x0=-1.0, z0=2.0, dx=0.2, dz=0.3)
        np.testing.assert_allclose(np.asarray(again.heights), h, rtol=1e-15)


# --- dynamics -------------------------------------------------------------------------------


def incline_prediction(theta, lam, t_phase):
    """Rolling acceleration down the slope with the steady slip the friction law needs.

    While |radius w| < vAdhesion_min / sAdhesion the adhesion threshold is constant,
    the steady slip velocity v_s is constant and the acceleration is the rolling
    wheel's g sin(theta) / (1 + I_axis / (m lam^2)) exactly (lam: the rolling radius,
    radius - pen). Later vAdhesion = sAdhesion radius |w| grows with the spin, so the
    slip is v_s = eps radius w with eps = sAdhesion xi fixed by the friction curve,
    v = (lam + eps radius) w, and a = g sin / (1 + I / (m lam (lam + eps radius))).
    """
    j = jw.SlipWheelJoint()
    mu_A, sA = float(j.mu_A), float(j.sAdhesion)
    gs, gc = G * np.sin(theta), G * np.cos(theta)
    if t_phase == "early":
        return gs / (1 + IA_ / (M_ * lam**2))
    eps = 0.0
    for _ in range(50):  # fixed point: eps -> a -> needed mu -> xi -> eps
        a = gs / (1 + IA_ / (M_ * lam * (lam + eps * R_)))
        mu_needed = (gs - a) / gc
        # mu_A (1.5 xi - 0.5 xi^3) = mu_needed, xi = v_slip / vAdhesion (v_small: 1e-5 m/s, negligible)
        xi = mu_needed / (1.5 * mu_A)
        for _ in range(50):
            xi = (mu_needed / mu_A + 0.5 * xi**3) / 1.5
        eps = sA * xi
    return gs / (1 + IA_ / (M_ * lam * (lam + eps * R_)))


@pytest.mark.parametrize("elastic", [False, True])
def test_incline_gives_the_rolling_acceleration(elastic):
    theta = np.pi / 6  # mu needed tan(30 deg) / (1 + m r^2 / I_axis) = 0.144 < mu_A
    wheel = on_road(jw.InclinedRoad(angle=theta), elastic_contact=elastic)
    s0 = jw.initial_state(wheel, **({"y": "static"} if elastic else {}))
    ts = grid(1.0)
    tr = jw.simulate(wheel, s0, ts, **TIGHT)
    assert tr.status == jw.Status.success
    downhill = np.array([np.cos(theta), -np.sin(theta), 0.0])
    speed = np.asarray(tr.v_0) @ downhill
    t = np.asarray(ts)
    lam = R_ - float(np.mean(tr.pen))
    # the centre stays at lam above the plane, f_n = m g cos(theta), nothing moves sideways
    height = (np.asarray(tr.y) + np.tan(theta) * np.asarray(tr.x)) * np.cos(theta)
    np.testing.assert_allclose(height, lam, atol=1e-9)
    # (elastic: f_n = c_z pen turns the solver's 1e-12 m position error into 1e-7 N)
    np.testing.assert_allclose(tr.f_n, M_ * G * np.cos(theta), rtol=1e-6 if elastic else 1e-9)
    np.testing.assert_allclose(tr.z, 0.0, atol=1e-12)
    w_rolling = np.abs(np.asarray(tr.w_axis)) * R_
    early = (t > 0.05) & (w_rolling < 0.95 * 1.25)
    late = t > 0.6
    for phase, mask in (("early", early), ("late", late)):
        acc = np.polyfit(t[mask], speed[mask], 1)[0]
        expected = incline_prediction(theta, lam, phase)
        print(
            f"incline elastic={elastic} {phase}: a = {acc:.9f}, predicted {expected:.9f}, rel. error {acc / expected - 1:.2e}"
        )
        assert acc == pytest.approx(expected, rel=1e-9), phase
    # the pure-rolling value, for the record: the steady slip costs 0.1 % later on
    assert incline_prediction(theta, R_, "early") == pytest.approx(G * np.sin(theta) / (1 + IA_ / (M_ * R_**2)))


DEFAULT = dict(x=0.2, z=0.2, der_angles=(0.0, 25.0, 0.1))
"""The default config's scenario: a spinning, slightly tipped wheel that precesses, slips, then rolls."""
FLAT_KEYS = ("x", "y", "z", "v_0", "w_0", "e_axis_0", "r_road_0", "f_n", "f_long", "f_lat", "e_n_0", "e_s_0")


@pytest.fixture(scope="module")
def flat_reference():
    wheel = jw.SlippingWheel(jw.SlipWheelJoint(mu_A=0.95, mu_S=0.5), BODY)
    return jw.simulate(wheel, jw.initial_state(wheel, **DEFAULT), grid(3.0), **TIGHT)


@pytest.mark.parametrize(
    "road", [jw.FlatRoad(), jw.BumpRoad(amplitude=0.0, wavelength=0.7, azimuth=0.4)], ids=["flat", "zero_bumps"]
)
def test_flat_roads_reproduce_the_core_model(flat_reference, road):
    wheel = on_road(road, mu_A=0.95, mu_S=0.5)
    s0 = jw.initial_state(wheel, **DEFAULT)
    ref = flat_reference
    tr = jw.simulate(wheel, s0, grid(3.0), **TIGHT)
    assert tr.status == ref.status == jw.Status.success
    dev = {k: float(np.max(np.abs(np.asarray(getattr(tr, k)) - np.asarray(getattr(ref, k))))) for k in FLAT_KEYS}
    print(type(road).__name__, {k: f"{v:.1e}" for k, v in dev.items()})
    # two integrations of the same equations at rtol = atol = 1e-10 (their steps differ by rounding)
    assert max(dev[k] for k in ("x", "y", "z", "r_road_0")) < 5e-9
    assert max(dev[k] for k in ("v_0", "e_axis_0")) < 5e-8 and dev["w_0"] < 5e-7
    assert max(dev[k] for k in ("f_n", "f_long", "f_lat")) < 2e-5  # f ~ 20 N, slip law slope 24 N per m/s
    assert dev["e_n_0"] == 0.0 and dev["e_s_0"] == 0.0


def test_frictionless_wheel_on_bumps_conserves_energy():
    # mu_A = mu_S = 0: only the normal force acts, and on a static road it does no work
    road = jw.BumpRoad(amplitude=0.02, wavelength=1.0, azimuth=0.3)
    wheel = on_road(road, mu_A=0.0, mu_S=0.0)
    s0 = jw.initial_state(wheel, vx=2.0, angles=(0.0, 0.0, 0.05), der_angles=(0.0, -20.0, 0.0))
    tr = jw.simulate(wheel, s0, grid(1.5), **TIGHT)
    assert tr.status == jw.Status.success
    e = np.asarray(tr.energy)
    kinetic = e + M_ * G * np.asarray(tr.y)
    print(
        f"frictionless bumps: energy drift {np.max(np.abs(e - e[0])):.2e} J of {e[0]:.3f} J; "
        f"kinetic energy varies by {np.ptp(kinetic):.3f} J; f_n in [{np.min(tr.f_n):.2f}, {np.max(tr.f_n):.2f}] N"
    )
    assert np.max(np.abs(e - e[0])) < 1e-8 * e[0]
    assert np.ptp(kinetic) > 0.5  # the wheel really climbs and falls (gravity does work)
    assert np.min(tr.f_n) > 0 and np.ptp(tr.f_n) > 10
    # the contact point is on the road and the rim is tangent to it there
    r = np.asarray(tr.r_road_0)
    np.testing.assert_allclose(r[:, 1], np.asarray(road.height(r[:, 0], r[:, 2], 0.0)), atol=1e-15)
    np.testing.assert_allclose(np.sum(np.asarray(tr.delta_0) * np.asarray(tr.e_axis_0), axis=-1), 0.0, atol=1e-14)
    np.testing.assert_allclose(np.linalg.norm(np.asarray(tr.delta_0), axis=-1), R_, atol=1e-14)
    np.testing.assert_allclose(np.sum(np.asarray(tr.e_s_0) * np.asarray(tr.e_n_0), axis=-1), 0.0, atol=1e-15)


BUMPS = jw.BumpRoad(amplitude=0.02, wavelength=1.0, azimuth=0.3)
ROLLING_OVER = dict(vx=2.0, angles=(0.0, 0.0, 0.05), der_angles=(0.0, -2.0 / R_, 0.0))
"""Rolling at 2 m/s over 2 cm bumps, slightly leaning, across the crests at 0.3 rad."""


@pytest.fixture(scope="module")
def rigid_on_bumps():
    wheel = on_road(BUMPS)
    return jw.simulate(wheel, jw.initial_state(wheel, **ROLLING_OVER), grid(1.5), **TIGHT)


def test_rigid_and_stiff_elastic_agree_on_bumps(rigid_on_bumps):
    rigid = rigid_on_bumps
    c_z = 1e7  # 40 x the default: static compression m g / c_z = 2 um
    wheel = on_road(BUMPS, elastic_contact=True, c_z=c_z, d_z=1.4 * np.sqrt(c_z * M_))
    elastic = jw.simulate(wheel, jw.initial_state(wheel, y="static", **ROLLING_OVER), grid(1.5), rtol=1e-9, atol=1e-9)
    assert rigid.status == elastic.status == jw.Status.success
    dev = lambda k: float(np.max(np.abs(np.asarray(getattr(rigid, k)) - np.asarray(getattr(elastic, k)))))
    settled = np.asarray(rigid.ts) > 0.05  # the elastic start (static sag, f_n = m g) settles in ~10 ms
    df_n = np.max(np.abs(np.asarray(rigid.f_n) - np.asarray(elastic.f_n))[settled])
    print(
        f"rigid vs elastic (c_z = 1e7): pen <= {np.max(elastic.pen):.2e} m; |dx| {dev('x'):.1e}, |dy| {dev('y'):.1e}, "
        f"|dz| {dev('z'):.1e} m, |dw_0| {dev('w_0'):.1e} rad/s, |df_n| {df_n:.2e} N of {np.ptp(rigid.f_n):.1f} N range"
    )
    # the elastic wheel sits pen ~ 3 um deeper and so rolls on a slightly smaller radius
    assert np.max(elastic.pen) < 5e-6
    assert dev("x") < 5e-5 and dev("z") < 3e-5 and dev("y") < 1e-5
    assert dev("w_0") < 1e-3
    assert df_n < 0.05
    np.testing.assert_allclose(elastic.r_road_0, rigid.r_road_0, atol=5e-5)


def test_oscillating_road_shakes_the_wheel():
    # a rigid wheel resting on a shaker: f_n = m (g + the road's acceleration), and it keeps touching
    A, f = 0.01, 3.0  # peak road acceleration A (2 pi f)^2 = 3.6 m/s^2 < g
    road = jw.OscillatingRoad(amplitude=A, frequency=f, phase=0.4)
    wheel = on_road(road)
    s0 = jw.initial_state(wheel, x=0.5, t0=0.0)
    np.testing.assert_allclose(s0.r_0[1], R_ + A * np.sin(0.4), atol=1e-15)  # starts touching
    np.testing.assert_allclose(s0.v_0[1], A * 2 * np.pi * f * np.cos(0.4), rtol=1e-14)  # and moving with the road
    ts = grid(1.0)
    tr = jw.simulate(wheel, s0, ts, **TIGHT)
    assert tr.status == jw.Status.success
    phase = 2 * np.pi * f * np.asarray(ts) + 0.4
    road_acc = -A * (2 * np.pi * f) ** 2 * np.sin(phase)
    np.testing.assert_allclose(tr.f_n, M_ * (G + road_acc), rtol=1e-9)
    np.testing.assert_allclose(tr.y, R_ + A * np.sin(phase), atol=1e-12)
    np.testing.assert_allclose(tr.x, 0.5, atol=1e-12)
    # the elastic initial state moves with the road too (der(pen) = 0)
    elastic = on_road(road, elastic_contact=True)
    e0 = jw.initial_state(elastic, x=0.5, y="static", t0=0.25)
    assert float(e0.v_0[1]) == pytest.approx(A * 2 * np.pi * f * np.cos(2 * np.pi * f * 0.25 + 0.4), rel=1e-12)
    assert float(e0.r_0[1]) == pytest.approx(R_ + A * np.sin(2 * np.pi * f * 0.25 + 0.4) - M_ * G / 250000, rel=1e-12)


def test_height_map_reproduces_the_bump_road(rigid_on_bumps):
    # the same bumps sampled every 5 mm along x and 2 cm along z (Catmull-Rom: heights to O(h^3),
    # slopes to O(h^2), curvature, and with it a rigid wheel's f_n, to O(h))
    sampled = jw.HeightMapRoad.from_road(BUMPS, x0=-1.0, z0=-1.0, dx=0.005, dz=0.02, nx=1001, nz=101)
    wheel = on_road(sampled)
    tr = jw.simulate(wheel, jw.initial_state(wheel, **ROLLING_OVER), grid(1.5), **TIGHT)
    ref = rigid_on_bumps
    assert tr.status == jw.Status.success
    assert -1.0 < np.min(tr.s) and np.max(tr.s) < 4.0 and np.max(np.abs(tr.w)) < 1.0  # stayed on the map
    dev = lambda k: float(np.max(np.abs(np.asarray(getattr(tr, k)) - np.asarray(getattr(ref, k)))))
    df_n = dev("f_n")
    print(
        f"height map vs bumps: |dx| {dev('x'):.1e}, |dy| {dev('y'):.1e}, |dz| {dev('z'):.1e} m, "
        f"|de_n| {dev('e_n_0'):.1e}, |df_n| {df_n:.3f} N of {np.ptp(ref.f_n):.1f} N range"
    )
    # (the positions differ mostly through the dynamics: f_n, hence friction, differ by 1 %)
    assert dev("y") < 5e-6 and dev("x") < 1e-5 and dev("z") < 3e-5
    assert dev("e_n_0") < 5e-5
    assert df_n < 0.02 * np.ptp(ref.f_n)


SHAKER = jw.OscillatingRoad(amplitude=0.01, frequency=3.0, phase=0.4)


def test_vector_field_gradient_wrt_road_amplitude():
    # Reverse mode through one evaluation on the bumps: the contact point's implicit derivative
    # (custom_jvp), the rigid constraint's velocity and curvature terms, f_n, the road frame.
    from jaxwheel.dynamics import mechanics, pack

    wheel = on_road(BUMPS)
    s = jnp.asarray(
        pack(
            wheel,
            jw.initial_state(
                wheel, x=0.37, z=0.11, angles=(0.2, 0.0, 0.15), der_angles=(0.5, -6.0, 1.0), vx=1.8, vz=-0.4
            ),
        )
    )

    def out(amplitude):
        m = mechanics(eqx.tree_at(lambda w: w.road.amplitude, wheel, amplitude), s, 0.3)
        return jnp.concatenate(
            [m["deriv"], jnp.stack([m["f_n"], m["y"], m["v_0"][1], m["s"], m["w"]]), m["e_n_0"], m["e_s_0"]]
        )

    a0, h = 0.02, 1e-4
    J = np.asarray(jax.jit(jax.jacrev(out))(jnp.asarray(a0)))
    out = jax.jit(out)
    central = lambda h: (np.asarray(out(jnp.asarray(a0 + h))) - np.asarray(out(jnp.asarray(a0 - h)))) / (2 * h)
    fd = (4 * central(h / 2) - central(h)) / 3  # Richardson extrapolation
    print(
        f"vector field d/d amplitude: max |autodiff - central difference| {np.max(np.abs(J - fd)):.1e} "
        f"of max |d/da| {np.max(np.abs(fd)):.1f}"
    )
    np.testing.assert_allclose(J, fd, rtol=1e-6, atol=1e-7 * np.max(np.abs(fd)))
    assert abs(J[12]) > 10  # d f_n / d amplitude: the bump's curvature matters


@pytest.mark.slow  # reverse mode through a road solver: a long compile
@pytest.mark.parametrize("road", [SHAKER, BUMPS], ids=["shaker", "bumps"])
def test_gradient_wrt_road_amplitude_matches_central_differences(road):
    ts = grid(0.4)

    def loss(amplitude):
        wheel = on_road(eqx.tree_at(lambda r: r.amplitude, road, amplitude))
        tr = jw.simulate(wheel, jw.initial_state(wheel, **ROLLING_OVER), ts, **TIGHT)
        return jnp.mean(tr.y**2) + 1e-3 * jnp.mean(tr.f_n**2) + jnp.mean(tr.x * tr.z)

    a0, h = float(road.amplitude), 2e-4
    g = float(jax.grad(loss)(jnp.asarray(a0)))
    central = lambda h: (float(loss(jnp.asarray(a0 + h))) - float(loss(jnp.asarray(a0 - h)))) / (2 * h)
    fd = (4 * central(h / 2) - central(h)) / 3  # Richardson: a plain central difference is off by O(h^2) = 1e-5 here
    print(
        f"{type(road).__name__}: d loss / d amplitude: autodiff {g:.9f}, central difference {fd:.9f}, rel. diff {g / fd - 1:.1e}"
    )
    assert g == pytest.approx(fd, rel=1e-6)


# --- configs and sweeps ---------------------------------------------------------------------


def test_road_configs(tmp_path):
    from jaxwheel.config import load_config, parse_config, parse_road

    cfg = load_config("configs/incline_45.toml")
    assert cfg.wheel.joint.surface and isinstance(cfg.wheel.road, jw.InclinedRoad)
    assert float(cfg.wheel.road.angle) == pytest.approx(np.pi / 4)
    np.testing.assert_allclose(cfg.state0().r_0, [0.0, R_ * np.sqrt(2), 0.0], atol=1e-15)  # y = r / cos(45 deg)
    bumps = load_config("configs/bumps.toml", {"road.amplitude": 0.03})
    assert float(bumps.wheel.road.amplitude) == 0.03 and float(bumps.wheel.road.azimuth) == 0.3
    # (the shape of the height map test's grid: the initial-state solver compiled there is reused)
    np.save(tmp_path / "map.npy", np.zeros((1001, 101)))
    (tmp_path / "map.toml").write_text('[road]\ntype = "height_map"\nfile = "map.npy"\ndx = 0.5\n')
    road = load_config(tmp_path / "map.toml").wheel.road  # the file is found beside the config
    assert isinstance(road, jw.HeightMapRoad) and np.shape(road.heights) == (1001, 101) and float(road.dx) == 0.5
    split = parse_config(
        '[road]\ntype = "split_mu"\nfactor_high = 0.2\n[road.base]\ntype = "bumps"\namplitude = 0.01\n'
        '[joint]\nelastic_contact = true\n[initial]\ny = "static"'
    )
    assert isinstance(split.wheel.road.base, jw.BumpRoad) and float(split.wheel.road.factor_high) == 0.2
    # y = "static": the tire starts compressed by its static load, c_z pen = m g e_n_y (default body m = 1)
    from jaxwheel._vec import V3
    from jaxwheel.contact import elastic_contact

    cp = elastic_contact(
        split.wheel.road, V3(*map(jnp.asarray, split.state0().r_0)), V3(*map(jnp.asarray, (0.0, 0.0, 1.0))), 0.0
    )
    assert R_ - float(cp.lam) == pytest.approx(1.0 * G * float(cp.e_n_0.y) / 250000.0, rel=1e-12)
    inline = parse_road({"type": "height_map", "heights": [[0.0, 0.1], [0.2, 0.3]], "dx": 1.0}, "x.toml", tmp_path)
    np.testing.assert_allclose(inline.heights, [[0.0, 0.1], [0.2, 0.3]])
    for text, match in [
        (
            '[road]\ntype = "bumps"\nangle = 0.1',
            r"x.toml: unknown key 'angle' in \[road\] \(type = 'bumps'\); allowed: type, amplitude",
        ),
        ('[road]\ntype = "gravel"', r"x.toml: \[road\] type = 'gravel': must be one of 'flat', 'incline'"),
        ("[road]\namplitude = 0.1", r"\[road\] type = None"),
        ('[road]\ntype = "bumps"\nwavelength = -1.0', r"x.toml: \[road\] BumpRoad.wavelength = -1.0: must be > 0"),
        ('[road]\ntype = "bumps"\namplitude = "high"', r"\[road\] amplitude = 'high': must be a number"),
        ('[road]\ntype = "height_map"\ndx = 1.0', r"needs exactly one of file"),
        ('[road]\ntype = "height_map"\nfile = "nowhere.npy"', r"nowhere.npy'\): cannot read"),
        (
            '[road]\ntype = "flat"\n[joint]\nsurface = false',
            r"x.toml: SlippingWheel: road = FlatRoad\(...\) is given but joint.surface = false",
        ),
        ("[joint]\nsurface = true", r"x.toml: SlippingWheel: joint.surface = true needs a road"),
        (
            '[road]\ntype = "incline"\nangle = 0.5\n[initial]\ny = 0.3',
            r"y = 0.3 contradicts the rigid contact constraint",
        ),
    ]:
        with pytest.raises(ValueError, match=match):
            parse_config(text, "x.toml")


def test_road_sweep_parameters():
    from jaxwheel.sweep.chunk import batched_inputs
    from jaxwheel.sweep.spec import parse_sweep

    base = open("configs/bumps.toml").read().replace('\nname = "bumps"', "")
    spec = parse_sweep(base + '\n[sweep.parameters]\n"road.amplitude" = {values = [0.0, 0.01, 0.02]}\n')
    assert spec.names == ("road.amplitude",) and spec.n_cases == 3
    wheel, s0 = batched_inputs(spec.names, spec.base.wheel, spec.base.initial, jnp.asarray(spec.cases))
    np.testing.assert_allclose(wheel.road.amplitude, [0.0, 0.01, 0.02])
    # each case starts touching its own road
    expected = [
        float(jw.initial_state(eqx.tree_at(lambda w: w.road.amplitude, spec.base.wheel, a), **spec.base.initial).r_0[1])
        for a in (0.0, 0.01, 0.02)
    ]
    np.testing.assert_allclose(np.asarray(s0.r_0)[:, 1], expected, rtol=1e-14)
    with pytest.raises(ValueError, match="road.frequency can be swept only when the base config's"):
        parse_sweep(base + '\n[sweep.parameters]\n"road.frequency" = {values = [1.0]}\n')

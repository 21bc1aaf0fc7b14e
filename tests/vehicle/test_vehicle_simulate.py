"""Solving vehicles (jaxwheel.vehicle.simulate): lift-off status, gradients, batches, bad inputs, compile reuse."""

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxwheel as jw

from cars import N, A, car, rest, rolling, shaker, with_inputs  # noqa: F401  (fixtures)


def test_liftoff_is_reported_with_wheel_and_time(car, rest):
    high = eqx.tree_at(lambda s: s.r, rest, rest.r + A([0.0, 0.03, 0.0]))  # 3 cm up: all four wheels in the air
    tr = jw.simulate_vehicle(car, high, jnp.linspace(0, 0.5, N))
    assert int(tr.status) == jw.VehicleStatus.wheel_lifted_off
    np.testing.assert_array_equal(np.asarray(tr.liftoff_time), 0.0)
    assert np.all(np.asarray(tr.liftoff_impulse) > 0)
    assert tr.messages()[0].startswith("a wheel lost contact with the road (f_n = 0): front-left at t = 0 s")
    assert np.all(np.asarray(tr.f_n[0]) == 0) and np.all(np.asarray(tr.f_n[-1]) > 0)  # it lands


def test_gradient_matches_central_differences():
    qc = shaker(5e-3, 3.0)
    s0 = jw.vehicle_initial_state(qc)
    ts = jnp.linspace(0, 1, N)

    def loss(p, adjoint=None):  # suspension damping and tire stiffness
        m = eqx.tree_at(lambda m: (m.suspension.damping, m.joint.c_z), qc, (p[0], p[1]))
        tr = jw.simulate_vehicle(m, s0, ts, rtol=1e-10, atol=1e-12, outputs=("r", "f_n"), adjoint=adjoint)
        return jnp.mean((tr.r[:, 1] - s0.y) ** 2) * 1e6 + jnp.mean(tr.f_n) * 1e-3

    p0 = jnp.array([1800.0, 250000.0])
    grad = np.asarray(jax.grad(loss)(p0))
    # forward mode through the same solve (diffrax.ForwardMode): the same derivative, to roundoff
    forward = np.asarray(jax.jacfwd(lambda p: loss(p, diffrax.ForwardMode()))(p0))
    np.testing.assert_allclose(forward, grad, rtol=1e-9)
    for i in range(2):
        h = float(p0[i]) * 1e-4
        e = jnp.zeros(2).at[i].set(h)
        cd = lambda h: (float(loss(p0 + e * h)) - float(loss(p0 - e * h))) / (2 * h * float(p0[i]) * 1e-4)
        richardson = (4 * cd(1.0) - cd(2.0)) / 3  # central differences with their h^2 error removed
        np.testing.assert_allclose(grad[i], richardson, rtol=1e-7)


def _braking_distance(car, s0, adjoint=None):
    """x(0.6 s) of the test car braking from 10 m/s (front wheels locked by 1500 N m each) as a
    function of (the tires' sliding friction mu_S, the rear brake torque [N m])."""
    ts = jnp.linspace(0.0, 0.6, 7)

    def distance(p):
        m = eqx.tree_at(
            lambda c: tuple(k.joint.mu_S for k in c.corners) + tuple(k.brake.value for k in c.corners),
            car,
            (p[0],) * 4 + (A(1500.0),) * 2 + (p[1],) * 2,
        )
        return jw.simulate_vehicle(m, s0, ts, rtol=1e-10, atol=1e-12, outputs=("r",), adjoint=adjoint).r[-1, 0]

    return distance


P_BRAKE = (0.6, 400.0)  # the front wheels slide (the slip law's sliding branch, the brake's tanh), the rear ones roll


def test_car_forward_mode_matches_central_differences(car, rolling):
    """The car's forward-mode Jacobian (diffrax.ForwardMode through the solve: stacked corners, Kane's
    equations, tires, brakes) against Richardson-extrapolated central differences."""
    distance = _braking_distance(car, rolling, diffrax.ForwardMode())
    p0 = A(P_BRAKE)
    jac = np.asarray(jax.jit(jax.jacfwd(distance))(p0))
    f = jax.jit(_braking_distance(car, rolling))
    for i, h in ((0, 1e-3), (1, 1.0)):
        e = jnp.zeros(2).at[i].set(h)
        cd = lambda k: (float(f(p0 + k * e)) - float(f(p0 - k * e))) / (2 * k * h)
        np.testing.assert_allclose(jac[i], (4 * cd(1.0) - cd(2.0)) / 3, rtol=1e-5)
    assert jac[0] < 0 and jac[1] < 0  # more grip or more brake: a shorter run


@pytest.mark.slow  # the car's reverse-mode program: about a minute of compilation
def test_car_forward_and_reverse_mode_agree(car, rolling):
    p0 = A(P_BRAKE)
    forward = np.asarray(jax.jit(jax.jacfwd(_braking_distance(car, rolling, diffrax.ForwardMode())))(p0))
    reverse = np.asarray(jax.jit(jax.grad(_braking_distance(car, rolling)))(p0))
    np.testing.assert_allclose(forward, reverse, rtol=1e-9)


def test_vmapped_batch_equals_single_runs():
    # a shaker sweep: frequency and suspension damping differ per element
    freqs, dampings = (1.2, 4.0, 9.0), (1800.0, 1200.0, 2500.0)
    models = [eqx.tree_at(lambda m: m.suspension.damping, shaker(5e-3, f), A(d)) for f, d in zip(freqs, dampings)]
    states = [jw.vehicle_initial_state(m) for m in models]
    ts = jnp.linspace(0, 2, N)
    stack = lambda xs: jax.tree.map(lambda *x: jnp.stack(x), *xs)
    trb = jw.simulate_vehicle_batch(stack(models), stack(states), ts, rtol=1e-10, atol=1e-12)
    assert trb.f_n.shape == (3, N, 1) and trb.r_road_0.shape == (3, N, 1, 3) and trb.status.shape == (3,)
    for i, (m, s0) in enumerate(zip(models, states)):
        tr = jw.simulate_vehicle(m, s0, ts, rtol=1e-10, atol=1e-12)
        assert int(trb.num_steps[i]) == int(tr.num_steps) and int(trb.status[i]) == int(tr.status) == 0
        # equal up to roundoff (vmapped arithmetic fuses differently), in each variable's units
        for name, tol in {"r": 1e-13, "r_0": 1e-13, "f_n": 1e-9, "travel": 1e-13, "spring_force": 1e-9}.items():
            a, b = np.asarray(getattr(trb, name)[i]), np.asarray(getattr(tr, name))
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=tol, err_msg=name)


@pytest.mark.slow  # a second compilation of the car's solver (vmapped): about a minute
def test_vmapped_car_batch_equals_single_runs(car, rolling):
    cars = [with_inputs(car, drive=(0, 0, 400, 400)), with_inputs(car, drive=(0, 0, 100, 100), steer=0.04)]
    cars[1] = eqx.tree_at(lambda c: tuple(k.joint.mu_A for k in c.corners), cars[1], (A(0.9),) * 4)
    ts = jnp.linspace(0, 2, N)
    batch = jax.tree.map(lambda *x: jnp.stack(x), *cars)
    states = jax.tree.map(lambda *x: jnp.stack(x), rolling, rolling)
    trb = jw.simulate_vehicle_batch(batch, states, ts)
    assert trb.f_n.shape == (2, N, 4) and trb.r_road_0.shape == (2, N, 4, 3)
    for i, c in enumerate(cars):
        tr = jw.simulate_vehicle(c, rolling, ts)
        assert int(trb.num_steps[i]) == int(tr.num_steps)
        # equal up to roundoff (vmapped arithmetic fuses differently), in each variable's units
        atol = {
            "r": 1e-12,
            "v": 1e-12,
            "angles": 1e-13,
            "f_n": 1e-8,
            "f_lat": 1e-8,
            "w_roll": 1e-9,
            "slip_ratio": 1e-10,
            "travel": 1e-13,
        }
        for name, tol in atol.items():
            a, b = np.asarray(getattr(trb, name)[i]), np.asarray(getattr(tr, name))
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=tol, err_msg=name)


def test_bad_inputs_to_the_solver(car, rest):
    ts = jnp.linspace(0, 1, N)
    with pytest.raises(ValueError, match="ts: must be finite and strictly increasing"):
        jw.simulate_vehicle(car, rest, ts[::-1])
    with pytest.raises(ValueError, match="state0 does not fit the model"):
        jw.simulate_vehicle(jw.QuarterCar(), rest, ts)
    with pytest.raises(ValueError, match="unknown variable"):
        jw.simulate_vehicle(car, rest, ts, outputs=("f_n", "nonsense"))
    with pytest.raises(ValueError, match="adjoint = 'forward': must be a diffrax adjoint"):
        jw.simulate_vehicle(car, rest, ts, adjoint="forward")
    bad = eqx.tree_at(lambda c: c.corners[1].suspension.stiffness, car, np.array(-1.0))
    with pytest.raises(ValueError, match=r"Suspension: stiffness = -1.0 violates stiffness > 0"):
        jw.simulate_vehicle(bad, rest, ts)
    with pytest.raises(ValueError, match="must be a Vehicle or a QuarterCar"):
        jw.vehicle_initial_state(jw.SlippingWheel())
    # a wheel mounted 5 m above the chassis cannot reach the road
    high = eqx.tree_at(lambda c: c.corners[0].position, car, np.array([1.1, 5.0, -0.78]))
    with pytest.raises(ValueError, match="do not touch the road at equilibrium|did not converge"):
        jw.vehicle_initial_state(high)


def test_new_values_reuse_the_compiled_vehicle_solver(monkeypatch):
    """Changing numeric values never retraces (equinox's trace counter, no global in the library)."""
    import equinox as eqx

    from jaxwheel.vehicle import simulate as vsim

    counted = eqx.debug.assert_max_traces(vsim.solve_states, max_traces=1)
    monkeypatch.setattr(vsim, "solve_states", counted)
    qc = jw.QuarterCar()
    ts = jnp.linspace(0.0, 0.05, 3)
    outputs = ("travel", "f_n", "r")  # an outputs tuple no other test uses: a fresh compile
    for m in (400.0, 350.0):
        model = eqx.tree_at(lambda q: q.sprung_mass, qc, jnp.asarray(m))
        jw.simulate_vehicle(model, jw.vehicle_initial_state(model), ts, outputs=outputs)
    assert eqx.debug.get_num_traces(counted) == 1

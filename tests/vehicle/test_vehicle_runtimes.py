"""Vehicles on both XLA:CPU runtimes: the same steps, statuses and trajectories (issue 29).

jaxlib 0.6.2's legacy runtime was once seen to take 1 844 steps instead of 514 on the quarter car's
shaker run, with the body moving 1.0 times the road instead of 2.3 (docs/performance.md), and vehicles
refused that runtime. `cases` runs one of each vehicle path in one process: the quarter car on the
shaker, a batch of two steered cars (what a vehicle sweep solves), the ABS + yaw-controlled car
braking to a stop (controllers and the stop event) and a vehicle fit's forward-mode Jacobian
(`identify.observe.observe_vehicle`); the test runs it again on the other runtime in a subprocess
(tests/runtimes.py) and compares.

The two runtimes do not compute the same arithmetic (the mass matrix and Newton solves are
`jaxwheel.linalg`'s loops on the legacy runtime, LAPACK on the thunk runtime, and XLA fuses
differently), so the results agree to round-off amplified by the adaptive solve, not bitwise: a step
count may differ by one or two where round-off tips a step-size decision, and the trajectories then by
much less than the solver tolerance. A miscompile like the one reported differs by a factor.

The comparison compiles four programs on each runtime, so it runs in the legacy job of .ci/run
(JAXWHEEL_TEST_RUNTIME=legacy, .ci/legacy_tests) and is skipped in the default run.
"""

import os
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxwheel as jw
from jaxwheel.runtime import cpu_runtime

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from runtimes import on_the_other_runtime  # noqa: E402

ROOT = os.path.join(os.path.dirname(__file__), "..", "..", "configs")


def _cfg(name):
    from jaxwheel.config.vehicle import load_vehicle_config

    return load_vehicle_config(os.path.join(ROOT, name + ".toml"))


def cases() -> dict:
    """Steps, statuses and trajectories of each vehicle path on this process's runtime (JSON-able)."""
    import equinox as eqx

    from jaxwheel.identify.observe import observe_vehicle
    from jaxwheel.vehicle.simulate import initial_array
    from jaxwheel.vehicle.stopping import stop

    out: dict = {"runtime": cpu_runtime()}
    lst = lambda x: np.asarray(x, dtype=float).tolist()  # noqa: E731

    shaker = _cfg("quarter_car_shaker")
    ts = jnp.linspace(0.0, 2.0, 401)
    tr = jw.simulate_vehicle(shaker.model, shaker.state0(), ts, rtol=shaker.rtol, atol=shaker.atol)
    out["quarter car"] = dict(steps=[int(tr.num_steps)], status=[int(tr.status)], y=lst(tr.r[:, 1]), f_n=lst(tr.f_n))

    steer = _cfg("car_step_steer")
    ts = jnp.linspace(0.0, 1.0, 101)
    select = lambda m: m.steering.values  # noqa: E731  (the steering table's angles)
    table = select(steer.model)
    cars = jax.vmap(lambda k: eqx.tree_at(select, steer.model, k * table))(jnp.array([1.0, 0.5]))
    states = jax.tree_util.tree_map(lambda x: jnp.stack([x, x]), steer.state0())
    tr = jw.simulate_vehicle_batch(cars, states, ts, rtol=steer.rtol, atol=steer.atol, outputs=("r", "f_n"))
    out["car batch"] = dict(steps=lst(tr.num_steps), status=lst(tr.status), r=lst(tr.r), f_n=lst(tr.f_n))

    abs_car = _cfg("car_abs_braking")
    s = stop(abs_car.model, abs_car.state0(), 6.0, rtol=abs_car.rtol, atol=abs_car.atol, n_save=61)
    out["ABS stop"] = dict(
        steps=[int(s.num_steps)],
        status=[int(s.status)],
        distance=[float(s.distance)],
        time=[float(s.time)],
        x=lst(s.x),
        z=lst(s.z),
        heading=lst(s.heading),
        slip_ratio=lst(s.slip_ratio),
    )

    y0 = initial_array(steer.model, steer.state0())
    ts = jnp.linspace(0.0, 0.5, 51)
    mu = lambda m: m.corners[0].joint.mu_A  # noqa: E731

    def speed(mu_a):
        car = eqx.tree_at(mu, steer.model, mu_a)
        values, _ = observe_vehicle(
            car, y0, ts, ("speed", "heading"), rtol=steer.rtol, atol=steer.atol, max_steps=65536, mode="forward"
        )
        return values

    values, jac = jax.jit(lambda m: (speed(m), jax.jacfwd(speed)(m)))(jnp.asarray(1.0))
    out["fit Jacobian"] = dict(steps=[], status=[], values=lst(values), jacobian=lst(jac))
    return out


TOLERANCE = {
    ("ABS stop", "distance"): 1e-5,  # measured 5e-7
    ("ABS stop", "time"): 1e-4,  # 1.4e-5: the root find of the stop time, on the speed's slope at v_stop
    ("ABS stop", "x"): 1e-5,
    ("ABS stop", "z"): 1e-5,  # 1.4e-6
    ("ABS stop", "heading"): 1e-5,
    ("ABS stop", "slip_ratio"): 1e-3,  # 1.2e-4: the ABS's tanh switching amplifies round-off in the wheel slip
    ("fit Jacobian", "jacobian"): 1e-4,  # 5.5e-6 of a derivative 1e-6 times the speed it scales
}
"""Largest difference between the runtimes, relative to the largest value, where it exceeds 1e-10 (measured
with jaxlib 0.6.2 on the development machine, 10x margin): the same steps on both runtimes, and the
controlled car's round-off amplified by its ABS, never a factor as the reported miscompile's."""


@pytest.mark.skipif(
    os.environ.get("JAXWHEEL_TEST_RUNTIME") != "legacy" or cpu_runtime() != "legacy",
    reason="compiles four vehicle programs on each runtime: the legacy job of .ci/run runs it",
)
def test_vehicles_take_the_same_steps_and_paths_on_both_runtimes():
    here = cases()
    there = on_the_other_runtime(__file__, "cases", cpu_runtime())
    for case, mine in here.items():
        if case == "runtime":
            continue
        theirs = there[case]
        np.testing.assert_array_equal(mine["status"], theirs["status"], err_msg=case)
        assert all(s == 0 for s in mine["status"]), (case, mine["status"])  # every run succeeded
        for a, b in zip(mine["steps"], theirs["steps"]):
            assert abs(a - b) <= max(2, a // 200), (case, mine["steps"], theirs["steps"])
        for key, value in mine.items():
            if key in ("steps", "status"):
                continue
            a, b = np.asarray(value), np.asarray(theirs[key])
            rel = TOLERANCE.get((case, key), 1e-10)
            np.testing.assert_allclose(a, b, rtol=0, atol=rel * np.max(np.abs(a)), err_msg=f"{case}: {key}")

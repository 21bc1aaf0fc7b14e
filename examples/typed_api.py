"""A typed use of jaxwheel's public API: what `mypy` (in .ci/run) checks against the package's types.

Run it with `python examples/typed_api.py`: a wheel launched at 5 m/s without spin slips, then rolls;
the script prints the time at which it stops slipping and the speed it keeps.
"""

import jax
import jax.numpy as jnp
import numpy as np

import jaxwheel as jw


def rolling_speed(mu_A: float, t1: float = 1.0) -> tuple[float, float]:
    """(time [s] at which the slip velocity first falls below 1 mm/s, final speed v_0_x [m/s])."""
    wheel = jw.SlippingWheel(jw.SlipWheelJoint(mu_A=mu_A, mu_S=0.75 * mu_A), jw.WheelBody(m=2.0))
    state0: jw.WheelState = jw.initial_state(wheel, vx=5.0)
    traj: jw.Trajectory = jw.simulate(wheel, state0, jnp.linspace(0.0, t1, 201))
    assert int(traj.status) == jw.Status.success, jw.Status(int(traj.status)).message
    slipping = np.asarray(traj.v_slip) > 1e-3
    t_roll = float(np.asarray(traj.ts)[np.argmin(slipping)])
    return t_roll, float(np.asarray(traj.v_0)[-1, 0])


if __name__ == "__main__":
    jax.config.update("jax_enable_x64", True)
    t_roll, v = rolling_speed(0.8)
    print(f"rolls from t = {t_roll:.3f} s at v_0_x = {v:.3f} m/s")

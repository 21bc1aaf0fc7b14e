"""Trajectory: the status reads as names (one trajectory's `result` is a `Status`), and the repr sums it up."""

import subprocess
import sys
from pathlib import Path

import numpy as np

import jaxwheel as jw

ROOT = Path(__file__).resolve().parents[1]


def trajectory(status, t_end=3.0):
    status = np.asarray(status, dtype=np.int32)
    b = status.shape
    return jw.Trajectory(
        ts=np.linspace(0.0, 3.0, 301),
        status=status,
        t_end=np.full(b, t_end),
        num_steps=np.full(b, 120),
        num_accepted_steps=np.full(b, 100),
        liftoff_impulse=np.zeros(b),
    )


def test_one_trajectory_has_its_status_as_the_enum():
    traj = trajectory(0)
    assert traj.result is jw.Status.success and str(traj.result) == "Status.success"
    assert traj.status_names == "success"
    assert repr(traj) == "Trajectory(success, t = 0 .. 3 s, 301 times, 120 steps)"
    early = trajectory(jw.Status.wheel_lying_flat, t_end=1.25)
    assert early.result is jw.Status.wheel_lying_flat
    assert repr(early) == "Trajectory(wheel_lying_flat, t = 0 .. 3 s, 301 times, ended at t = 1.25 s, 120 steps)"


def test_a_batch_reads_as_names_and_counts():
    traj = trajectory([[0, 1, 0], [0, 0, 4]])
    assert traj.status_names.shape == (2, 3) and traj.status_names[0, 1] == "max_steps_reached"
    assert traj.result[1, 2] is jw.Status.invalid_parameters
    assert repr(traj) == (
        "Trajectory(batch (2, 3): 4 success, 1 max_steps_reached, 1 invalid_parameters; t = 0 .. 3 s, 301 times)"
    )


SCRIPT = """
import jax
jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp
import jaxwheel as jw
wheel = jw.SlippingWheel(jw.SlipWheelJoint(), jw.WheelBody())
traj = jw.simulate(wheel, jw.initial_state(wheel, der_angles=(0, 5, 0)), jnp.linspace(0, 0.1, 11))
print(traj.result)
print(traj)
"""


def test_printing_a_solved_trajectory_says_what_happened():
    p = subprocess.run(
        [sys.executable, "-c", SCRIPT],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
        env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin", "JAX_PLATFORMS": "cpu"},
    )
    assert p.returncode == 0, p.stderr
    first, second = p.stdout.splitlines()[-2:]
    assert first == "Status.success"
    assert second.startswith("Trajectory(success, t = 0 .. 0.1 s, 11 times, ") and second.endswith(" steps)")

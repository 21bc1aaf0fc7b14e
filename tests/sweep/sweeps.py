"""Sweeps shared by the tests of jaxwheel.sweep: one structure for every sweep that runs.

Every sweep that runs shares one structure (the four swept names below, the
same time grid, chunk and batch size, outputs), so the tests compile the chunk
solver once per device. The fixtures are imported by the test modules that use them.
"""

import json

import jax
import pytest

from jaxwheel.sweep import open_sweep, run_sweep
from jaxwheel.sweep.spec import parse_sweep

from conftest import N_SAVE

BASE = f"""
description = "test sweep"
[joint]
sAdhesion = 0.04
[body]
m = 2.0
[initial]
x = 0.5
[time]
t1 = 0.6
n_save = {N_SAVE}
[solver]
max_steps = 3000
[output]
directory = "out"
name = "t"
metrics = "all"
trajectories = ["x", "f_long", "v_0"]
"""
NAMES = ("joint.mu_A", "joint.mu_S", "initial.vx", "initial.angles[3]")
GRID = (
    BASE
    + """
[sweep]
chunk_size = 8
batch_size = 4
[sweep.parameters]
"joint.mu_A" = {linspace = [0.5, 1.1, 3]}
"joint.mu_S" = {values = [0.3, 0.6]}
"initial.vx" = {geomspace = [1.0, 4.0, 3]}
"initial.angles[3]" = {values = [0.0]}
"""
)


def table_sweep(rows):
    cols = {n: [float(r[j]) for r in rows] for j, n in enumerate(NAMES)}
    body = "\n".join(f'"{n}" = {json.dumps(v)}' for n, v in cols.items())
    return BASE + "\n[sweep]\nchunk_size = 8\nbatch_size = 4\n[sweep.table]\n" + body + "\n"


@pytest.fixture(scope="module")
def grid_spec():
    return parse_sweep(GRID, "grid.toml")


@pytest.fixture(scope="module")
def full_run(grid_spec, tmp_path_factory):
    """The reference: the grid sweep in one process on one device."""
    store = tmp_path_factory.mktemp("full") / "full.zarr"
    result = run_sweep(grid_spec, store=store, devices=jax.devices()[:1])
    return result, open_sweep(store).load()

"""Sweep definitions (jaxwheel.sweep.spec): grids, random axes, tables, and errors that name file, key and allowed values."""

import numpy as np
import pytest

import jaxwheel as jw
from jaxwheel.sweep.spec import parse_sweep

from sweeps import BASE, GRID, NAMES, grid_spec  # noqa: F401  (fixtures)


def test_grid_is_the_outer_product_in_c_order(grid_spec):
    assert grid_spec.names == NAMES
    assert grid_spec.n_cases == 18 and grid_spec.n_chunks == 3
    assert grid_spec.grid_axes == (("joint.mu_A", 3), ("joint.mu_S", 2), ("initial.vx", 3), ("initial.angles[3]", 1))
    c = grid_spec.cases
    np.testing.assert_allclose(c[:4, 2], [1.0, 2.0, 4.0, 1.0])  # last axis fastest
    np.testing.assert_allclose(np.unique(c[:, 0]), [0.5, 0.8, 1.1])
    assert grid_spec.chunk_slice(2) == slice(16, 18)


def test_axis_kinds_random_and_tables(tmp_path):
    spec = parse_sweep(
        BASE.replace('metrics = "all"', 'metrics = ["final_speed"]')
        + """
[sweep]
samples = 5
seed = 7
[sweep.parameters]
"joint.mu_A" = {logspace = [-1, 0, 2]}
"joint.mu_S" = {arange = [0.1, 0.35, 0.1]}
"initial.vx" = {uniform = [1.0, 2.0]}
"body.m" = {loguniform = [1.0, 4.0]}
"""
    )
    assert spec.n_cases == 2 * 3 * 5 and spec.grid_axes == ()
    assert spec.metrics == ("status", "final_speed")  # status is always kept
    np.testing.assert_allclose(np.unique(spec.cases[:, 0]), [0.1, 1.0])
    np.testing.assert_allclose(np.unique(spec.cases[:, 1]), [0.1, 0.2, 0.3])
    again = parse_sweep(spec.source)
    np.testing.assert_array_equal(spec.cases, again.cases)  # the seed fixes the samples
    assert np.all((spec.cases[:, 2] >= 1) & (spec.cases[:, 2] <= 2))
    assert spec.fingerprint == again.fingerprint
    assert parse_sweep(spec.source.replace("seed = 7", "seed = 8")).fingerprint != spec.fingerprint

    (tmp_path / "cases.csv").write_text("joint.mu_A,initial.vx\n0.5,1\n0.9,3\n")
    (tmp_path / "s.toml").write_text(BASE + '[sweep]\n[sweep.table]\nfile = "cases.csv"\n')
    spec = jw.sweep.load_sweep(tmp_path / "s.toml")
    assert spec.names == ("joint.mu_A", "initial.vx")
    np.testing.assert_array_equal(spec.cases, [[0.5, 1.0], [0.9, 3.0]])


@pytest.mark.parametrize(
    "edit, message",
    [
        (("[sweep]", "[sweep]\nchunks = 4"), "unknown key 'chunks' in [sweep]; allowed: chunk_size"),
        (
            ('"joint.mu_S" = {values', '"joint.mu_Q" = {values'),
            "unknown parameter 'joint.mu_Q'; did you mean 'joint.mu_S' or 'joint.mu_A'",
        ),
        (('"joint.mu_S" = {values', '"joint.sequence" = {values'), "unknown parameter 'joint.sequence'"),
        (("[0.5, 1.1, 3]", "[0.5, 1.1, 0]"), "number of points 0 must be an integer >= 1"),
        (("geomspace = [1.0, 4.0, 3]", "geomspace = [0.0, 4.0, 3]"), "geomspace needs start > 0"),
        (("geomspace = [1.0, 4.0, 3]", "uniform = [4.0, 1.0]"), "needs low < high"),
        (("geomspace = [1.0, 4.0, 3]", "uniform = [1.0, 4.0]"), "samples = N is needed"),
        (("geomspace = [1.0, 4.0, 3]", "between = [1.0, 4.0]"), "must be one of {values = [...]}"),
        (('metrics = "all"', 'metrics = ["top_speed"]'), "unknown name 'top_speed'; allowed: status"),
        (('["x", "f_long", "v_0"]', '["xx"]'), "[output] trajectories: unknown name 'xx'"),
        (("[joint]", "[joint]\nmu = 1.0"), "unknown key 'mu' in [joint]; allowed: radius"),
        (("[output]", "[outputs]\nname = 'old'\n[output]"), "give [output] only, not both [output] and [outputs]"),
        (("batch_size = 4", "batch_size = 3"), "chunk_size = 8 must be a multiple of batch_size = 3"),
    ],
)
def test_bad_definitions_name_file_key_and_allowed_values(edit, message):
    with pytest.raises(ValueError) as e:
        parse_sweep(GRID.replace(*edit), "configs/bad.toml")
    assert str(e.value).startswith("configs/bad.toml: ") and message in str(e.value), str(e.value)

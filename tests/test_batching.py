"""Host batches (jaxwheel.batching): ordering, grouping, reassembly and failure, with a stand-in
solve (no ODE: the real solve is covered by test_simulate.py's grouped-batch test)."""

import threading

import jax.numpy as jnp
import numpy as np
import pytest

from jaxwheel.batching import group_order, run_groups


@pytest.mark.parametrize("n, size", [(1, 4), (7, 2), (8, 4), (9, 4), (100, 7)])
def test_group_order_covers_every_element_once_sorted_by_cost(n, size):
    cost = np.random.default_rng(n).permutation(n).astype(float)
    groups = group_order(cost, n, size)
    assert groups.shape == (-(-n // size), size)
    flat = groups.ravel()
    assert sorted(set(flat.tolist())) == list(range(n))
    # each group holds neighbours in cost order: its cost range never overlaps another's
    spans = sorted((cost[g].min(), cost[g].max()) for g in groups)
    assert all(a[1] <= b[0] for a, b in zip(spans, spans[1:]))
    np.testing.assert_array_equal(group_order(None, n, size).ravel()[:n], np.arange(n))


def test_run_groups_returns_results_in_input_order():
    n = 23
    x = np.random.default_rng(0).normal(size=(n, 3))
    cost = -x[:, 0]  # any order
    seen = []

    def solve(tree):
        seen.append(threading.current_thread().name)
        return {"double": 2 * tree["x"], "norm": jnp.linalg.norm(tree["x"], axis=-1)}

    out = run_groups(solve, ({"x": x},), n, cost, group_size=4, workers=2)
    np.testing.assert_allclose(out["double"], 2 * x)
    np.testing.assert_allclose(out["norm"], np.linalg.norm(x, axis=-1))
    assert len(seen) == 6 and any(name.startswith("jaxwheel-batch") for name in seen)


def test_a_failing_group_raises_and_cancels_the_queued_groups():
    n, calls = 40, []

    def solve(tree):
        calls.append(1)
        if len(calls) == 2:
            raise RuntimeError("group failed")
        return {"x": tree}

    with pytest.raises(RuntimeError, match="group failed"):
        run_groups(solve, (np.zeros((n, 1)),), n, None, group_size=2, workers=1)
    assert len(calls) < 20  # of 20 groups, the ones queued behind the failure never ran


def test_on_group_hands_each_group_over_and_keeps_nothing():
    import jax

    n, got = 10, {}
    x = np.arange(n, dtype=float)[:, None]
    devices = jax.devices("cpu")[:1]

    def solve(tree):
        assert tree.devices() == set(devices)
        return {"x": tree}

    def on_group(k, idx, out):
        got[k] = (idx, out)

    assert run_groups(solve, (x,), n, None, group_size=4, workers=2, devices=devices, on_group=on_group) is None
    assert sorted(got) == [0, 1, 2]
    for k, (idx, out) in got.items():
        np.testing.assert_array_equal(idx, [min(4 * k + j, n - 1) for j in range(4)])  # the last group padded
        np.testing.assert_array_equal(out["x"][:, 0], x[idx, 0])

"""The slip-law interface: the spec's triple-S law through it gives the results of the code before it, bitwise."""

import jax
import numpy as np
import pytest

from golden import GOLDEN, cases, run

pytestmark = pytest.mark.skipif(
    not jax.__version__.startswith("0.6.2"),
    reason="the golden arrays were written on the pinned stack (jax 0.6.2); another XLA may round differently",
)


@pytest.mark.parametrize("name", ["rigid", "elastic", "car"])
def test_triple_s_through_the_interface_is_bitwise_unchanged(name):
    golden = np.load(GOLDEN)
    got = run(*cases()[name])
    keys = sorted(k.partition("|")[2] for k in golden if k.startswith(name + "|"))
    assert sorted(got) == keys
    for key in keys:
        want = golden[f"{name}|{key}"]
        np.testing.assert_array_equal(got[key], want, err_msg=f"{name}: {key}", strict=True)

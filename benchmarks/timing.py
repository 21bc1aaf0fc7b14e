"""Timing shared by the benchmarks."""

import time

import jax
import numpy as np


def timed(fn, repeat):
    """(first call [s], median of `repeat` further calls [s], the first call's result).

    Every call waits for JAX's asynchronous dispatch, so a call's time is its
    whole work; the first call includes any compilation.
    """
    t = time.perf_counter()
    out = jax.block_until_ready(fn())
    first = time.perf_counter() - t
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        jax.block_until_ready(fn())
        times.append(time.perf_counter() - t)
    return first, float(np.median(times)), out

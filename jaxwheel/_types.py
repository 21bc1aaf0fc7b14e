"""Type aliases used on public signatures (jaxtyping)."""

from typing import TypeAlias

import numpy as np
from jaxtyping import Array, ArrayLike, Bool, Float, Int

Scalar: TypeAlias = Float[ArrayLike, ""]
"""A real scalar: a Python float, a 0-d NumPy array or a 0-d JAX array."""

ScalarLike: TypeAlias = Float[ArrayLike, "*batch"]
"""A real parameter value, possibly carrying leading batch axes."""

Vector3: TypeAlias = Float[ArrayLike, "*batch 3"]
"""A 3-vector resolved in the world frame unless the name says otherwise."""

Quaternion: TypeAlias = Float[ArrayLike, "*batch 4"]
"""A unit quaternion (w, x, y, z) rotating frame_a vectors into the world frame."""

Times: TypeAlias = Float[ArrayLike, " times"]
"""A strictly increasing 1-d grid of output times in seconds."""

__all__ = [
    "Array",
    "ArrayLike",
    "Bool",
    "Float",
    "Int",
    "Quaternion",
    "Scalar",
    "ScalarLike",
    "Times",
    "Vector3",
    "np",
]

"""3-vectors as triples of scalars, for the vector field.

Under `vmap` every component is then a contiguous (batch,) array, so XLA:CPU
vectorises the whole right-hand side across the batch; (batch, 3)-shaped
intermediates with their length-3 minor axis (jnp.cross, @) do not vectorise.
"""

from typing import NamedTuple

import jax.numpy as jnp


class V3(NamedTuple):
    x: object
    y: object
    z: object

    # NamedTuple's + and * are tuple concatenation/repetition: override them.
    def __add__(self, o):
        return V3(self.x + o.x, self.y + o.y, self.z + o.z)

    def __sub__(self, o):
        return V3(self.x - o.x, self.y - o.y, self.z - o.z)

    def __neg__(self):
        return V3(-self.x, -self.y, -self.z)

    def __mul__(self, s):
        return V3(self.x * s, self.y * s, self.z * s)

    __rmul__ = __mul__

    def __truediv__(self, s):
        return V3(self.x / s, self.y / s, self.z / s)

    def dot(self, o):
        return self.x * o.x + self.y * o.y + self.z * o.z

    def cross(self, o):
        return V3(
            self.y * o.z - self.z * o.y,
            self.z * o.x - self.x * o.z,
            self.x * o.y - self.y * o.x,
        )

    def array(self):
        return jnp.stack([jnp.asarray(self.x), jnp.asarray(self.y), jnp.asarray(self.z)], axis=-1)

    @staticmethod
    def of(a):
        return V3(a[..., 0], a[..., 1], a[..., 2])


def quat_columns(q) -> tuple[V3, V3, V3]:
    """Columns of the body-to-world matrix of the quaternion q = (w, x, y, z), normalised.

    The rotation of q/|q| is the quadratic form of q scaled by 2/|q|^2, so the
    normalisation costs one division and no square root.
    """
    w, x, y, z = q[0], q[1], q[2], q[3]
    s = 2.0 / (w * w + x * x + y * y + z * z)
    c1 = V3(1 - s * (y * y + z * z), s * (x * y + w * z), s * (x * z - w * y))
    c2 = V3(s * (x * y - w * z), 1 - s * (x * x + z * z), s * (y * z + w * x))
    c3 = V3(s * (x * z + w * y), s * (y * z - w * x), 1 - s * (x * x + y * y))
    return c1, c2, c3


def quat_rate(q, w_0: V3):
    """dq/dt = 0.5 (0, w_0) * q for a world-frame angular velocity."""
    qw, qx, qy, qz = q[0], q[1], q[2], q[3]
    return (
        0.5 * (-w_0.x * qx - w_0.y * qy - w_0.z * qz),
        0.5 * (w_0.x * qw + w_0.y * qz - w_0.z * qy),
        0.5 * (w_0.y * qw + w_0.z * qx - w_0.x * qz),
        0.5 * (w_0.z * qw + w_0.x * qy - w_0.y * qx),
    )

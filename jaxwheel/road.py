"""Road surfaces y = h(x, z, t) for `SlipWheelJoint(surface=True)`.

A road is a frozen `eqx.Module` (a pytree: its numbers can be swept, vmapped and
differentiated) that implements `height`. Everything else the spec's surface
frame provides comes from that one function by autodiff, so it is exact for
every road: the normal e_n_0 = (-h_x, 1, -h_z)/|.| and the heading e_s_0, the
world x axis projected onto the tangent plane (the surface frame's x axis).

Roads may also scale the friction coefficients where the wheel touches them
(`mu_factor`), e.g. a split-mu road; the spec's joint reads mu_A and mu_S times
that factor. Plain roads return 1.
"""

import abc

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._vec import V3


def _scalar(value, name: str, *, positive: bool = False):
    a = np.asarray(value, dtype=float) if not isinstance(value, jax.Array) else value
    if not isinstance(a, jax.Array):
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name} = {value!r}: must be finite")
        if positive and not np.all(a > 0):
            raise ValueError(f"{name} = {value!r}: must be > 0")
    return jnp.asarray(a, dtype=float)


class AbstractRoad(eqx.Module):
    """A road surface y = height(x, z, t) in the world frame [m]."""

    @abc.abstractmethod
    def height(self, x, z, t):
        """Road height y [m] at the world point (x, z) [m] at time t [s]."""

    def mu_factor(self, x, z):
        """Factor on mu_A and mu_S at (x, z); 1 unless the road says otherwise."""
        return jnp.ones_like(jnp.asarray(x, dtype=float))

    def slope(self, x, z, t):
        """(dh/dx, dh/dz) at (x, z, t), by forward-mode autodiff."""
        hx = jax.jvp(lambda u: self.height(u, z, t), (x,), (jnp.ones_like(x),))[1]
        hz = jax.jvp(lambda u: self.height(x, u, t), (z,), (jnp.ones_like(z),))[1]
        return hx, hz

    def normal(self, x, z, t) -> V3:
        """e_n_0: the unit upward normal of the surface at (x, z, t)."""
        hx, hz = self.slope(x, z, t)
        inv = 1.0 / jnp.sqrt(1.0 + hx * hx + hz * hz)
        return V3(-hx * inv, inv, -hz * inv)

    def heading(self, x, z, t) -> V3:
        """e_s_0: world x projected onto the tangent plane at (x, z, t), normalised."""
        n = self.normal(x, z, t)
        e = V3(1.0 - n.x * n.x, -n.x * n.y, -n.x * n.z)
        return e / jnp.sqrt(e.dot(e))


class FlatRoad(AbstractRoad):
    """The plane y = offset (offset = 0 is the spec's flat ground, as a surface road)."""

    offset: object = 0.0
    """Height of the plane [m]."""

    def __check_init__(self):
        _scalar(self.offset, "FlatRoad.offset")

    def height(self, x, z, t):
        return jnp.zeros_like(x + z) + self.offset


class InclinedRoad(AbstractRoad):
    """A plane through the origin falling by `angle` along the horizontal direction `azimuth`.

    h = -tan(angle) (x cos(azimuth) + z sin(azimuth)): with azimuth = 0 the road
    goes down towards +x.
    """

    angle: object = 0.0
    """Slope angle [rad], |angle| < pi/2; positive: downhill along the azimuth direction."""
    azimuth: object = 0.0
    """Horizontal downhill direction, measured from +x towards +z [rad]."""
    offset: object = 0.0
    """Height at the origin [m]."""

    def __check_init__(self):
        a = _scalar(self.angle, "InclinedRoad.angle")
        if not isinstance(a, jax.core.Tracer) and not bool(jnp.all(jnp.abs(a) < np.pi / 2)):
            raise ValueError(f"InclinedRoad.angle = {self.angle!r}: must satisfy |angle| < pi/2")
        _scalar(self.azimuth, "InclinedRoad.azimuth")
        _scalar(self.offset, "InclinedRoad.offset")

    def height(self, x, z, t):
        return self.offset - jnp.tan(self.angle) * (x * jnp.cos(self.azimuth) + z * jnp.sin(self.azimuth))


class BumpRoad(AbstractRoad):
    """Sinusoidal bumps h = amplitude sin(2 pi (x cos(azimuth) + z sin(azimuth)) / wavelength + phase)."""

    amplitude: object = 0.01
    """Bump amplitude [m] (zero gives the flat road)."""
    wavelength: object = 2.0
    """Distance between crests along the azimuth direction [m]."""
    azimuth: object = 0.0
    """Direction of travel across the crests, from +x towards +z [rad]."""
    phase: object = 0.0
    """Phase of the sine at the origin [rad]."""

    def __check_init__(self):
        _scalar(self.amplitude, "BumpRoad.amplitude")
        _scalar(self.wavelength, "BumpRoad.wavelength", positive=True)
        _scalar(self.azimuth, "BumpRoad.azimuth")
        _scalar(self.phase, "BumpRoad.phase")

    def height(self, x, z, t):
        u = x * jnp.cos(self.azimuth) + z * jnp.sin(self.azimuth)
        return self.amplitude * jnp.sin(2 * jnp.pi * u / self.wavelength + self.phase)


class OscillatingRoad(AbstractRoad):
    """A flat road moving vertically, h = offset + amplitude sin(2 pi frequency t + phase) (a shaker rig)."""

    amplitude: object = 0.01
    """Vertical amplitude [m]."""
    frequency: object = 1.0
    """Oscillation frequency [Hz]."""
    phase: object = 0.0
    """Phase at t = 0 [rad]."""
    offset: object = 0.0
    """Mean height [m]."""

    def __check_init__(self):
        _scalar(self.amplitude, "OscillatingRoad.amplitude")
        _scalar(self.frequency, "OscillatingRoad.frequency")
        _scalar(self.phase, "OscillatingRoad.phase")
        _scalar(self.offset, "OscillatingRoad.offset")

    def height(self, x, z, t):
        return jnp.zeros_like(x + z) + self.offset + self.amplitude * jnp.sin(2 * jnp.pi * self.frequency * t + self.phase)


class SplitMuRoad(AbstractRoad):
    """A base road whose friction differs on either side of the line z = boundary (split-mu braking).

    mu_factor is `factor_low` where z < boundary and `factor_high` where z >= boundary.
    """

    base: AbstractRoad = FlatRoad()
    """The road's geometry."""
    factor_low: object = 1.0
    """Factor on mu_A, mu_S where z < boundary [-], >= 0."""
    factor_high: object = 0.3
    """Factor on mu_A, mu_S where z >= boundary [-], >= 0."""
    boundary: object = 0.0
    """z of the dividing line [m]."""

    def __check_init__(self):
        if not isinstance(self.base, AbstractRoad):
            raise ValueError(f"SplitMuRoad.base must be a road, got {type(self.base).__name__}")
        for name in ("factor_low", "factor_high"):
            v = _scalar(getattr(self, name), f"SplitMuRoad.{name}")
            if not isinstance(v, jax.core.Tracer) and not bool(jnp.all(v >= 0)):
                raise ValueError(f"SplitMuRoad.{name} = {getattr(self, name)!r}: must be >= 0")
        _scalar(self.boundary, "SplitMuRoad.boundary")

    def height(self, x, z, t):
        return self.base.height(x, z, t)

    def mu_factor(self, x, z):
        return jnp.where(z < self.boundary, self.factor_low, self.factor_high) + jnp.zeros_like(x)

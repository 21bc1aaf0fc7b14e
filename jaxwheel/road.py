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
import dataclasses
from pathlib import Path
from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._types import ArrayLike, Float
from ._validation import as_real as _real
from ._validation import all_finite, is_concrete
from ._vec import V3


def _scalar(value, name: str, *, positive: bool = False):
    """Check a concrete field (batched values element-wise); traced values pass (see `valid`)."""
    if is_concrete(value):
        a = np.asarray(value, dtype=float)
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name} = {np.asarray(value).tolist()!r}: must be finite")
        if positive and not np.all(a > 0):
            raise ValueError(f"{name} = {np.asarray(value).tolist()!r}: must be > 0")
    return value


class AbstractRoad(eqx.Module):
    """A road surface y = height(x, z, t) in the world frame [m]."""

    POSITIVE: ClassVar[tuple[str, ...]] = ()
    """The fields that must be > 0; every other number must be finite."""

    def __check_init__(self):
        # runs after a subclass's own checks (equinox walks the MRO): every numeric field finite,
        # element-wise when batched, the POSITIVE ones > 0; a sub-road checked itself when built
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if not isinstance(value, AbstractRoad):
                _scalar(value, f"{type(self).__name__}.{f.name}", positive=f.name in self.POSITIVE)

    @abc.abstractmethod
    def height(self, x, z, t):
        """Road height y [m] at the world point (x, z) [m] at time t [s]."""

    @property
    def planar(self) -> bool:
        """True if the road is a plane at every instant (its normal does not depend on x, z).

        The contact solve is then exact in one Newton step (`jaxwheel.contact`),
        which keeps the compiled vector field small. Curved roads return False.
        """
        return False

    def valid(self):
        """Scalar bool, traceable: every number is finite and in range (one unbatched road).

        Concrete values are checked at construction; this is the same check for
        traced ones (one element of a batch), which the solver turns into
        `Status.invalid_parameters`.
        """
        return all_finite(self)

    def harmless(self):
        """A road of the same pytree structure on which nothing can go wrong (flat, y = 0).

        The solver integrates an invalid batch element with it for one step, so
        that no NaN arises before the element is masked.
        """
        return jax.tree_util.tree_map(jnp.zeros_like, self)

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

    offset: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Height of the plane [m]."""

    @property
    def planar(self) -> bool:
        return True

    def height(self, x, z, t):
        return jnp.zeros_like(x + z) + self.offset


class InclinedRoad(AbstractRoad):
    """A plane through the origin falling by `angle` along the horizontal direction `azimuth`.

    h = -tan(angle) (x cos(azimuth) + z sin(azimuth)): with azimuth = 0 the road
    goes down towards +x.
    """

    angle: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Slope angle [rad], |angle| < pi/2; positive: downhill along the azimuth direction."""
    azimuth: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Horizontal downhill direction, measured from +x towards +z [rad]."""
    offset: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Height at the origin [m]."""

    def __check_init__(self):
        a = _scalar(self.angle, "InclinedRoad.angle")
        if is_concrete(a) and not np.all(np.abs(np.asarray(a)) < np.pi / 2):
            raise ValueError(f"InclinedRoad.angle = {np.asarray(a).tolist()!r}: must satisfy |angle| < pi/2")

    def valid(self):
        return all_finite(self) & jnp.all(jnp.abs(self.angle) < np.pi / 2)

    @property
    def planar(self) -> bool:
        return True

    def height(self, x, z, t):
        return self.offset - jnp.tan(self.angle) * (x * jnp.cos(self.azimuth) + z * jnp.sin(self.azimuth))


class BumpRoad(AbstractRoad):
    """Sinusoidal bumps h = amplitude sin(2 pi (x cos(azimuth) + z sin(azimuth)) / wavelength + phase)."""

    amplitude: Float[ArrayLike, "*b"] = eqx.field(default=0.01, converter=_real)
    """Bump amplitude [m] (zero gives the flat road)."""
    wavelength: Float[ArrayLike, "*b"] = eqx.field(default=2.0, converter=_real)
    """Distance between crests along the azimuth direction [m]."""
    azimuth: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Direction of travel across the crests, from +x towards +z [rad]."""
    phase: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Phase of the sine at the origin [rad]."""

    POSITIVE = ("wavelength",)

    def valid(self):
        return all_finite(self) & jnp.all(self.wavelength > 0)

    def harmless(self):
        return eqx.tree_at(lambda r: r.wavelength, super().harmless(), jnp.ones_like(self.wavelength))

    def height(self, x, z, t):
        u = x * jnp.cos(self.azimuth) + z * jnp.sin(self.azimuth)
        return self.amplitude * jnp.sin(2 * jnp.pi * u / self.wavelength + self.phase)


class OscillatingRoad(AbstractRoad):
    """A flat road moving vertically, h = offset + amplitude sin(2 pi frequency t + phase) (a shaker rig)."""

    amplitude: Float[ArrayLike, "*b"] = eqx.field(default=0.01, converter=_real)
    """Vertical amplitude [m]."""
    frequency: Float[ArrayLike, "*b"] = eqx.field(default=1.0, converter=_real)
    """Oscillation frequency [Hz]."""
    phase: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Phase at t = 0 [rad]."""
    offset: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """Mean height [m]."""

    @property
    def planar(self) -> bool:
        return True

    def height(self, x, z, t):
        return (
            jnp.zeros_like(x + z) + self.offset + self.amplitude * jnp.sin(2 * jnp.pi * self.frequency * t + self.phase)
        )


class SplitMuRoad(AbstractRoad):
    """A base road whose friction differs on either side of the line z = boundary (split-mu braking).

    mu_factor is `factor_low` where z < boundary and `factor_high` where z >= boundary.
    """

    base: AbstractRoad = eqx.field(default_factory=FlatRoad)
    """The road's geometry."""
    factor_low: Float[ArrayLike, "*b"] = eqx.field(default=1.0, converter=_real)
    """Factor on mu_A, mu_S where z < boundary [-], >= 0."""
    factor_high: Float[ArrayLike, "*b"] = eqx.field(default=0.3, converter=_real)
    """Factor on mu_A, mu_S where z >= boundary [-], >= 0."""
    boundary: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """z of the dividing line [m]."""

    def __check_init__(self):
        if not isinstance(self.base, AbstractRoad):
            raise ValueError(f"SplitMuRoad.base must be a road, got {type(self.base).__name__}")
        for name in ("factor_low", "factor_high"):
            v = _scalar(getattr(self, name), f"SplitMuRoad.{name}")
            if is_concrete(v) and not np.all(np.asarray(v) >= 0):
                raise ValueError(f"SplitMuRoad.{name} = {np.asarray(v).tolist()!r}: must be >= 0")

    def valid(self):
        return self.base.valid() & all_finite(self) & jnp.all(self.factor_low >= 0) & jnp.all(self.factor_high >= 0)

    def harmless(self):
        return eqx.tree_at(lambda r: r.base, super().harmless(), self.base.harmless())

    @property
    def planar(self) -> bool:
        return self.base.planar

    def height(self, x, z, t):
        return self.base.height(x, z, t)

    def mu_factor(self, x, z):
        return jnp.where(z < self.boundary, self.factor_low, self.factor_high) + jnp.zeros_like(x)


def _catmull_rom(u, n):
    """Cell index i (..., int) of the fractional grid index u of n >= 2 nodes, and the Catmull-Rom
    weights (..., 4) of nodes i-1 .. i+2 and their derivatives d/du.

    The cubic through p[i-1..i+2] with slopes (p[i+1] - p[i-1])/2 at the nodes:
    it interpolates and is C1, so the road's normal is continuous (its curvature
    jumps at grid lines). Outside the grid u is clamped: the road continues at its
    edge height. The weights are plain polynomials of the cell coordinate, so
    derivatives of every order stay small programs.
    """
    # (where, not clip: clip's derivative is 1/2 at the bounds, i.e. at every node)
    inside = (u >= 0) & (u <= n - 1)
    u = jnp.where(u < 0, 0.0, jnp.where(u > n - 1, n - 1.0, u))
    i = jnp.clip(jnp.floor(u), 0, n - 2)
    t = u - i
    t2, t3 = t * t, t * t * t
    w = jnp.stack(
        [(-t + 2 * t2 - t3) / 2, (2 - 5 * t2 + 3 * t3) / 2, (t + 4 * t2 - 3 * t3) / 2, (t3 - t2) / 2], axis=-1
    )
    dw = jnp.stack(
        [(-1 + 4 * t - 3 * t2) / 2, (-10 * t + 9 * t2) / 2, (1 + 8 * t - 9 * t2) / 2, (3 * t2 - 2 * t) / 2], axis=-1
    )
    return i.astype(jnp.int32), w, jnp.where(inside[..., None], dw, 0.0)


def _fold_ghosts(block, i, n):
    """Rows of a (..., 4, k) node block at cell i: the clipped ghost rows beyond the grid's ends
    become linear extrapolations, p[-1] = 2 p[0] - p[1] and p[n] = 2 p[n-1] - p[n-2]."""
    lo = jnp.where((i == 0)[..., None], 2 * block[..., 1, :] - block[..., 2, :], block[..., 0, :])
    hi = jnp.where((i == n - 2)[..., None], 2 * block[..., 2, :] - block[..., 1, :], block[..., 3, :])
    return jnp.stack([lo, block[..., 1, :], block[..., 2, :], hi], axis=-2)


class HeightMapRoad(AbstractRoad):
    """A sampled road: heights on a regular (x, z) grid, interpolated by Catmull-Rom splines.

    heights[i, j] is the road height at (x0 + i dx, z0 + j dz). Between the nodes
    the height is the tensor-product Catmull-Rom (cubic convolution) interpolant:
    it passes through every node and is C1, so e_n_0 and e_s_0 are continuous;
    the curvature (and with it a rigid wheel's f_n) jumps at grid lines. Outside
    the grid the road keeps the height of the nearest edge point (flat beyond the
    edge in the direction away from the grid; the normal may jump there if the
    edge is sloped). Build one with `HeightMapRoad(heights, x0=..., dx=...)`,
    `HeightMapRoad.from_file` (.npy or CSV) or `HeightMapRoad.from_road`.
    """

    heights: Float[ArrayLike, "*b nx nz"] = eqx.field(converter=_real)
    """Road heights y at the grid nodes [m], shape (nx, nz), nx, nz >= 2."""
    x0: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """x of the first grid column heights[0, :] [m]."""
    z0: Float[ArrayLike, "*b"] = eqx.field(default=0.0, converter=_real)
    """z of the first grid row heights[:, 0] [m]."""
    dx: Float[ArrayLike, "*b"] = eqx.field(default=0.1, converter=_real)
    """Grid spacing along x [m], > 0."""
    dz: Float[ArrayLike, "*b"] = eqx.field(default=0.1, converter=_real)
    """Grid spacing along z [m], > 0."""

    POSITIVE = ("dx", "dz")

    def __check_init__(self):
        if is_concrete(self.heights):
            h = np.asarray(self.heights)
            if h.ndim < 2 or h.shape[-1] < 2 or h.shape[-2] < 2:
                raise ValueError(
                    f"HeightMapRoad.heights: shape {h.shape}: must be (nx, nz) with nx >= 2 and nz >= 2 "
                    "(heights[i, j] at x0 + i*dx, z0 + j*dz)"
                )
            if not np.all(np.isfinite(h)):
                bad = np.argwhere(~np.isfinite(h))[0].tolist()
                raise ValueError(f"HeightMapRoad.heights: must be finite; heights{bad} = {h[tuple(bad)]}")

    @classmethod
    def from_file(cls, path, *, x0=0.0, z0=0.0, dx=0.1, dz=0.1) -> "HeightMapRoad":
        """Read heights[i, j] from a .npy file or a CSV file (row i: x0 + i dx, column j: z0 + j dz)."""
        path = Path(path)
        try:
            if path.suffix.lower() == ".npy":
                heights = np.load(path, allow_pickle=False)
            elif path.suffix.lower() in (".csv", ".txt"):
                heights = np.loadtxt(path, delimiter=",", ndmin=2)
            else:
                raise ValueError(f"unknown file type {path.suffix!r}: use .npy or .csv")
        except OSError as e:
            raise ValueError(f"HeightMapRoad.from_file({str(path)!r}): cannot read: {e}") from None
        except ValueError as e:
            raise ValueError(f"HeightMapRoad.from_file({str(path)!r}): {e}") from None
        heights = np.asarray(heights)
        if not np.issubdtype(heights.dtype, np.number):
            raise ValueError(f"HeightMapRoad.from_file({str(path)!r}): not a numeric array ({heights.dtype})")
        try:
            return cls(heights, x0=x0, z0=z0, dx=dx, dz=dz)
        except ValueError as e:
            raise ValueError(f"HeightMapRoad.from_file({str(path)!r}): {e}") from None

    @classmethod
    def from_road(cls, road: AbstractRoad, *, x0, z0, dx, dz, nx: int, nz: int, t=0.0) -> "HeightMapRoad":
        """Sample another road's heights at time t on the grid (nx x nz nodes from (x0, z0))."""
        xs = x0 + dx * np.arange(nx)
        zs = z0 + dz * np.arange(nz)
        X, Z = np.meshgrid(xs, zs, indexing="ij")
        heights = np.asarray(road.height(jnp.asarray(X), jnp.asarray(Z), t))
        return cls(heights, x0=x0, z0=z0, dx=dx, dz=dz)

    def _local(self, x, z):
        x, z = jnp.broadcast_arrays(jnp.asarray(x, dtype=float), jnp.asarray(z, dtype=float))
        heights = jnp.asarray(self.heights)
        nx, nz = heights.shape[-2:]
        i, wx, dwx = _catmull_rom((x - self.x0) / self.dx, nx)
        j, wz, dwz = _catmull_rom((z - self.z0) / self.dz, nz)
        ix = jnp.clip(i[..., None] + jnp.arange(-1, 3), 0, nx - 1)
        jz = jnp.clip(j[..., None] + jnp.arange(-1, 3), 0, nz - 1)
        h = heights[ix[..., :, None], jz[..., None, :]]  # the 4 x 4 nodes around (x, z)
        # the ghost nodes are folded into the node values (which carry no x, z derivative),
        # not into the weights, so that derivatives never pass through the selects
        h = jnp.swapaxes(_fold_ghosts(jnp.swapaxes(_fold_ghosts(h, i, nx), -1, -2), j, nz), -1, -2)
        # elementwise products and a sum (fused), not a dot (a separate kernel per call on CPU)
        form = lambda a, b: jnp.sum(a[..., :, None] * h * b[..., None, :], axis=(-2, -1))
        return form, (wx, dwx / self.dx), (wz, dwz / self.dz)

    def height(self, x, z, t):
        form, (wx, _), (wz, _) = self._local(x, z)
        return form(wx, wz)

    def slope(self, x, z, t):
        # both derivatives from one gather (the generic slope would differentiate height twice)
        form, (wx, dwx), (wz, dwz) = self._local(x, z)
        return form(dwx, wz), form(wx, dwz)

    def valid(self):
        return all_finite(self) & jnp.all(self.dx > 0) & jnp.all(self.dz > 0)

    def harmless(self):
        zero = super().harmless()
        return eqx.tree_at(lambda r: (r.dx, r.dz), zero, (jnp.ones_like(self.dx), jnp.ones_like(self.dz)))


ROAD_TYPES = {
    "flat": FlatRoad,
    "incline": InclinedRoad,
    "bumps": BumpRoad,
    "height_map": HeightMapRoad,
    "oscillating": OscillatingRoad,
    "split_mu": SplitMuRoad,
}
"""The road types by the name a config's [road] `type` gives them (one spelling each)."""

ROAD_ALIASES = {"inclined": "incline"}
"""Older spellings still accepted (vehicle configs used to say "inclined")."""

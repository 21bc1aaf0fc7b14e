"""Fitted parameters: the constraints hold by reparametrisation, never by clipping.

The optimiser works on an unconstrained vector theta; `Parametrisation.physical`
maps it to the parameters in physical units:

    mu_A          = exp(a)                                (or mu_S / ratio when mu_S is fixed)
    mu_S          = mu_A * (lo + (hi - lo) * sigmoid(b))  (mu_S / mu_A in the user range [lo, hi])
    sAdhesion     = exp(c)                                (or sSlide * sigmoid(c) when sSlide is fixed)
    sSlide        = sAdhesion + exp(d)                    (sAdhesion < sSlide)
    vAdhesion_min = exp(e)                                (or vSlide_min * sigmoid(e) when vSlide_min is fixed)
    vSlide_min    = vAdhesion_min + exp(f)                (vAdhesion_min < vSlide_min)
    radius, c_z, d_z, m, I_axis, I_long = exp(.)          (positivity)

so every iterate of every optimiser is a valid wheel. A parameter that is not
fitted keeps the value of the base wheel, and the constraints are taken
relative to it.
"""

import dataclasses
import functools

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..wheel import SlippingWheel

JOINT_PARAMETERS = ("mu_A", "mu_S", "sAdhesion", "sSlide", "vAdhesion_min", "vSlide_min", "radius", "c_z", "d_z")
BODY_PARAMETERS = ("m", "I_axis", "I_long")
FITTABLE = JOINT_PARAMETERS + BODY_PARAMETERS
"""Parameters that can be fitted, in the order they are reported."""

_PAIRS = (("sAdhesion", "sSlide"), ("vAdhesion_min", "vSlide_min"))


def base_values(wheel: SlippingWheel) -> dict[str, float]:
    """The fittable parameters of an unbatched wheel, as floats."""
    out = {k: float(np.asarray(getattr(wheel.joint, k))) for k in JOINT_PARAMETERS}
    out.update({k: float(np.asarray(getattr(wheel.body, k))) for k in BODY_PARAMETERS})
    return out


@dataclasses.dataclass(frozen=True)
class Parametrisation:
    """Map between the unconstrained theta and the fitted physical parameters.

    **Arguments:**

    - `names`: the fitted parameters (any subset of `FITTABLE`), in the order of theta.
    - `fixed`: values of every fittable parameter (the base wheel's); used for
      the ones not fitted, and for the constraints that involve them.
    - `mu_S_ratio`: (lo, hi), the allowed range of mu_S / mu_A, 0 <= lo < hi.
    """

    names: tuple[str, ...]
    fixed: dict
    mu_S_ratio: tuple[float, float] = (0.2, 1.0)

    def __post_init__(self):
        # hashable (a static field of jitted problems): the fixed values become sorted pairs
        object.__setattr__(self, "names", tuple(self.names))
        object.__setattr__(self, "mu_S_ratio", tuple(float(x) for x in self.mu_S_ratio))
        items = self.fixed.items() if isinstance(self.fixed, dict) else self.fixed
        object.__setattr__(self, "fixed", tuple(sorted((k, float(v)) for k, v in items)))
        unknown = [n for n in self.names if n not in FITTABLE]
        if unknown:
            raise ValueError(f"cannot fit {unknown}: fittable parameters are {', '.join(FITTABLE)}")
        if len(set(self.names)) != len(self.names) or not self.names:
            raise ValueError(f"parameters = {list(self.names)}: give each fitted parameter once, at least one")
        lo, hi = self.mu_S_ratio
        if not (0.0 <= lo < hi):
            raise ValueError(f"mu_S_ratio = {list(self.mu_S_ratio)}: need 0 <= lo < hi")

    @property
    def fixed_values(self) -> dict:
        return dict(self.fixed)

    @property
    def size(self) -> int:
        return len(self.names)

    def physical(self, theta) -> dict:
        """{name: value} of the fitted parameters (traceable; theta has shape (size,))."""
        u = {n: theta[i] for i, n in enumerate(self.names)}
        lo, hi = self.mu_S_ratio
        p = {}
        fit = lambda n: n in u
        val = lambda n: p[n] if n in p else self.fixed_values[n]
        if fit("mu_A"):
            if fit("mu_S"):
                p["mu_A"] = jnp.exp(u["mu_A"])
            else:
                p["mu_A"] = self.fixed_values["mu_S"] / (lo + (hi - lo) * jax.nn.sigmoid(u["mu_A"]))
        if fit("mu_S"):
            p["mu_S"] = val("mu_A") * (lo + (hi - lo) * jax.nn.sigmoid(u["mu_S"]))
        for small, large in _PAIRS:
            if fit(small):
                p[small] = jnp.exp(u[small]) if fit(large) else self.fixed_values[large] * jax.nn.sigmoid(u[small])
            if fit(large):
                p[large] = val(small) + jnp.exp(u[large])
        for n in ("radius", "c_z", "d_z") + BODY_PARAMETERS:
            if fit(n):
                p[n] = jnp.exp(u[n])
        return {n: p[n] for n in self.names}

    def physical_vector(self, theta):
        p = self.physical(theta)
        return jnp.stack([p[n] for n in self.names])

    def physical_many(self, thetas) -> np.ndarray:
        """Physical values (n, size) of many theta (n, size), compiled (one small program per
        parametrisation and shape, instead of dozens of eager operations)."""
        return np.asarray(_physical_many(self, jnp.asarray(thetas, dtype=float)))

    def physical_jacobian(self, theta) -> np.ndarray:
        """d physical / d theta (size, size) at theta, compiled."""
        return np.asarray(_physical_jacobian(self, jnp.asarray(theta, dtype=float)))

    def unconstrained(self, values: dict) -> np.ndarray:
        """theta from physical values of the fitted parameters (ValueError when they break a constraint)."""
        lo, hi = self.mu_S_ratio
        v = {n: float(values[n]) for n in self.names}
        full = {**self.fixed_values, **v}
        where = lambda n: n in v

        def logit(x, n):
            if not 0.0 < x < 1.0:
                raise ValueError(f"{n} = {v[n]:.6g} breaks a constraint (see jaxwheel.identify.params)")
            return float(np.log(x) - np.log1p(-x))

        def log(x, n):
            if not x > 0:
                raise ValueError(f"{n} = {v[n]:.6g} breaks a constraint: must be > 0"
                                 + (" (and above its lower partner)" if n in ("sSlide", "vSlide_min") else ""))
            return float(np.log(x))

        t = {}
        if where("mu_A"):
            t["mu_A"] = log(v["mu_A"], "mu_A") if where("mu_S") else logit(
                (full["mu_S"] / v["mu_A"] - lo) / (hi - lo), "mu_A")
        if where("mu_S"):
            t["mu_S"] = logit((v["mu_S"] / full["mu_A"] - lo) / (hi - lo), "mu_S")
        for small, large in _PAIRS:
            if where(small):
                t[small] = log(v[small], small) if where(large) else logit(v[small] / full[large], small)
            if where(large):
                t[large] = log(v[large] - full[small], large)
        for n in ("radius", "c_z", "d_z") + BODY_PARAMETERS:
            if where(n):
                t[n] = log(v[n], n)
        return np.array([t[n] for n in self.names])

    def feasible(self, values: dict) -> bool:
        try:
            self.unconstrained(values)
        except ValueError:
            return False
        return True

    def constraint_violation(self, values: dict) -> float:
        """max(0, worst violation) of every constraint for physical values (for tests and checks)."""
        lo, hi = self.mu_S_ratio
        f = {**self.fixed_values, **{k: np.asarray(v, float) for k, v in values.items()}}
        checks = [-f[n] for n in FITTABLE if n in values]
        checks += [f["sAdhesion"] - f["sSlide"], f["vAdhesion_min"] - f["vSlide_min"]]
        if "mu_S" in values or "mu_A" in values:
            checks += [lo * f["mu_A"] - f["mu_S"], f["mu_S"] - hi * f["mu_A"]]
        return float(max(0.0, max(np.max(c) for c in checks)))

    def sample_starts(self, centre: dict, bounds: dict, n: int, seed: int) -> np.ndarray:
        """n feasible starts (n, size): log-uniform in `bounds` {name: (lo, hi)}, or within
        a factor 1.5 of `centre` for parameters without bounds; the first start is `centre`
        when it is feasible. Infeasible draws (e.g. sSlide below sAdhesion) are redrawn."""
        rng = np.random.default_rng(seed)
        out = []
        if self.feasible(centre):
            out.append(self.unconstrained(centre))
        tries = 0
        while len(out) < n:
            tries += 1
            if tries > 1000 * n:
                raise ValueError(f"could not draw {n} feasible starts within the bounds {bounds}")
            draw = {}
            for k in self.names:
                lo, hi = bounds.get(k, (centre[k] / 1.5, centre[k] * 1.5))
                draw[k] = float(np.exp(rng.uniform(np.log(lo), np.log(hi))))
            if self.feasible(draw):
                out.append(self.unconstrained(draw))
        return np.stack(out[:n])


@functools.partial(jax.jit, static_argnums=0)
def _physical_many(param, thetas):
    return jax.vmap(param.physical_vector)(thetas)


@functools.partial(jax.jit, static_argnums=0)
def _physical_jacobian(param, theta):
    return jax.jacfwd(param.physical_vector)(theta)


def apply(wheel: SlippingWheel, values: dict) -> SlippingWheel:
    """The wheel with the named parameters replaced (traced values pass through)."""
    names = list(values)
    where = lambda w: tuple(getattr(w.joint if n in JOINT_PARAMETERS else w.body, n) for n in names)
    return eqx.tree_at(where, wheel, tuple(jnp.asarray(values[n], dtype=float) for n in names))

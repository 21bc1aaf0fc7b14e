"""Fitted parameters: every iterate stays in the feasible set by reparametrisation.

The feasible set is a box [lo, hi] per fitted parameter (`[fit.bounds]`, or
`DEFAULT_BOUNDS`) intersected with the constraints between parameters:

    mu_S_ratio[0] * mu_A <= mu_S <= mu_S_ratio[1] * mu_A
    sAdhesion * (1 + GAP) <= sSlide,   vAdhesion_min * (1 + GAP) <= vSlide_min

The optimiser works on an unconstrained vector theta. Parameter k lies in an
interval [L_k, U_k]: its box, narrowed by the constraint against its partner
(a fixed partner's value, or the partner fitted before it: mu_A before mu_S,
sAdhesion before sSlide, vAdhesion_min before vSlide_min; the partner fitted
first has its box narrowed to the values for which the second one has room).
In log space it is

    log p_k = log L_k + (log U_k - log L_k) * u_k,   u_k = (1 + sin theta_k) / 2

(MINUIT's transformation for bounded parameters). Why not exp, logit and
log-differences, as before: those saturate inside the feasible set (a flat slip
curve, mu_S -> mu_A and sSlide -> sAdhesion, sent the logit to 14 and
log(sSlide - sAdhesion) to -7, where their Jacobian columns vanish and
Levenberg-Marquardt cannot leave). The sine is periodic: its derivative vanishes
only on the box's faces, and a step of order one crosses any face back into the
box instead of creeping toward it. The unit coordinates u cover the feasible
set once, so a space-filling sample of the unit cube (`halton`) is a
space-filling sample of the feasible set (`Parametrisation.sample`).
"""

import dataclasses
import functools

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..vehicle.car import Vehicle
from ..wheel import SlippingWheel

# The single place where the fittable parameter paths are listed: when
# jaxwheel/parameters.py's registry lands, JOINT_PARAMETERS, BODY_PARAMETERS and
# DEFAULT_BOUNDS come from it here.
JOINT_PARAMETERS = ("mu_A", "mu_S", "sAdhesion", "sSlide", "vAdhesion_min", "vSlide_min", "radius", "c_z", "d_z")
BODY_PARAMETERS = ("m", "I_axis", "I_long")
FITTABLE = JOINT_PARAMETERS + BODY_PARAMETERS
"""Parameters of a wheel that can be fitted, in the order they are reported."""
TIRE_PARAMETERS = ("mu_A", "mu_S", "sAdhesion", "sSlide", "vAdhesion_min", "vSlide_min")
"""The slip law's parameters: what a vehicle fit identifies of its tires."""
AXLES = {"tire.": (0, 1, 2, 3), "front.tire.": (0, 1), "rear.tire.": (2, 3)}
"""Parameter-path prefixes of a vehicle's tires and the wheels (FL, FR, RL, RR) each one sets:
`tire.mu_A` is shared by all four tires, `front.tire.mu_A` and `rear.tire.mu_A` set one axle."""
VEHICLE_FITTABLE = tuple(a + n for a in AXLES for n in TIRE_PARAMETERS)
"""Parameters of a vehicle that can be fitted (the paths of `AXLES` and `TIRE_PARAMETERS`)."""

DEFAULT_BOUNDS = {"mu_A": (0.1, 2.0), "mu_S": (0.05, 2.0), "sAdhesion": (0.005, 0.5), "sSlide": (0.01, 1.0),
                  "vAdhesion_min": (0.005, 0.5), "vSlide_min": (0.01, 1.0)}
"""Feasible box of the slip-law parameters when `[fit.bounds]` does not give one: friction
coefficients of tires on roads (0.1 .. 2), slip thresholds as fractions of the rolling speed
and minimum threshold speeds in m/s. Other parameters: a factor `DEFAULT_FACTOR` around the
base wheel's value."""
DEFAULT_FACTOR = 2.0
GAP = 1e-3
"""sSlide >= (1 + GAP) sAdhesion (and likewise the minimum speeds): the wheel requires
sSlide > sAdhesion strictly."""
START_MARGIN = 1e-3
"""Starts are kept this far (in unit coordinates) inside the box's faces, where the
transformation's derivative vanishes."""

_PAIRS = (("mu_A", "mu_S"), ("sAdhesion", "sSlide"), ("vAdhesion_min", "vSlide_min"))


def split_path(name: str) -> tuple[str, str]:
    """'front.tire.mu_A' -> ('front.tire.', 'mu_A'); 'mu_A' -> ('', 'mu_A'). The constraints pair
    parameters of one prefix (one wheel, or one set of tires)."""
    prefix, dot, base = name.rpartition(".")
    return prefix + dot, base


def prefixes(names) -> tuple[str, ...]:
    """The distinct prefixes of parameter paths, in order."""
    return tuple(dict.fromkeys(split_path(n)[0] for n in names))


def base_values(model: SlippingWheel | Vehicle) -> dict[str, float]:
    """The fittable parameters of an unbatched wheel (`FITTABLE`) or car (`VEHICLE_FITTABLE`), as
    floats; a car's per axle from the axle's first wheel (FL, RL), shared from the front-left wheel."""
    if isinstance(model, Vehicle):
        out = {}
        for prefix, wheels in AXLES.items():
            joint = model.corners[wheels[0]].joint
            out.update({prefix + k: float(np.asarray(getattr(joint, k))) for k in TIRE_PARAMETERS})
        return out
    out = {k: float(np.asarray(getattr(model.joint, k))) for k in JOINT_PARAMETERS}
    out.update({k: float(np.asarray(getattr(model.body, k))) for k in BODY_PARAMETERS})
    return out


def halton(n: int, d: int, seed: int = 0) -> np.ndarray:
    """n points of the d-dimensional Halton sequence in [0, 1)^d (radical inverses in the first
    d primes), randomly shifted modulo 1 by `seed` (a Cranley-Patterson rotation: every seed gives
    an equally space-filling sample)."""
    primes: list[int] = []
    k = 2
    while len(primes) < d:
        if all(k % p for p in primes):
            primes.append(k)
        k += 1
    out = np.zeros((n, d))
    for j, b in enumerate(primes):
        i = np.arange(1, n + 1)
        f = 1.0 / b
        while np.any(i > 0):
            out[:, j] += f * (i % b)
            i //= b
            f /= b
    return (out + np.random.default_rng(seed).random(d)) % 1.0


def _fmt(x):
    return f"{x:.6g}"


@dataclasses.dataclass(frozen=True)
class Parametrisation:
    """Map between the unconstrained theta and the fitted physical parameters.

    **Arguments:**

    - `names`: the fitted parameters (any subset of `FITTABLE`), in the order of theta.
    - `fixed`: values of every fittable parameter (the base wheel's); used for
      the ones not fitted, and for the constraints that involve them.
    - `mu_S_ratio`: (lo, hi), the allowed range of mu_S / mu_A, 0 <= lo < hi.
    - `bounds`: {name: (lo, hi)}, 0 < lo < hi, the feasible box of fitted parameters
      (`DEFAULT_BOUNDS` or a factor `DEFAULT_FACTOR` around `fixed` for the others).
    """

    names: tuple[str, ...]
    fixed: dict
    mu_S_ratio: tuple[float, float] = (0.2, 1.0)
    bounds: dict = dataclasses.field(default_factory=dict)

    def __post_init__(self):
        # hashable (a static field of jitted problems): dicts become sorted pairs
        object.__setattr__(self, "names", tuple(self.names))
        object.__setattr__(self, "mu_S_ratio", tuple(float(x) for x in self.mu_S_ratio))
        items = self.fixed.items() if isinstance(self.fixed, dict) else self.fixed
        object.__setattr__(self, "fixed", tuple(sorted((k, float(v)) for k, v in items)))
        vehicle = any(n in VEHICLE_FITTABLE for n in self.names)
        allowed = VEHICLE_FITTABLE if vehicle else FITTABLE
        unknown = [n for n in self.names if n not in allowed]
        if unknown:
            raise ValueError(f"cannot fit {unknown}: fittable parameters are {', '.join(allowed)}")
        if len(set(self.names)) != len(self.names) or not self.names:
            raise ValueError(f"parameters = {list(self.names)}: give each fitted parameter once, at least one")
        for n in self.names:
            pre, base = split_path(n)
            if pre == "tire." and ({"front.tire." + base, "rear.tire." + base} & set(self.names)):
                raise ValueError(f"parameters: {n} (shared by all four tires) with a per-axle {base}: fit it "
                                 f"either shared ({n}) or per axle (front.{n}, rear.{n})")
        missing = [n for n in self.names if n not in dict(self.fixed)]
        if missing:
            raise ValueError(f"fixed values lack {missing}")
        lo, hi = self.mu_S_ratio
        if not (0.0 <= lo < hi):
            raise ValueError(f"mu_S_ratio = {list(self.mu_S_ratio)}: need 0 <= lo < hi")
        given = dict(self.bounds.items() if isinstance(self.bounds, dict) else self.bounds)
        for k, v in given.items():
            if k not in self.names:
                raise ValueError(f"bounds for {k!r}, which is not fitted (fitted: {', '.join(self.names)})")
            if not (len(v) == 2 and 0 < float(v[0]) < float(v[1]) and np.isfinite(float(v[1]))):
                raise ValueError(f"bounds {k} = {list(v)}: must be [lo, hi] with 0 < lo < hi")
        fixed = dict(self.fixed)
        box = {}
        for n in self.names:
            if n in given:
                box[n] = (float(given[n][0]), float(given[n][1]))
            elif split_path(n)[1] in DEFAULT_BOUNDS:
                box[n] = DEFAULT_BOUNDS[split_path(n)[1]]
            else:
                box[n] = (fixed[n] / DEFAULT_FACTOR, fixed[n] * DEFAULT_FACTOR)
        object.__setattr__(self, "bounds", tuple((n, box[n]) for n in self.names))
        self._check_room()

    # ------------------------------------------------------------------ the feasible set
    @property
    def fixed_values(self) -> dict:
        return dict(self.fixed)

    @property
    def box(self) -> dict:
        """{name: (lo, hi)} of the fitted parameters, as given or defaulted."""
        return dict(self.bounds)

    @property
    def size(self) -> int:
        return len(self.names)

    def _limits(self, n, values, xp):
        """(L, U) of parameter n given the values of the parameters before it (fitted or fixed)."""
        lo, hi = self.box[n]
        r_lo, r_hi = self.mu_S_ratio
        fit = set(self.names)
        f = self.fixed_values
        pre, base = split_path(n)
        mx, mn = (xp.maximum, xp.minimum) if xp is jnp else (max, min)
        if base == "mu_A":
            # the first of its pair: room for mu_S (fitted: its box, else its value) above r_lo mu_A, below r_hi mu_A
            s = pre + "mu_S"
            s_lo, s_hi = self.box[s] if s in fit else (f[s], f[s])
            lo = max(lo, s_lo / r_hi)
            hi = min(hi, s_hi / r_lo) if r_lo > 0 else hi
        elif base == "mu_S":
            a = values[pre + "mu_A"] if pre + "mu_A" in fit else f[pre + "mu_A"]
            lo, hi = mx(lo, r_lo * a), mn(hi, r_hi * a)
        for small, large in _PAIRS[1:]:
            small, large = pre + small, pre + large
            if n == small and large in f:
                l_hi = self.box[large][1] if large in fit else f[large]
                hi = min(hi, l_hi / (1 + GAP))
            elif n == large and small in f:
                a = values[small] if small in fit else f[small]
                lo = mx(lo, a * (1 + GAP))
        return lo, hi

    def _check_room(self):
        """The feasible set is not empty: every parameter has room whatever its partner's value."""
        fit = set(self.names)
        r_lo, r_hi = self.mu_S_ratio
        f = self.fixed_values
        for n in self.names:
            lo, hi = self.box[n]
            pre, base = split_path(n)
            if base in ("mu_A", "sAdhesion", "vAdhesion_min"):
                L, U = self._limits(n, {}, np)
                if not L < U:
                    partner = pre + dict(_PAIRS)[base]
                    what = (f"[fit.bounds] {partner} = {list(self.box[partner])}" if partner in fit
                            else f"{partner} = {_fmt(f[partner])}")
                    rule = (f"{r_lo:g} mu_A <= mu_S <= {r_hi:g} mu_A (mu_S_ratio)" if base == "mu_A"
                            else f"{n} < {partner}")
                    raise ValueError(f"bounds {n} = [{_fmt(lo)}, {_fmt(hi)}] with {what}: no value satisfies {rule}")
            elif base in ("mu_S", "sSlide", "vSlide_min") and pre + dict((b, a) for a, b in _PAIRS)[base] not in fit:
                partner = pre + dict((b, a) for a, b in _PAIRS)[base]
                L, U = self._limits(n, {}, np)
                if not L < U:
                    rule = (f"{r_lo:g} mu_A <= mu_S <= {r_hi:g} mu_A (mu_S_ratio)" if base == "mu_S"
                            else f"{partner} < {n}")
                    raise ValueError(f"bounds {n} = [{_fmt(lo)}, {_fmt(hi)}] with {partner} = {_fmt(f[partner])}: "
                                     f"no value satisfies {rule}")

    # ------------------------------------------------------------------ maps
    def physical(self, theta) -> dict:
        """{name: value} of the fitted parameters (traceable; theta has shape (size,))."""
        p: dict[str, float] = {}
        for i, n in enumerate(self.names):
            L, U = self._limits(n, p, jnp)
            u = 0.5 * (1.0 + jnp.sin(theta[i]))
            p[n] = jnp.exp(jnp.log(L) + (jnp.log(U) - jnp.log(L)) * u)
        return p

    def from_unit(self, u) -> tuple[dict, object]:
        """({name: value}, sum_k log(log U_k - log L_k)) at unit coordinates u (size,) in (0, 1)
        (traceable): the values, and the log Jacobian of u -> log p (triangular: L_k and U_k depend
        only on the parameters before k), for densities on the feasible set."""
        p: dict = {}
        log_span = 0.0
        for i, n in enumerate(self.names):
            L, U = self._limits(n, p, jnp)
            span = jnp.log(U) - jnp.log(L)
            p[n] = jnp.exp(jnp.log(L) + span * u[i])
            log_span = log_span + jnp.log(span)
        return p, log_span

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

    def unit(self, thetas) -> np.ndarray:
        """Unit coordinates u = (1 + sin theta) / 2 in [0, 1]: 0 and 1 are the faces of the feasible set."""
        return 0.5 * (1.0 + np.sin(np.asarray(thetas, float)))

    def violation(self, values: dict) -> str | None:
        """None when the physical values of the fitted parameters are feasible, else the first
        broken constraint in words (naming the parameter and its bound)."""
        v = {n: float(values[n]) for n in self.names}
        r_lo, r_hi = self.mu_S_ratio
        f = {**self.fixed_values, **v}
        for n in self.names:
            if not np.isfinite(v[n]) or v[n] <= 0:
                return f"{n} = {_fmt(v[n])} must be > 0"
            lo, hi = self.box[n]
            if not lo <= v[n] <= hi:
                return f"{n} = {_fmt(v[n])} is outside its bounds [{_fmt(lo)}, {_fmt(hi)}]"
        for pre in prefixes(self.names):
            a, s = pre + "mu_A", pre + "mu_S"
            if (a in v or s in v) and not r_lo * f[a] <= f[s] <= r_hi * f[a]:
                return (f"{s} = {_fmt(f[s])}, {a} = {_fmt(f[a])} break {r_lo:g} {a} <= {s} <= "
                        f"{r_hi:g} {a} (mu_S_ratio)")
            for small, large in _PAIRS[1:]:
                small, large = pre + small, pre + large
                if (small in v or large in v) and not f[large] >= f[small] * (1 + GAP) * (1 - 1e-12):
                    return f"{small} = {_fmt(f[small])}, {large} = {_fmt(f[large])} break {small} < {large}"
        for n in self.names:  # the narrowed box of the first of a pair (room for the second)
            L, U = self._limits(n, v, np)
            if not L * (1 - 1e-12) <= v[n] <= U * (1 + 1e-12):
                return (f"{n} = {_fmt(v[n])} is outside [{_fmt(L)}, {_fmt(U)}], the values of its bounds that "
                        f"leave its partner room within the partner's bounds")
        return None

    def unconstrained(self, values: dict, margin: float = 0.0) -> np.ndarray:
        """theta from physical values of the fitted parameters (ValueError naming the constraint when
        they break one). `margin`: unit coordinates are moved at least this far inside the faces."""
        why = self.violation(values)
        if why is not None:
            raise ValueError(f"breaks a constraint: {why}")
        v = {n: float(values[n]) for n in self.names}
        th = []
        for n in self.names:
            L, U = self._limits(n, v, np)
            u = float(np.clip((np.log(v[n]) - np.log(L)) / (np.log(U) - np.log(L)), margin, 1.0 - margin))
            th.append(float(np.arcsin(2.0 * u - 1.0)))
        return np.array(th)

    def feasible(self, values: dict) -> bool:
        return self.violation(values) is None

    def constraint_violation(self, values: dict) -> float:
        """max(0, worst violation) of the constraints between parameters and of positivity, for
        physical values (arrays allowed; for tests and checks)."""
        lo, hi = self.mu_S_ratio
        f = {**self.fixed_values, **{k: np.asarray(v, float) for k, v in values.items()}}
        checks = [-f[n] for n in values]
        for pre in prefixes(list(values) + list(self.names)):
            checks += [f[pre + "sAdhesion"] - f[pre + "sSlide"], f[pre + "vAdhesion_min"] - f[pre + "vSlide_min"]]
            if pre + "mu_S" in values or pre + "mu_A" in values:
                checks += [lo * f[pre + "mu_A"] - f[pre + "mu_S"], f[pre + "mu_S"] - hi * f[pre + "mu_A"]]
        for n in values:
            if n in self.box:
                checks += [self.box[n][0] - f[n], f[n] - self.box[n][1]]
        return float(max(0.0, max(np.max(c) for c in checks)))

    def sample(self, n: int, seed: int = 0) -> np.ndarray:
        """theta (n, size) of a space-filling sample of the feasible set: a shifted Halton sample
        of the unit coordinates (kept `START_MARGIN` inside the faces)."""
        u = np.clip(halton(n, self.size, seed), START_MARGIN, 1.0 - START_MARGIN)
        return np.arcsin(2.0 * u - 1.0)


@functools.partial(jax.jit, static_argnums=0)
def _physical_many(param, thetas):
    return jax.vmap(param.physical_vector)(thetas)


@functools.partial(jax.jit, static_argnums=0)
def _physical_jacobian(param, theta):
    return jax.jacfwd(param.physical_vector)(theta)


def apply(model: SlippingWheel | Vehicle, values: dict):
    """The wheel or car with the named parameters replaced (traced values pass through); a car's tire
    paths (`VEHICLE_FITTABLE`) set the wheels their prefix names (`AXLES`)."""
    if isinstance(model, Vehicle):
        targets = []
        for name, value in values.items():
            if name not in VEHICLE_FITTABLE:
                raise ValueError(f"cannot set {name!r} on a vehicle; fittable: {', '.join(VEHICLE_FITTABLE)}")
            prefix, base = split_path(name)
            targets += [(i, base, value) for i in AXLES[prefix]]
        if not targets:
            return model
        where = lambda c: tuple(getattr(c.corners[i].joint, k) for i, k, _ in targets)
        return eqx.tree_at(where, model, tuple(jnp.asarray(v, dtype=float) for _, _, v in targets))
    names = list(values)
    where = lambda w: tuple(getattr(w.joint if n in JOINT_PARAMETERS else w.body, n) for n in names)
    return eqx.tree_at(where, model, tuple(jnp.asarray(values[n], dtype=float) for n in names))

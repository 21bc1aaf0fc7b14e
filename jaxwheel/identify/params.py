"""Fitted parameters: every iterate stays in the feasible set by reparametrisation.

Any fittable path of the parameter registry (`jaxwheel.parameters`) can be fitted: a wheel's joint
and body fields (`mu_A`, `c_z`, `m`, ...) and its law's coefficients (`PDX1`, ...: the registry's
`tire.<field>`), and a car's tire paths (`tire.mu_A` for all four tires, `front.tire.PKY1` and
`rear.tire.PKY1` per axle; `AXLES`), and the transient slip's relaxation lengths where the tires have one
(a wheel's `sigma_kappa`, `sigma_alpha`, the registry's `tire.relaxation.sigma_kappa`; a car's
`tire.relaxation.sigma_kappa`, `front.tire.relaxation.sigma_kappa`, ...). The feasible set is a box [lo, hi] per fitted parameter
(`[fit.bounds]`, else the law's `FIT_BOUNDS`, else a factor `DEFAULT_FACTOR` around the base value:
`default_box`), within the registry's admissible range (its one-field rules: `mu_A >= 0`,
`FNOMIN > 0`, ...), intersected with the constraints the laws declare between their fields
(`AbstractSlipLaw.CONSTRAINTS`; the triple-S law's:

    mu_S_ratio[0] * mu_A <= mu_S <= mu_S_ratio[1] * mu_A
    sAdhesion * (1 + gap) <= sSlide,   vAdhesion_min * (1 + gap) <= vSlide_min ).

The optimiser works on an unconstrained vector theta. Parameter k lies in an interval [L_k, U_k]:
its box, narrowed by each constraint against its partner (a fixed partner's value, or the partner
evaluated before it: a constraint's first field comes first; the first one has its box narrowed to
the values for which the second one has room). With u_k = (1 + sin theta_k) / 2 (MINUIT's
transformation for bounded parameters) it is

    log p_k = log L_k + (log U_k - log L_k) u_k     where the box is positive (lo > 0),
        p_k =     L_k + (    U_k -     L_k) u_k     where it reaches zero or below (PKY1 < 0, PEX1).

Why not exp, logit and log-differences, as before: those saturate inside the feasible set (a flat
slip curve, mu_S -> mu_A and sSlide -> sAdhesion, sent the logit to 14 and log(sSlide - sAdhesion)
to -7, where their Jacobian columns vanish and Levenberg-Marquardt cannot leave). The sine is
periodic: its derivative vanishes only on the box's faces, and a step of order one crosses any face
back into the box instead of creeping toward it. The unit coordinates u cover the feasible set once,
so a space-filling sample of the unit cube (`halton`) is a space-filling sample of the feasible set
(`Parametrisation.sample`).
"""

import dataclasses
import functools

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .. import parameters as registry
from ..bounds import BODY_BOUNDS, JOINT_BOUNDS, Order, Ratio
from ..tire import DEFAULT as TRIPLE_S, law_class, law_name
from ..tire.transient import SlipRelaxation
from ..tire.triple_s import FIELDS as TRIPLE_S_FIELDS
from ..vehicle.car import Vehicle
from ..wheel import SlippingWheel

AXLES = {"tire.": (0, 1, 2, 3), "front.tire.": (0, 1), "rear.tire.": (2, 3)}
"""Parameter-path prefixes of a vehicle's tires and the wheels (FL, FR, RL, RR) each one sets:
`tire.mu_A` is shared by all four tires, `front.tire.mu_A` and `rear.tire.mu_A` set one axle."""
DEFAULT_FACTOR = 2.0
"""A fitted parameter without `[fit.bounds]` or a law's `FIT_BOUNDS` lies within this factor of its base
value (its sign kept), clipped to the registry's admissible range (`default_box`)."""
START_MARGIN = 1e-3
"""Starts are kept this far (in unit coordinates) inside the box's faces, where the
transformation's derivative vanishes."""


def _joint_fields() -> tuple[str, ...]:
    return tuple(p.field for p in registry.registry().values() if p.section == "joint" and p.fittable)


def _body_fields() -> tuple[str, ...]:
    return tuple(p.field for p in registry.registry().values() if p.section == "body" and p.fittable)


def _law_fields(law: str) -> tuple[str, ...]:
    """The fittable fields of a law other than the joint's own triple-S law (its registry paths tire.*)."""
    if law == TRIPLE_S:
        return ()
    return tuple(
        n
        for n in registry.numeric_fields(law_class(law))
        if registry.registry().get(f"tire.{n}") and registry.registry()[f"tire.{n}"].fittable
    )


RELAXATION = registry.RELAXATION_FITTABLE
"""The transient slip's fittable fields (`SlipRelaxation.sigma_kappa`, `sigma_alpha`): a wheel's by these
names, a car's as `tire.relaxation.sigma_kappa` (and per axle)."""


def wheel_fittable(law: str = TRIPLE_S, relaxation: bool = False) -> tuple[str, ...]:
    """A wheel's fittable parameters, in the order they are reported: the joint's fields (the triple-S
    law's among them), the body's, its law's coefficients, then (`relaxation`: a joint with transient slip)
    the relaxation lengths."""
    return _joint_fields() + _body_fields() + _law_fields(law) + (RELAXATION if relaxation else ())


def tire_fittable(law: str = TRIPLE_S) -> tuple[str, ...]:
    """The slip law's parameters of a car's tires: the triple-S fields of the joints, or the law's."""
    return tuple(n for n in TRIPLE_S_FIELDS if n != "v_small") if law == TRIPLE_S else _law_fields(law)


def vehicle_fittable(law: str = TRIPLE_S, relaxation: bool = False) -> tuple[str, ...]:
    """A car's fittable tire paths (every prefix of `AXLES` with every field of `tire_fittable`, and with
    `relaxation` the relaxation lengths `tire.relaxation.sigma_kappa`, ...)."""
    fields = tire_fittable(law) + (tuple("relaxation." + n for n in RELAXATION) if relaxation else ())
    return tuple(a + n for a in AXLES for n in fields)


def _axle_path(name: str) -> tuple[str, str]:
    """'front.tire.relaxation.sigma_kappa' -> ('front.tire.', 'relaxation.sigma_kappa'); ('', name) when no
    prefix of `AXLES` starts it."""
    for prefix in AXLES:
        if name.startswith(prefix):
            return prefix, name[len(prefix) :]
    return "", name


FITTABLE = wheel_fittable()
"""Parameters of a triple-S wheel that can be fitted, in the order they are reported."""


def split_path(name: str) -> tuple[str, str]:
    """'front.tire.mu_A' -> ('front.tire.', 'mu_A'); 'mu_A' -> ('', 'mu_A'). The constraints pair
    parameters of one prefix (one wheel, or one set of tires)."""
    prefix, dot, base = name.rpartition(".")
    return prefix + dot, base


def prefixes(names) -> tuple[str, ...]:
    """The distinct prefixes of parameter paths, in order."""
    return tuple(dict.fromkeys(split_path(n)[0] for n in names))


def model_law(model: SlippingWheel | Vehicle) -> str:
    """The config name of a wheel's or a car's slip law ('triple_s' for the joints' own)."""
    joint = model.corners[0].joint if isinstance(model, Vehicle) else model.joint
    return law_name(joint.law)


def canonical(name: str, vehicle: bool = False) -> str:
    """A wheel's parameter by its registry path or its field: 'joint.mu_A' and 'body.m' and 'tire.PDX1' are
    'mu_A', 'm' and 'PDX1' (the names a wheel fit reports); a car's tire paths stay as they are."""
    if vehicle:
        return name
    if name.startswith(registry.RELAXATION):
        return name.removeprefix(registry.RELAXATION)
    section, dot, field = name.partition(".")
    return field if dot and section in ("joint", "body", "tire") else name


def base_values(model: SlippingWheel | Vehicle) -> dict[str, float]:
    """The fittable parameters of an unbatched wheel (`wheel_fittable`) or car (`vehicle_fittable`), as
    floats; a car's per axle from the axle's first wheel (FL, RL), shared from the front-left wheel."""
    law = model_law(model)
    if isinstance(model, Vehicle):
        out = {}
        for prefix, wheels in AXLES.items():
            joint = model.corners[wheels[0]].joint
            src = joint if law == TRIPLE_S else joint.law
            out.update({prefix + k: float(np.asarray(getattr(src, k))) for k in tire_fittable(law)})
            if joint.relaxation is not None:
                out.update(
                    {f"{prefix}relaxation.{k}": float(np.asarray(getattr(joint.relaxation, k))) for k in RELAXATION}
                )
        return out
    out = {k: float(np.asarray(getattr(model.joint, k))) for k in _joint_fields()}
    out.update({k: float(np.asarray(getattr(model.body, k))) for k in _body_fields()})
    out.update({k: float(np.asarray(getattr(model.joint.law, k))) for k in _law_fields(law)})
    if model.joint.relaxation is not None:
        out.update({k: float(np.asarray(getattr(model.joint.relaxation, k))) for k in RELAXATION})
    return out


@functools.cache
def _rules(law: str, field: str) -> tuple:
    """The registry's one-field rules (`jaxwheel.bounds.Bound`) of a fitted field."""
    tables = []
    if field in _joint_fields():
        tables.append(JOINT_BOUNDS)
    if field in _body_fields():
        tables.append(BODY_BOUNDS)
    if field in _law_fields(law):
        tables.append(law_class(law).BOUNDS)
    if field in RELAXATION:
        tables.append(SlipRelaxation.BOUNDS)
    return tuple(b for t in tables for b in t if b.fields == (field,))


def _admissible(law: str, field: str, x: float) -> bool:
    return all(bool(b.test(np, np.float64(x))) for b in _rules(law, field))


def law_bounds(law: str) -> dict:
    """{field: (lo, hi)}: the boxes the laws declare (`FIT_BOUNDS`) for the fields of a wheel or car of `law`."""
    out = dict(law_class(TRIPLE_S).FIT_BOUNDS)
    if law != TRIPLE_S:
        out.update(law_class(law).FIT_BOUNDS)
    return out


def law_constraints(law: str) -> tuple:
    """The constraints (`Order`, `Ratio`) between the fields of a wheel or car of `law`: the joint's own
    triple-S law's (its fields are joint fields whatever the law) and the law's."""
    out = tuple(law_class(TRIPLE_S).CONSTRAINTS)
    return out if law == TRIPLE_S else out + tuple(law_class(law).CONSTRAINTS)


def default_box(law: str, field: str, value: float) -> tuple[float, float]:
    """The feasible box of a field no `[fit.bounds]` names: the law's `FIT_BOUNDS`, else the factor
    `DEFAULT_FACTOR` around its value (sign kept; [-1, 1] around 0), the face below kept in the registry's
    admissible range (a field that must be >= 0 starts at 0)."""
    box = law_bounds(law).get(field)
    if box is not None:
        return (float(box[0]), float(box[1]))
    v, f = float(value), DEFAULT_FACTOR
    lo, hi = (v / f, v * f) if v > 0 else (v * f, v / f) if v < 0 else (-1.0, 1.0)
    if not _admissible(law, field, lo):
        lo = 0.0 if _admissible(law, field, 0.0) and _admissible(law, field, hi) else lo
    return lo, hi


def _fmt(x):
    return f"{x:.6g}"


@dataclasses.dataclass(frozen=True)
class Parametrisation:
    """Map between the unconstrained theta and the fitted physical parameters.

    **Arguments:**

    - `names`: the fitted parameters (any of `base_values(model)`: `wheel_fittable(law)` or
      `vehicle_fittable(law)`), in the order of theta.
    - `fixed`: values of every fittable parameter (the base model's, `base_values`); used for the ones
      not fitted, and for the constraints that involve them.
    - `mu_S_ratio`: (lo, hi), 0 <= lo < hi: the range of the laws' `Ratio` constraints (the triple-S
      law's mu_S / mu_A; `[fit] mu_S_ratio`).
    - `bounds`: {name: (lo, hi)}, lo < hi, the feasible box of fitted parameters (default `default_box`);
      within the registry's admissible range of the field.
    - `law`: the config name of the model's slip law (`model_law`), whose bounds and constraints apply.
    """

    names: tuple[str, ...]
    fixed: dict
    mu_S_ratio: tuple[float, float] = (0.2, 1.0)
    bounds: dict = dataclasses.field(default_factory=dict)
    law: str = TRIPLE_S
    _pairs: tuple = dataclasses.field(default=(), init=False, repr=False, compare=False)
    """(constraint, first, second) of every law constraint a fitted parameter takes part in."""
    _order: tuple = dataclasses.field(default=(), init=False, repr=False, compare=False)
    """Indices of `names` in evaluation order (a constraint's second parameter after its first)."""

    def __post_init__(self):
        # hashable (a static field of jitted problems): dicts become sorted pairs
        object.__setattr__(self, "names", tuple(self.names))
        object.__setattr__(self, "mu_S_ratio", tuple(float(x) for x in self.mu_S_ratio))
        items = self.fixed.items() if isinstance(self.fixed, dict) else self.fixed
        object.__setattr__(self, "fixed", tuple(sorted((k, float(v)) for k, v in items)))
        fixed = dict(self.fixed)
        unknown = [n for n in self.names if n not in fixed]
        if unknown:
            near = [registry.suggest(n, list(fixed)) for n in unknown]
            hint = "; ".join(f"{n}: did you mean {' or '.join(x)}?" for n, x in zip(unknown, near) if x)
            raise ValueError(
                f"cannot fit {unknown}: not a fittable parameter of the model ({len(fixed)} in all, "
                f"e.g. {', '.join(list(fixed)[:8])}, ...)" + (f"; {hint}" if hint else "")
            )
        if len(set(self.names)) != len(self.names) or not self.names:
            raise ValueError(f"parameters = {list(self.names)}: give each fitted parameter once, at least one")
        for n in self.names:
            pre, base = _axle_path(n)
            if pre == "tire." and ({"front.tire." + base, "rear.tire." + base} & set(self.names)):
                raise ValueError(
                    f"parameters: {n} (shared by all four tires) with a per-axle {base}: fit it "
                    f"either shared ({n}) or per axle (front.{n}, rear.{n})"
                )
        lo, hi = self.mu_S_ratio
        if not (0.0 <= lo < hi):
            raise ValueError(f"mu_S_ratio = {list(self.mu_S_ratio)}: need 0 <= lo < hi")
        given = dict(self.bounds.items() if isinstance(self.bounds, dict) else self.bounds)
        for k, v in given.items():
            if k not in self.names:
                raise ValueError(f"bounds for {k!r}, which is not fitted (fitted: {', '.join(self.names)})")
            if not (
                len(v) == 2 and np.isfinite(float(v[0])) and np.isfinite(float(v[1])) and float(v[0]) < float(v[1])
            ):
                raise ValueError(f"bounds {k} = {list(v)}: must be [lo, hi] with lo < hi, both finite")
        box = {}
        for n in self.names:
            field = split_path(n)[1]
            box[n] = (float(given[n][0]), float(given[n][1])) if n in given else default_box(self.law, field, fixed[n])
            for face in box[n]:
                bad = [b.allowed for b in _rules(self.law, field) if not bool(b.test(np, np.float64(face)))]
                if bad:
                    what = "bounds" if n in given else "default bounds (set [fit.bounds])"
                    raise ValueError(
                        f"{what} {n} = [{_fmt(box[n][0])}, {_fmt(box[n][1])}]: {_fmt(face)} breaks "
                        f"{bad[0]} (the parameter registry's range of {field})"
                    )
        object.__setattr__(self, "bounds", tuple((n, box[n]) for n in self.names))
        pairs = []  # the constraints of the fitted parameters, per prefix: (kind, first, second)
        for pre in prefixes(self.names):
            for c in law_constraints(self.law):
                a, b = pre + c.fields[0], pre + c.fields[1]
                if (a in self.names or b in self.names) and a in fixed and b in fixed:
                    pairs.append((c, a, b))
        for c, a, b in pairs:
            for n in (a, b):
                if n in self.names and box[n][0] <= 0:
                    raise ValueError(
                        f"bounds {n} = [{_fmt(box[n][0])}, {_fmt(box[n][1])}]: the constraint between "
                        f"{a} and {b} needs a positive box"
                    )
        object.__setattr__(self, "_pairs", tuple(pairs))
        # evaluation order: a constraint's second parameter after its first
        seconds = {b for _, a, b in pairs if a in self.names}
        order = [i for i, n in enumerate(self.names) if n not in seconds]
        order += [i for i, n in enumerate(self.names) if n in seconds]
        object.__setattr__(self, "_order", tuple(order))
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

    @property
    def logarithmic(self) -> tuple[bool, ...]:
        """Per fitted parameter: True where its box is positive (log-scaled), False where it reaches zero
        or below (linear)."""
        return tuple(self.box[n][0] > 0 for n in self.names)

    def scale(self, values) -> np.ndarray:
        """A typical magnitude per fitted parameter at `values` (size,): |value| where the parameter is
        log-scaled, the larger of |value| and a tenth of its box's width where it is linear (a value
        that may cross zero)."""
        v = np.abs(np.asarray(values, float))
        width = np.array([self.box[n][1] - self.box[n][0] for n in self.names])
        return np.where(self.logarithmic, v, np.maximum(v, 0.1 * width))

    def _rule(self, c, a, b) -> str:
        if isinstance(c, Ratio):
            r_lo, r_hi = self.mu_S_ratio
            return f"{r_lo:g} {a} <= {b} <= {r_hi:g} {a} ({c.key})"
        return f"{a} < {b}"

    def _limits(self, n, values, xp):
        """(L, U) of parameter n given the values of the parameters before it (fitted or fixed)."""
        lo, hi = self.box[n]
        r_lo, r_hi = self.mu_S_ratio
        fit = set(self.names)
        f = self.fixed_values
        mx, mn = (xp.maximum, xp.minimum) if xp is jnp else (max, min)
        for c, a, b in self._pairs:
            if isinstance(c, Ratio):
                if n == a:  # room for the second (fitted: its box, else its value) within [r_lo a, r_hi a]
                    s_lo, s_hi = self.box[b] if b in fit else (f[b], f[b])
                    lo = max(lo, s_lo / r_hi)
                    hi = min(hi, s_hi / r_lo) if r_lo > 0 else hi
                elif n == b:
                    x = values[a] if a in fit else f[a]
                    lo, hi = mx(lo, r_lo * x), mn(hi, r_hi * x)
            elif isinstance(c, Order):
                if n == a:
                    hi = min(hi, (self.box[b][1] if b in fit else f[b]) / (1 + c.gap))
                elif n == b:
                    x = values[a] if a in fit else f[a]
                    lo = mx(lo, x * (1 + c.gap))
        return lo, hi

    def _check_room(self):
        """The feasible set is not empty: every parameter has room whatever its partner's value."""
        fit = set(self.names)
        f = self.fixed_values
        for c, a, b in self._pairs:
            for n, partner in ((a, b), (b, a)):
                if n not in fit or (n == b and a in fit):
                    continue  # the second of a fitted pair has room by the first one's narrowed box
                lo, hi = self.box[n]
                L, U = self._limits(n, {}, np)
                if not L < U:
                    what = (
                        f"[fit.bounds] {partner} = {list(self.box[partner])}"
                        if partner in fit
                        else f"{partner} = {_fmt(f[partner])} (fixed)"
                    )
                    raise ValueError(
                        f"bounds {n} = [{_fmt(lo)}, {_fmt(hi)}] with {what}: no value satisfies {self._rule(c, a, b)}"
                    )

    # ------------------------------------------------------------------ maps
    def _map(self, u, xp):
        """({name: value}, sum_k log |d p_k / d u_k|) at unit coordinates u."""
        p = {}
        log_jac = 0.0
        for i in self._order:
            n = self.names[i]
            L, U = self._limits(n, p, xp)
            if self.box[n][0] > 0:
                span = xp.log(U) - xp.log(L)
                p[n] = xp.exp(xp.log(L) + span * u[i])
                log_jac = log_jac + xp.log(span) + xp.log(p[n])
            else:
                p[n] = L + (U - L) * u[i]
                log_jac = log_jac + xp.log(U - L)
        return {n: p[n] for n in self.names}, log_jac

    def physical(self, theta) -> dict:
        """{name: value} of the fitted parameters (traceable; theta has shape (size,))."""
        return self._map([0.5 * (1.0 + jnp.sin(theta[i])) for i in range(self.size)], jnp)[0]

    def from_unit(self, u) -> tuple[dict, object]:
        """({name: value}, sum_k log |d p_k / d u_k|) at unit coordinates u (size,) in (0, 1) (traceable):
        the values, and the log Jacobian of u -> p (triangular: L_k and U_k depend only on the
        parameters before k), for densities on the feasible set."""
        return self._map(u, jnp)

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
        for n, log in zip(self.names, self.logarithmic):
            if not np.isfinite(v[n]) or (log and v[n] <= 0):
                return f"{n} = {_fmt(v[n])} must be > 0" if np.isfinite(v[n]) else f"{n} = {_fmt(v[n])} is not finite"
            lo, hi = self.box[n]
            if not lo <= v[n] <= hi:
                return f"{n} = {_fmt(v[n])} is outside its bounds [{_fmt(lo)}, {_fmt(hi)}]"
        for c, a, b in self._pairs:
            if isinstance(c, Ratio) and not r_lo * f[a] <= f[b] <= r_hi * f[a]:
                return f"{b} = {_fmt(f[b])}, {a} = {_fmt(f[a])} break {self._rule(c, a, b)}"
            if isinstance(c, Order) and not f[b] >= f[a] * (1 + c.gap) * (1 - 1e-12):
                return f"{a} = {_fmt(f[a])}, {b} = {_fmt(f[b])} break {self._rule(c, a, b)}"
        for n in self.names:  # the narrowed box of the first of a pair (room for the second)
            L, U = self._limits(n, v, np)
            tol = 1e-12 * max(abs(L), abs(U), 1e-300)
            if not L - tol <= v[n] <= U + tol:
                return (
                    f"{n} = {_fmt(v[n])} is outside [{_fmt(L)}, {_fmt(U)}], the values of its bounds that "
                    f"leave its partner room within the partner's bounds"
                )
        return None

    def unconstrained(self, values: dict, margin: float = 0.0) -> np.ndarray:
        """theta from physical values of the fitted parameters (ValueError naming the constraint when
        they break one). `margin`: unit coordinates are moved at least this far inside the faces."""
        why = self.violation(values)
        if why is not None:
            raise ValueError(f"breaks a constraint: {why}")
        v = {n: float(values[n]) for n in self.names}
        th = np.zeros(self.size)
        for i in self._order:
            n = self.names[i]
            L, U = self._limits(n, v, np)
            if self.box[n][0] > 0:
                u = (np.log(v[n]) - np.log(L)) / (np.log(U) - np.log(L))
            else:
                u = (v[n] - L) / (U - L)
            th[i] = float(np.arcsin(2.0 * float(np.clip(u, margin, 1.0 - margin)) - 1.0))
        return th

    def feasible(self, values: dict) -> bool:
        return self.violation(values) is None

    def constraint_violation(self, values: dict) -> float:
        """max(0, worst violation) of the constraints between parameters, of positivity (the log-scaled
        ones) and of the boxes, for physical values (arrays allowed; for tests and checks)."""
        lo, hi = self.mu_S_ratio
        f = {**self.fixed_values, **{k: np.asarray(v, float) for k, v in values.items()}}
        checks = [-f[n] for n, log in zip(self.names, self.logarithmic) if log and n in values]
        for c, a, b in self._pairs:
            if a not in values and b not in values:
                continue
            if isinstance(c, Ratio):
                checks += [lo * f[a] - f[b], f[b] - hi * f[a]]
            else:
                checks.append(f[a] - f[b])
        for n in values:
            if n in self.box:
                checks += [self.box[n][0] - f[n], f[n] - self.box[n][1]]
        return float(max(0.0, max((np.max(c) for c in checks), default=0.0)))

    def sample(self, n: int, seed: int = 0) -> np.ndarray:
        """theta (n, size) of a space-filling sample of the feasible set: a shifted Halton sample
        of the unit coordinates (kept `START_MARGIN` inside the faces)."""
        u = np.clip(halton(n, self.size, seed), START_MARGIN, 1.0 - START_MARGIN)
        return np.arcsin(2.0 * u - 1.0)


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


@functools.partial(jax.jit, static_argnums=0)
def _physical_many(param, thetas):
    return jax.vmap(param.physical_vector)(thetas)


@functools.partial(jax.jit, static_argnums=0)
def _physical_jacobian(param, theta):
    return jax.jacfwd(param.physical_vector)(theta)


def _setter(model: SlippingWheel, name: str):
    """Where a wheel's parameter lives: its joint, its body or its law."""
    if name in _joint_fields():
        return lambda w: getattr(w.joint, name)
    if name in _body_fields():
        return lambda w: getattr(w.body, name)
    if model.joint.law is not None and hasattr(model.joint.law, name):
        return lambda w: getattr(w.joint.law, name)
    if name in RELAXATION and model.joint.relaxation is not None:
        return lambda w: getattr(w.joint.relaxation, name)
    raise ValueError(f"cannot set {name!r} on the wheel: fittable are {', '.join(wheel_fittable(model_law(model)))}")


def apply(model: SlippingWheel | Vehicle, values: dict):
    """The wheel or car with the named parameters replaced (traced values pass through); a car's tire
    paths (`vehicle_fittable`) set the wheels their prefix names (`AXLES`), on the joints (triple-S) or
    their law."""
    if isinstance(model, Vehicle):
        law = model_law(model)
        relaxed = model.corners[0].joint.relaxation is not None
        targets = []
        for name, value in values.items():
            prefix, base = _axle_path(name)
            relax = base.startswith("relaxation.") and relaxed and base.removeprefix("relaxation.") in RELAXATION
            if prefix not in AXLES or not (relax or base in tire_fittable(law)):
                raise ValueError(
                    f"cannot set {name!r} on a vehicle; fittable: {', '.join(vehicle_fittable(law, relaxed))}"
                )
            targets += [(i, base, value) for i in AXLES[prefix]]
        if not targets:
            return model

        def src(c, i, k):
            joint = c.corners[i].joint
            if k.startswith("relaxation."):
                return joint.relaxation, k.removeprefix("relaxation.")
            return (joint if law == TRIPLE_S else joint.law), k

        where = lambda c: tuple(getattr(*src(c, i, k)) for i, k, _ in targets)
        return eqx.tree_at(where, model, tuple(jnp.asarray(v, dtype=float) for _, _, v in targets))
    names = list(values)
    if not names:
        return model
    getters = [_setter(model, n) for n in names]
    where = lambda w: tuple(g(w) for g in getters)
    return eqx.tree_at(where, model, tuple(jnp.asarray(values[n], dtype=float) for n in names))

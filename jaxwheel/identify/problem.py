"""Weighted least squares through the ODE solve: the residuals of one parameter set on every run.

All runs are solved together: their time grids are padded to one length (padded
samples sit a microsecond apart after the run's end and carry zero weight) and
their torques become piecewise-linear tables of one length, so one compiled,
vmapped solve serves every run, every start and every optimiser iteration.

A car's runs (`VehicleRuns`) are stacked the same way: their steering, drive and brake inputs
become piecewise-linear tables of one length, and a flat road beside a split-mu road becomes a
split-mu road with factor 1 on both sides (the same friction, bit for bit), so the runs' models
stack into one pytree; the fitted parameters are then tire paths (`params.vehicle_fittable`).
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .. import exported
from .._validation import all_finite
from ..road import FlatRoad, SplitMuRoad
from ..state import initial_state
from ..torque import ConstantTorque, PiecewiseLinearTorque
from ..vehicle.car import Vehicle
from ..vehicle.parts import stack_modules
from ..vehicle.simulate import initial_array
from ..vehicle.state import vehicle_initial_state
from ..wheel import SlippingWheel
from ..contact import slip_law
from ..tire.base import ContactSlip
from .data import Run
from .observe import observe, observe_vehicle
from .params import Parametrisation, apply
from .rig import RigTable

_FAILED = 1e6
"""Residual scale of a run whose solve failed (the step is then rejected)."""


def torque_table(tau, t_end: float, n: int):
    """A torque as a piecewise-linear table of exactly n points; extra points after t_end hold the last value."""
    if isinstance(tau, ConstantTorque):
        times, values = np.array([t_end + 1.0, t_end + 2.0]), np.full(2, float(np.asarray(tau.value)))
    elif isinstance(tau, PiecewiseLinearTorque):
        times, values = np.asarray(tau.times, float), np.asarray(tau.values, float)
    else:
        raise ValueError(f"fits take constant or piecewise-linear torques, got {type(tau).__name__}")
    extra = n - times.size
    start = max(t_end, times[-1]) + 1.0
    times = np.concatenate([times, start + np.arange(extra)])
    values = np.concatenate([values, np.full(extra, values[-1])])
    return times, values


def _table(fn, t_end: float, n: int) -> PiecewiseLinearTorque:
    # the wheel fits' padding (`torque_table`): points after t_end hold the last value
    times, values = torque_table(fn, t_end, n)
    return PiecewiseLinearTorque(times, values)


def _inputs(car: Vehicle):
    return (car.steering,) + tuple(x for c in car.corners for x in (c.drive, c.brake))


def _with_inputs(car: Vehicle, tables) -> Vehicle:
    steering, rest = tables[0], tables[1:]
    corners = tuple(
        eqx.tree_at(lambda c: (c.drive, c.brake), c, (rest[2 * i], rest[2 * i + 1])) for i, c in enumerate(car.corners)
    )
    return eqx.tree_at(lambda m: (m.steering, m.corners), car, (steering, corners))


def _common_roads(cars):
    """Flat roads become split-mu roads with factor 1 when another run is on a split-mu road."""
    split = [c.road for c in cars if isinstance(c.road, SplitMuRoad) and isinstance(c.road.base, FlatRoad)]
    if not split:
        return cars
    same = SplitMuRoad(base=FlatRoad(), boundary=0.0, factor_low=1.0, factor_high=1.0)
    return [eqx.tree_at(lambda m: m.road, c, same) if isinstance(c.road, FlatRoad) else c for c in cars]


def stable_dtmax(cars) -> float | None:
    """The step cap [s] under which a locked wheel's derivatives stay right: 1 / lambda, lambda the
    largest rate of the brake regularisation, brake / (brake_w_eps I_axis) [1/s] (None without brakes).

    A locked wheel is held by brake tanh(spin_rate / brake_w_eps): a stiff, well-damped mode (about
    1200/s for the example car). The step-size controller sees only the solution, which that mode
    keeps near equilibrium, so it grows the step to the edge of the explicit solver's stability;
    the forward-mode tangents it does not see are then not damped, and d spin_rate / d mu_A of the
    locked wheel came out as large as 6e5 where finite differences give ~0 (1.2 s of the split-mu
    braking example), which put the fits on spurious stationary points. With h lambda <= 1 the mode
    is damped in the tangents too."""
    lam = 0.0
    for car in cars:
        for c in car.corners:
            peak = float(np.max(np.abs(np.asarray(getattr(c.brake, "values", getattr(c.brake, "value", 0.0))))))
            lam = max(lam, peak / (float(np.asarray(car.brake_w_eps)) * float(np.asarray(c.wheel.I_axis))))
    return 1.0 / lam if lam > 0 else None


class VehicleRuns(eqx.Module):
    """The cars of every vehicle run, stacked (leading run axis), and their initial states."""

    models: Vehicle
    """The runs' cars (inputs and road included), every numeric leaf with a leading run axis."""
    y0: jax.Array
    """(runs, state) packed initial states (`jaxwheel.vehicle.simulate.initial_array`)."""
    dtmax: float | None = eqx.field(static=True, default=None)
    """The largest solver step [s] (`stable_dtmax`)."""

    @classmethod
    def build(cls, runs, t_ends) -> "VehicleRuns":
        """From the vehicle runs (`Run` with `vehicle` set) and the last simulated time of each."""
        cars = [r.vehicle for r in runs]
        for r, car in zip(runs, cars):
            if not isinstance(car, Vehicle):
                raise ValueError(f"run {r.name!r}: vehicle fits take a four-wheel Vehicle, got {type(car).__name__}")
            for fn in _inputs(car):
                if not isinstance(fn, (ConstantTorque, PiecewiseLinearTorque)):
                    raise ValueError(
                        f"run {r.name!r}: vehicle fits take constant or piecewise-linear steering, "
                        f"drive and brake inputs, got {type(fn).__name__}"
                    )
        n = max([2] + [np.size(getattr(fn, "times", np.zeros(2))) for c in cars for fn in _inputs(c)])
        cars = [_with_inputs(c, [_table(fn, float(t), n) for fn in _inputs(c)]) for c, t in zip(cars, t_ends)]
        cars = _common_roads(cars)
        # the equilibrium of the car as configured (the tables hold its inputs' values at t0)
        for r, c in zip(runs, cars):  # the solves check only the fitted values (`predict`): the rest here
            try:
                c.check()
            except ValueError as e:
                raise ValueError(f"run {r.name!r}: {e}") from None
        y0 = [initial_array(c, vehicle_initial_state(r.vehicle, **r.initial)) for c, r in zip(cars, runs)]
        try:
            models = stack_modules(cars)
        except ValueError as e:
            names = ", ".join(repr(r.name) for r in runs)
            raise ValueError(
                f"runs {names}: their cars must have the same structure to be fitted together (the same "
                f"road type, tire switches and input kinds): {e}"
            ) from None
        return cls(models, jnp.stack(y0), stable_dtmax(cars))

    def predict(self, values: dict, ts, signals: tuple, *, rtol, atol, max_steps, mode: str):
        """(signals (runs, len(signals), samples), ok (runs,)) with the tire parameters `values`."""

        # The cars were checked concretely when the runs were built (`build`) and the fitted values stay
        # in their box (the parametrisation), so the solve's traced checks are the fitted values'
        # finiteness alone: the checks of every parameter of four Magic Formula tires took the compile of
        # the fit's tangent program past 7 GB (docs/performance.md, 2026-12-22, third session).
        checked = all_finite(values)

        def one(car, y0, t):
            return observe_vehicle(
                apply(car, values),
                y0,
                t,
                signals,
                rtol=rtol,
                atol=atol,
                max_steps=max_steps,
                mode=mode,
                dtmax=self.dtmax,
                checked=checked,
            )

        return jax.vmap(one)(self.models, self.y0, ts)


class Problem(eqx.Module):
    """The weighted least-squares problem of fitting `param` to time-series `runs` and
    steady-state slip-curve tables (`curves`), jointly.

    Build it with `Problem.build`. Its arrays (data, weights, initial states,
    torques, operating points, base wheel) are pytree leaves, its structure (signals,
    parameter names, solver settings) static fields, so problems of the same shapes share
    compiled code: refitting other data or other noise does not recompile.

    Residual vector: sqrt(w_s) * (model - data) for every run, signal and sample, then for
    every slip-curve row and measured column; zero where the data are missing (NaN) or
    padded. Loss: 0.5 * sum of squares.
    """

    wheel: SlippingWheel | None
    """Base wheel: fixed parameters (and the values of the unfitted ones); None for vehicle runs."""
    ts: jax.Array
    """(runs, samples) simulation times (initial time first, padding after the end)."""
    meas: jax.Array
    """(runs, signals, samples) measured values (0 where missing)."""
    sqrtw: jax.Array
    """(runs, signals, samples) square-root weights (0 where missing or padded)."""
    state0: object
    """Initial `WheelState` per run (leading run axis); None without runs."""
    tau: PiecewiseLinearTorque | None
    """Torque table per run (leading run axis); None without runs."""
    curve_v: jax.Array
    """(K,) longitudinal slip velocity v_slip_long of every steady-state entry (row x measured column) [m/s]."""
    curve_vlat: jax.Array
    """(K,) lateral slip velocity v_slip_lat [m/s] (0 for a slip curve)."""
    curve_w: jax.Array
    """(K,) rolling rate [rad/s] of a slip-curve entry: its rolling speed is |radius w| (radius as fitted); 0 for
    a rig entry."""
    curve_vroll: jax.Array
    """(K,) rolling speed [m/s] of a rig entry (0 for a slip-curve entry)."""
    curve_vx: jax.Array
    """(K,) wheel-centre speed along the heading, v_long [m/s]."""
    curve_fn: jax.Array
    """(K,) normal force of every entry [N]."""
    curve_camber: jax.Array
    """(K,) inclination angle [rad]."""
    curve_lat: jax.Array
    """(K,) 1 where the entry measures the lateral force, 0 the longitudinal one."""
    curve_scale: jax.Array
    """(K,) the measured value per simulator force (`Trajectory.f_long`, f_lat): 1 for a slip curve's f_long,
    1 / f_n for its mu, -1 for a rig table's forces on the tire (TYDEX Fx, Fy)."""
    curve_meas: jax.Array
    """(K,) measured values (0 where missing)."""
    curve_sqrtw: jax.Array
    """(K,) square-root weights (0 where missing)."""
    param: Parametrisation = eqx.field(static=True)
    signals: tuple = eqx.field(static=True)
    rtol: float = eqx.field(static=True)
    atol: float = eqx.field(static=True)
    max_steps: int = eqx.field(static=True)
    vehicle: VehicleRuns | None = None
    """The runs' cars when the runs are vehicle runs (`Run.vehicle`): the fitted parameters are then
    tire paths (`params.vehicle_fittable`) and the signals `signals.VEHICLE_SIGNALS`."""
    curve_mz: jax.Array | None = None
    """(K,) 1 where a rig entry measures the aligning moment Mz (the law's `moments`), 0 elsewhere; None when
    no entry does (the program then has no moments in it)."""
    curve_pressure: jax.Array | None = None
    """(K,) each entry's inflation pressure [Pa] (NaN: the law's INFLPRES); None when no rig table gives one."""

    @classmethod
    def build(
        cls,
        wheel: SlippingWheel,
        runs: list[Run],
        param: Parametrisation,
        *,
        curves=(),
        rtol: float = 1e-8,
        atol: float = 1e-8,
        max_steps: int = 65536,
    ) -> "Problem":
        """**Arguments:** the base `wheel`, the time-series `runs` and the steady-state tables `curves`
        (slip curves, `jaxwheel.identify.curves.SlipCurve`, and rig tables, `jaxwheel.identify.rig.RigTable`,
        of any slip law) fitted jointly with one parameter set,
        the `Parametrisation` of the fitted parameters, and ODE solver settings. Vehicle runs
        (`Run.vehicle` set; `wheel` None, no curves) fit a car's tires."""
        runs, curves = list(runs), list(curves)
        if not runs and not curves:
            raise ValueError("no runs to fit")
        cars = [r.vehicle is not None for r in runs]
        if any(cars) and (not all(cars) or curves):
            raise ValueError("a fit takes either vehicle runs only or wheel runs and slip curves, not both")
        signals = tuple(dict.fromkeys(s for r in runs for s in r.signals))
        grids = []
        for r in runs:
            t = r.sample_times()
            grids.append(np.concatenate([[r.t_initial], t[t > r.t_initial]]))
        L = max([g.size for g in grids] or [2])
        nR, nS = len(runs), len(signals)
        ts = np.empty((nR, L))
        meas = np.zeros((nR, nS, L))
        sqrtw = np.zeros((nR, nS, L))
        count = 0
        for i, (r, g) in enumerate(zip(runs, grids)):
            ts[i, : g.size] = g
            ts[i, g.size :] = g[-1] + 1e-6 * np.arange(1, L - g.size + 1)
            idx = np.searchsorted(g, r.sample_times())
            for j, s in enumerate(signals):
                if s not in r.signals:
                    continue
                v = r.values(s)
                ok = np.isfinite(v)
                meas[i, j, idx[ok]] = v[ok]
                sqrtw[i, j, idx[ok]] = np.sqrt(r.weight(s))
                count += int(ok.sum())
        cols: dict[str, list] = {
            k: []
            for k in (
                "v",
                "vlat",
                "w",
                "vroll",
                "vx",
                "fn",
                "camber",
                "lat",
                "mz",
                "pressure",
                "scale",
                "meas",
                "sqrtw",
            )
        }
        law = None if wheel is None else wheel.joint.law
        rig_tables = [c for c in curves if isinstance(c, RigTable)]
        if any("Mz" in c.signals for c in rig_tables) and not hasattr(law, "moments"):
            raise ValueError(
                f"a rig table measures Mz, and the slip law ({type(law).__name__}) gives no aligning moment; "
                "fit the Magic Formula (law = 'magic_formula')"
            )
        if any(c.pressure is not None for c in rig_tables) and not getattr(law, "mf61", False):
            raise ValueError(
                "a rig table has a pressure column, and the slip law has no pressure terms: the Magic Formula "
                "of MF 6.1/6.2 (FITTYP = 61 or 62) has them"
            )
        radius = float(np.asarray(wheel.joint.radius)) if wheel is not None else 1.0
        for c in curves:
            if isinstance(c, RigTable):
                kin = c.kinematics()
                row = {
                    "v": kin["v_slip_long"],
                    "vlat": kin["v_slip_lat"],
                    "w": np.zeros(kin["f_n"].size),
                    "vroll": kin["v_roll"],
                    "vx": kin["v_long"],
                    "fn": kin["f_n"],
                    "camber": kin["camber"],
                    "pressure": np.full(kin["f_n"].size, np.nan) if c.pressure is None else np.asarray(c.pressure),
                }
            else:
                v, w = np.asarray(c.v_slip_long, float), np.asarray(c.w_roll, float)
                zero = np.zeros(v.size)
                row = {
                    "v": v,
                    "vlat": zero,
                    "w": w,
                    "vroll": zero,
                    "vx": np.abs(radius * w) + v,
                    "fn": np.asarray(c.f_n, float),
                    "camber": zero,
                    "pressure": np.full(v.size, np.nan),
                }
            for s in c.signals:
                v = np.asarray(c.values[s], float)
                ok = np.isfinite(v)
                for k, x in row.items():
                    cols[k].append(x)
                cols["lat"].append(np.full(v.size, 1.0 if s == "f_lat" else 0.0))
                cols["mz"].append(np.full(v.size, 1.0 if s == "Mz" else 0.0))
                # the measured value per model value: a rig's forces are on the tire (-1), its Mz the law's (1)
                cols["scale"].append(
                    (np.ones(v.size) if s == "Mz" else -np.ones(v.size))
                    if isinstance(c, RigTable)
                    else 1.0 / row["fn"]
                    if s == "mu"
                    else np.ones(v.size)
                )
                cols["meas"].append(np.where(ok, v, 0.0))
                cols["sqrtw"].append(np.where(ok, np.sqrt(c.weight(s)), 0.0))
                count += int(ok.sum())
        if count <= param.size:
            raise ValueError(f"{count} measured samples for {param.size} parameters: not enough data")
        flat = lambda parts: jnp.asarray(np.concatenate(parts) if parts else np.zeros(0))
        vehicle = None
        if runs and all(cars):
            tau = state0 = None
            vehicle = VehicleRuns.build(runs, [float(g[-1]) for g in grids])
        elif runs:
            M = max(np.size(getattr(r.tau, "times", np.zeros(2))) for r in runs)
            tabs = [torque_table(r.tau, float(g[-1]), max(M, 2)) for r, g in zip(runs, grids)]
            tau = PiecewiseLinearTorque(np.stack([a for a, _ in tabs]), np.stack([b for _, b in tabs]))
            states = [initial_state(wheel, **r.initial) for r in runs]
            state0 = jax.tree_util.tree_map(lambda *a: np.stack([np.asarray(x) for x in a]), *states)
        else:
            tau = state0 = None
        c = {k: flat(v) for k, v in cols.items()}
        return cls(
            wheel,
            jnp.asarray(ts),
            jnp.asarray(meas),
            jnp.asarray(sqrtw),
            state0,
            tau,
            c["v"],
            c["vlat"],
            c["w"],
            c["vroll"],
            c["vx"],
            c["fn"],
            c["camber"],
            c["lat"],
            c["scale"],
            c["meas"],
            c["sqrtw"],
            param,
            signals,
            float(rtol),
            float(atol),
            int(max_steps),
            vehicle,
            c["mz"] if any("Mz" in t.signals for t in rig_tables) else None,
            c["pressure"] if any(t.pressure is not None for t in rig_tables) else None,
        )

    @property
    def n_residuals(self) -> int:
        """Measured samples in the loss (nonzero weights) of one data set. Not a field: problems
        that differ only in their data, or in which samples are missing, share compiled code."""
        w, c = np.asarray(self.sqrtw), np.asarray(self.curve_sqrtw)
        return int(np.count_nonzero(w[0] if w.ndim == 4 else w) + np.count_nonzero(c[0] if c.ndim == 2 else c))

    @property
    def n_runs(self) -> int:
        return int(self.ts.shape[0])

    def wheel_at(self, theta) -> SlippingWheel:
        return apply(self.wheel, self.param.physical(theta))

    def predict(self, theta, mode: str = "reverse"):
        """(model signals (runs, signals, samples), ok (runs,)) of the time-series runs."""
        if self.n_runs == 0:
            return jnp.zeros(self.meas.shape), jnp.ones(0, bool)
        if self.vehicle is not None:
            return self.vehicle.predict(
                self.param.physical(theta),
                self.ts,
                self.signals,
                rtol=self.rtol,
                atol=self.atol,
                max_steps=self.max_steps,
                mode=mode,
            )
        wheel = self.wheel_at(theta)

        def one(state0, ts, times, values):
            w = eqx.tree_at(lambda w: w.tau, wheel, PiecewiseLinearTorque(times, values))
            return observe(
                w, state0, ts, self.signals, rtol=self.rtol, atol=self.atol, max_steps=self.max_steps, mode=mode
            )

        assert self.tau is not None  # wheel runs have their torque tables
        return jax.vmap(one)(self.state0, self.ts, self.tau.times, self.tau.values)

    def predict_curves(self, theta):
        """(K,) model values of the steady-state entries (slip curves' f_long or mu, rig tables' Fx or Fy):
        the wheel's slip law (`AbstractSlipLaw.response`) at each entry's contact kinematics."""
        joint = self.wheel_at(theta).joint
        slip = ContactSlip(
            self.curve_v,
            self.curve_vlat,
            jnp.abs(joint.radius * self.curve_w) + self.curve_vroll,
            self.curve_vx,
            self.curve_fn,
            self.curve_camber,
            jnp.ones_like(self.curve_fn),
        )
        law = slip_law(joint)
        if self.curve_pressure is not None:  # each rig row at its own inflation pressure
            p = self.curve_pressure
            law = eqx.tree_at(lambda m: m.INFLPRES, law, jnp.where(jnp.isfinite(p), p, law.INFLPRES))
        r = law.response(slip)
        f = self.curve_fn * r.mu * jnp.where(self.curve_lat > 0, r.lat, r.long) / r.norm
        if self.curve_mz is not None:  # the law's aligning moment where the entry measures Mz
            f = jnp.where(self.curve_mz > 0, law.moments(slip).Mz, f)
        return self.curve_scale * f

    def residuals(self, theta, mode: str = "reverse"):
        parts = []
        if self.n_runs:
            pred, ok = self.predict(theta, mode)
            r = self.sqrtw * (pred - self.meas)
            r = jnp.where(ok[:, None, None], r, _FAILED * self.sqrtw)
            parts.append(r.reshape(-1))
        if self.curve_v.size:
            parts.append(self.curve_sqrtw * (self.predict_curves(theta) - self.curve_meas))
        return jnp.concatenate(parts)

    def loss(self, theta, mode: str = "reverse"):
        r = self.residuals(theta, mode)
        return 0.5 * jnp.sum(r * r)


@eqx.filter_jit
def residuals(problem: Problem, theta):
    """Jitted residual vector (reverse-mode differentiable solve)."""
    return problem.residuals(theta, "reverse")


@eqx.filter_jit
def predict(problem: Problem, theta):
    return problem.predict(theta, "reverse")


@eqx.filter_jit
def jacobian(problem: Problem, theta):
    """Jitted forward-mode Jacobian d residuals / d theta, (N, P)."""
    return jax.jacfwd(lambda th: problem.residuals(th, "forward"))(theta)


@eqx.filter_jit
def loss_and_grad(problem: Problem, theta):
    """Jitted loss and its reverse-mode gradient."""
    return jax.value_and_grad(lambda th: problem.loss(th, "reverse"))(theta)


# ---------------------------------------------------------------------- batched evaluations
# Every start in lockstep, vmapped: the optimisers call these from Python. The data enter
# with one copy per start (`per_start`), so one compiled function serves many starts on
# one data set (`fit`) and one start on each of many data sets (`fit_datasets`) alike:
# each is compiled once per problem shape and number of starts, whatever the optimiser.


_DATA = lambda q: (q.meas, q.sqrtw, q.curve_meas, q.curve_sqrtw)
"""The data leaves of a problem: what `stack_data` stacks and `per_start` tiles."""


def stack_data(problems: list[Problem]) -> Problem:
    """One problem whose data (measurements and weights) carry a leading axis, one entry per
    problem: the problems must differ in their data only (same runs, signals, grids, wheel)."""
    first = problems[0]
    # everything but the data: array leaves and structure (static fields: signals, parameters, solver)
    rest = lambda p: jax.tree_util.tree_flatten(eqx.tree_at(_DATA, p, (0.0,) * 4))
    leaves0, tree0 = rest(first)
    for k, p in enumerate(problems[1:], 1):
        leaves, tree = rest(p)
        if (
            tree != tree0
            or any(a.shape != b.shape for a, b in zip(_DATA(p), _DATA(first)))
            or not all(np.array_equal(np.asarray(a), np.asarray(b)) for a, b in zip(leaves, leaves0))
        ):
            raise ValueError(
                f"stack_data: problem {k} differs from problem 0 in more than its data (measurements and weights)"
            )
    return eqx.tree_at(_DATA, first, tuple(jnp.stack(d) for d in zip(*(_DATA(p) for p in problems))))


def windowed(problem: Problem, fraction: float) -> Problem:
    """The problem on the first `fraction` (0, 1] of every run's time span: the later samples get zero
    weight and their times are moved to a microsecond apart after the last one kept, so the solve ends
    there. The same shapes: the same compiled program serves every window (`fit`'s continuation)."""
    if not 0 < fraction <= 1:
        raise ValueError(f"window fraction = {fraction!r}: must be in (0, 1]")
    if fraction == 1 or problem.n_runs == 0 or problem.vehicle is not None:
        return problem
    ts, sqrtw = np.array(problem.ts), np.array(problem.sqrtw)
    for i in range(ts.shape[0]):
        real = np.flatnonzero(np.diff(ts[i]) > 2e-6)  # padded samples sit 1e-6 apart
        t_end = ts[i, real[-1] + 1] if real.size else ts[i, 0]
        cut = ts[i, 0] + fraction * (t_end - ts[i, 0])
        keep = int(np.searchsorted(ts[i], cut, side="right"))
        keep = max(keep, 2)
        ts[i, keep:] = ts[i, keep - 1] + 1e-6 * np.arange(1, ts.shape[1] - keep + 1)
        sqrtw[..., i, :, keep:] = 0.0
    return eqx.tree_at(lambda q: (q.ts, q.sqrtw), problem, (jnp.asarray(ts), jnp.asarray(sqrtw)))


def n_data_sets(problem: Problem) -> int | None:
    """The number of stacked data sets (`stack_data`, `per_start`), None for a single one."""
    return None if problem.curve_meas.ndim == 1 else int(problem.curve_meas.shape[0])


def per_start(problem: Problem, starts: int) -> Problem:
    """The problem with one copy of its data per start (unchanged when it has them already)."""
    n = n_data_sets(problem)
    if n is not None:
        if n != starts:
            raise ValueError(f"the problem holds {n} data sets, but {starts} starts were given")
        return problem
    tile = lambda a: jnp.broadcast_to(a, (starts,) + a.shape)
    return eqx.tree_at(_DATA, problem, tuple(tile(d) for d in _DATA(problem)))


def _each(problem, fn, thetas):
    def one(th, data):
        return fn(eqx.tree_at(_DATA, problem, data), th)

    return jax.vmap(one)(thetas, _DATA(problem))


def _jacfwd_residuals(pb, th):
    both = lambda t: (lambda r: (r, r))(pb.residuals(t, "forward"))
    J, r = jax.jacfwd(both, has_aux=True)(th)
    return r, J


@eqx.filter_jit
@eqx.debug.assert_max_traces(max_traces=None)
def linearise_vmapped(problem, thetas):
    """Residuals (S, N) and forward-mode Jacobian (S, N, P) of every start, all runs of all starts in
    one vmapped (lockstep) solve: the vehicle fits' program (`linearise_starts` takes it for them)."""
    return _each(problem, _jacfwd_residuals, thetas)


# ---------------------------------------------------------------------- the per-element engine
# A wheel fit's work is (start, run) elements: one solve of one run at one parameter vector with its
# forward-mode tangents. `linearise_group` solves a fixed-size group of elements one after another
# (`jax.lax.map`, each with its own step count), and `_groups` spreads the groups over one thread per
# core, so no element waits for a slower one in a batched while loop and every core is busy. Measured
# on configs/fit_example.toml (16 elements, legacy runtime): 27 ms per evaluation against 214 ms for
# the lockstep vmap of `linearise_vmapped`; jax.linearize + vmap over the 4 directions 34 ms, a
# reverse-mode Jacobian (one vjp per residual row) 2.4 s per element (docs/performance.md).


class _RunModel(eqx.Module):
    """What the solve of one element needs besides its own data: the base wheel and the settings."""

    wheel: SlippingWheel
    rtol: np.ndarray
    """The solver's relative tolerance (an array: the global phase's looser one shares the program)."""
    atol: np.ndarray
    param: Parametrisation = eqx.field(static=True)
    signals: tuple = eqx.field(static=True)
    max_steps: int = eqx.field(static=True)


def _run_model(problem: "Problem", rtol: float | None = None) -> _RunModel:
    rtol = problem.rtol if rtol is None else rtol
    atol = problem.atol * rtol / problem.rtol
    return _RunModel(
        problem.wheel,
        np.asarray(rtol, float),
        np.asarray(atol, float),
        problem.param,
        problem.signals,
        problem.max_steps,
    )


# Exported (jaxwheel.exported): a wheel fit's program, the one whose tracing costs seconds. The
# optimiser's steps stay plain jits: loaded from an exported entry, the Levenberg-Marquardt step
# (optimistix's state in its inputs) crashed XLA:CPU's legacy runtime (a segmentation fault, measured
# 2026-12-22 with jaxlib 0.6.2, not yet understood), and they trace in well under a second.
@exported.filter_jit
@eqx.debug.assert_max_traces(max_traces=None)  # counted: one trace per fit shape (tests/identify/)
def linearise_group(model: _RunModel, thetas, state0, ts, times, values, meas, sqrtw):
    """Weighted residuals (G, signals, samples) and their forward-mode Jacobian (G, signals, samples, P)
    of G elements, each a run (its initial state, times, torque table, data and weights) at its own
    parameter vector: solved one after another, each with its own steps (`jax.lax.map`)."""

    def one(args):
        th, s0, t, tt, tv, m, w = args

        def res(theta):
            wheel = eqx.tree_at(
                lambda x: x.tau, apply(model.wheel, model.param.physical(theta)), PiecewiseLinearTorque(tt, tv)
            )
            pred, ok = observe(
                wheel, s0, t, model.signals, rtol=model.rtol, atol=model.atol, max_steps=model.max_steps, mode="forward"
            )
            r = jnp.where(ok, w * (pred - m), _FAILED * w)
            return r, r

        J, r = jax.jacfwd(res, has_aux=True)(th)
        return r, J

    return jax.lax.map(one, (thetas, state0, ts, times, values, meas, sqrtw))


def linearise_posterior(problem, theta):
    """Residuals (N,) and forward-mode Jacobian (N, P) at one theta, traceable (inside the NUTS
    kernel): the runs one after another (`linearise_group`'s `lax.map`), then the slip-curve entries."""
    rs, Js = [], []
    if problem.n_runs:
        R = problem.n_runs
        run = (problem.state0, problem.ts, problem.tau.times, problem.tau.values)
        r, J = linearise_group(
            _run_model(problem), jnp.broadcast_to(theta, (R, theta.shape[0])), *run, problem.meas, problem.sqrtw
        )
        rs.append(r.reshape(-1))
        Js.append(J.reshape(-1, theta.shape[0]))
    if problem.curve_v.size:
        both = lambda t: (lambda r: (r, r))(problem.curve_sqrtw * (problem.predict_curves(t) - problem.curve_meas))
        J, r = jax.jacfwd(both, has_aux=True)(theta)
        rs.append(r)
        Js.append(J)
    return jnp.concatenate(rs), jnp.concatenate(Js)


@eqx.filter_jit
def _linearise_curves(problem, thetas):
    def fn(pb, th):
        both = lambda t: (lambda r: (r, r))(pb.curve_sqrtw * (pb.predict_curves(t) - pb.curve_meas))
        J, r = jax.jacfwd(both, has_aux=True)(th)
        return r, J

    return _each(problem, fn, thetas)


_COMPILED_GROUPS: set = set()
"""The argument shapes `linearise_group` has run with in this process (its first call is made alone:
the compiled program is then shared by the threads instead of being compiled by each)."""


def group_size(elements: int, workers: int | None = None) -> int:
    """Elements per group: one group per core for a fit's `elements` (starts x runs)."""
    return max(1, -(-elements // (workers or _workers())))


def _workers() -> int:
    from ..batching import default_workers

    return default_workers()


def _groups(fn, args: tuple, n: int, size: int, key) -> tuple:
    """fn(*group) over n elements (leading axis of every leaf of `args`) in groups of `size` (the last
    padded with its last element), one thread per core; NumPy outputs in element order."""
    from concurrent.futures import ThreadPoolExecutor

    leaves, treedef = jax.tree_util.tree_flatten(args)
    leaves = [np.asarray(a) for a in leaves]
    k = -(-n // size)
    idx = np.minimum(np.arange(k * size), n - 1).reshape(k, size)
    call = lambda g: jax.tree_util.tree_map(
        np.asarray, fn(*jax.tree_util.tree_unflatten(treedef, [a[idx[g]] for a in leaves]))
    )
    outs: list = [None] * k
    todo = list(range(k))
    if key not in _COMPILED_GROUPS:
        outs[0] = call(0)
        _COMPILED_GROUPS.add(key)
        todo = todo[1:]
    if len(todo) == 1:
        outs[todo[0]] = call(todo[0])
    elif todo:
        with ThreadPoolExecutor(min(len(todo), _workers()), thread_name_prefix="jaxwheel-fit") as pool:
            for g, out in zip(todo, pool.map(call, todo)):
                outs[g] = out
    return jax.tree_util.tree_map(lambda *parts: np.concatenate(parts)[:n], *outs)


def _per_run(problem):
    """(state0, ts, tau times, tau values) of every run, leading run axis, NumPy."""
    assert problem.tau is not None
    return jax.tree_util.tree_map(np.asarray, (problem.state0, problem.ts, problem.tau.times, problem.tau.values))


def _run_linearisation(problem, thetas, size: int | None = None, rtol: float | None = None):
    """(r (S, R, signals, samples), J (..., P)) of every start and run through `linearise_group`."""
    S, R = thetas.shape[0], problem.n_runs
    meas, sqrtw = np.asarray(problem.meas), np.asarray(problem.sqrtw)
    if meas.ndim == 3:  # one data set for every start
        meas, sqrtw = np.broadcast_to(meas, (S,) + meas.shape), np.broadcast_to(sqrtw, (S,) + sqrtw.shape)
    run = jax.tree_util.tree_map(lambda a: np.tile(a, (S,) + (1,) * (a.ndim - 1)), _per_run(problem))
    th = np.repeat(np.asarray(thetas, float), R, axis=0)
    n = S * R
    size = size or group_size(n)
    model = _run_model(problem, rtol)
    args = (th, *run, meas.reshape((n,) + meas.shape[2:]), sqrtw.reshape((n,) + sqrtw.shape[2:]))
    key = (id(problem.param), problem.signals, size, tuple(np.shape(a) for a in jax.tree_util.tree_leaves(args)[1:]))
    r, J = _groups(lambda *a: linearise_group(model, *a), args, n, size, key)
    return r.reshape((S, R) + r.shape[1:]), J.reshape((S, R) + J.shape[1:])


def linearise_starts(problem, thetas, size: int | None = None):
    """Residuals (S, N) and forward-mode Jacobian (S, N, P) of every start (`problem` with one data set,
    or one per start: `per_start`, `stack_data`). A wheel fit's runs go through the per-element engine
    (`linearise_group`, groups of `size` elements, default one group per core); a car's through
    `linearise_vmapped`."""
    thetas = np.asarray(thetas, dtype=float)
    if problem.vehicle is not None:
        return linearise_vmapped(per_start(problem, thetas.shape[0]), thetas)
    S, P = thetas.shape
    rs, Js = [], []
    if problem.n_runs:
        r, J = _run_linearisation(problem, thetas, size)
        rs.append(r.reshape(S, -1))
        Js.append(J.reshape(S, -1, P))
    if problem.curve_v.size:
        r, J = _linearise_curves(per_start(problem, S), thetas)
        rs.append(np.asarray(r))
        Js.append(np.asarray(J))
    return np.concatenate(rs, axis=1), np.concatenate(Js, axis=1)


def linearise_active(problem, thetas, active=None):
    """`linearise_starts` of the `active` starts only (bool (S,), None: all); the others' residuals and
    Jacobians are zeros (a terminated start's are not used), so a converged start costs nothing. The
    group size stays that of all starts: the same compiled program serves every iteration."""
    thetas = np.asarray(thetas, dtype=float)
    if active is None or problem.vehicle is not None or np.all(active) or not problem.n_runs:
        # steady-state tables alone cost microseconds: every start, one compiled shape
        return linearise_starts(problem, thetas)
    S = thetas.shape[0]
    size = group_size(S * problem.n_runs)
    keep = np.flatnonzero(active)
    sub = (
        problem
        if n_data_sets(problem) is None
        else eqx.tree_at(_DATA, problem, tuple(np.asarray(d)[keep] for d in _DATA(problem)))
    )
    r, J = linearise_starts(sub, thetas[keep], size=size)
    R = np.zeros((S,) + r.shape[1:])
    JJ = np.zeros((S,) + J.shape[1:])
    R[keep], JJ[keep] = r, J
    return R, JJ


def sample_losses(problem, thetas, size: int | None = None, rtol: float | None = None):
    """Loss (N,) at many parameter vectors (N, P) on one data set: the global phase. A wheel fit's
    points go through `linearise_group`, the program the local fits use (its Jacobian costs about one
    more solve per element, less than compiling a forward-only program: docs/performance.md), in
    groups of the local fits' size; a car's through one vmapped forward solve."""
    thetas = np.asarray(thetas, dtype=float)
    if problem.vehicle is not None or not problem.n_runs:
        return np.asarray(_vmapped_losses(problem, thetas))
    r, _ = _run_linearisation(problem, thetas, size, rtol)
    loss = 0.5 * np.sum(r.reshape(r.shape[0], -1) ** 2, axis=1)
    if problem.curve_v.size:
        loss = loss + np.asarray(_vmapped_curve_losses(problem, thetas))
    return loss


@eqx.filter_jit
def _vmapped_losses(problem, thetas):
    return jax.vmap(lambda th: problem.loss(th, "forward"))(thetas)


@eqx.filter_jit
def _vmapped_curve_losses(problem, thetas):
    def one(th):
        r = problem.curve_sqrtw * (problem.predict_curves(th) - problem.curve_meas)
        return 0.5 * jnp.sum(r * r)

    return jax.vmap(one)(thetas)


@eqx.filter_jit
def value_and_grad_reverse_starts(problem, thetas):
    return _each(problem, lambda pb, th: jax.value_and_grad(lambda t: pb.loss(t, "reverse"))(th), thetas)


def batch_linearise(problem: Problem, thetas):
    """Residuals (S, N) and their forward-mode Jacobian (S, N, P) at thetas (S, P), in one pass
    (`problem` with one data set, or `stack_data` of S)."""
    return linearise_starts(problem, np.asarray(thetas, dtype=float))


GRADIENTS = ("forward", "reverse")
"""How 'adam' and 'lbfgs' get the loss gradient: 'forward' as J^T r from the forward-mode
Jacobian (`batch_linearise`: cheap for a few parameters), 'reverse' by reverse mode through
the solve (`RecursiveCheckpointAdjoint`)."""


def batch_value_and_grad(problem: Problem, thetas, gradient: str = "forward"):
    """Loss (S,) and gradient (S, P) at thetas (S, P)."""
    thetas = np.asarray(thetas, dtype=float)
    if gradient == "forward":
        r, J = (np.asarray(a) for a in batch_linearise(problem, thetas))
        return 0.5 * np.sum(r * r, axis=1), np.einsum("snp,sn->sp", J, r)
    if gradient == "reverse":
        return value_and_grad_reverse_starts(per_start(problem, thetas.shape[0]), thetas)
    raise ValueError(f"gradient = {gradient!r}: choose one of {', '.join(GRADIENTS)}")

"""The observed signals of a four-wheel car for identification: its tires fitted from a vehicle test.

A vehicle run is a manoeuvre of a `jaxwheel.vehicle.Vehicle` (its inputs, road and initial
speed from a vehicle config) and what a test car's instruments measure: the chassis speed,
its velocity, acceleration and yaw rate in chassis axes, and the four wheels' spin rates
(`VEHICLE_SIGNALS`). The fitted parameters are tire parameters, shared by the four tires
(`tire.mu_A`) or per axle (`front.tire.mu_A`, `rear.tire.mu_A`): `params.AXLES`.

All runs are solved in one vmapped solve: their steering, drive and brake inputs become
piecewise-linear tables of one length, and a flat road beside a split-mu road becomes a
split-mu road with factor 1 on both sides (the same friction, bit for bit), so the runs'
models stack into one pytree. The solve is `jaxwheel.vehicle.simulate.solve_one`, the
vehicle's one diffrax call, with `diffrax.ForwardMode()` for the fits' forward-mode
Jacobians and the checkpointed adjoint for reverse mode.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..road import FlatRoad, SplitMuRoad
from ..solver import resolve_solver
from ..torque import ConstantTorque, PiecewiseLinearTorque
from ..vehicle.car import Vehicle
from ..vehicle.parts import stack_modules
from ..status import VehicleStatus
from ..vehicle.simulate import initial_array, solve_one
from ..vehicle.state import vehicle_initial_state
from .params import AXLES, TIRE_PARAMETERS, VEHICLE_FITTABLE, split_path

WHEELS = ("FL", "FR", "RL", "RR")
VEHICLE_SIGNALS = {
    "speed": ("m/s", "chassis mass-centre speed |v|"),
    "v_body_x": ("m/s", "mass-centre velocity along the chassis x axis (forward)"),
    "v_body_z": ("m/s", "mass-centre velocity along the chassis z axis (to the right)"),
    "accel_body_x": ("m/s^2", "mass-centre acceleration along the chassis x axis (longitudinal)"),
    "accel_body_z": ("m/s^2", "mass-centre acceleration along the chassis z axis (lateral, to the right)"),
    "omega_body_y": ("rad/s", "chassis angular velocity about its y axis: the yaw rate (positive: turning left)"),
    "heading": ("rad", "chassis heading (the first Cardan angle, sequence [2, 3, 1], continuous)"),
    **{f"spin_rate_{w}": ("rad/s", f"{w} wheel spin rate relative to its carrier (negative rolling forward)")
       for w in WHEELS},
}
"""Signals of a vehicle run: {name: (unit, meaning)}. Chassis axes: x forward, y up, z right."""

_NEEDS = {"speed": ("v",), "v_body_x": ("v", "R"), "v_body_z": ("v", "R"), "accel_body_x": ("accel", "R"),
          "accel_body_z": ("accel", "R"), "omega_body_y": ("omega_body",), "heading": ("angles",),
          **{f"spin_rate_{w}": ("spin_rate",) for w in WHEELS}}


def signal_values(out: dict, name: str):
    """One signal (times,) from a solve's outputs (`solve_one`)."""
    if name == "speed":
        return jnp.sqrt(jnp.sum(out["v"] ** 2, axis=-1))
    if name in ("v_body_x", "v_body_z", "accel_body_x", "accel_body_z"):
        vec = out["v" if name.startswith("v_") else "accel"]
        axis = 0 if name.endswith("x") else 2
        return jnp.sum(out["R"][..., :, axis] * vec, axis=-1)  # R's columns are the chassis axes
    if name == "omega_body_y":
        return out["omega_body"][..., 1]
    if name == "heading":
        return out["angles"][..., 0]
    if name.startswith("spin_rate_"):
        return out["spin_rate"][..., WHEELS.index(name[len("spin_rate_"):])]
    raise ValueError(f"unknown vehicle signal {name!r}; known: {', '.join(VEHICLE_SIGNALS)}")


def base_values(car: Vehicle) -> dict[str, float]:
    """The fittable tire parameters of an unbatched car, as floats: per axle from its first wheel
    (FL, RL), shared from the front-left wheel."""
    out = {}
    for prefix, wheels in AXLES.items():
        joint = car.corners[wheels[0]].joint
        out.update({prefix + k: float(np.asarray(getattr(joint, k))) for k in TIRE_PARAMETERS})
    return out


def apply(car: Vehicle, values: dict) -> Vehicle:
    """The car with the named tire parameters (`VEHICLE_FITTABLE` paths) replaced on the wheels each
    path sets (traced values pass through)."""
    targets = []
    for name, value in values.items():
        if name not in VEHICLE_FITTABLE:
            raise ValueError(f"cannot set {name!r} on a vehicle; fittable: {', '.join(VEHICLE_FITTABLE)}")
        prefix, base = split_path(name)
        targets += [(i, base, value) for i in AXLES[prefix]]
    if not targets:
        return car
    where = lambda c: tuple(getattr(c.corners[i].joint, k) for i, k, _ in targets)
    return eqx.tree_at(where, car, tuple(jnp.asarray(v, dtype=float) for _, _, v in targets))


def _table(fn, t_end: float, n: int) -> PiecewiseLinearTorque:
    # the wheel fits' padding (problem.torque_table): points after t_end hold the last value
    from .problem import torque_table

    times, values = torque_table(fn, t_end, n)
    return PiecewiseLinearTorque(times, values)


def _inputs(car: Vehicle):
    return (car.steering,) + tuple(x for c in car.corners for x in (c.drive, c.brake))


def _with_inputs(car: Vehicle, tables) -> Vehicle:
    steering, rest = tables[0], tables[1:]
    corners = tuple(eqx.tree_at(lambda c: (c.drive, c.brake), c, (rest[2 * i], rest[2 * i + 1]))
                    for i, c in enumerate(car.corners))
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
                    raise ValueError(f"run {r.name!r}: vehicle fits take constant or piecewise-linear steering, "
                                     f"drive and brake inputs, got {type(fn).__name__}")
        n = max([2] + [np.size(getattr(fn, "times", np.zeros(2))) for c in cars for fn in _inputs(c)])
        cars = [_with_inputs(c, [_table(fn, float(t), n) for fn in _inputs(c)]) for c, t in zip(cars, t_ends)]
        cars = _common_roads(cars)
        # the equilibrium of the car as configured (the tables hold its inputs' values at t0)
        y0 = [initial_array(c, vehicle_initial_state(r.vehicle, **r.initial)) for c, r in zip(cars, runs)]
        try:
            models = stack_modules(cars)
        except ValueError as e:
            names = ", ".join(repr(r.name) for r in runs)
            raise ValueError(f"runs {names}: their cars must have the same structure to be fitted together (the same "
                             f"road type, tire switches and input kinds): {e}") from None
        return cls(models, jnp.stack(y0), stable_dtmax(cars))

    def predict(self, values: dict, ts, signals: tuple, *, rtol, atol, max_steps, mode: str):
        """(signals (runs, len(signals), samples), ok (runs,)) with the tire parameters `values`."""
        adjoint = None
        if mode == "forward":
            import diffrax

            adjoint = diffrax.ForwardMode()
        outputs = tuple(dict.fromkeys(k for s in signals for k in _NEEDS[s]))

        def one(car, y0, t):
            out = solve_one(apply(car, values), y0, t, rtol, atol, max_steps=max_steps, solver=resolve_solver(None),
                            outputs=outputs, adjoint=adjoint, dtmax=self.dtmax)
            # a wheel that lifts off and lands again is valid physics (elastic contact), not a failed solve
            ok = (out["status"] == VehicleStatus.success) | (out["status"] == VehicleStatus.wheel_lifted_off)
            return jnp.stack([signal_values(out, s) for s in signals]), ok

        return jax.vmap(one)(self.models, self.y0, ts)

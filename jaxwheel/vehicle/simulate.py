"""Solving a vehicle's reduced ODE with diffrax and reporting every wheel's spec variables."""

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx

from .. import exported
from .._types import Array, ArrayLike, Bool, Float, Int
from .._validation import all_finite, is_concrete
from ..rotations import matrix_to_angles
from ..solver import implicit_root_finder, resolve_solver
from ..simulate import check_solve_args, require_x64
from ..status import VehicleStatus, solve_status
from .dynamics import deflection_size, explicit_field, flatness, mechanics, state_size, stiff_field, vector_field
from .model import AbstractVehicle


class VehicleTrajectory(eqx.Module):
    """A vehicle's motion and every wheel's spec variables at the output times.

    Shapes: (*batch, times, ...) for the chassis, (*batch, times, wheels[, 3]) for
    per-wheel variables (wheels FL, FR, RL, RR for a `Vehicle`; one for a
    `QuarterCar`). Vectors are world-frame. Samples after an early stop are NaN.
    Variables left out by `outputs` are None.
    """

    ts: Float[Array, " times"]
    """Output times [s]."""
    status: Int[Array, "*b"]
    """A `VehicleStatus` code per trajectory."""
    t_end: Float[Array, "*b"]
    """Time the integration reached [s]."""
    num_steps: Int[Array, "*b"]
    """Solver steps taken (accepted and rejected)."""
    num_accepted_steps: Int[Array, "*b"]
    """Accepted solver steps."""
    liftoff_impulse: Float[Array, "*b wheels"]
    """Per wheel, the integral of max(0, -(c_z pen + d_z der(pen))) dt [N*s]: > 0 iff the wheel
    lost contact at some time (also between output times)."""
    liftoff_time: Float[Array, "*b wheels"]
    """Per wheel, the first output time at which it had lost contact (NaN: never) [s]; the
    lift-off itself happened after the previous output time."""
    # chassis (sprung body)
    r: Float[Array, "*b times 3"] | None = None
    """Chassis mass centre [m]."""
    quat: Float[Array, "*b times 4"] | None = None
    """Chassis orientation (w, x, y, z), chassis to world."""
    R: Float[Array, "*b times 3 3"] | None = None
    """Chassis to world rotation matrix (columns: chassis x forward, y up, z right)."""
    angles: Float[Array, "*b times 3"] | None = None
    """Chassis Cardan angles [heading, pitch, roll] in the sequence [2, 3, 1] [rad]; heading continuous."""
    v: Float[Array, "*b times 3"] | None = None
    """Chassis mass-centre velocity [m/s]."""
    accel: Float[Array, "*b times 3"] | None = None
    """Chassis mass-centre acceleration [m/s^2]."""
    omega: Float[Array, "*b times 3"] | None = None
    """Chassis angular velocity, world frame [rad/s]."""
    omega_body: Float[Array, "*b times 3"] | None = None
    """Chassis angular velocity in chassis axes (roll x, yaw y, pitch z) [rad/s]."""
    energy: Float[Array, "*b times"] | None = None
    """Kinetic + gravity + suspension spring + tire spring (0.5 c_z max(0, pen)^2) energy [J]."""
    # joints and inputs, per wheel
    travel: Float[Array, "*b times wheels"] | None = None
    """Suspension travel [m] (positive: extension)."""
    travel_rate: Float[Array, "*b times wheels"] | None = None
    """d(travel)/dt [m/s]."""
    spring_force: Float[Array, "*b times wheels"] | None = None
    """Suspension force, compression positive [N]."""
    spin_angle: Float[Array, "*b times wheels"] | None = None
    """Wheel rotation relative to its carrier [rad]."""
    spin_rate: Float[Array, "*b times wheels"] | None = None
    """Wheel spin relative to its carrier about e_axis_0 [rad/s]."""
    steer: Float[Array, "*b times wheels"] | None = None
    """Steering angle of each wheel [rad]."""
    drive: Float[Array, "*b times wheels"] | None = None
    """Drive torque input [N*m] (positive forward)."""
    brake: Float[Array, "*b times wheels"] | None = None
    """Brake torque input (magnitude) [N*m]."""
    axle_torque: Float[Array, "*b times wheels"] | None = None
    """Net torque on the wheel about e_axis_0 from drive and (regularised) brake [N*m]."""
    # the spec's variables, per wheel
    r_0: Float[Array, "*b times wheels 3"] | None = None
    """frame_a.r_0: the wheel centre [m]."""
    e_axis_0: Float[Array, "*b times wheels 3"] | None = None
    """Unit vector along the wheel axis (frame_a z)."""
    v_0: Float[Array, "*b times wheels 3"] | None = None
    """Velocity of the wheel centre [m/s]."""
    w_0: Float[Array, "*b times wheels 3"] | None = None
    """Angular velocity of the wheel [rad/s]."""
    w_roll: Float[Array, "*b times wheels"] | None = None
    """Wheel rolling angular velocity: the spin about frame_a z, w_0 . e_axis_0 [rad/s]."""
    r_road_0: Float[Array, "*b times wheels 3"] | None = None
    """Contact point on the road [m]."""
    delta_0: Float[Array, "*b times wheels 3"] | None = None
    """Wheel centre to contact point [m]."""
    e_n_0: Float[Array, "*b times wheels 3"] | None = None
    """Road normal at the contact point."""
    e_long_0: Float[Array, "*b times wheels 3"] | None = None
    """Longitudinal unit vector of the contact frame."""
    e_lat_0: Float[Array, "*b times wheels 3"] | None = None
    """Lateral unit vector of the contact frame."""
    e_s_0: Float[Array, "*b times wheels 3"] | None = None
    """Road heading at the contact point."""
    aux: Float[Array, "*b times wheels 3"] | None = None
    """e_n_0 x e_axis_0."""
    s: Float[Array, "*b times wheels"] | None = None
    """Road surface parameter 1 (contact point x) [m]."""
    w: Float[Array, "*b times wheels"] | None = None
    """Road surface parameter 2 (contact point z) [m]."""
    pen: Float[Array, "*b times wheels"] | None = None
    """Tire penetration [m] (> 0 when compressed)."""
    der_pen: Float[Array, "*b times wheels"] | None = None
    """der(pen) [m/s]."""
    f_n: Float[Array, "*b times wheels"] | None = None
    """Normal contact force on the wheel [N]."""
    f: Float[Array, "*b times wheels"] | None = None
    """Total traction force [N]."""
    f_long: Float[Array, "*b times wheels"] | None = None
    """Longitudinal contact force [N]."""
    f_lat: Float[Array, "*b times wheels"] | None = None
    """Lateral contact force [N]."""
    Mx: Float[Array, "*b times wheels"] | None = None
    """The slip law's overturning moment at the contact (TYDEX/ISO-W) [N*m]; NaN for a law without moments."""
    My: Float[Array, "*b times wheels"] | None = None
    """The slip law's rolling resistance moment (< 0 rolling forward) [N*m]; NaN for a law without moments."""
    Mz: Float[Array, "*b times wheels"] | None = None
    """The slip law's aligning moment about the contact normal [N*m] (no steering compliance: an output)."""
    f_wheel_0: Float[Array, "*b times wheels 3"] | None = None
    """Force on the wheel at the contact point [N]."""
    vContact_0: Float[Array, "*b times wheels 3"] | None = None
    """Velocity of the wheel's material point at the contact [m/s]."""
    v_slip_long: Float[Array, "*b times wheels"] | None = None
    """Longitudinal slip velocity [m/s]."""
    v_slip_lat: Float[Array, "*b times wheels"] | None = None
    """Lateral slip velocity [m/s]."""
    v_slip: Float[Array, "*b times wheels"] | None = None
    """Slip velocity magnitude plus v_small [m/s]."""
    slip_ratio: Float[Array, "*b times wheels"] | None = None
    """v_slip_long / (v_0 . e_long_0) (denominator replaced by v_small below v_small)."""
    vAdhesion: Float[Array, "*b times wheels"] | None = None
    """Slip velocity of the adhesion peak [m/s]."""
    vSlide: Float[Array, "*b times wheels"] | None = None
    """Slip velocity where the sliding plateau starts [m/s]."""
    mu_factor: Float[Array, "*b times wheels"] | None = None
    """The road's friction factor at the contact point [1]."""
    u_long: Float[Array, "*b times wheels"] | None = None
    """Longitudinal contact deflection of the transient slip (a joint with `relaxation`): der(u_long) =
    -v_slip_long - V u_long / sigma_kappa [m]; NaN without relaxation."""
    u_lat: Float[Array, "*b times wheels"] | None = None
    """Lateral contact deflection of the transient slip: der(u_lat) = -v_slip_lat - V u_lat / sigma_alpha [m];
    NaN without relaxation."""
    v_slip_long_lag: Float[Array, "*b times wheels"] | None = None
    """The lagged longitudinal slip velocity the slip law sees, -V u_long / sigma_kappa [m/s]; NaN without
    relaxation (the law sees v_slip_long)."""
    v_slip_lat_lag: Float[Array, "*b times wheels"] | None = None
    """The lagged lateral slip velocity the slip law sees, -V u_lat / sigma_alpha [m/s]; NaN without relaxation."""

    @property
    def ok(self) -> Bool[Array, "*b"]:
        return self.status == VehicleStatus.success

    def messages(self, wheel_names=("front-left", "front-right", "rear-left", "rear-right")) -> list[str]:
        """Readable status of every trajectory (flattened over batch axes), naming lifted wheels and times."""
        status = np.ravel(np.asarray(self.status))
        times = np.asarray(self.liftoff_time).reshape(status.shape[0], -1)
        names = (
            wheel_names if times.shape[1] == len(wheel_names) else tuple(f"wheel {i}" for i in range(times.shape[1]))
        )
        out = []
        for code, row in zip(status, times):
            msg = VehicleStatus(int(code)).message
            lifted = [f"{names[i]} at t = {row[i]:.4g} s" for i in range(len(row)) if np.isfinite(row[i])]
            if lifted:
                msg += ": " + ", ".join(lifted)
            out.append(msg)
        return out


_SUMMARY = ("ts", "status", "t_end", "num_steps", "num_accepted_steps", "liftoff_impulse", "liftoff_time")
OUTPUTS = tuple(name for name in VehicleTrajectory.__dataclass_fields__ if name not in _SUMMARY)
"""Names of the per-time variables a VehicleTrajectory can carry (the `outputs` choices)."""


def solve_states(
    model, y0, ts, rtol, atol, *, max_steps, solver, adjoint=None, dtmax=None, v_stop=None, checked=None
) -> dict:
    """The vehicle's one `diffrax.diffeqsolve`: the states at `ts` and the solve's outcome, no outputs.

    Events: a wheel lying flat (the spec's assert) and invalid inputs end the solve; with
    `v_stop` [m/s] also the chassis speed falling to v_stop, located by root finding (so the
    time of the stop is differentiable: `stopping.stop`). Returns `ys` (times, n), `y_end`,
    `t_end`, `valid`, the diffrax `result`, `lying_flat`, `slowed` (the v_stop event fired),
    `liftoff_impulse` and the step counts.

    `checked`: None, or a traced bool that stands for the model's own checks (`valid()` and every
    leaf finite) where the caller knows the rest of the model holds: a fit, whose car was checked
    concretely and whose fitted values stay in their box, passes their finiteness alone. The checks
    of every parameter of a Magic Formula car are a few thousand operations; fed into the tangent
    program of the car fit, they took XLA:CPU's fusion pass past 7 GB (docs/performance.md,
    2026-12-22, third session).
    """
    n_w, n_q = model.n_wheels, model.n_q
    own = model.valid() & all_finite(model) if checked is None else checked
    valid = own & jnp.all(jnp.isfinite(y0)) & (ts[-1] > ts[0])
    jump_ts = model.jump_times()
    if jump_ts is not None:
        valid = valid & jnp.all(jnp.isfinite(jump_ts))
        jump_ts = jnp.where(jnp.isfinite(jump_ts), jump_ts, ts[0])

    def flat(t, y, args, **kwargs):
        return flatness(args[0], y, t) >= 0.99

    def invalid(t, y, args, **kwargs):
        return ~valid

    def slow(t, y, args, **kwargs):
        v = y[n_q : n_q + 3]
        return jnp.sqrt(v @ v) - v_stop

    conds = [flat, invalid] + ([slow] if v_stop is not None else [])
    root_finder: optx.AbstractRootFinder | None = optx.Newton(rtol=1e-8, atol=1e-8) if v_stop is not None else None
    terms: diffrax.AbstractTerm
    if is_imex(solver):  # the stiff wheel spin in the implicit term, the rest explicit (they sum to vector_field)
        terms = diffrax.MultiTerm(diffrax.ODETerm(explicit_field), diffrax.ODETerm(stiff_field))
    else:
        terms = diffrax.ODETerm(vector_field)
    sol = diffrax.diffeqsolve(
        terms,
        solver,
        ts[0],
        ts[-1],
        None,
        y0,
        args=(model, valid),
        saveat=diffrax.SaveAt(subs=[diffrax.SubSaveAt(ts=ts), diffrax.SubSaveAt(t1=True)]),
        stepsize_controller=diffrax.PIDController(rtol=rtol, atol=atol, jump_ts=jump_ts, dtmax=dtmax),
        event=diffrax.Event(cond_fn=conds, root_finder=root_finder),
        max_steps=max_steps,
        throw=False,
        # ForwardMode for jax.jacfwd (identification's Jacobians); the checkpointed default for jax.grad
        adjoint=diffrax.RecursiveCheckpointAdjoint() if adjoint is None else adjoint,
    )
    mask = sol.event_mask if sol.event_mask is not None else (False,) * len(conds)
    y_end = sol.ys[1][0]
    return dict(
        ys=sol.ys[0],
        y_end=y_end,
        t_end=sol.ts[1][0],
        valid=valid,
        result=sol.result,
        lying_flat=mask[0],
        slowed=valid & mask[2] if v_stop is not None else jnp.array(False),
        liftoff_impulse=jnp.where(valid, y_end[n_q + model.n_u : n_q + model.n_u + n_w], 0.0),
        num_steps=sol.stats["num_steps"],
        num_accepted_steps=sol.stats["num_accepted_steps"],
    )


def _observe_states(model, solved, y0, ts, outputs) -> dict:
    """Every output variable at `ts` from `solve_states`' result (NaN where not simulated), the status
    and the lift-off report: a program apart from the solve's, as the wheel's (`jaxwheel.simulate`)."""
    ys, t_end, valid = solved["ys"], solved["t_end"], solved["valid"]
    simulated = valid & (ts <= t_end) & jnp.all(jnp.isfinite(ys), axis=-1)
    ys_safe = jnp.where(simulated[:, None], ys, y0)
    obs = jax.vmap(lambda t, y: mechanics(model, y, t))(ts, ys_safe)
    for k in ("deriv", "flatness", "rhs", "M", "u_dot"):
        del obs[k]
    impulse_ts = obs.pop("liftoff_integral")
    obs["angles"] = _chassis_angles(obs["R"])
    lifted = ((impulse_ts > 0) | (obs["f_n"] <= 0)) & simulated[:, None]
    liftoff_time = jnp.where(jnp.any(lifted, axis=0), ts[jnp.argmax(lifted, axis=0)], jnp.nan)
    impulse = solved["liftoff_impulse"]
    obs = {k: jnp.where(simulated.reshape((-1,) + (1,) * (v.ndim - 1)), v, jnp.nan) for k, v in obs.items()}
    lifted_off = jnp.any(impulse > 0) | jnp.any(jnp.isfinite(liftoff_time))
    status = solve_status(solved["result"], lying_flat=solved["lying_flat"], contact_lost=lifted_off, valid=valid)
    if outputs is not None:
        obs = {k: obs[k] for k in outputs}
    return dict(
        obs,
        status=status.astype(jnp.int32),
        t_end=jnp.where(valid, t_end, ts[0]),
        num_steps=solved["num_steps"],
        num_accepted_steps=solved["num_accepted_steps"],
        liftoff_impulse=impulse,
        liftoff_time=liftoff_time,
    )


def _solve_one(model, y0, ts, rtol, atol, *, max_steps, solver, outputs, adjoint=None, dtmax=None, checked=None):
    solved = solve_states(
        model, y0, ts, rtol, atol, max_steps=max_steps, solver=solver, adjoint=adjoint, dtmax=dtmax, checked=checked
    )
    return _observe_states(model, solved, y0, ts, outputs)


def solve_one(
    model, y0, ts, rtol, atol, *, max_steps, solver, outputs=None, adjoint=None, dtmax=None, checked=None
) -> dict:
    """One (unbatched) vehicle solve from the packed initial array `y0` (`pack` plus the lift-off
    integrals), traceable: {output: (times, ...)} plus status, t_end, step counts and lift-off.
    `adjoint`: a diffrax adjoint (`diffrax.ForwardMode()` for forward-mode derivatives); the
    one place, with `simulate_vehicle`, that solves a vehicle (`jaxwheel.identify.observe.observe_vehicle` uses it).
    `dtmax`: the largest step [s] (None: no cap; the step-size controller sees the solution only,
    not its derivatives, see `jaxwheel.identify.problem.stable_dtmax`). `checked`: as for `solve_states`."""
    return _solve_one(
        model,
        y0,
        ts,
        rtol,
        atol,
        max_steps=max_steps,
        solver=solver,
        outputs=outputs,
        adjoint=adjoint,
        dtmax=dtmax,
        checked=checked,
    )


def initial_array(model, state0):
    """The packed initial array of a model and its state (checked): what `solve_one` takes."""
    return _initial_array(model, state0, state_size(model))


def _chassis_angles(R):
    """[heading, pitch, roll] (sequence [2, 3, 1]) along the trajectory, heading unwrapped."""
    ang = jax.vmap(lambda m: matrix_to_angles((2, 3, 1), m))(R)
    return ang.at[:, 0].set(jnp.unwrap(ang[:, 0]))


@exported.filter_jit
def _solve_program(model, y0, ts, rtol, atol, *, max_steps, solver, batched, adjoint):
    fn = lambda m, y: solve_states(m, y, ts, rtol, atol, max_steps=max_steps, solver=solver, adjoint=adjoint)
    return eqx.filter_vmap(fn)(model, y0) if batched else fn(model, y0)


@exported.filter_jit
def _observe_program(model, solved, y0, ts, *, outputs, batched):
    fn = lambda m, s, y: _observe_states(m, s, y, ts, outputs)
    return eqx.filter_vmap(fn)(model, solved, y0) if batched else fn(model, solved, y0)


def _solve(model, y0, ts, rtol, atol, *, max_steps, solver, outputs, batched, adjoint):
    """The solve and the outputs as two programs (as the wheel's): the solve compiles the same
    whichever `outputs` are kept, and neither waits for the other's compilation when cached."""
    solved = _solve_program(
        model, y0, ts, rtol, atol, max_steps=max_steps, solver=solver, batched=batched, adjoint=adjoint
    )
    out = _observe_program(model, solved, y0, ts, outputs=outputs, batched=batched)
    return VehicleTrajectory(ts=ts, **out)


IMEX_SOLVERS = {
    "imex": diffrax.KenCarp4,
    "kencarp3": diffrax.KenCarp3,
    "kencarp4": diffrax.KenCarp4,
    "kencarp5": diffrax.KenCarp5,
}
"""Vehicle solver names beyond `jaxwheel.solver.SOLVER_NAMES`: diffrax's IMEX methods, with the wheels'
spin rates under their axle and tire torques (`dynamics.stiff_field`) as the implicit term."""


def is_imex(solver) -> bool:
    return isinstance(solver, (diffrax.KenCarp3, diffrax.KenCarp4, diffrax.KenCarp5))


def vehicle_solver(solver) -> diffrax.AbstractSolver:
    """The diffrax solver of a vehicle's `solver=`: an IMEX name of `IMEX_SOLVERS`, "auto", else
    `resolve_solver`'s.

    "auto" is Tsit5 for a vehicle: measured on the car braking to a standstill on split mu
    (benchmarks/vehicle.py, docs/vehicles.md "Speed"), Kvaerno5 and the IMEX methods cost more than
    Tsit5's thousands of small steps at rest, on the default CPU runtime the vehicles run on."""
    if isinstance(solver, str) and solver in IMEX_SOLVERS:
        return IMEX_SOLVERS[solver](root_finder=implicit_root_finder())
    if solver == "auto":
        return resolve_solver(None)
    return resolve_solver(solver)


def check_adjoint(adjoint):
    """ValueError unless `adjoint` is None or a diffrax adjoint."""
    if adjoint is not None and not isinstance(adjoint, diffrax.AbstractAdjoint):
        raise ValueError(f"adjoint = {adjoint!r}: must be a diffrax adjoint, e.g. diffrax.ForwardMode()")


def check_inputs(model, ts, rtol, atol, max_steps, outputs):
    """(ts, outputs) checked before anything compiles: float64 on, a vehicle model, the solve
    arguments, known output names and the model's own parameters (ValueError otherwise)."""
    require_x64()
    if not isinstance(model, AbstractVehicle):
        raise ValueError(f"simulate_vehicle: model must be a Vehicle or a QuarterCar, got {type(model).__name__}")
    ts = check_solve_args(ts, rtol, atol, max_steps)
    if outputs is not None:
        outputs = tuple(outputs)
        unknown = [name for name in outputs if name not in OUTPUTS]
        if unknown:
            raise ValueError(f"outputs: unknown variable(s) {unknown}; choose from {', '.join(OUTPUTS)}")
    model.check()
    return ts, outputs


def _initial_array(model, state0, n):
    if not isinstance(state0, model.state_type):
        raise ValueError(
            f"simulate_vehicle: state0 does not fit the model: a {type(model).__name__} takes a "
            f"{model.state_type.__name__}, got {type(state0).__name__} (see vehicle_initial_state)"
        )
    y0 = jnp.concatenate([model.pack(state0), jnp.zeros(model.n_wheels + deflection_size(model))])
    if y0.shape != (n,):
        raise ValueError(
            f"simulate_vehicle: state0 does not fit the model (packed size {y0.shape[0]}, expected {n}); "
            "use vehicle_initial_state(model, ...)"
        )
    if is_concrete(y0) and not np.all(np.isfinite(np.asarray(y0))):
        raise ValueError("simulate_vehicle: state0 must be finite")
    return y0


def simulate_vehicle(
    model: AbstractVehicle,
    state0,
    ts: Float[ArrayLike, " times"],
    *,
    rtol: float = 1e-6,
    atol: float = 1e-8,
    max_steps: int = 262144,
    solver: diffrax.AbstractSolver | None = None,
    outputs: tuple[str, ...] | None = None,
    adjoint: diffrax.AbstractAdjoint | None = None,
) -> VehicleTrajectory:
    """Simulate a `Vehicle` or `QuarterCar` from `state0`, saving every wheel's spec variables at `ts`.

    **Arguments:**

    - `model`: the vehicle's parameters; `state0`: its initial state (`vehicle_initial_state`).
    - `ts`: output times; the solve runs from ts[0] to ts[-1].
    - `rtol`, `atol`: tolerances of the PID step-size controller (diffrax `Tsit5` by default);
      the breakpoints of steering, drive and brake tables are its `jump_ts`.
    - `max_steps`: solver step budget.
    - `solver`: a diffrax solver or a name (`jaxwheel.solver.named_solver`): default
      "tsit5" (`diffrax.Tsit5()`); "stiff" (Kvaerno5) takes fewer steps to a standstill but
      each costs far more (benchmarks/vehicle.py); "imex" (KenCarp4; "kencarp3", "kencarp5")
      treats each wheel's spin under its brake and tire torques implicitly (`IMEX_SOLVERS`);
      "auto": `vehicle_solver`'s measured choice.
    - `outputs`: names of the per-time variables to keep (see `OUTPUTS`); None keeps all.
    - `adjoint`: how the solve is differentiated. None: `diffrax.RecursiveCheckpointAdjoint()`
      (reverse mode: `jax.grad`, `jax.vjp`). `diffrax.ForwardMode()`: forward mode (`jax.jvp`,
      `jax.jacfwd`), the cheaper one for the derivatives with respect to a few parameters
      (docs/vehicles.md, "Speed"); reverse mode then fails (JAX cannot transpose the solve's loop).

    **Returns:**

    A `VehicleTrajectory`. Parameters out of range raise `ValueError` before anything
    compiles; changing numeric values reuses the compiled solver. The function is
    traceable: `jax.vmap`, `jax.grad` and `jax.jit` work through it (traced values are
    checked inside, status `invalid_parameters`).
    """
    ts, outputs = check_inputs(model, ts, rtol, atol, max_steps, outputs)
    check_adjoint(adjoint)
    y0 = _initial_array(model, state0, state_size(model))
    return _solve(
        model,
        y0,
        jnp.asarray(ts),
        jnp.asarray(rtol, dtype=float),
        jnp.asarray(atol, dtype=float),
        max_steps=max_steps,
        solver=vehicle_solver(solver),
        outputs=outputs,
        batched=False,
        adjoint=adjoint,
    )


def simulate_vehicle_batch(
    models: AbstractVehicle,
    states0,
    ts: Float[ArrayLike, " times"],
    *,
    rtol: float = 1e-6,
    atol: float = 1e-8,
    max_steps: int = 262144,
    solver: diffrax.AbstractSolver | None = None,
    outputs: tuple[str, ...] | None = None,
    adjoint: diffrax.AbstractAdjoint | None = None,
) -> VehicleTrajectory:
    """Simulate a batch of vehicles in one vmapped solve.

    Every array leaf of `models` and `states0` carries one leading batch axis of the same
    size (build them with `jax.vmap`, e.g. `jax.vmap(lambda mu: eqx.tree_at(f, car, mu))(mus)`,
    or stack single models with `jax.tree.map(lambda *x: jnp.stack(x), *cars)`). Each element
    gets its own status. See `simulate_vehicle` for the other arguments (`adjoint` included).
    """
    ts, outputs = check_inputs(models, ts, rtol, atol, max_steps, outputs)
    check_adjoint(adjoint)
    n = state_size(models)
    y0 = eqx.filter_vmap(lambda m, s: _initial_array(m, s, n))(models, states0)
    return _solve(
        models,
        y0,
        jnp.asarray(ts),
        jnp.asarray(rtol, dtype=float),
        jnp.asarray(atol, dtype=float),
        max_steps=max_steps,
        solver=vehicle_solver(solver),
        outputs=outputs,
        batched=True,
        adjoint=adjoint,
    )

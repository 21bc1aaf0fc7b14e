"""Solving the reduced ODE with diffrax and reporting the spec's variables."""

import dataclasses
import math

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._types import ArrayLike, Float
from .dynamics import flat_road_flatness, mechanical_size, mechanics, pack, vector_field
from .solver import STIFF_SOLVER, auto_stiff_steps, check_solver, resolve_solver
from .runtime import cpu_runtime, note_if_slow
from .selfcheck import self_check
from ._packed import jitted_call, packed_call
from .rotations import alternative_angles, matrix_to_angles, w_to_angles_rates
from .state import WheelState
from ._validation import CORE_NDIM, all_finite, field_names, is_concrete
from .batching import DEFAULT_GROUP_SIZE, default_workers, expected_cost, run_groups
from .wheel import SlippingWheel, check_wheel, default_joint_leaves, wheel_valid
from .status import Status, solve_status  # noqa: F401  (Status re-exported for callers of this module)
from .trajectory import OUTPUTS, Trajectory


def _continue_angles(sequence, angles0, R_t, w_t):
    """Cardan angles along the trajectory, continuous from angles0.

    Every orientation has two angle sets (`alternative_angles`). Each sample takes
    the set, shifted by multiples of 2 pi, nearest the previous sample, so phi_roll
    keeps accumulating through the gimbal-lock orientations of a spinning wheel.
    The distance between consecutive samples is the same whichever set both take,
    so whether to switch sets is decided per pair, the choice is a running parity
    of the switches, and the 2 pi shifts are a running sum: no sequential loop.
    """
    two_pi = 2.0 * math.pi
    wrap = lambda a: a - two_pi * jnp.round(a / two_pi)
    dist = lambda a, b: jnp.sum(wrap(a - b) ** 2, axis=-1)
    # R_t holds frame_a.R (world -> frame_a); the angles describe its transpose.
    principal = jax.vmap(lambda R: matrix_to_angles(sequence, R.T))(R_t)
    other = jax.vmap(lambda a: alternative_angles(sequence, a))(principal)
    first = dist(other[0], angles0) < dist(principal[0], angles0)
    switch = dist(other[1:], principal[:-1]) < dist(principal[1:], principal[:-1])
    parity = (
        first.astype(jnp.int32) + jnp.concatenate([jnp.zeros(1, jnp.int32), jnp.cumsum(switch.astype(jnp.int32))])
    ) % 2
    chosen = jnp.where(parity[:, None] == 1, other, principal)
    start = angles0 + wrap(chosen[0] - angles0)
    steps = jnp.concatenate([jnp.zeros((1, 3)), jnp.cumsum(wrap(jnp.diff(chosen, axis=0)), axis=0)])
    ang = start + steps
    dang = jax.vmap(lambda a, w: w_to_angles_rates(sequence, a, w))(ang, w_t)
    return ang, dang


def _safe_inputs(wheel, state0, ts):
    """(valid, wheel, state0, ts) with an invalid element replaced by a harmless default.

    An invalid element is integrated with a default wheel for one step (so no NaN
    can arise), stopped by the `invalid` event, then masked.
    """
    tau_ok = all_finite(wheel.tau)
    if wheel.tau.jump_times() is not None:
        tau_ok = tau_ok & jnp.all(jnp.diff(wheel.tau.jump_times()) > 0)
    valid = wheel_valid(wheel) & tau_ok & all_finite(state0) & (ts[-1] > ts[0])
    default = SlippingWheel()
    safe = eqx.tree_at(
        lambda w: (w.joint, w.body, w.g, w.n, w.tau),
        wheel,
        (
            jax.tree_util.tree_unflatten(jax.tree_util.tree_structure(wheel.joint), default_joint_leaves(wheel.joint)),
            default.body,
            default.g,
            default.n,
            # a finite torque of the same structure (a table keeps increasing times)
            jax.tree_util.tree_map(lambda l: jnp.arange(l.shape[-1], dtype=float) if jnp.ndim(l) else 0.0, wheel.tau),
        ),
    )
    if wheel.road is not None:  # and a flat road of the same structure
        safe = eqx.tree_at(lambda w: w.road, safe, wheel.road.harmless())
    wheel_used = jax.tree_util.tree_map(lambda a, b: jnp.where(valid, a, b), wheel, safe)
    safe_state = WheelState(
        r_0=jnp.array([0.0, 0.3, 0.0]),
        v_0=jnp.zeros(3),
        q=jnp.array([1.0, 0, 0, 0]),
        w_0=jnp.zeros(3),
        angles=jnp.zeros(3),
    )
    state_used = jax.tree_util.tree_map(lambda a, b: jnp.where(valid, a, b), state0, safe_state)
    ts_used = jnp.where(valid, ts, jnp.linspace(0.0, 1.0, ts.shape[0]))
    return valid, wheel_used, state_used, ts_used


def solve_states(wheel, state0, ts, rtol, atol, *, max_steps, solver=None, adjoint=None) -> dict:
    """One unbatched solve of the reduced ODE: the flat states at `ts` and the solve's status.

    The only place that calls `diffrax.diffeqsolve` for the free wheel. The spec's
    variables are not computed here but by `observe_states` from the saved states,
    which keeps them out of the solver's compiled loop (and its compile time).

    **Returns:** a dict with `ys` (times, n) (NaN where not simulated), the inputs
    actually integrated (`wheel`, `state0`, `ts`: a harmless default where the
    inputs are invalid), `valid`, `status`, `t_end`, `num_steps`,
    `num_accepted_steps` and `liftoff_impulse`.
    """
    valid, wheel_used, state_used, ts_used = _safe_inputs(wheel, state0, ts)
    y0 = pack(wheel_used, state_used)

    if wheel.joint.surface:

        def flat(t, y, args, **kwargs):
            return mechanics(args, y, t, observe=False)["flatness"] >= 0.99
    else:

        def flat(t, y, args, **kwargs):  # on y = 0, |e_n . e_axis| is |e_axis_y|: the state alone
            return flat_road_flatness(args, y) >= 0.99

    def invalid(t, y, args, **kwargs):
        return ~valid

    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(vector_field),
        resolve_solver(solver),
        ts_used[0],
        ts_used[-1],
        None,
        y0,
        args=wheel_used,
        saveat=diffrax.SaveAt(subs=[diffrax.SubSaveAt(ts=ts_used), diffrax.SubSaveAt(t1=True)]),
        stepsize_controller=diffrax.PIDController(rtol=rtol, atol=atol, jump_ts=wheel_used.tau.jump_times()),
        event=diffrax.Event(cond_fn=[flat, invalid]),
        adjoint=diffrax.RecursiveCheckpointAdjoint() if adjoint is None else adjoint,
        max_steps=max_steps,
        throw=False,
    )
    ys, y_end = sol.ys[0], sol.ys[1][0]
    t_end = sol.ts[1][0]
    liftoff = jnp.zeros(()) if wheel.joint.elastic_contact else y_end[mechanical_size(wheel) - 1]
    event_flat, _ = sol.event_mask if sol.event_mask is not None else (False, False)
    status = solve_status(sol.result, lying_flat=event_flat, contact_lost=liftoff > 0, valid=valid)
    return dict(
        ys=ys,
        wheel=wheel_used,
        state0=state_used,
        ts=ts_used,
        valid=valid,
        status=status,
        t_end=jnp.where(valid, t_end, ts[0]),
        num_steps=sol.stats["num_steps"],
        num_accepted_steps=sol.stats["num_accepted_steps"],
        liftoff_impulse=liftoff,
    )


def observe_states(solved: dict, ts, outputs=None) -> dict:
    """The spec's variables at the output times from `solve_states`' result (one element).

    Samples that were not simulated (after an early stop, or an invalid element)
    are NaN. `outputs` restricts the variables (XLA then computes only those).
    """
    wheel, state0, ys, ts_used = solved["wheel"], solved["state0"], solved["ys"], solved["ts"]
    y0 = pack(wheel, state0)
    finite = jnp.all(jnp.isfinite(ys), axis=-1)
    obs = jax.vmap(lambda t, s: mechanics(wheel, s, t))(ts_used, jnp.where(finite[:, None], ys, y0))
    del obs["deriv"], obs["flatness"]
    if outputs is None or {"angles", "der_angles", "phi_roll", "w_roll"} & set(outputs):
        angles, der_angles = _continue_angles(wheel.joint.sequence, state0.angles, obs["R"], obs["w_0"])
        obs.update(angles=angles, der_angles=der_angles, phi_roll=angles[:, 1], w_roll=der_angles[:, 1])
    if outputs is not None:  # XLA then never computes the others
        obs = {k: obs[k] for k in outputs}
    simulated = solved["valid"] & (ts <= solved["t_end"]) & finite
    return {k: jnp.where(simulated.reshape((-1,) + (1,) * (v.ndim - 1)), v, jnp.nan) for k, v in obs.items()}


_STATS = ("status", "t_end", "num_steps", "num_accepted_steps", "liftoff_impulse")


def solve_one(wheel, state0, ts, rtol, atol, *, max_steps, solver=None, outputs=None, adjoint=None) -> dict:
    """`solve_states` then `observe_states` in one trace: the spec's variables and the
    solve's statistics of one element (used by the identification residuals, `jaxwheel.identify.observe`)."""
    solved = solve_states(wheel, state0, ts, rtol, atol, max_steps=max_steps, solver=solver, adjoint=adjoint)
    return dict(observe_states(solved, ts, outputs), **{k: solved[k] for k in _STATS})


ENGINES = ("map", "vmap")
"""How a batch is solved inside one compiled program: "map" solves its elements one after
another (`jax.lax.map`), each with its own step count; "vmap" solves them in lockstep (one
batched while loop, which runs until the slowest element is done and pays the batched
bookkeeping on every step). Which is faster depends on where the loop runs (`default_engine`)."""


def default_engine() -> str:
    """The faster engine for concrete batches on this process's backend and XLA:CPU runtime.

    "map" on XLA:CPU's legacy runtime, which compiles a whole scalar solve into one function;
    "vmap" on its thunk runtime, which dispatches every kernel of the loop body on its own, so
    one element per loop pays that dispatch alone (measured there with 2 000 random wheels:
    lockstep groups of 256 about 5x faster than one element after another, docs/performance.md),
    and "vmap" on a GPU.
    """
    if jax.default_backend() != "cpu":
        return "vmap"
    return "map" if cpu_runtime() == "legacy" else "vmap"


def _map_batch(fn, args, batch, batch_size, engine="vmap"):
    if batch == ():  # one element: no vmap, whose batched while loop costs time
        out = fn(args)
    elif engine == "map":
        out = jax.lax.map(fn, args)
    elif batch_size is None or math.prod(batch) <= batch_size:
        out = jax.vmap(fn)(args)
    else:
        out = jax.lax.map(fn, args, batch_size=batch_size)
    return jax.tree_util.tree_map(lambda v: v.reshape(batch + v.shape[1:]) if batch else v, out)


@eqx.filter_jit
@eqx.debug.assert_max_traces(max_traces=None)  # counts traces (eqx.debug.get_num_traces): tests check reuse
def batched_solve(wheel, state0, ts, rtol, atol, *, max_steps, solver, batch_size, batch, adjoint, engine):
    """`solve_states` over a flat batch (or, with batch == (), one element), reshaped to `batch`."""
    fn = lambda ws: solve_states(*ws, ts, rtol, atol, max_steps=max_steps, solver=solver, adjoint=adjoint)
    return _map_batch(fn, (wheel, state0), batch, batch_size, engine)


@eqx.filter_jit
def batched_observe(solved, ts, *, batch_size, batch, outputs):
    """`observe_states` over the (reshaped) result of `batched_solve`, as a Trajectory.

    A program of its own, apart from the solve's: XLA then compiles the solve the same
    whichever `outputs` are kept, so every variable is bitwise the same in either case.
    """
    flat = jax.tree_util.tree_map(lambda v: v.reshape((-1,) + v.shape[len(batch) :]) if batch else v, solved)
    obs = _map_batch(lambda s: observe_states(s, ts, outputs), flat, batch, batch_size)
    return Trajectory(ts=ts, **obs, **{k: solved[k] for k in _STATS})


_CORE_NDIM = {**CORE_NDIM, "r_0": 1, "v_0": 1, "q": 1, "w_0": 1, "angles": 1}


def _batch_shape(*trees) -> tuple[int, ...]:
    shapes = []
    for tree in trees:
        for name, leaf in field_names(tree):
            arr = np.shape(leaf)
            shapes.append(arr[: len(arr) - _CORE_NDIM.get(name, 0)])
    return np.broadcast_shapes(*shapes) if shapes else ()


def _broadcast(tree, batch):
    names = iter(field_names(tree))

    def b(leaf):
        name, _ = next(names)
        core = np.shape(leaf)[np.ndim(leaf) - _CORE_NDIM.get(name, 0) :]
        return jnp.broadcast_to(jnp.asarray(leaf, dtype=float), batch + core).reshape((-1,) + core)

    return jax.tree_util.tree_map(b, tree)


def require_x64():
    """RuntimeError unless float64 is on; and a one-time `RuntimeNote` when CPU solves run on
    XLA's slow thunk runtime (every solve entry point calls this first)."""
    if not jax.config.jax_enable_x64:
        raise RuntimeError(
            "jaxwheel needs float64: call jax.config.update('jax_enable_x64', True) "
            "(or set JAX_ENABLE_X64=1) before creating arrays"
        )
    note_if_slow(jax.default_backend())
    self_check()


def check_solve_args(ts, rtol, atol, max_steps):
    if np.ndim(ts) != 1 or np.shape(ts)[0] < 2:
        raise ValueError(f"ts: must be a 1-d array of at least 2 times, got shape {np.shape(ts)}")
    if is_concrete(ts):  # traced times (inside the caller's jit) are the caller's responsibility
        ts = np.asarray(ts, dtype=np.float64)
        if not np.all(np.isfinite(ts)) or not np.all(np.diff(ts) > 0):
            raise ValueError("ts: must be finite and strictly increasing")
    for name, value in (("rtol", rtol), ("atol", atol)):
        if is_concrete(value) and not (np.isfinite(value) and value > 0):
            raise ValueError(f"{name} = {value!r}: must be > 0")
    if not (isinstance(max_steps, int) and max_steps > 0):
        raise ValueError(f"max_steps = {max_steps!r}: must be a positive integer")
    return ts


def _auto(wheel_b, state_b, ts, batch, **kwargs) -> Trajectory:
    """`solver="auto"` on a concrete batch: the stiff solver where `expected_cost` exceeds
    `solver.auto_stiff_steps()`, the explicit one elsewhere; an element the explicit solver
    leaves at max_steps is solved again with the stiff one (its statistics are the stiff solve's)."""
    if batch == ():
        wheel_b, state_b = _broadcast(wheel_b, (1,)), _broadcast(state_b, (1,))
    take = lambda tree, idx: jax.tree_util.tree_map(lambda leaf: np.asarray(leaf)[idx], tree)
    stiff = np.asarray(expected_cost(wheel_b, state_b, float(ts[-1] - ts[0]))) > auto_stiff_steps()
    stiff = np.broadcast_to(stiff, (math.prod(batch),)).copy()
    parts = {}
    explicit = np.flatnonzero(~stiff)
    if explicit.size:
        tr = _simulate_batch(take(wheel_b, explicit), take(state_b, explicit), ts, solver=None, **kwargs)
        parts["explicit"] = (explicit, tr)
        stiff[explicit[np.asarray(tr.status) == Status.max_steps_reached]] = True
    idx = np.flatnonzero(stiff)
    if idx.size:  # after the explicit part: a retried element's stiff result replaces its explicit one
        parts["stiff"] = (
            idx,
            _simulate_batch(take(wheel_b, idx), take(state_b, idx), ts, solver=STIFF_SOLVER, **kwargs),
        )
    return _interleave(parts, batch, ts)


def _interleave(parts: dict, batch, ts) -> Trajectory:
    """One Trajectory of shape `batch` from solves of index subsets {key: (flat indices, Trajectory)}."""
    n = math.prod(batch)
    fields = {}
    for idx, tr in parts.values():
        for f in dataclasses.fields(tr):
            v = getattr(tr, f.name)
            if f.name == "ts" or v is None:
                continue
            v = np.asarray(v)
            if f.name not in fields:
                fields[f.name] = np.empty((n,) + v.shape[1:], dtype=v.dtype)
            fields[f.name][idx] = v
    return Trajectory(ts=jnp.asarray(ts), **{k: jnp.asarray(v.reshape(batch + v.shape[1:])) for k, v in fields.items()})


def simulate_batch(
    wheel: SlippingWheel,
    state0: WheelState,
    ts: Float[ArrayLike, " times"],
    *,
    rtol: float = 1e-6,
    atol: float = 1e-8,
    max_steps: int = 65536,
    batch_size: int | None = DEFAULT_GROUP_SIZE,
    solver: diffrax.AbstractSolver | str | None = None,
    outputs: tuple[str, ...] | None = None,
    adjoint: diffrax.AbstractAdjoint = diffrax.RecursiveCheckpointAdjoint(),
    workers: int | None = None,
    sort: bool = True,
    engine: str | None = None,
) -> Trajectory:
    """Simulate many wheels at once.

    Any numeric field of `wheel` and `state0` may carry leading batch axes; they
    broadcast like NumPy. Each element gets its own status: an invalid or failing
    element never spoils the others.

    **Arguments:**

    - `wheel`, `state0`: parameters and initial states (see `initial_state`).
    - `ts`: output times; the solve runs from ts[0] to ts[-1].
    - `rtol`, `atol`: tolerances of the PID step-size controller.
    - `max_steps`: solver step budget per element.
    - `batch_size`: elements solved in lockstep (one vmapped solve). A batch larger
      than this, given as concrete arrays, is ordered by expected cost, cut into
      groups of `batch_size` and the groups run in parallel on `workers` threads
      (`jaxwheel.batching`); under the caller's jit/grad trace the groups are a
      `jax.lax.map` instead. None: one vmap over the whole batch.
    - `solver`: a diffrax solver, or a name: "tsit5" (the default, None: `diffrax.Tsit5()`),
      "unrolled_tsit5" (`jaxwheel.solver.UnrolledTsit5`, the same steps with the stages
      unrolled), "stiff" (`diffrax.Kvaerno5()`, for wheels whose slip law is stiff: light
      wheels, small vAdhesion_min, long nearly-rolling runs), or "auto": the stiff solver
      where `batching.expected_cost` estimates more than `solver.auto_stiff_steps()`
      explicit steps, and for any element the explicit solver leaves at `max_steps`;
      chosen per element of a concrete batch (traced inputs: the default).
    - `outputs`: names of the per-time variables to keep (see `OUTPUTS`); None keeps
      all. The others are never computed, which saves time and memory in big batches.
    - `adjoint`: how the solve is differentiated; default
      `diffrax.RecursiveCheckpointAdjoint()` (reverse mode: `jax.grad`, `jax.vjp`).
      `diffrax.ForwardMode()` makes forward mode work instead (`jax.jvp`, `jax.jacfwd`),
      the cheaper choice for Jacobians with respect to a few parameters; reverse mode
      then fails (JAX cannot transpose the solver's while loop).
    - `workers`: threads for the groups of a concrete batch; default: the XLA CPU
      devices if there are several, else the usable cores.
    - `sort`: order a concrete batch's groups by `batching.expected_cost` (elements
      of similar cost finish together); the results come back in input order.
    - `engine`: how a group of a concrete batch is solved (`ENGINES`): "map", one
      solve per element after another on each core, each with its own step count;
      "vmap", the group in lockstep. None: `default_engine()`, "map" on XLA:CPU's legacy
      runtime, "vmap" on its thunk runtime and on a GPU. A batch traced by the caller's jit, grad or vmap is always
      vmapped. Both give the same trajectories (on a CPU bitwise, tests/test_simulate.py).

    **Returns:**

    A `Trajectory` with arrays of shape (*batch, times, ...).
    """
    return _simulate_batch(
        wheel,
        state0,
        ts,
        rtol=rtol,
        atol=atol,
        max_steps=max_steps,
        batch_size=batch_size,
        solver=solver,
        outputs=outputs,
        adjoint=adjoint,
        workers=workers,
        sort=sort,
        engine=engine,
    )


def _simulate_batch(
    wheel, state0, ts, *, rtol, atol, max_steps, batch_size, solver, outputs, adjoint, workers, sort, engine, batch=None
) -> Trajectory:
    """`simulate_batch`; `batch`: the batch shape when the caller has it already."""
    require_x64()
    ts = check_solve_args(ts, rtol, atol, max_steps)
    if batch_size is not None and not (isinstance(batch_size, int) and batch_size > 0):
        raise ValueError(f"batch_size = {batch_size!r}: must be a positive integer or None")
    if adjoint is not None and not isinstance(adjoint, diffrax.AbstractAdjoint):
        raise ValueError(f"adjoint = {adjoint!r}: must be a diffrax adjoint, e.g. diffrax.ForwardMode()")
    if outputs is not None:
        outputs = tuple(outputs)
        unknown = [name for name in outputs if name not in OUTPUTS]
        if unknown:
            raise ValueError(f"outputs: unknown variable(s) {unknown}; choose from {', '.join(OUTPUTS)}")
    if workers is not None and not (isinstance(workers, int) and workers > 0):
        raise ValueError(f"workers = {workers!r}: must be a positive integer or None")
    if engine is not None and engine not in ENGINES:
        raise ValueError(f"engine = {engine!r}: must be None or one of {', '.join(map(repr, ENGINES))}")
    check_solver(solver)
    batch = tuple(_batch_shape(wheel, state0)) if batch is None else batch
    if batch == ():
        wheel_b, state_b = wheel, state0
    else:
        wheel_b, state_b = _broadcast(wheel, batch), _broadcast(state0, batch)
    concrete = all(is_concrete(leaf) for leaf in jax.tree_util.tree_leaves((wheel_b, state_b, ts, rtol, atol)))
    if solver == "auto":
        if not concrete:  # traced inputs: the choice cannot depend on their values
            solver = None
        else:
            return _auto(
                wheel_b,
                state_b,
                ts,
                batch,
                rtol=rtol,
                atol=atol,
                max_steps=max_steps,
                batch_size=batch_size,
                outputs=outputs,
                adjoint=adjoint,
                workers=workers,
                sort=sort,
                engine=engine,
            )
    else:
        solver = resolve_solver(solver)

    engine = engine or (default_engine() if concrete else "vmap")

    def solve(w, s, group):
        # one element is one solve whichever the engine: naming it so lets both engines share its program
        one = math.prod(group) == 1
        static = dict(
            max_steps=max_steps,
            solver=solver,
            batch_size=batch_size,
            batch=group,
            adjoint=adjoint,
            engine="map" if one else engine,
        )
        args = (w, s, ts, np.float64(rtol) if concrete else rtol, np.float64(atol) if concrete else atol)
        solved = packed_call(batched_solve, args, static)
        return jitted_call(
            batched_observe, (solved, jnp.asarray(ts)), dict(batch_size=batch_size, batch=group, outputs=outputs)
        )

    n = math.prod(batch)
    workers = default_workers() if workers is None else workers
    group_size = n if batch_size is None else batch_size
    if engine == "map":  # every core gets work, however small the batch
        group_size = min(group_size, -(-n // workers))
    if batch == () or group_size >= n or not concrete:
        return solve(wheel_b, state_b, batch)
    cost = np.asarray(expected_cost(wheel_b, state_b, float(ts[-1] - ts[0]))) if sort else None

    def solve_group(w, s):
        tr = solve(w, s, (group_size,))
        return {
            f.name: getattr(tr, f.name)
            for f in dataclasses.fields(tr)
            if f.name != "ts" and getattr(tr, f.name) is not None
        }

    out = run_groups(solve_group, (wheel_b, state_b), n, cost, group_size=group_size, workers=workers)
    return Trajectory(ts=jnp.asarray(ts), **{k: jnp.asarray(v.reshape(batch + v.shape[1:])) for k, v in out.items()})


def simulate(
    wheel: SlippingWheel,
    state0: WheelState,
    ts: Float[ArrayLike, " times"],
    *,
    rtol: float = 1e-6,
    atol: float = 1e-8,
    max_steps: int = 65536,
    solver: diffrax.AbstractSolver | str | None = None,
    outputs: tuple[str, ...] | None = None,
    adjoint: diffrax.AbstractAdjoint = diffrax.RecursiveCheckpointAdjoint(),
) -> Trajectory:
    """Simulate one wheel from `state0`, saving the spec's variables at `ts`.

    Parameters out of range raise `ValueError` here, before anything compiles.
    Changing numeric parameters or the initial state reuses the compiled solver.
    See `simulate_batch` for the arguments.
    """
    check_wheel(wheel)
    for name, leaf in field_names(state0):
        if is_concrete(leaf) and not np.all(np.isfinite(np.asarray(leaf))):
            raise ValueError(f"simulate: state0.{name} = {np.asarray(leaf).tolist()}: must be finite")
    if _batch_shape(wheel, state0) != ():
        raise ValueError("simulate: batched parameters or states; use simulate_batch")
    return _simulate_batch(
        wheel,
        state0,
        ts,
        rtol=rtol,
        atol=atol,
        max_steps=max_steps,
        batch_size=DEFAULT_GROUP_SIZE,
        solver=solver,
        outputs=outputs,
        adjoint=adjoint,
        workers=None,
        sort=True,
        engine=None,
        batch=(),
    )

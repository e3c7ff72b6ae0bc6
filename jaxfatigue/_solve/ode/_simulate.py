"""`simulate`: kinematics → dynamics → strength → fatigue ODE (diffrax) over the whole work."""

import math
import warnings
from typing import Literal

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Bool, Float, Int

from ..._body._anthropometry import Operator
from ..._body._dynamics import inverse_dynamics
from ..._body._kinematics import (
    check_path_reachable,
    inverse_kinematics,
    joint_motion,
)
from ..._body._range_of_motion import RangeOfMotion, warn_outside_range
from ..._body._range_of_motion import resolve as resolve_range_of_motion
from ..._body._strength import AbstractStrength
from ..._fatigue._ma import AbstractFatigueModel
from ..._fatigue._three_compartment import CompartmentState
from ..._task._assignment import Assignment, assignment_options
from ..._task._groups import GROUPS as GROUPS
from ..._task._groups import JOINTS as JOINTS
from ..._task._groups import MODES as MODES
from ..._task._groups import MVC_MODES as MVC_MODES
from ..._task._groups import Mode as Mode
from ..._task._groups import MvcMode as MvcMode
from ..._task._groups import group_loads as group_loads
from ..._task._groups import working_groups as working_groups
from ..._task._trajectory import (
    PULL,
    PUSH,
    Task,
    hand_state,
    num_phases,
    phase_durations,
    phase_kind,
    phase_starts,
)
from ..._validation import (
    check,
    check_int,
    is_traced,
    positive,
    warn_if_float32,
)
from .._engine import MAX_PHASES as MAX_PHASES
from .._engine import METHODS as METHODS
from .._engine import check_phase_count as check_phase_count
from .._engine import constant_mvc as constant_mvc
from .._engine import default_inputs, elbow_displacement
from .._engine import piecewise_applies as piecewise_applies
from .._engine import resolve_method as resolve_method
from .._summary import RESULTS as RESULTS
from .._summary import Summary as Summary
from .._summary import either, first_result, raise_result
from ..periodic._periodic import periodic_summary_unchecked, reach_checked
from ..piecewise import _compartment_path as _cp
from ..samples._phase_samples import MAX_ROOTS, NODES, PIECES
from ..samples._quadrature import sign_scans, torque_zeros
from ._tolerances import Tolerances, tolerance_options


class PointState(eqx.Module):
    """Everything the model knows at one instant (joint × group arrays are `(2, 2)`)."""

    hand: Float[Array, "2"]
    q: Float[Array, "2"]
    qd: Float[Array, "2"]
    qdd: Float[Array, "2"]
    torque: Float[Array, "2"]
    mvc: Float[Array, "2 2"]
    load: Float[Array, "2 2"]
    active: Bool[Array, "2 2"]


def point_state(
    task: Task,
    operator: Operator,
    strength: AbstractStrength,
    phase: Int[Array, ""],
    u: Float[Array, ""],
    *,
    mode: Mode = "phase",
    mvc_constant: Float[Array, "2 2"] | None = None,
    check: bool = True,
) -> PointState:
    """The model at normalised time `u` in [0, 1] of a push (`phase=0`), pull (`1`) or rest
    (`2`) phase. `check=False` skips the reach check (for callers that mask unreachable
    cases themselves)."""
    hand = hand_state(task, phase, u)
    js = joint_motion(hand.p, hand.v, hand.a, operator.arm, name="hand position", check=check)
    torque = inverse_dynamics(
        js.q, js.qd, js.qdd, operator.arm, tool_mass=task.tool_mass, hand_force=hand.force
    )
    mvc = strength(js.q) if mvc_constant is None else mvc_constant
    active = working_groups(torque, phase, mode=mode)
    return PointState(
        hand.p, js.q, js.qd, js.qdd, torque, mvc, group_loads(torque, mode=mode), active
    )


class Simulation(eqx.Module):
    """Time series of a simulation, sampled at `samples_per_phase` points per phase (both
    ends of each phase included, so phase switches appear as jumps), plus its `summary`.

    Shapes: `N = max_phases × samples_per_phase` samples; joint × group arrays `(N, 2, 2)`.
    Samples past the end of work repeat the final time and are marked `valid = False`.

    - `t` (s), `phase` (0 push, 1 pull, 2 rest), `valid`;
    - `hand` (m), `q` (rad), `qd` (rad/s), `qdd` (rad/s²), `torque` (N·m), all `(N, 2)`;
    - `mvc` (Γ_MVC used, N·m), `load` (Γ_joint, N·m), `active`, `cem` (Γcem, N·m) and
      `remaining` (`Γcem/Γcem(0) = exp(−k ∫ Γ_joint/Γ_MVC du)` for Ma's model).
    """

    t: Float[Array, " N"]
    phase: Int[Array, " N"]
    valid: Bool[Array, " N"]
    hand: Float[Array, "N 2"]
    q: Float[Array, "N 2"]
    qd: Float[Array, "N 2"]
    qdd: Float[Array, "N 2"]
    torque: Float[Array, "N 2"]
    mvc: Float[Array, "N 2 2"]
    load: Float[Array, "N 2 2"]
    active: Bool[Array, "N 2 2"]
    cem: Float[Array, "N 2 2"]
    remaining: Float[Array, "N 2 2"]
    summary: Summary


def _risk_time(t, m, mask, spp):
    """First time the margin `m = Γcem − Γ_joint` reaches 0 where `mask` (flattened samples,
    `spp` per phase), linearly interpolated inside a phase; `inf` if never."""
    crossed = mask & (m <= 0)
    idx = jnp.argmax(crossed)
    prev = jnp.maximum(idx - 1, 0)
    can_interp = (idx % spp != 0) & mask[prev] & (m[prev] > 0)
    denom = jnp.where(can_interp, m[prev] - m[idx], 1.0)
    frac = jnp.where(can_interp, m[prev] / denom, 1.0)
    t_cross = jnp.where(can_interp, t[prev] + frac * (t[idx] - t[prev]), t[idx])
    return jnp.where(jnp.any(crossed), t_cross, jnp.inf)


class _Problem(eqx.Module):
    """The fatigue ODE of a task in phase time s: phase j occupies s in [j, j+1] and
    t = start_j + (s − j) T_j. Phase switches then sit at the integers whatever the durations,
    so the solver steps exactly onto them (`jump_ts`) and derivatives with respect to the
    durations are exact."""

    task: Task
    operator: Operator
    model: AbstractFatigueModel
    strength: AbstractStrength
    mode: str = eqx.field(static=True)
    n: int = eqx.field(static=True)
    mvc_c: Float[Array, "2 2"] | None
    mvc0: Float[Array, "2 2"]
    starts: Float[Array, " n+1"]
    durations: Float[Array, " n"]
    last_j: Int[Array, ""]
    s_end: Float[Array, ""]
    #: Whether checks are compiled in (`eqx.error_if`, for traced inputs); with `False` the
    #: problems are reported in `result` (a `RESULTS` item) and raised by the caller.
    throw: bool = eqx.field(static=True)
    result: RESULTS

    def state_at(self, j, u) -> PointState:
        """The model at normalised time u of phase j."""
        return point_state(
            self.task,
            self.operator,
            self.strength,
            phase_kind(self.task, j),
            u,
            mode=self.mode,
            mvc_constant=self.mvc_c,
            check=self.throw,
        )

    def phase_time(self, t: Float[Array, "*shape"]) -> Float[Array, "*shape"]:
        """Phase time s of wall times t (s), clipped to the work time."""
        t = jnp.clip(t, 0.0, self.task.duration)
        j = jnp.clip(jnp.searchsorted(self.starts, t, side="right") - 1, 0, self.n - 1)
        return jnp.minimum(j + (t - self.starts[j]) / self.durations[j], self.s_end)

    def jump_times(self):
        """Phase times (`s`) where the vector field is not smooth: every phase switch, and
        every zero of a joint torque inside a work phase (there `|Γ|` has a kink, or the
        working group changes). Steps end exactly there, so that no step straddles a kink:
        the value is accurate there too, and its derivative is that of the integral."""
        n = self.n
        switches = jnp.arange(1.0, n)
        scans = sign_scans(self.task, self.operator)
        push = torque_zeros(self.task, self.operator, PUSH, _MAX_ROOTS, scans[0])[0]
        pull = torque_zeros(self.task, self.operator, PULL, _MAX_ROOTS, scans[1])[0]
        kinds = phase_kind(self.task, jnp.arange(n))[:, None]
        # Roots not found are padded with 1 (the phase's end: a switch already).
        u = jnp.where(kinds == PUSH, push[None], jnp.where(kinds == PULL, pull[None], 1.0))
        zeros = (jnp.arange(n)[:, None] + u).reshape(-1)
        # Held fixed for differentiation: with a step ending at the zero, each step's
        # integrand is smooth, so the derivative of the quadrature is that of the integral
        # (a simple zero adds nothing to first order); moving the step ends themselves
        # through the root finder is not needed and not stable.
        return jax.lax.stop_gradient(jnp.sort(jnp.concatenate([switches, zeros])))

    def piecewise(self, s_save):
        """The three-compartment state at the phase times `s_save` from the exact
        piecewise-linear engine (`_compartment_path`), and a `RESULTS` item."""
        sh, _, _ = _cp.shift(
            self.task, self.operator, self.model, self.strength, mode=self.mode,
            mvc_c=self.mvc_c, n=self.n, pieces=PIECES, nodes=NODES, max_roots=MAX_ROOTS,
            n_needed=self.last_j + 1,
        )  # fmt: skip
        j = jnp.clip(jnp.floor(s_save).astype(int), 0, self.n - 1)
        u = jnp.clip(s_save - j, 0.0, 1.0)
        xs = jax.vmap(_cp.state_at, in_axes=(None, 0, 0, 0))(sh, j, phase_kind(self.task, j), u)
        ma, mf = xs[..., 0].reshape(-1, 2, 2), xs[..., 1].reshape(-1, 2, 2)
        ok = (self.model.LD == self.model.LR) & jnp.all(sh.groups.real)
        result = first_result(
            (RESULTS.piecewise_model, ~ok), (RESULTS.piecewise_switches, sh.missed > 0)
        )
        return CompartmentState(ma, 1.0 - ma - mf, mf), result

    def solve(self, s_save, rtol, atol, max_steps, adjoint, *, throw=True):
        """Γ state at the phase times `s_save`, and whether the solve succeeded."""

        def vector_field(s, y, args):
            j = jnp.clip(jnp.floor(s).astype(int), 0, self.n - 1)
            ps = self.state_at(j, jnp.clip(s - j, 0.0, 1.0))
            dy = self.model.vector_field(y, ps.load, ps.mvc, ps.active)
            return jax.tree_util.tree_map(lambda d: self.durations[j] * d, dy)

        controller = diffrax.ClipStepSizeController(
            diffrax.PIDController(rtol=rtol, atol=atol), jump_ts=self.jump_times()
        )
        sol = diffrax.diffeqsolve(
            diffrax.ODETerm(vector_field),
            diffrax.Tsit5(),
            t0=0.0,
            t1=self.s_end,
            dt0=None,
            y0=self.model.initial_state(self.mvc0),
            saveat=diffrax.SaveAt(ts=s_save),
            stepsize_controller=controller,
            max_steps=max_steps,
            adjoint=diffrax.RecursiveCheckpointAdjoint() if adjoint is None else adjoint,
            throw=throw,
        )
        return sol.ys, sol.result == diffrax.RESULTS.successful


_MAX_ROOTS = 4  # torque zeros per phase (both joints) given to the solver as jump times


def _problem(task, operator, model, strength, mode, mvc_mode, n, throw=True) -> _Problem:
    if throw:
        task = reach_checked(task.validated(), operator)
        model = model.validated()
    arm = operator.arm
    starts = phase_starts(task, n)
    durations = phase_durations(task, n)
    q0 = inverse_kinematics(task.p0, arm, name="p0", check=throw)
    qf = inverse_kinematics(task.pf, arm, name="pf", check=throw)
    if mvc_mode == "constant":
        mvc_c = constant_mvc(task, operator, strength, check=throw)
        mvc_c = jnp.broadcast_to(mvc_c[:, None], (2, 2))
        mvc0 = mvc_c
    else:
        mvc_c = None
        s0, sf = strength(q0), strength(qf)
        mvc0 = jnp.stack([s0[:, 0], sf[:, 1]], axis=1)
    # The allocated phases must cover the work (eagerly checked in `simulation_options` when the
    # durations are concrete; here for traced ones): never a summary that stops early.
    short = task.duration > starts[n] * (1.0 + 1e-12)
    bad_mvc0 = ~jnp.all(mvc0 > 0)
    if throw:
        mvc0 = check("Γ_MVC (Chaffin capacity at the start postures)", mvc0, positive, "> 0 N·m")
        duration = RESULTS.max_phases_short.error_if(task.duration, short)
        task = eqx.tree_at(lambda t: t.duration, task, duration)
    result = first_result((RESULTS.mvc_start, bad_mvc0), (RESULTS.max_phases_short, short))
    last_j = jnp.clip(jnp.searchsorted(starts, task.duration, side="left") - 1, 0, n - 1)
    s_end = last_j + (task.duration - starts[last_j]) / durations[last_j]
    return _Problem(
        task,
        operator,
        model,
        strength,
        mode,
        n,
        mvc_c,
        mvc0,
        starts,
        durations,
        last_j,
        s_end,
        throw,
        result,
    )


@eqx.filter_jit
def simulate_compiled(
    task,
    operator,
    model,
    strength,
    *,
    mode,
    mvc_mode,
    spp,
    n,
    rtol,
    atol,
    max_steps,
    throw=True,
    adjoint=None,
    method="ode",
    solve_throw=True,
):
    """The compiled core of `simulate`: the `Simulation`, its `summary.result` a `RESULTS`
    item. With `throw=True` every check is compiled in; with `False` none is (no host
    callback, so the program can be cached) and `result` says what went wrong.
    `solve_throw=False`: a failed solve is reported in `result` even when checks are
    compiled in."""
    pb = _problem(task, operator, model, strength, mode, mvc_mode, n, throw)
    task, n, last_j, s_end = pb.task, pb.n, pb.last_j, pb.s_end
    starts, durations, state_at = pb.starts, pb.durations, pb.state_at

    # Save grid: `spp` points per phase, both ends included, clipped to the end of work.
    u_grid = jnp.linspace(0.0, 1.0, spp)
    s_raw = (jnp.arange(n)[:, None] + u_grid[None, :]).reshape(-1)
    s_grid = jnp.minimum(s_raw, s_end)
    valid = s_raw <= s_end
    j_eff = jnp.minimum(jnp.repeat(jnp.arange(n), spp), last_j)  # each sample's own phase
    u_eff = jnp.clip(s_grid - j_eff, 0.0, 1.0)
    t_grid = starts[j_eff] + u_eff * durations[j_eff]
    if method == "piecewise":
        ys, engine_result = pb.piecewise(s_grid)
        solved = jnp.asarray(True)
    else:
        ys, solved = pb.solve(s_grid, rtol, atol, max_steps, adjoint, throw=throw and solve_throw)
        engine_result = RESULTS.successful
    pts = jax.vmap(state_at)(j_eff, u_eff)
    cem = jax.vmap(pb.model.capacity)(ys, pts.mvc)
    mvc_series = pts.mvc
    if throw:
        mvc_series = check(
            "Γ_MVC (Chaffin capacity along the path)", mvc_series, positive, "> 0 N·m"
        )
    path_ok = jnp.all(jnp.where(valid[:, None, None], pts.mvc, 1.0) > 0)
    result = first_result((RESULTS.mvc_path, ~path_ok), (RESULTS.max_steps_reached, ~solved))
    result = either(either(pb.result, result), engine_result)

    mask = pts.active & valid[:, None, None]
    works = jnp.any(mask, axis=0)
    peak = jnp.max(jnp.where(mask, pts.load, -jnp.inf), axis=0)
    peak = jnp.where(works, peak, 0.0)  # a group that never works: 0
    peak_rel = jnp.max(jnp.where(mask, pts.load / pts.mvc, -jnp.inf), axis=0)
    risk = jax.vmap(jax.vmap(lambda m, a: _risk_time(t_grid, m, a, spp), in_axes=1), in_axes=1)(
        cem - pts.load, mask
    )
    loaded = mask & (pts.load > 0)
    ratio = cem / jnp.where(loaded, pts.load, 1.0) - 1.0
    summary = Summary(
        mvc_initial=cem[0],
        cem_final=cem[-1],
        torque_peak=peak,
        risk_time=risk,
        elbow_displacement=elbow_displacement(task, operator, check=throw),
        least_margin=jnp.min(jnp.where(loaded, ratio, jnp.inf), axis=0),
        peak_load=jnp.where(works, peak_rel, 0.0),
        cycle_integral=jnp.full((2, 2), jnp.nan),  # the periodic path's only
        risk_cycles=jnp.full((2, 2), jnp.nan),
        result=result,
    )
    if method == "ode" and getattr(pb.model, "exact_periodic", False):
        summary = exact_derivatives(summary, (task, operator, pb.model, strength), mode, mvc_mode)
    return Simulation(
        t=t_grid,
        phase=phase_kind(task, j_eff),
        valid=valid,
        hand=pts.hand,
        q=pts.q,
        qd=pts.qd,
        qdd=pts.qdd,
        torque=pts.torque,
        mvc=mvc_series,
        load=pts.load,
        active=pts.active,
        cem=cem,
        remaining=cem / cem[0],
        summary=summary,
    )


#: The summary's fields whose derivatives `exact_derivatives` takes from the periodic path.
EXACT_FIELDS = ("mvc_initial", "cem_final", "torque_peak", "risk_time")


def exact_derivatives(summary: Summary, inputs, mode: str, mvc: str) -> Summary:
    """The ODE's `summary` with its derivatives (forward or reverse, any order) taken from the
    exact periodic path of the same inputs `(task, operator, model, strength)` (Ma2009,
    MaRecovery), which is traced only under differentiation.

    The values stay the ODE's (they agree with the periodic path to ~1e-10). Their
    derivatives through the adaptive solve are not the integral's where a joint torque's
    zero moves inside a phase (`|Γ_joint|` has a kink there): differentiating the solver's
    steps across a moving kink is off by up to a few percent (issue 19), while the periodic
    path integrates piece by piece between the zeros and differentiates exactly. A field
    that is infinite (a risk time not reached) has derivative 0."""
    dynamic, static = eqx.partition(inputs, eqx.is_array)

    @jax.custom_jvp
    def exact(values, dynamic):
        return values

    @exact.defjvp
    def exact_jvp(primals, tangents):
        values, dynamic = primals

        def periodic(dynamic):
            from_periodic = periodic_summary_unchecked(
                *eqx.combine(dynamic, static), mode=mode, mvc=mvc
            )
            return tuple(getattr(from_periodic, f) for f in EXACT_FIELDS)

        _, dots = jax.jvp(periodic, (dynamic,), (tangents[1],))
        dots = tuple(jnp.where(jnp.isfinite(v), d, 0.0) for v, d in zip(values, dots, strict=True))
        return values, dots

    # The ODE's values enter without their own derivatives: a summary-only objective never
    # differentiates through the solver.
    values = tuple(jax.lax.stop_gradient(getattr(summary, f)) for f in EXACT_FIELDS)
    values = exact(values, dynamic)
    return eqx.tree_at(lambda s: [getattr(s, f) for f in EXACT_FIELDS], summary, list(values))


def simulate(
    task: Task | None = None,
    operator: Operator | None = None,
    model: AbstractFatigueModel | None = None,
    *,
    strength: AbstractStrength | None = None,
    assignment: Assignment | None = None,
    samples_per_phase: int = 65,
    max_phases: int | None = None,
    tolerances: Tolerances | None = None,
    range_of_motion: RangeOfMotion | bool | None = None,
    in_graph_checks: bool | None = None,
    adjoint: diffrax.AbstractAdjoint | None = None,
    method: Literal["auto", "ode", "piecewise"] = "auto",
    throw: bool = True,
) -> Simulation:
    """Simulate a repetitive push/pull task: hand path → inverse kinematics → Lagrangian
    torques → Chaffin capacities → Ma's fatigue ODE per joint and muscle group, integrated with
    diffrax (Tsit5, adaptive steps that stop at every phase switch) over the whole work time.

    jit-compiled (no recompilation for new values of the same shapes and options), and
    differentiable with respect to every continuous input (fatigue rates, forces, positions,
    durations, anthropometry, tool mass). Batch it with `jax.vmap` (pass `max_phases`).

    **Derivatives.** For [`jaxfatigue.Ma2009`][] and [`jaxfatigue.MaRecovery`][] the
    summary's `mvc_initial`, `cem_final`, `torque_peak` and `risk_time` take their
    derivatives from the exact periodic path ([`jaxfatigue.periodic_summary`][]; the values
    stay the ODE's, which agree with it to ~1e-10): differentiating the adaptive solve across
    a torque zero that moves inside a phase is off by up to a few percent, the periodic path
    is exact, and a summary-only objective then never differentiates through the solver. The
    time series keep the solver's derivatives. The three-compartment models' default engine
    (`method="piecewise"`) is exact and so are its derivatives; through diffrax
    (`method="ode"`, needed for `LD ≠ LR` or `r_rule="recovering"`) the solver steps onto the
    torque zeros (`jump_ts`) and the summary keeps the solver's derivatives, within 1e-4 to
    2e-4 (relative to the gradient's largest component) of the exact engine's where a zero
    lies inside a phase (the adaptive steps, and this error with them, move with last-bit
    changes of the inputs). A risk time that is not reached (`inf`) has
    derivative 0 by definition; a finite one has its exact, non-zero derivative. Supported:
    `jax.grad`/`jax.jacrev`, and `jax.jacrev(jax.jacrev(...))` for second order with the
    default adjoint; `jax.jvp`, `jax.jacfwd`, `jax.hessian` and `jax.jacfwd(jax.jacfwd(...))`
    need `adjoint=diffrax.ForwardMode()` (the default adjoint cannot be differentiated in
    forward mode).

    **Arguments:**

    - `task`: the [`jaxfatigue.Task`][] (default: the paper's 20 cm task, 37 min).
    - `operator`: the [`jaxfatigue.Operator`][] (default: Winter male, 1.88 m, 90 kg).
    - `model`: the fatigue model (default [`jaxfatigue.Ma2009`][] with k = 0.17 / 0.24 min⁻¹).
    - `strength`: the strength model (default `ChaffinStrength(operator.sex)`).
    - `assignment`: the [`jaxfatigue.Assignment`][]: how the muscle groups are assigned
      their load (`mode`: by phase, the default, `"phase_signed"` or `"torque_direction"`,
      see `working_groups` in `jaxfatigue/_task/_groups.py`) and the MVC they are measured
      against (`mvc`: `"variable"`, the default, or `"constant"`). Every group rests during
      the task's rests.
    - `samples_per_phase`: time-series samples per phase, ≥ 2 (static).
    - `max_phases`: static number of phases to allocate; default: the task's own count
      (needs concrete durations — pass it when durations are traced or vmapped).
    - `tolerances`: the solver's [`jaxfatigue.Tolerances`][] (`rtol`, `atol`, `max_steps`;
      default: 1e-10 in float64 and a step budget sized to the work). When the duration is
      traced (e.g. a `Task` built inside your `jit`) the budget cannot include a stiff
      model's steps per second of work: a warning says so, and such a model then needs
      `max_steps` given.
    - `range_of_motion`: the joints' [`jaxfatigue.RangeOfMotion`][] (default `None`: the
      AAOS ranges); a hand path that needs a posture outside it raises a
      `RangeOfMotionWarning` naming the joint, its angle and the limit (the model still
      computes it; a recommendation should not use it). `False`: no check. Checked for
      concrete inputs only (not under `jit`).
    - `in_graph_checks`: whether the input checks are compiled into the program
      (`eqx.error_if`). Default `None`: when an input is traced. `False` is for callers that
      validated concrete inputs with [`jaxfatigue.check_inputs`][] and then trace
      `simulate` themselves (e.g. to export it): the program is then the one an eager call
      compiles. A problem found inside (Γ_MVC ≤ 0, a failed solve) is still reported.
    - `adjoint`: how diffrax differentiates the solve (default
      `diffrax.RecursiveCheckpointAdjoint()`, for `jax.grad`); `diffrax.ForwardMode()` for
      `jax.jvp`, `jax.jacfwd` and forward-over-forward Hessians, cheapest for a few inputs.
    - `method`: how the fatigue ODE is integrated. `"ode"`: diffrax (any model).
      `"piecewise"`: for a [`jaxfatigue.ThreeCompartment`][] with `LD == LR` and
      `r_rule="rest"` (every preset), the exact piecewise-linear engine: each regime of the
      controller solved in closed form on the phase's pieces, the switches between them
      located (agrees with a tight diffrax solve to ~1e-9 relative; an 8-h shift in well
      under a second instead of minutes; `tolerances` and `adjoint` are then unused).
      Default `"auto"`: `"piecewise"` where it applies, else `"ode"`.
    - `throw`: whether a problem found inside the engine (Γ_MVC ≤ 0 on the path, a failed
      solve, a case beyond the piecewise engine) raises (default), or is returned in
      `summary.result` (a [`jaxfatigue.RESULTS`][] item) for the caller to handle, as a
      batch over many cases does (the series are then not to be used). The input checks
      raise either way.

    **Returns:** a [`jaxfatigue.Simulation`][] with the time series and its `summary` (a
    [`jaxfatigue.Summary`][]; its `cycle_integral` and `risk_cycles` are the periodic
    path's and NaN here).

    **Raises:** `ValueError` (at once, for concrete inputs) naming the parameter: unreachable
    `p0`/`pf`, non-positive durations, negative forces or tool mass, `k ≤ 0`; `TypeError` for
    an `assignment` that is not an [`jaxfatigue.Assignment`][]. Under `jit`/`vmap`/`grad`
    the same checks raise Equinox runtime errors.

    **References:** Sakka, Chablat, Ma & Bennis 2015, doi:10.1504/IJHFMS.2015.068117;
    Ma et al. 2009, doi:10.1016/j.ergon.2008.04.004; P. Kidger, *On Neural Differential
    Equations* (diffrax), 2021, arXiv:2202.02435.
    """
    mode, mvc = assignment_options(assignment)
    warn_if_float32()
    o = simulation_options(task, operator, model, strength, mode, mvc, max_phases, tolerances)
    check_range_of_motion(o, range_of_motion)
    samples_per_phase = check_int("samples_per_phase", samples_per_phase, minimum=2)
    method = resolve_method(o.model, method, o.task)
    sim = simulate_compiled(
        o.task,
        o.operator,
        o.model,
        o.strength,
        mode=mode,
        mvc_mode=mvc,
        spp=int(samples_per_phase),
        n=o.n,
        rtol=o.rtol,
        atol=o.atol,
        max_steps=o.max_steps,
        throw=o.traced if in_graph_checks is None else bool(in_graph_checks),
        adjoint=adjoint,
        method=method,
        solve_throw=bool(throw),
    )
    return raise_result(sim, sim.summary.result) if throw else sim


def check_inputs(
    task: Task | None = None,
    operator: Operator | None = None,
    model: AbstractFatigueModel | None = None,
    *,
    strength: AbstractStrength | None = None,
    assignment: Assignment | None = None,
    max_phases: int | None = None,
    tolerances: Tolerances | None = None,
    range_of_motion: RangeOfMotion | bool | None = None,
) -> dict:
    """Check the inputs of [`jaxfatigue.simulate`][] without simulating: every eager check
    it makes (reach, durations, phase count, options, range of motion), for example before
    a long computation or before calling `simulate` under your own `jit`.

    **Arguments:** as for `simulate` (concrete values).

    **Returns:** the options `simulate` would use, `{"max_phases", "tolerances"}` (the
    [`jaxfatigue.Tolerances`][] with every default filled in): pass them on when calling it
    with traced inputs.

    **Raises:** the `ValueError`s of `simulate`; warns as it does.
    """
    mode, mvc = assignment_options(assignment)
    o = simulation_options(task, operator, model, strength, mode, mvc, max_phases, tolerances)
    check_range_of_motion(o, range_of_motion)
    return {"max_phases": o.n, "tolerances": Tolerances(o.rtol, o.atol, o.max_steps)}


def check_range_of_motion(o: "_Options", range_of_motion, *, stacklevel: int = 4) -> None:
    """Warn when the task's hand path leaves the joints' range of motion (concrete inputs)."""
    if range_of_motion is False or is_traced((o.task.p0, o.task.pf, o.operator)):
        return
    warn_outside_range(
        o.task, o.operator, resolve_range_of_motion(range_of_motion), stacklevel=stacklevel
    )


class _Options(eqx.Module):
    task: Task
    operator: Operator
    model: AbstractFatigueModel
    strength: AbstractStrength
    n: int
    rtol: float
    atol: float
    max_steps: int
    traced: bool  # whether an input is traced: checks must then be compiled in


def simulation_options(task, operator, model, strength, mode, mvc, max_phases, tolerances):
    """Defaults and eager checks shared by `simulate` and `capacity_at`."""
    tolerances = tolerance_options(tolerances)
    task, operator, model, strength = default_inputs(task, operator, model, strength)
    durations_known = not is_traced((task.t_push, task.t_pull, task.duration, task.rest_duration))
    needed = check_phase_count(task) if durations_known else None
    if max_phases is None:
        n = needed if needed is not None else num_phases(task)  # traced: a clear error
    else:
        n = check_int("max_phases", max_phases)
        if needed is not None and n < needed:
            raise ValueError(
                f"max_phases={n} is smaller than the {needed} phases the work needs "
                f"(duration {float(task.duration):g} s): pass max_phases >= {needed}"
            )
    # Reachability of the path is checked eagerly where values are concrete (traced ones are
    # checked inside the compiled program).
    if not is_traced((task.p0, task.pf, operator.arm)):
        check_path_reachable(task.p0, task.pf, operator.arm)
    max_steps = tolerances.max_steps
    if max_steps is None:
        stiff = float(model.steps_per_second)
        seconds = 0.0 if stiff == 0 or is_traced(task.duration) else float(task.duration)
        if stiff and is_traced(task.duration):
            warnings.warn(
                f"simulate: the task's duration is traced, so the default max_steps "
                f"({32 * n + 1024}) cannot include {type(model).__name__}'s "
                f"{stiff:g} steps per second of work; pass tolerances=Tolerances(max_steps=...) "
                f"(about {stiff:g} × duration + {32 * n + 1024}) if the solve stops with "
                "'maximum number of solver steps'",
                stacklevel=3,
            )
        steps = 32 * n + 1024 + math.ceil(stiff * seconds)
    else:
        steps = int(max_steps)
    rtol, atol = tolerances.resolved()
    traced = is_traced((task, operator, model, strength))
    return _Options(task, operator, model, strength, n, rtol, atol, steps, traced)

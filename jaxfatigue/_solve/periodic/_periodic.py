"""The exact periodic fast path for Ma's model: a whole shift from one cycle's integrals.

Ma's ODE `dΓcem/dt = −k (Γ_joint/Γ_MVC) Γcem` is linear in Γcem, so
`log Γcem(t) = log Γcem(0) − k ∫₀ᵗ g` with `g = Γ_joint/Γ_MVC` while the group works (0
otherwise), and `g` repeats every cycle (rests add nothing). One cycle's integrals then give
Γcem at any time, and the cost of a case does not depend on the shift length.

Per phase (push, pull) the integrand is analytic except where a joint torque changes sign
(`|Γ|` has a kink there, and in `torque_direction` mode the working group switches). The
phase is cut at those zeros (found by bracketed secant steps from a coarse sign scan) and
at `pieces` uniform breakpoints, and each piece is integrated by `nodes`-point Gauss–Lobatto
(ends included and shared by neighbouring pieces). The shift's last phase, up to the end of
the shift, adds one piece of its own: from the phase's last breakpoint before the end, so
that it too is smooth. The same nodes carry a polynomial interpolant per piece, on which
the first risk crossing is located by bracketed secant steps, to well below a microsecond.
"""

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array

from ..._body._anthropometry import Operator
from ..._body._kinematics import check_path_reachable, path_reachable
from ..._body._range_of_motion import RangeOfMotion, warn_outside_range
from ..._body._range_of_motion import resolve as resolve_range_of_motion
from ..._body._strength import AbstractStrength
from ..._fatigue._ma import Ma2009, MaRecovery
from ..._fatigue._three_compartment import ThreeCompartment
from ..._task._assignment import Assignment, assignment_options
from ..._task._clock import cycle_start_time, lunch_start_time
from ..._task._trajectory import PULL, PUSH, REST, Task
from ..._validation import check_int, is_traced, warn_if_float32
from .._engine import (
    check_phase_count,
    constant_mvc,
    default_inputs,
    elbow_displacement,
    piecewise_applies,
    resolve_method,
)
from .._summary import RESULTS, Summary, either, raise_result, result_from_flags, roots_detail
from ..piecewise import _compartment_path as _cp
from ..samples._phase_samples import MAX_ROOTS as MAX_ROOTS
from ..samples._phase_samples import NODES as NODES
from ..samples._phase_samples import PIECES as PIECES
from ..samples._phase_samples import PhaseSamples, in_last_cycle, piece_nodes
from ..samples._phase_samples import both_phases as _both_phases
from ..samples._phase_samples import columns as _columns
from ..samples._phase_samples import locate as _locate
from ..samples._phase_samples import peaks as _peaks
from ..samples._phase_samples import shift_samples as _shift_samples
from ..samples._quadrature import (
    first_fall,
    horner,
    lobatto_tables,
    piece_interpolant,
    piece_peak,
    piece_running_integral,
)
from . import _recovery_periodic as _rp

_CROSSING_STEPS = 8  # Illinois steps for a risk crossing within a sample interval


def _cycle_start(task: Task, c, every=None):
    m = task.rest_every
    every = m if every is None else every
    return cycle_start_time(c, task.period, every, task.rest_duration, has_rest=m != 0)


def _crossings(ph: PhaseSamples, first, level, cols, k, duration, vinv: np.ndarray):
    """Normalised time of the first risk crossing in a phase of every group (shape
    `(2, nc)`: joints, then the phase's columns `cols`): bracketed secant steps on the
    margin between sample `first − 1` and the first sample past the level, with the load
    and `g` interpolated by the piece's polynomial through its nodes.

    The groups' pieces and samples are picked by one-hot sums over the few pieces and
    samples, not gathers: under `vmap` XLA's CPU gathers cost more than the sums."""
    nodes = vinv.shape[0]
    n_p = ph.b.shape[0] - 1
    powers = np.arange(nodes).reshape(-1, 1, 1)
    piece = jnp.clip((first - 1) // (nodes - 1), 0, n_p - 1)  # (2, nc)

    def pick(values, index):  # values (n, ...) → values[index] per group, (..., 2, nc)
        hot = np.arange(values.shape[0]).reshape((-1,) + (1,) * (values.ndim - 1)) == index
        return jnp.sum(jnp.where(hot, values, 0.0), axis=0)

    col = np.asarray(cols)
    lo = pick(ph.u[:, None, None], jnp.maximum(first - 1, 0))
    hi = pick(ph.u[:, None, None], first)
    a_p = pick(ph.b[:-1, None, None], piece)
    b_p = pick(ph.b[1:, None, None], piece)
    half = jnp.maximum((b_p - a_p) / 2, 1e-300)
    g_n = pick(ph.g_nodes[..., col], piece[None])  # (N, 2, nc)
    l_n = pick(ph.load_nodes[..., col], piece[None])
    cum_a = pick(ph.cum[..., col], piece * (nodes - 1))
    # Monomial coefficients, the matrix product unrolled (a small contraction under `vmap`
    # would cost XLA transposes of the batch).
    cg = jnp.stack([sum(float(v) * g_n[n] for n, v in enumerate(row)) for row in vinv])
    cl = jnp.stack([sum(float(v) * l_n[n] for n, v in enumerate(row)) for row in vinv])
    prim_c = cg / (powers + 1)  # ∫_{-1}^{s} Σ c_k x^k dx = Σ c_k (s^{k+1} − (−1)^{k+1})/(k+1)
    prim_0 = jnp.sum(prim_c * (-1.0) ** (powers + 1), axis=0)

    rate = k * duration  # (2, 1): outside `margin`, which closes over floats only

    def margin(uu):
        s = jnp.clip((uu - a_p) / half - 1.0, -1.0, 1.0)
        integral = cum_a + half * (horner(prim_c, s) * s - prim_0)
        load = jnp.maximum(horner(cl, s), 1e-300)
        return level - jnp.log(load) - rate * integral

    # Bracketed secant (Illinois) on the margin, which is smooth within the piece. As a
    # loop, not unrolled: the sweep's kernel ran 4 % faster so (alternating runs, 40,960
    # layouts: 5.69–5.78 against 5.91–6.01 µs per case), with the same outputs.
    u_star = first_fall(margin, lo, hi, _CROSSING_STEPS, unroll=False)
    return jnp.where(first == 0, 0.0, u_star)


def periodic_summary(
    task: Task | None = None,
    operator: Operator | None = None,
    model: Ma2009 | MaRecovery | ThreeCompartment | None = None,
    strength: AbstractStrength | None = None,
    *,
    assignment: Assignment | None = None,
    pieces: int = PIECES,
    nodes: int = NODES,
    max_roots: int = MAX_ROOTS,
    range_of_motion: RangeOfMotion | bool | None = None,
    max_phases: int | None = None,
    throw: bool = True,
) -> Summary:
    """The outcome of a whole shift from one cycle's samples, exactly (no time stepping).

    Differentiable, and cheap to `vmap`: for Ma's models the cost of a case does not grow
    with `task.duration`; for the three-compartment model it grows with the number of
    phases, by a closed-form update per piece (see [`jaxfatigue.simulate`][]'s
    `method="piecewise"`). For Ma's models the cycles between rests and before the lunch
    are traced: another rest schedule or lunch reuses the compiled program (one each for a
    task with rests, a lunch, or both). Checks its inputs as [`jaxfatigue.simulate`][] does
    (eagerly for concrete values, compiled in with `eqx.error_if` under a trace);
    [`jaxfatigue.sweep`][] flags bad cases instead of raising.

    **Arguments:**

    - `task`, `operator`: the [`jaxfatigue.Task`][] (rest schedules included) and
      [`jaxfatigue.Operator`][] (defaults, as in [`jaxfatigue.simulate`][]: the paper's task
      and [`jaxfatigue.winter_operator`][]`()`).
    - `model`: a [`jaxfatigue.Ma2009`][] (default, `Ma2009()`) or
      [`jaxfatigue.MaRecovery`][] (their ODE is linear in Γcem: closed forms over the
      shift), or a [`jaxfatigue.ThreeCompartment`][] with
      `LD == LR` and `r_rule="rest"` (the exact piecewise-linear engine; its
      `risk_cycles` counts the cycles before the risk within the shift, `inf` beyond it).
    - `strength`: the strength model (default [`jaxfatigue.ChaffinStrength`][] of the
      operator's sex).
    - `assignment`: the [`jaxfatigue.Assignment`][] (group assignment and MVC; default
      `Assignment()`: by phase, MVC at the current posture).
    - `pieces`, `nodes`: uniform pieces per phase (`>= 1`) and Gauss–Lobatto nodes per
      piece (both ends included, `>= 3`); the phase is also cut at every torque zero (up to
      `max_roots` per phase, both joints together, `>= 0`) and at the shift's end (static).
    - `range_of_motion`: as in [`jaxfatigue.simulate`][] (default: warn outside the AAOS
      ranges; `False`: no check).
    - `max_phases`: for the three-compartment model, the static number of phases to
      integrate (default: the task's own count; pass it when durations are traced).
    - `throw`: whether a problem the engine finds (Γ_MVC ≤ 0 on the path, more torque
      sign changes in a phase than `max_roots`, a three-compartment case beyond the
      piecewise engine) raises (default), or is returned in the summary's `result` (a
      [`jaxfatigue.RESULTS`][] item) for the caller to handle, as a batch does. The input
      checks (reach, durations, forces, rates) raise either way.

    **Returns:** a [`jaxfatigue.Summary`][] (its `elbow_displacement`, `cycle_integral`,
    `risk_cycles` and `result` included).

    **Raises:** `TypeError` for another model or an `assignment` that is not an
    [`jaxfatigue.Assignment`][]; `ValueError` for `pieces`, `nodes` or `max_roots` out of
    range, an unreachable `p0`/`pf`, a path
    through the arm's inner unreachable disc, and (with `throw=True`) Γ_MVC ≤ 0 on the path
    or more torque sign changes in a phase than `max_roots`. Under a trace the same checks
    are Equinox runtime errors.

    **References:** Ma et al. 2009, doi:10.1016/j.ergon.2008.04.004; G. H. Golub,
    J. H. Welsch, *Calculation of Gauss quadrature rules*, Math. Comp. 23:221-230, 1969,
    doi:10.1090/S0025-5718-69-99647-1 (Gauss–Lobatto: §4)
    """
    mode, mvc = assignment_options(assignment)
    warn_if_float32()
    task, operator, model, strength = default_inputs(task, operator, model, strength)
    if isinstance(model, ThreeCompartment):
        if task.lunch_after:
            raise ValueError(_NO_LUNCH_3CC)
        if not piecewise_applies(model):
            resolve_method(model, "piecewise")  # raises, saying why
        max_phases = _phase_count(task, max_phases)
    elif not getattr(model, "exact_periodic", False):
        raise TypeError(
            f"the periodic fast path needs a Ma2009, MaRecovery or ThreeCompartment model, "
            f"got {type(model).__name__}; use simulate (or sweep with method='ode')"
        )
    _check_quadrature(pieces, nodes, max_roots)
    task, counts = traced_schedule(task, model)
    if is_traced((task, operator, model, strength)):
        # One compiled program with its checks: under an eager `jax.grad` or `jax.vmap` the
        # checks would otherwise run (and compile) operation by operation.
        return _checked_summary(
            task, operator, model, strength, counts, mode=mode, mvc=mvc, pieces=pieces,
            nodes=nodes, max_roots=max_roots, max_phases=max_phases, throw=bool(throw),
        )  # fmt: skip
    check_path_reachable(task.p0, task.pf, operator.arm)
    warn_outside_range(task, operator, resolve_range_of_motion(range_of_motion))
    s = _periodic_summary_jit(
        task,
        operator,
        model,
        strength,
        mode=mode,
        mvc=mvc,
        pieces=pieces,
        nodes=nodes,
        max_roots=max_roots,
        max_phases=max_phases,
        **counts,
    )
    return raise_result(s, s.result, roots_detail(max_roots)) if throw else s


_REACH_MESSAGES = (
    "",
    "p0 is out of the arm's reach",
    "pf is out of the arm's reach",
    "the path from p0 to pf passes through the arm's unreachable inner disc",
)


def _phase_count(task, max_phases):
    """The static phase count for the three-compartment engine."""
    if max_phases is not None:
        return check_int("max_phases", max_phases)
    if is_traced((task.t_push, task.t_pull, task.duration, task.rest_duration)):
        raise ValueError(
            "the three-compartment model needs a static phase count: pass max_phases= when "
            "the task's durations are traced"
        )
    return check_phase_count(task)


def traced_schedule(task: Task, model) -> tuple[Task, dict]:
    """For Ma's models: `task` with its static counts of cycles between rests and before
    the lunch reduced to markers (1: there are rests, a lunch), and the counts themselves as
    arrays for [`periodic_summary_unchecked`][]'s `rest_cycles` and `lunch_cycles`, so that
    one compiled program serves every rest schedule and lunch of a model and mode (3 in all:
    rests, a lunch, both). The three-compartment engine keeps them static."""
    if isinstance(model, ThreeCompartment):
        return task, {}
    counts, markers = {}, {}
    if task.rest_every:
        counts["rest_cycles"], markers["rest_every"] = jnp.asarray(task.rest_every), 1
    if task.lunch_after:
        counts["lunch_cycles"], markers["lunch_after"] = jnp.asarray(task.lunch_after), 1
    return (dataclasses.replace(task, **markers) if markers else task), counts


def _check_quadrature(pieces, nodes, max_roots):
    for name, value, low in (
        ("pieces", pieces, 1),
        ("nodes", nodes, 3),
        ("max_roots", max_roots, 0),
    ):
        check_int(name, value, minimum=low)


def periodic_summary_unchecked(
    task: Task,
    operator: Operator,
    model: Ma2009,
    strength: AbstractStrength,
    *,
    mode: str = "phase",
    mvc: str = "variable",
    pieces: int = PIECES,
    nodes: int = NODES,
    max_roots: int = MAX_ROOTS,
    max_phases: int | None = None,
    loop: str = "scan",
    cem0: Array | None = None,
    lunch_cycles: Array | None = None,
    rest_cycles: Array | None = None,
) -> Summary:
    """`periodic_summary` without input checks (the sweep and the layout search mask
    invalid cases themselves). For the three-compartment model `max_phases` is required
    and `loop="while"` is cheaper under `vmap` (forward-mode differentiable only). `cem0`
    (`(2, 2)`, N·m; Ma's models, a task without a lunch): Γcem at the start instead of the
    rested Γ_MVC, or a function giving it from the rested Γ_MVC `(2, 2)` (Ma2009) or from
    the cycle (`_recovery_periodic.Cycle`, MaRecovery). `lunch_cycles` (a task with a
    lunch): the cycles before the lunch as a (traced) number instead of the static
    `task.lunch_after`, so that one compiled program serves every lunch (the sweep).
    `rest_cycles` (Ma's models, a task with rests): likewise the cycles between rests,
    traced, in place of the static `task.rest_every` (which then says only that there are
    rests): one program serves every rest schedule."""
    if rest_cycles is not None and (task.rest_every == 0 or isinstance(model, ThreeCompartment)):
        raise ValueError("rest_cycles needs a task with rests (rest_every > 0) and Ma's models")
    if task.lunch_after:
        if isinstance(model, ThreeCompartment):
            raise ValueError(_NO_LUNCH_3CC)
        return _lunch_summary(
            task, operator, model, strength, lunch_cycles, mode=mode, mvc=mvc, pieces=pieces,
            nodes=nodes, max_roots=max_roots, rest_cycles=rest_cycles,
        )  # fmt: skip
    if isinstance(model, ThreeCompartment):
        return _cp.summary(
            task, operator, model, strength, mode=mode, mvc_c=initial_constant_mvc(task, operator,
            strength, mvc), n=max_phases, pieces=pieces, nodes=nodes, max_roots=max_roots,
            loop=loop,
        )  # fmt: skip
    if isinstance(model, MaRecovery):
        return _recovery_summary(
            task, operator, model, strength, mode=mode, mvc=mvc, pieces=pieces, nodes=nodes,
            max_roots=max_roots, cem0=cem0, every=rest_cycles,
        )  # fmt: skip
    mvc_c = initial_constant_mvc(task, operator, strength, mvc)
    k = model.k_per_second  # (2, 1)
    c_end, kind_end, u_end = _locate(task, task.duration, rest_cycles)
    # The last phase to the shift's end: one piece of the phase that holds it, rather than a
    # breakpoint at the end in both phases.
    phases, end = _shift_samples(
        task, operator, strength, mode, mvc_c, pieces, nodes, max_roots, end=(kind_end, u_end)
    )  # fmt: skip
    push, pull = phases
    durations = (task.t_push, task.t_pull)
    per_cycle = task.t_push * push.total + task.t_pull * pull.total  # s
    offsets = (jnp.zeros((2, 2)), task.t_push * push.total)
    partial = jnp.where(
        kind_end == PUSH,
        task.t_push * end.at_end,
        jnp.where(kind_end == PULL, offsets[1] + task.t_pull * end.at_end, per_cycle),
    )
    total = c_end * per_cycle + jnp.where(kind_end == REST, 0.0, partial)
    if mvc_c is None:
        mvc0 = jnp.stack([push.mvc[0][:, 0], pull.mvc[0][:, 1]], axis=1)
    else:
        mvc0 = mvc_c
    if callable(cem0):
        cem0 = cem0(mvc0)
    log_mvc0 = jnp.log(jnp.maximum(mvc0 if cem0 is None else cem0, 1e-300))
    cem_final = jnp.exp(log_mvc0 - k * total)

    peak, peak_torque = _peaks(phases, c_end, kind_end, u_end, mode, end)
    risk = jnp.full((2, 2), jnp.inf)
    risk_cycles = jnp.full((2, 2), jnp.inf)
    least = jnp.full((2, 2), jnp.inf)
    xi, _, vinv = lobatto_tables(nodes)
    for kind, ph, dur, off in zip((PUSH, PULL), phases, durations, offsets, strict=True):
        cols = _columns(kind, mode)
        load, active = ph.load[:, :, cols], ph.active[:, :, cols]
        works = active & (load > 0)

        # Margin in cycle c at sample s: h = A − k c I − φ(s), φ = log Γ_joint + k T ∫₀^u g.
        a_level = (log_mvc0 - k * off)[:, cols]
        phi = _log_phi(load, works, k * dur * ph.cum[:, :, cols])
        psi = jnp.max(phi, axis=0)
        decay = (k * per_cycle)[:, cols]
        # (Guarded so that a group that never works, ψ = −inf, gives no NaN gradient.)
        works_here = jnp.isfinite(psi)
        gap = jnp.where(works_here, a_level - jnp.where(works_here, psi, 0.0), 1.0)
        safe_decay = jnp.where(decay > 0, decay, 1.0)
        c_real = jnp.where(gap <= 0, 0.0, jnp.where(decay > 0, gap / safe_decay, jnp.inf))
        c_real = jnp.where(works_here, c_real, jnp.inf)
        c_star = jnp.ceil(c_real)
        level = a_level - jnp.where(jnp.isfinite(c_star), c_star, 0.0) * decay  # (2, nc)
        hit = phi >= level
        hit = jnp.where(jnp.any(hit, axis=0), hit, phi == psi)  # rounding at the maximum
        first = jnp.argmax(hit, axis=0)  # (2, nc)

        u_star = _crossings(ph, first, level, cols, k, dur, vinv)
        t_star = (
            _cycle_start(task, c_star, rest_cycles)
            + jnp.where(kind == PULL, task.t_push, 0.0)
            + (u_star * dur)
        )
        # A phase that would start exactly at the end of the shift does not happen.
        in_time = (t_star < task.duration) | ((t_star <= task.duration) & (u_star > 0))
        any_work = jnp.any(works, axis=0)
        reached = jnp.isfinite(c_star) & in_time & any_work
        risk = risk.at[:, cols].min(jnp.where(reached, t_star, jnp.inf))
        risk_cycles = risk_cycles.at[:, cols].min(jnp.where(any_work, c_real, jnp.inf))

        # Least margin: log(Γcem/Γ_joint) = A − k c I − φ(s) falls with the cycle c, so each
        # sample's least is in the last cycle that reaches it: the one under way at the end
        # (index c_end, c_end cycles completed) where the shift ends after the sample in
        # it, else the one before (also when the shift ends in a rest).
        last = in_last_cycle(kind, kind_end, ph.u, u_end)
        c_s = jnp.where(last, c_end, c_end - 1.0)[:, None, None]  # (S, 1, 1)
        seen = works & (c_s >= 0)
        log_m = jnp.where(seen, a_level[None] - c_s * decay[None] - phi, jnp.inf)
        least = least.at[:, cols].min(_margin(jnp.min(log_m, axis=0)))
        # Between the samples: the largest φ of the piece holding the least margin, located
        # on its interpolant (a shallow dip of the margin between two nodes is not
        # missed), in the last cycle that reaches it.
        n_p = ph.b.shape[0] - 1
        col = np.asarray(cols)
        half = ((ph.b[1:] - ph.b[:-1]) / 2)[:, None, None]
        per_piece = (ph.load_nodes[..., col], ph.g_nodes[..., col],
                     ph.cum[:: nodes - 1][:-1][..., col], half)  # fmt: skip
        ok = jnp.all(piece_nodes(works, n_p, nodes), axis=1)  # (P, 2, nc)

        def to_nodes(x, n_p=n_p):
            return jnp.moveaxis(piece_nodes(x, n_p, nodes), 1, 0)

        top, s_pk, hot = piece_peak(
            _piece_phi, per_piece, (k * dur,), xi, to_nodes(phi), ok, score=to_nodes(-log_m)
        )
        lo = jnp.sum(jnp.where(hot, ph.b[:-1, None, None], 0.0), axis=0)
        u_pk = lo + jnp.sum(jnp.where(hot, half, 0.0), axis=0) * (s_pk + 1.0)
        c_p = jnp.where(in_last_cycle(kind, kind_end, u_pk, u_end), c_end, c_end - 1.0)
        log_p = jnp.where(jnp.isfinite(top) & (c_p >= 0), a_level - c_p * decay - top, jnp.inf)
        least = least.at[:, cols].min(_margin(log_p))
    # The end piece's samples, in the cycle under way at the end (every group: the mask
    # keeps those that work in that phase; none in a rest, nor in a phase that would begin
    # exactly at the end: it does not happen).
    end_pull = kind_end == PULL
    works = end.active & (end.load > 0) & (u_end > 0)
    phi = _log_phi(end.load, works, k * jnp.where(end_pull, task.t_pull, task.t_push) * end.cum)
    level = log_mvc0 - k * jnp.where(end_pull, offsets[1], 0.0) - c_end * k * per_cycle
    least = jnp.minimum(least, _margin(jnp.min(jnp.where(works, level - phi, jnp.inf), axis=0)))
    half = (end.u[-1] - end.u[0]) / 2  # and between its nodes, as for the phases
    g_end = jnp.where(end.active, end.load / end.mvc, 0.0)
    per_piece = (end.load[None], g_end[None], end.cum[:1], jnp.reshape(half, (1, 1, 1)))
    rate = k * jnp.where(end_pull, task.t_pull, task.t_push)
    ok = jnp.all(works, axis=0)[None]
    top, _, _ = piece_peak(_piece_phi, per_piece, (rate,), xi, phi[:, None], ok)
    least = jnp.minimum(least, _margin(jnp.where(jnp.isfinite(top), level - top, jnp.inf)))
    return Summary(
        mvc_initial=mvc0,
        cem_final=cem_final,
        torque_peak=peak_torque,
        risk_time=risk,
        elbow_displacement=elbow_displacement(task, operator, check=False),
        least_margin=least,
        peak_load=peak,
        cycle_integral=per_cycle,
        risk_cycles=risk_cycles,
        result=result_from_flags(push.flags | pull.flags),
    )


def _piece_phi(load_nodes, g_nodes, cum_start, half, rate):
    """`φ(s) = log Γ_joint(s) + rate ∫₀^u g` on each piece (`s ∈ [−1, 1]` its local
    coordinate), from the interpolating polynomials through the pieces' nodes
    (`load_nodes`, `g_nodes` `(P, N, 2, nc)`; `cum_start` `(P, 2, nc)`, ∫g at each piece's
    start; `half` the pieces' half-lengths, broadcastable; `rate` `k T`, `(2, 1)`)."""
    load = piece_interpolant(load_nodes)
    integral = piece_running_integral(g_nodes, cum_start, half)
    return lambda s: jnp.log(jnp.maximum(load(s), 1e-300)) + rate * integral(s)


def _log_phi(load, works, integral):
    """φ = log Γ_joint + k T ∫₀^u g (`integral`) where a group works, −inf elsewhere (the
    log guarded, so that a group that does not work gives no NaN gradient)."""
    return jnp.where(works, jnp.log(jnp.where(works, load, 1.0)) + integral, -jnp.inf)


def _margin(low):
    """Γcem/Γ_joint − 1 from its least log, `low` (inf where no sample was seen)."""
    fin = jnp.isfinite(low)
    return jnp.where(fin, jnp.expm1(jnp.where(fin, low, 0.0)), jnp.inf)


def initial_constant_mvc(task, operator, strength, mvc):
    """The constant Γ_MVC (`(2, 2)`, or `None` for the posture-dependent one)."""
    if mvc != "constant":
        return None
    return jnp.broadcast_to(constant_mvc(task, operator, strength, check=False)[:, None], (2, 2))


def recovery_cycle(
    task, operator, model, strength, *, mode, mvc, pieces=PIECES, nodes=NODES,
    max_roots=MAX_ROOTS,
):  # fmt: skip
    """One cycle of a [`jaxfatigue.MaRecovery`][] task (`_recovery_periodic.Cycle`), which
    the rest schedule does not change, and the two phases' samples."""
    mvc_c = initial_constant_mvc(task, operator, strength, mvc)
    push, pull = _both_phases(task, operator, strength, mode, mvc_c, pieces, nodes, max_roots)
    if mvc_c is None:
        mvc0 = jnp.stack([push.mvc[0][:, 0], pull.mvc[0][:, 1]], axis=1)
        mvc_rest = push.mvc[0]  # during a rest the hand is at p0
    else:
        mvc0 = mvc_rest = mvc_c
    return _rp.cycle(push, pull, task, model, mvc0, mvc_rest, nodes), push, pull


def _recovery_summary(
    task, operator, model, strength, *, mode, mvc, pieces, nodes, max_roots, cem0=None,
    every=None,
):  # fmt: skip
    """`periodic_summary_unchecked` for [`jaxfatigue.MaRecovery`][] (see `_recovery_periodic`);
    `cem0`: Γcem at the start, or a function of the cycle giving it (default: Γ_MVC);
    `every`: the cycles between rests, traced (default: the static `task.rest_every`)."""
    cyc, push, pull = recovery_cycle(
        task, operator, model, strength, mode=mode, mvc=mvc, pieces=pieces, nodes=nodes,
        max_roots=max_roots,
    )  # fmt: skip
    mvc0 = cyc.mvc0
    if cem0 is not None:
        cyc = eqx.tree_at(lambda c: c.mvc0, cyc, cem0(cyc) if callable(cem0) else cem0)
    out = _rp.outcome(
        cyc, task.duration, float(task.rest_every) if every is None else every,
        task.rest_duration, mode=mode, has_rest=None if every is None else True,
    )  # fmt: skip
    c_end, kind_end, u_end = _locate(task, task.duration, every)
    peak, peak_torque = _peaks((push, pull), c_end, kind_end, u_end, mode)
    return Summary(
        mvc_initial=mvc0,
        cem_final=out.cem_final,
        torque_peak=peak_torque,
        risk_time=out.risk_time,
        elbow_displacement=elbow_displacement(task, operator, check=False),
        least_margin=out.margin,
        peak_load=peak,
        cycle_integral=task.t_push * push.total + task.t_pull * pull.total,
        risk_cycles=out.risk_cycles,
        result=result_from_flags(push.flags | pull.flags),
    )


_NO_LUNCH_3CC = (
    "the three-compartment fast engine has one rest length and takes no lunch break: use "
    "simulate(method='ode')"
)


def _lunch_summary(task, operator, model, strength, lunch_cycles=None, **options):
    """A shift with a lunch: the morning (`lunch_after` cycles, from rest), the lunch (Ma2009
    pauses; MaRecovery recovers towards the Γ_MVC at `p0`, in closed form), then the
    afternoon, which starts the schedule afresh from the capacity after the lunch. Each part
    is a lunch-free shift of the exact periodic path, both from one `lax.scan` of two steps
    (the capacity carried across the lunch): the compiled program holds the path once, not
    twice (about half the compile time). `lunch_cycles`: the cycles before the lunch, traced
    (default: the static `task.lunch_after`)."""
    lunch = task.lunch_duration
    every = options.get("rest_cycles")
    if lunch_cycles is None and every is None:
        n, start = task.lunch_after, task.lunch_start
    else:
        n = task.lunch_after if lunch_cycles is None else lunch_cycles
        every = task.rest_every if every is None else every
        start = lunch_start_time(n, task.period, every, task.rest_duration)
    recovers = isinstance(model, MaRecovery)

    def part(after, xs):
        duration, first = xs  # the part's length (s); whether it is the morning

        if recovers:

            def cem0(cyc):
                recovered = cyc.mvc_rest + (after - cyc.mvc_rest) * jnp.exp(-cyc.r * lunch)
                return jnp.where(first, cyc.mvc0, recovered)

        else:

            def cem0(mvc0):
                return jnp.where(first, mvc0, after)

        s = periodic_summary_unchecked(
            task.without_lunch(duration), operator, model, strength, cem0=cem0, **options
        )
        return s.cem_final.astype(after.dtype), s

    lengths = jnp.stack(jnp.broadcast_arrays(start, task.duration - start - lunch))
    _, parts = jax.lax.scan(part, jnp.zeros((2, 2)), (lengths, jnp.array([True, False])))
    morning, afternoon = (jax.tree_util.tree_map(lambda x, i=i: x[i], parts) for i in (0, 1))
    in_morning = jnp.isfinite(morning.risk_time)
    return Summary(
        mvc_initial=morning.mvc_initial,
        cem_final=afternoon.cem_final,
        torque_peak=jnp.maximum(morning.torque_peak, afternoon.torque_peak),
        risk_time=jnp.where(in_morning, morning.risk_time, start + lunch + afternoon.risk_time),
        elbow_displacement=morning.elbow_displacement,
        least_margin=jnp.minimum(morning.least_margin, afternoon.least_margin),
        peak_load=jnp.maximum(morning.peak_load, afternoon.peak_load),
        cycle_integral=morning.cycle_integral,
        risk_cycles=jnp.where(in_morning, morning.risk_cycles, n + afternoon.risk_cycles),
        result=either(morning.result, afternoon.result),
    )


# An eager call compiles once (and is cached) rather than dispatching op by op.
_periodic_summary_jit = eqx.filter_jit(periodic_summary_unchecked)


@eqx.filter_jit
def _checked_summary(
    task, operator, model, strength, counts, *, mode, mvc, pieces, nodes, max_roots, max_phases,
    throw,
):  # fmt: skip
    """[`periodic_summary`][] for traced inputs: the checks compiled in (`eqx.error_if`);
    `counts` as [`traced_schedule`][] gives them."""
    start = None
    if "lunch_cycles" in counts:
        every = counts.get("rest_cycles", 0)
        start = lunch_start_time(counts["lunch_cycles"], task.period, every, task.rest_duration)
    task, model = task.validated(lunch_start=start), model.validated()
    task = reach_checked(task, operator)
    s = periodic_summary_unchecked(
        task, operator, model, strength, mode=mode, mvc=mvc, pieces=pieces, nodes=nodes,
        max_roots=max_roots, max_phases=max_phases, **counts,
    )  # fmt: skip
    return s.result.error_if(s, s.result != RESULTS.successful) if throw else s


def reach_checked(task: Task, operator: Operator) -> Task:
    """`task`, through a compiled check (`eqx.branched_error_if`) that names what is out of
    reach: p0, pf or the path through the inner disc. Everything computed from the returned
    task waits for the check, so its message comes before those of later checks that the
    same bad input would trip (a posture's inverse kinematics)."""
    ok0, okf, ok_path = path_reachable(task.p0, task.pf, operator.arm)
    code = jnp.where(~ok0, 1, jnp.where(~okf, 2, jnp.where(~ok_path, 3, 0)))
    return eqx.branched_error_if(task, code > 0, code, _REACH_MESSAGES)

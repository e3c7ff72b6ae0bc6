"""The exact periodic fast path for Ma's model: a whole shift from one cycle's integrals.

Ma's ODE `dΓcem/dt = −k (Γ_joint/Γ_MVC) Γcem` is linear in Γcem, so
`log Γcem(t) = log Γcem(0) − k ∫₀ᵗ g` with `g = Γ_joint/Γ_MVC` while the group works (0
otherwise), and `g` repeats every cycle (rests add nothing). One cycle's integrals then give
Γcem at any time, and the cost of a case does not depend on the shift length.

Per phase (push, pull) the integrand is analytic except where a joint torque changes sign
(`|Γ|` has a kink there, and in `torque_direction` mode the working group switches). The
phase is cut at those zeros (found by bracketed secant steps from a coarse sign scan), at
`pieces` uniform breakpoints and at the end of the shift, and each piece is integrated by
`nodes`-point Gauss–Lobatto (ends included and shared by neighbouring pieces). The same
nodes carry a polynomial interpolant per piece, on which the first risk crossing is located
by bracketed secant steps, to well below a microsecond.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float, Int

from . import _recovery_periodic as _rp
from ._anthropometry import Operator
from ._fatigue import Ma2009, MaRecovery
from ._kinematics import check_path_reachable, is_reachable
from ._pointwise import phase_torque
from ._quadrature import (
    cumulative_integral,
    first_fall,
    horner,
    lobatto_tables,
    sorted_small,
    torque_zeros,
)
from ._range_of_motion import RangeOfMotion, warn_outside_range
from ._range_of_motion import resolve as resolve_range_of_motion
from ._simulate import MODES, MVC_MODES, constant_mvc, group_loads, working_groups
from ._strength import AbstractStrength
from ._trajectory import PULL, PUSH, REST, Task
from ._validation import check_choice, is_traced, warn_if_float32

#: Default quadrature: uniform pieces per phase and Gauss–Lobatto nodes per piece (ends
#: included and shared with the neighbours, so 5 new samples a piece; exact to degree 9). With
#: these the per-cycle integrals agree with a 64-piece, 16-node rule to better than 1e-9
#: relative on 800 random layouts (6e-10 at worst; tests/test_periodic.py checks 1e-8). Fewer
#: samples miss 1e-9: 3 pieces of 6 nodes give 1.5e-9 to 2e-8, 4 pieces of 5 nodes 4e-8 to 9e-8.
PIECES, NODES, MAX_ROOTS = 4, 6, 2
_CROSSING_STEPS = 8  # Illinois steps for a risk crossing within a sample interval


class PeriodicSummary(eqx.Module):
    """The shift's outcome per joint × group (`(2, 2)`: rows shoulder/elbow, columns
    push/pull), from [`jaxfatigue.periodic_summary`][].

    - `mvc_initial`: Γcem(0), N·m.
    - `cem_final`: Γcem at the end of the shift, N·m.
    - `risk_time`: first time (s) Γcem falls to the working group's Γ_joint; `inf` if not
      within the shift.
    - `peak_load`: largest relative load Γ_joint/Γ_MVC while the group works (0 if never).
    - `torque_peak`: largest Γ_joint (N·m) while the group works (0 if never).
    - `cycle_integral`: `∫ g dt` over one cycle (s), the per-cycle decay of `log Γcem` is
      `k` times it.
    - `risk_cycles`: the (real-valued) number of cycles at which the risk would first be
      reached, ignoring the shift's end (`inf` if never); smooth in the task, for
      optimisation.
    - `flags`: int bit mask of problems found (see `jaxfatigue.sweep` reasons): `256` if a
      torque changes sign more often in a phase than the quadrature resolves, `128` if
      Γ_MVC ≤ 0 somewhere on the path.
    """

    mvc_initial: Float[Array, "2 2"]
    cem_final: Float[Array, "2 2"]
    risk_time: Float[Array, "2 2"]
    peak_load: Float[Array, "2 2"]
    torque_peak: Float[Array, "2 2"]
    cycle_integral: Float[Array, "2 2"]
    risk_cycles: Float[Array, "2 2"]
    flags: Int[Array, ""]


FLAG_MVC = 128
FLAG_ROOTS = 256


class _Phase(eqx.Module):
    """One phase kind's samples: breakpoints `b` (P+1), nodes `x` (P, N), and at the samples
    `[x_i0 = b_i, x_i1 … x_iN−2]` per piece then `b_P` (S = P (N−1) + 1) the loads, Γ_MVC
    and working mask."""

    b: Float[Array, " P+1"]
    u: Float[Array, " S"]
    load: Float[Array, "S 2 2"]
    mvc: Float[Array, "S 2 2"]
    active: Bool[Array, "S 2 2"]
    g_nodes: Float[Array, "P N 2 2"]
    load_nodes: Float[Array, "P N 2 2"]
    cum: Float[Array, "S 2 2"]  # ∫₀^u g du at every sample
    total: Float[Array, "2 2"]  # ∫₀¹ g du
    at_end: Float[Array, "2 2"]  # ∫₀^u_end g du
    flags: Int[Array, ""]


def _phase(task, operator, strength, kind, u_end, mode, mvc_c, pieces, nodes, max_roots):
    xi = lobatto_tables(nodes)[0]
    roots, too_many = torque_zeros(task, operator, kind, max_roots)
    ends = [] if u_end is None else [u_end[None]]  # None: no breakpoint at the shift's end
    b = sorted_small(jnp.concatenate([jnp.linspace(0.0, 1.0, pieces + 1), roots, *ends]))
    a_, b_ = b[:-1], b[1:]
    half = (b_ - a_) / 2
    x = a_[:, None] + half[:, None] * (jnp.asarray(xi)[None, :] + 1.0)  # (P, N), x[:, 0] = a_
    n_p = b.shape[0] - 1
    u = jnp.concatenate([x[:, :-1].reshape(-1), b[-1:]])  # each piece's nodes but its last

    def at(ui):
        tau, q = phase_torque(task, operator, kind, ui, angles=True)
        mvc = strength(q) if mvc_c is None else mvc_c
        return group_loads(tau, mode=mode), mvc, working_groups(tau, kind, mode=mode)

    load, mvc, active = jax.vmap(at)(u)
    g = jnp.where(active, load / mvc, 0.0)
    node_idx = (np.arange(n_p)[:, None] * (nodes - 1) + np.arange(nodes)[None, :]).reshape(-1)
    g_nodes = g[node_idx].reshape(n_p, nodes, 2, 2)
    load_nodes = load[node_idx].reshape(n_p, nodes, 2, 2)
    cum_b, cum = cumulative_integral(g_nodes, half, nodes)
    end_idx = jnp.clip(jnp.searchsorted(b, 1.0 if u_end is None else u_end, side="left"), 0, n_p)
    flags = jnp.where(too_many, FLAG_ROOTS, 0) | jnp.where(jnp.any(mvc <= 0), FLAG_MVC, 0)
    return _Phase(
        b, u, load, mvc, active, g_nodes, load_nodes, cum, cum_b[-1], cum_b[end_idx], flags
    )


def _locate(task: Task, t):
    """Completed cycles before time `t` (s), the phase kind at `t` and its normalised time."""
    period = task.period
    m = task.rest_every
    if m == 0:
        c = jnp.floor(t / period)
        r = t - c * period
        in_rest = jnp.asarray(False)
    else:
        block = m * period + task.rest_duration
        nb = jnp.floor(t / block)
        r_b = t - nb * block
        in_rest = r_b >= m * period
        cb = jnp.where(in_rest, m, jnp.floor(r_b / period))
        c = nb * m + cb
        r = jnp.where(in_rest, 0.0, r_b - cb * period)
    push = r < task.t_push
    kind = jnp.where(in_rest, REST, jnp.where(push, PUSH, PULL))
    u = jnp.where(push, r / task.t_push, (r - task.t_push) / task.t_pull)
    return c, kind, jnp.clip(jnp.where(in_rest, 0.0, u), 0.0, 1.0)


def _cycle_start(task: Task, c):
    m = task.rest_every
    rests = jnp.floor(c / m) * task.rest_duration if m else 0.0
    return c * task.period + rests


def _crossing(ph: _Phase, first, level, jg, k, duration, vinv: np.ndarray):
    """Normalised time of the first risk crossing of group `jg` (0…3, joint-major) in a
    phase: bracketed secant steps on the margin between sample `first − 1` and the first
    sample past the level, with the load and `g` interpolated by the piece's polynomial
    through its nodes."""
    nodes = vinv.shape[0]
    powers = np.arange(nodes)
    j, gi = jg // 2, jg % 2
    piece = jnp.clip((first - 1) // (nodes - 1), 0, ph.b.shape[0] - 2)
    lo, hi = ph.u[jnp.maximum(first - 1, 0)], ph.u[first]
    a_p, b_p = ph.b[piece], ph.b[piece + 1]
    half = jnp.maximum((b_p - a_p) / 2, 1e-300)
    cg = jnp.asarray(vinv) @ ph.g_nodes[piece, :, j, gi]
    cl = jnp.asarray(vinv) @ ph.load_nodes[piece, :, j, gi]
    cum_a = ph.cum[piece * (nodes - 1), j, gi]
    prim_c = cg / (powers + 1)  # ∫_{-1}^{s} Σ c_k x^k dx = Σ c_k (s^{k+1} − (−1)^{k+1})/(k+1)
    prim_0 = jnp.sum(prim_c * (-1.0) ** (powers + 1))

    def margin(uu):
        s = jnp.clip((uu - a_p) / half - 1.0, -1.0, 1.0)
        integral = cum_a + half * (horner(prim_c, s) * s - prim_0)
        load = jnp.maximum(horner(cl, s), 1e-300)
        return level - jnp.log(load) - k[j, 0] * duration * integral

    # Bracketed secant (Illinois) on the margin, which is smooth within the piece.
    u_star = first_fall(margin, lo, hi, _CROSSING_STEPS)
    return jnp.where(first == 0, 0.0, u_star)


def periodic_summary(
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
    range_of_motion: RangeOfMotion | bool | None = None,
) -> PeriodicSummary:
    """The outcome of a whole shift of Ma's model from one cycle, exactly (no time stepping).

    Differentiable, and cheap to `vmap`: the cost of a case does not grow with
    `task.duration`. Checks its inputs as [`jaxfatigue.simulate`][] does (eagerly for
    concrete values, compiled in with `eqx.error_if` under a trace);
    [`jaxfatigue.sweep`][] flags bad cases instead of raising.

    **Arguments:**

    - `task`, `operator`: the [`jaxfatigue.Task`][] (rest schedules included) and
      [`jaxfatigue.Operator`][].
    - `model`: a [`jaxfatigue.Ma2009`][] (the fast path needs an ODE linear in Γcem with no
      recovery; other models go through [`jaxfatigue.simulate`][]).
    - `strength`: the strength model (e.g. [`jaxfatigue.ChaffinStrength`][]).
    - `mode`, `mvc`: as in [`jaxfatigue.simulate`][] (keyword-only, static).
    - `pieces`, `nodes`: uniform pieces per phase (`>= 1`) and Gauss–Lobatto nodes per
      piece (both ends included, `>= 3`); the phase is also cut at every torque zero (up to
      `max_roots` per joint and phase, `>= 0`) and at the shift's end (static).
    - `range_of_motion`: as in [`jaxfatigue.simulate`][] (default: warn outside the AAOS
      ranges; `False`: no check).

    **Returns:** a [`jaxfatigue.PeriodicSummary`][].

    **Raises:** `TypeError` for a model other than Ma2009; `ValueError` for an unknown `mode`
    or `mvc`, `pieces`, `nodes` or `max_roots` out of range, an unreachable `p0`/`pf`, a path
    through the arm's inner unreachable disc, Γ_MVC ≤ 0 on the path, or more torque sign
    changes in a phase than `max_roots`.

    **References:** Ma et al. 2009, doi:10.1016/j.ergon.2008.04.004; G. H. Golub,
    J. H. Welsch, *Calculation of Gauss quadrature rules*, Math. Comp. 23:221-230, 1969,
    doi:10.1090/S0025-5718-69-99647-1 (Gauss–Lobatto: §4)
    """
    warn_if_float32()
    if not getattr(model, "exact_periodic", False):
        raise TypeError(
            f"the periodic fast path needs a Ma2009 or MaRecovery model (linear in Γcem), got "
            f"{type(model).__name__}; use simulate (or sweep with method='ode')"
        )
    check_choice("mode", mode, MODES)
    check_choice("mvc", mvc, MVC_MODES)
    _check_quadrature(pieces, nodes, max_roots)
    if is_traced((task, operator, model, strength)):
        # One compiled program with its checks: under an eager `jax.grad` or `jax.vmap` the
        # checks would otherwise run (and compile) operation by operation.
        return _checked_summary(
            task, operator, model, strength, mode=mode, mvc=mvc, pieces=pieces, nodes=nodes,
            max_roots=max_roots,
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
    )
    code = jnp.where((s.flags & FLAG_MVC) > 0, 1, jnp.where((s.flags & FLAG_ROOTS) > 0, 2, 0))
    if is_traced(code):
        return eqx.branched_error_if(s, code > 0, code, _result_messages(max_roots))
    if int(code):
        raise ValueError(_result_messages(max_roots)[int(code)])
    return s


_REACH_MESSAGES = (
    "",
    "p0 is out of the arm's reach",
    "pf is out of the arm's reach",
    "the path from p0 to pf passes through the arm's unreachable inner disc",
)


def _result_messages(max_roots):
    return (
        "",
        "Γ_MVC (Chaffin capacity along the path) must be > 0 N·m",
        f"a joint torque changes sign more than max_roots={max_roots} times in a phase: "
        "raise max_roots or use simulate",
    )


def _check_quadrature(pieces, nodes, max_roots):
    for name, value, low in (
        ("pieces", pieces, 1),
        ("nodes", nodes, 3),
        ("max_roots", max_roots, 0),
    ):
        if not isinstance(value, int) or isinstance(value, bool) or value < low:
            raise ValueError(f"{name} must be an int >= {low}, got {value!r}")


def _periodic_summary(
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
) -> PeriodicSummary:
    """`periodic_summary` without input checks (the sweep and the layout search mask
    invalid cases themselves)."""
    if isinstance(model, MaRecovery):
        return _recovery_summary(
            task, operator, model, strength, mode=mode, mvc=mvc, pieces=pieces, nodes=nodes,
            max_roots=max_roots,
        )  # fmt: skip
    mvc_c = _initial_mvc(task, operator, strength, mvc)
    k = model.k_per_second  # (2, 1)
    c_end, kind_end, u_end = _locate(task, task.duration)
    phases = [
        _phase(
            task,
            operator,
            strength,
            kind,
            jnp.where(kind_end == kind, u_end, 1.0),
            mode,
            mvc_c,
            pieces,
            nodes,
            max_roots,
        )
        for kind in (PUSH, PULL)
    ]
    push, pull = phases
    durations = (task.t_push, task.t_pull)
    per_cycle = task.t_push * push.total + task.t_pull * pull.total  # s
    offsets = (jnp.zeros((2, 2)), task.t_push * push.total)
    partial = jnp.where(
        kind_end == PUSH,
        task.t_push * push.at_end,
        jnp.where(kind_end == PULL, offsets[1] + task.t_pull * pull.at_end, per_cycle),
    )
    total = c_end * per_cycle + jnp.where(kind_end == REST, 0.0, partial)
    if mvc_c is None:
        mvc0 = jnp.stack([push.mvc[0][:, 0], pull.mvc[0][:, 1]], axis=1)
    else:
        mvc0 = mvc_c
    log_mvc0 = jnp.log(jnp.maximum(mvc0, 1e-300))
    cem_final = jnp.exp(log_mvc0 - k * total)

    peak, peak_torque = _peaks(phases, c_end, kind_end, u_end, mode)
    risk = jnp.full((2, 2), jnp.inf)
    risk_cycles = jnp.full((2, 2), jnp.inf)
    vinv = lobatto_tables(nodes)[2]
    for kind, ph, dur, off in zip((PUSH, PULL), phases, durations, offsets, strict=True):
        cols = _columns(kind, mode)
        nc = len(cols)
        load, active = ph.load[:, :, cols], ph.active[:, :, cols]
        works = active & (load > 0)

        # Margin in cycle c at sample s: h = A − k c I − φ(s), φ = log Γ_joint + k T ∫₀^u g.
        a_level = (log_mvc0 - k * off)[:, cols]
        phi = jnp.where(
            works, jnp.log(jnp.where(works, load, 1.0)) + k * dur * ph.cum[:, :, cols], -jnp.inf
        )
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

        jg = (2 * np.arange(2)[:, None] + np.asarray(cols)[None, :]).reshape(-1)
        u_star = jax.vmap(_crossing, in_axes=(None, 0, 0, 0, None, None, None))(
            ph, first.reshape(-1), level.reshape(-1), jnp.asarray(jg), k, dur, vinv
        ).reshape(2, nc)
        t_star = (
            _cycle_start(task, c_star) + jnp.where(kind == PULL, task.t_push, 0.0) + (u_star * dur)
        )
        # A phase that would start exactly at the end of the shift does not happen.
        in_time = (t_star < task.duration) | ((t_star <= task.duration) & (u_star > 0))
        any_work = jnp.any(works, axis=0)
        reached = jnp.isfinite(c_star) & in_time & any_work
        risk = risk.at[:, cols].min(jnp.where(reached, t_star, jnp.inf))
        risk_cycles = risk_cycles.at[:, cols].min(jnp.where(any_work, c_real, jnp.inf))
    return PeriodicSummary(
        mvc_initial=mvc0,
        cem_final=cem_final,
        risk_time=risk,
        peak_load=peak,
        torque_peak=peak_torque,
        cycle_integral=per_cycle,
        risk_cycles=risk_cycles,
        flags=push.flags | pull.flags,
    )


def _columns(kind, mode):
    """The groups that can work in a phase: its own (static) unless they follow the
    torque's direction."""
    return [0, 1] if mode == "torque_direction" else [kind]


def _peaks(phases, c_end, kind_end, u_end, mode):
    """The largest relative load and torque (N·m) of each group while it works within the
    shift (`(2, 2)` each, 0 for a group that never works)."""
    peak = jnp.full((2, 2), -jnp.inf)
    peak_torque = jnp.full((2, 2), -jnp.inf)
    for kind, ph in zip((PUSH, PULL), phases, strict=True):
        cols = _columns(kind, mode)
        # Samples inside the shift (matters only for a shift shorter than a cycle).
        in_shift = (c_end >= 1) | (kind < jnp.where(kind_end == REST, 2, kind_end))
        in_shift = in_shift | ((kind_end == kind) & (ph.u <= u_end))  # (S,)
        load, active = ph.load[:, :, cols], ph.active[:, :, cols]
        seen = active & in_shift[:, None, None]
        pk = jnp.max(jnp.where(seen, load / ph.mvc[:, :, cols], -jnp.inf), axis=0)
        peak = peak.at[:, cols].max(pk)
        peak_torque = peak_torque.at[:, cols].max(jnp.max(jnp.where(seen, load, -jnp.inf), axis=0))
    finite = jnp.isfinite(peak)
    return jnp.where(finite, peak, 0.0), jnp.where(finite, peak_torque, 0.0)


def _initial_mvc(task, operator, strength, mvc):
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
    mvc_c = _initial_mvc(task, operator, strength, mvc)
    push, pull = (
        _phase(task, operator, strength, kind, None, mode, mvc_c, pieces, nodes, max_roots)
        for kind in (PUSH, PULL)
    )
    if mvc_c is None:
        mvc0 = jnp.stack([push.mvc[0][:, 0], pull.mvc[0][:, 1]], axis=1)
        mvc_rest = push.mvc[0]  # during a rest the hand is at p0
    else:
        mvc0 = mvc_rest = mvc_c
    return _rp.cycle(push, pull, task, model, mvc0, mvc_rest, nodes), push, pull


def _recovery_summary(task, operator, model, strength, *, mode, mvc, pieces, nodes, max_roots):
    """`_periodic_summary` for [`jaxfatigue.MaRecovery`][] (see `_recovery_periodic`)."""
    cyc, push, pull = recovery_cycle(
        task, operator, model, strength, mode=mode, mvc=mvc, pieces=pieces, nodes=nodes,
        max_roots=max_roots,
    )  # fmt: skip
    mvc0 = cyc.mvc0
    out = _rp.outcome(cyc, task.duration, float(task.rest_every), task.rest_duration, mode=mode)
    c_end, kind_end, u_end = _locate(task, task.duration)
    peak, peak_torque = _peaks((push, pull), c_end, kind_end, u_end, mode)
    return PeriodicSummary(
        mvc_initial=mvc0,
        cem_final=out.cem_final,
        risk_time=out.risk_time,
        peak_load=peak,
        torque_peak=peak_torque,
        cycle_integral=task.t_push * push.total + task.t_pull * pull.total,
        risk_cycles=out.risk_cycles,
        flags=push.flags | pull.flags,
    )


# An eager call compiles once (and is cached) rather than dispatching op by op.
_periodic_summary_jit = eqx.filter_jit(_periodic_summary)


@eqx.filter_jit
def _checked_summary(task, operator, model, strength, *, mode, mvc, pieces, nodes, max_roots):
    """[`periodic_summary`][] for traced inputs: the checks compiled in (`eqx.error_if`)."""
    task, model = task.validated(), model.validated()
    ok0, okf, ok_path = path_reachable(task, operator)
    code = jnp.where(~ok0, 1, jnp.where(~okf, 2, jnp.where(~ok_path, 3, 0)))
    task = eqx.branched_error_if(task, code > 0, code, _REACH_MESSAGES)
    s = _periodic_summary(
        task, operator, model, strength, mode=mode, mvc=mvc, pieces=pieces, nodes=nodes,
        max_roots=max_roots,
    )  # fmt: skip
    code = jnp.where((s.flags & FLAG_MVC) > 0, 1, jnp.where((s.flags & FLAG_ROOTS) > 0, 2, 0))
    return eqx.branched_error_if(s, code > 0, code, _result_messages(max_roots))


def path_reachable(task: Task, operator: Operator) -> tuple[Array, Array, Array]:
    """Whether `p0`, `pf` and the whole straight path between them are strictly inside the
    arm's reach (the outer circle is convex, so the path leaves the inner disc only if its
    closest point to the shoulder does)."""
    arm = operator.arm
    r_in = jnp.abs(arm.upper_length - arm.fore_length)
    d = task.pf - task.p0
    lam = jnp.clip(-jnp.dot(task.p0, d) / jnp.maximum(jnp.dot(d, d), 1e-300), 0.0, 1.0)
    closest = jnp.linalg.norm(task.p0 + lam * d)
    return is_reachable(task.p0, arm), is_reachable(task.pf, arm), closest > r_in

"""The exact periodic fast path for Ma's model with recovery ([`jaxfatigue.MaRecovery`][]).

Per group the ODE is linear in Γcem, `dC/dt = −a(t) C + b(t)`, with
`a = k Γ_joint/Γ_MVC` while the group works (plus `R` where it recovers) or `R` while it
rests, and `b = R Γ_MVC(θ(t))` where it recovers. From the start of a cycle

    C(t) = e^{−A(t)} (C(0) + W(t)),   A = ∫ a,   W = ∫ e^{A} b,

so a cycle maps Γcem affinely, `C ↦ e^{−Λ} (C + W_c)`, and a rest of `r` seconds at `p0`
maps it to `M_r + (C − M_r) e^{−R r}` (`M_r` the Γ_MVC there). The capacity after any number
of cycles and rest blocks is then a closed-form power of these maps, and the first cycle in
which a working group reaches its risk solves `C_c = θ` in closed form (the capacity at the
cycle's start below which the cycle crosses, `θ = max_s (Γ_joint e^{A} − W)`). The cost of a
case does not depend on the shift's length, and the schedule (`rest_every`, `rest_duration`)
enters only the closed forms: [`jaxfatigue.design_rest`][] evaluates thousands of schedules
from one cycle's integrals.

`A` and `W` are running Gauss–Lobatto integrals on the pieces of [`jaxfatigue.
periodic_summary`][]'s quadrature (phases cut at the torque zeros); values between samples
(the shift's end, a risk crossing) come from each piece's interpolating polynomial.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ..._task._clock import by_schedule
from ..._task._clock import cycle_start_time as clock_cycle_start
from ..._task._clock import locate as clock_locate
from ..._task._trajectory import PULL, PUSH, REST
from ..samples._phase_samples import columns, in_last_cycle, piece_nodes
from ..samples._quadrature import (
    first_fall,
    horner,
    lobatto_tables,
    piece_interpolant,
    piece_peak,
    piece_running_integral,
)
from ._recovery_cycle import Cycle, RecoveryPhase
from ._recovery_cycle import cycle as cycle

_CROSSING_STEPS = 8  # Illinois steps for a risk crossing within a sample interval


# --- Powers of an affine map x ↦ e^{−γ} x + δ -------------------------------------------------


def _ratio(n, gamma):
    """`(1 − e^{−nγ}) / (1 − e^{−γ})`, `n` where `γ = 0`."""
    zero = gamma == 0
    g = jnp.where(zero, 1.0, gamma)
    return jnp.where(zero, n, jnp.expm1(-n * g) / jnp.expm1(-g))


def power(x0, gamma, delta, n):
    """`x_n` for `x_{i+1} = e^{−γ} x_i + δ` (`n` real, ≥ 0)."""
    return jnp.exp(-n * gamma) * x0 + delta * _ratio(n, gamma)


def first_below(x0, gamma, delta, theta):
    """The real `n ≥ 0` at which `x_n` (see [`power`][]) first equals `theta`, `0` if
    `x0 ≤ theta`, `inf` if it never falls to it (the sequence is monotone)."""
    below = x0 <= theta
    nonzero = gamma != 0
    g = jnp.where(nonzero, gamma, 1.0)
    fixed = -delta / jnp.expm1(-g)  # the fixed point (γ ≠ 0)
    d_theta = theta - fixed
    q = (x0 - theta) / jnp.where(d_theta != 0, d_theta, 1.0)
    ok = (d_theta != 0) & (q > -1.0)
    n = jnp.log1p(jnp.where(ok, q, 0.0)) / g
    ok = ok & (n > 0) & nonzero
    # γ = 0: x_n = x0 + n δ.
    lin_ok = (~nonzero) & (delta < 0)
    n_lin = (x0 - theta) / jnp.where(lin_ok, -delta, 1.0)
    n = jnp.where(ok, n, jnp.where(lin_ok, n_lin, jnp.inf))
    return jnp.where(below, 0.0, n)


class Schedule(eqx.Module):
    """The closed forms of a schedule: a rest of `rest` s after every `every` cycles (`every`
    real-valued, `0` for none), for a [`Cycle`][]. `static` (a Python bool, or `None` when
    `every` is traced) says whether there are rest blocks at all, so that a static schedule
    compiles only its own closed forms (a rest of 0 s in blocks is the same shift as none)."""

    cyc: Cycle
    every: Float[Array, ""]
    rest: Float[Array, ""]
    static: bool | None = eqx.field(static=True, default=None)

    @property
    def has_rest(self):
        if self.static is not None:
            return self.static
        return (self.every > 0) & (self.rest > 0)

    def _rest_or_0(self):
        return by_schedule(self.has_rest, lambda: self.rest, lambda: jnp.zeros_like(self.rest))

    @property
    def m(self):
        return by_schedule(self.has_rest, lambda: self.every, lambda: jnp.ones_like(self.every))

    @property
    def delta(self):
        """The cycle map's offset `δ = e^{−Λ} W_c`."""
        return jnp.exp(-self.cyc.log_decay) * self.cyc.w_cycle

    @property
    def rho(self):
        return jnp.exp(-self.cyc.r * self._rest_or_0())

    def block(self):
        """The block map (`every` cycles then a rest) as `(γ_b, δ_b)`."""
        lam, m, rho = self.cyc.log_decay, self.m, self.rho
        delta_m = power(0.0, lam, self.delta, m)
        gamma = m * lam + self.cyc.r * self._rest_or_0()
        return gamma, rho * delta_m + (1.0 - rho) * self.cyc.mvc_rest

    def block_start(self, nb):
        gamma, delta = self.block()
        return power(self.cyc.mvc0, gamma, delta, nb)

    def start(self, c):
        """Γcem (N·m) at the start of cycle `c` (`c` cycles completed, rests included)."""
        lam = self.cyc.log_decay

        def with_rest():
            nb = jnp.floor(c / self.m)
            return power(self.block_start(nb), lam, self.delta, c - nb * self.m)

        return by_schedule(
            self.has_rest, with_rest, lambda: power(self.cyc.mvc0, lam, self.delta, c)
        )

    def cycle_start_time(self, c):
        return clock_cycle_start(
            c, self.cyc.t_push + self.cyc.t_pull, self.m, self.rest, has_rest=self.has_rest
        )

    def columns(self, cols: list[int]) -> "Schedule":
        """The schedule's closed forms for the groups of columns `cols` (static) only."""
        c = self.cyc
        sliced = [x[:, cols] for x in (c.log_decay, c.w_cycle, c.mvc0, c.mvc_rest)]
        cyc = eqx.tree_at(lambda c: (c.log_decay, c.w_cycle, c.mvc0, c.mvc_rest), c, sliced)
        return Schedule(cyc, self.every, self.rest, self.static)

    def first_cycle(self, theta):
        """The first cycle (an integer-valued float, `inf` if never) whose start capacity is
        `≤ theta`, and a real-valued count for optimisation (piecewise smooth with rests)."""
        lam, c0, delta = self.cyc.log_decay, self.cyc.mvc0, self.delta

        def no_rest():
            c_real = first_below(c0, lam, delta, theta)
            return jnp.ceil(c_real), c_real

        def with_rest():
            # With rests the block start falls (or rises) monotonically, and within a block
            # the cycle starts too: a block crosses first at its first or its last cycle.
            m = self.m
            gamma_b, delta_b = self.block()
            firsts = []
            for j in (0.0, m - 1.0):
                # C_{n,j} = e^{−jΛ} B_n + δ_j ≤ θ  ⟺  B_n ≤ (θ − δ_j) e^{jΛ}.
                theta_j = (theta - power(0.0, lam, delta, j)) * jnp.exp(j * lam)
                firsts.append(jnp.ceil(first_below(c0, gamma_b, delta_b, theta_j)))
            nb = jnp.minimum(*firsts)
            finite = jnp.isfinite(nb)
            start = self.block_start(jnp.where(finite, nb, 0.0))
            j_real = jnp.clip(first_below(start, lam, delta, theta), 0.0, m - 1.0)
            j_real = jnp.where(jnp.isfinite(j_real), j_real, m - 1.0)
            c = jnp.where(finite, nb * m + jnp.ceil(j_real), jnp.inf)
            return c, jnp.where(finite, nb * m + j_real, jnp.inf)

        return by_schedule(self.has_rest, with_rest, no_rest)

    def locate(self, t):
        """At time `t` (s): completed cycles, phase kind, normalised time in the phase, the
        cycles completed in the current block and the time spent in the current rest (the
        phase clock, `_task._clock.locate`)."""
        t = jnp.asarray(t, float)
        return clock_locate(
            t, self.cyc.t_push, self.cyc.t_pull, self.m, self.rest, has_rest=self.has_rest
        )


class Outcome(eqx.Module):
    """A MaRecovery shift's outcome per joint × group (`(2, 2)`), see
    [`jaxfatigue.Summary`][]; `margin` is the least `Γcem/Γ_joint − 1` over the
    working samples of the shift (`inf` for a group that never works)."""

    cem_final: Float[Array, "2 2"]
    risk_time: Float[Array, "2 2"]
    risk_cycles: Float[Array, "2 2"]
    margin: Float[Array, "2 2"]
    rest_time: Float[Array, ""]


def _crossing(ph: RecoveryPhase, first, c_start, factor, j, g):
    """Normalised time in `[lo, hi]` (one sample interval, so one piece) where the capacity
    of group `(j, g)` falls to `factor · Γ_joint`: bracketed secant steps on the piece's
    polynomials of that group alone, on the margin `e^{−a0} (C + W) − f Γ_joint e^{A_loc}`
    (the capacity's excess, scaled by the positive `e^{A}`: same sign, no logarithms)."""
    nodes = ph.a_nodes.shape[1]
    lo, hi = ph.u[jnp.maximum(first - 1, 0)], ph.u[first]
    piece, a_p, half = ph.piece_bounds(jnp.clip((first - 1) // (nodes - 1), 0, ph.b.shape[0] - 2))
    cl, (a_start, prim_a), (w_start, prim_w) = ph.primitives(piece, half, j, g)
    cap0 = (c_start + ph.w0[j, g]) / ph.e0[j, g]

    def margin(uu):
        s = jnp.clip((uu - a_p) / half - 1.0, -1.0, 1.0)
        a = a_start + half * horner(prim_a, s) * s
        w = w_start + half * horner(prim_w, s) * s
        return cap0 + w - factor * horner(cl, s) * jnp.exp(a)

    return first_fall(margin, lo, hi, _CROSSING_STEPS)


def _piece_psi(a_nodes, a_start, w_nodes, w_start, load_nodes, half, a0, w0, e0, c_start):
    """`ψ(s) = log(Γ_joint / Γcem) = A + log Γ_joint − log(C + W)` on each piece of a
    phase, from the interpolants through its nodes, for a cycle that starts at `C`."""
    a_loc = piece_running_integral(a_nodes, a_start, half)
    w_loc = piece_running_integral(w_nodes, w_start, half)
    load = piece_interpolant(load_nodes)

    def psi(s):
        cap = jnp.maximum(c_start + w0 + e0 * w_loc(s), 1e-300)
        return a0 + a_loc(s) + jnp.log(jnp.maximum(load(s), 1e-300)) - jnp.log(cap)

    return psi


def _piece_least(ph: RecoveryPhase, cols, c_start, works):
    """`(2, nc)`: the least `Γcem/Γ_joint − 1` of a cycle that starts at `c_start`
    `(2, nc)`, on the interpolants of `A`, `W` and `Γ_joint` through the nodes of the piece
    that holds it (`inf` where no piece works throughout, per `works` at the samples), and
    where it is (normalised time)."""
    col = np.asarray(cols)
    nodes = ph.a_nodes.shape[1]
    n_p = ph.b.shape[0] - 1
    half = ((ph.b[1:] - ph.b[:-1]) / 2)[:, None, None]
    per_piece = (
        ph.a_nodes[..., col], ph.a_loc[:: nodes - 1][:-1][..., col], ph.w_nodes[..., col],
        ph.w_loc[:: nodes - 1][:-1][..., col], ph.load_nodes[..., col], half,
    )  # fmt: skip
    shared = (ph.a0[:, col], ph.w0[:, col], ph.e0[:, col], c_start)
    ea, w, ld = ph.ea[..., col], ph.w[..., col], ph.load[..., col]
    at_samples = jnp.log(jnp.maximum(ea * ld, 1e-300)) - jnp.log(jnp.maximum(c_start + w, 1e-300))
    ok = jnp.all(piece_nodes(works, n_p, nodes), axis=1)
    xi = lobatto_tables(nodes)[0]
    at_nodes = jnp.moveaxis(piece_nodes(at_samples, n_p, nodes), 1, 0)
    peak, s, hot = piece_peak(_piece_psi, per_piece, shared, xi, at_nodes, ok)
    least = jnp.where(jnp.isfinite(peak), jnp.expm1(-jnp.where(jnp.isfinite(peak), peak, 0.0)),
                      jnp.inf)  # fmt: skip
    lo = jnp.sum(jnp.where(hot, ph.b[:-1, None, None], 0.0), axis=0)
    return least, lo + jnp.sum(jnp.where(hot, half, 0.0), axis=0) * (s + 1.0)


def outcome(
    cyc: Cycle,
    duration: Float[Array, ""],
    every: Float[Array, ""],
    rest: Float[Array, ""],
    *,
    load_factor: Float[Array, ""] = 1.0,
    refine: bool = True,
    mode: str = "torque_direction",
    has_rest: bool | None = None,
) -> Outcome:
    """The shift's outcome for a schedule (a rest of `rest` s after every `every` cycles;
    `every = 0`: none) and a load factor (risk where `Γcem ≤ load_factor · Γ_joint`).
    `refine=False` (static) skips the crossing's secant steps and takes the first sample at
    risk (cheaper to compile; the risk time is then late by up to one sample interval).
    `mode` (static) says which groups can work in which phase (`phase`, `phase_signed`:
    the phase's own; `torque_direction`, the default: any), so that only their crossings
    are located. `has_rest` (static): whether there are rests, where `every` is traced but
    the schedule's kind is known (only that branch is then built)."""
    if has_rest is not None:  # static, with a traced `every` (the sweep's rest schedules)
        static = has_rest
    else:
        static = None if isinstance(every, jax.Array) else bool(every > 0)
    sch = Schedule(cyc, jnp.asarray(every, float), jnp.asarray(rest, float), static)
    c_end, kind_end, u_end, nb_end, cb_end, elapsed = sch.locate(duration)

    # Γcem at the end of the shift.
    pre = by_schedule(
        sch.has_rest,
        lambda: power(sch.block_start(nb_end), cyc.log_decay, sch.delta, cb_end),
        lambda: sch.start(c_end),
    )
    in_rest = kind_end == REST
    after_rest = cyc.mvc_rest + (pre - cyc.mvc_rest) * jnp.exp(-cyc.r * elapsed)
    at_push, at_pull = cyc.push.at(u_end), cyc.pull.at(u_end)
    a_end = jnp.where(kind_end == PUSH, at_push[0], at_pull[0])
    w_end = jnp.where(kind_end == PUSH, at_push[1], at_pull[1])
    cem_final = jnp.where(in_rest, after_rest, jnp.exp(-a_end) * (pre + w_end))

    # The worst (lowest) start capacity among the completed cycles: the first, the last, or
    # the last one before the current block's rest-refreshed start.
    last = jnp.maximum(c_end - 1.0, 0.0)
    prev_block_end = jnp.floor(last / sch.m) * sch.m - 1.0
    worst = jnp.minimum(sch.start(0.0), sch.start(last))
    if sch.has_rest is not False:
        worst = jnp.where(
            sch.has_rest & (prev_block_end >= 0),
            jnp.minimum(worst, sch.start(jnp.maximum(prev_block_end, 0.0))),
            worst,
        )
    partial_start = jnp.where(in_rest, jnp.inf, sch.start(c_end))

    risk = jnp.full((2, 2), jnp.inf)
    risk_cycles = jnp.full((2, 2), jnp.inf)
    margin = jnp.full((2, 2), jnp.inf)
    for kind, ph in ((PUSH, cyc.push), (PULL, cyc.pull)):
        # Only the groups that can work in this phase (static columns).
        cols = columns(kind, mode)
        sub = sch.columns(cols)
        dur = cyc.t_push if kind == PUSH else cyc.t_pull
        works = ph.works[:, :, cols]
        load = jnp.where(works, ph.load[:, :, cols], 1.0)
        ea, w = ph.ea[:, :, cols], ph.w[:, :, cols]
        # Cycle-start capacity below which this sample is at risk: f Γ_joint e^{A} − W.
        theta_s = jnp.where(works, load_factor * load * ea - w, -jnp.inf)
        theta = jnp.max(theta_s, axis=0)  # (2, nc)
        any_work = jnp.any(works, axis=0)
        c_star, c_real = sub.first_cycle(jnp.where(any_work, theta, 0.0))
        c_star = jnp.where(any_work, c_star, jnp.inf)
        c_fin = jnp.where(jnp.isfinite(c_star), c_star, 0.0)
        # (Materialised: XLA would otherwise fuse these closed forms into the comparison
        # below and evaluate them once per sample.)
        c_cap = jax.lax.optimization_barrier(sub.start(c_fin))  # (2, nc)
        hit = theta_s >= c_cap
        hit = jnp.where(jnp.any(hit, axis=0), hit, theta_s == theta)  # rounding at the max
        first = jnp.argmax(hit, axis=0)  # (2, nc)
        u_hi = ph.u[first]
        if refine:
            # One group at a time (static indices: no gathers over the groups).
            found = [
                [
                    _crossing(ph, first[j, i], c_cap[j, i], load_factor, j, g)
                    for i, g in enumerate(cols)
                ]
                for j in range(2)
            ]
            u_star = jnp.asarray(found)
        else:
            u_star = u_hi
        u_star = jnp.where(first == 0, 0.0, u_star)
        t_star = sch.cycle_start_time(c_fin) + jnp.where(kind == PULL, cyc.t_push, 0.0)
        t_star = t_star + u_star * dur
        in_time = (t_star < duration) | ((t_star <= duration) & (u_star > 0))
        reached = jnp.isfinite(c_star) & in_time
        risk = risk.at[:, cols].min(jnp.where(reached, t_star, jnp.inf))
        risk_cycles = risk_cycles.at[:, cols].min(jnp.where(any_work, c_real, jnp.inf))

        # Least Γcem/Γ_joint − 1 over the working samples of the shift.
        inv = 1.0 / (ea * load)

        def ratio(c_start, w=w, inv=inv):
            return (c_start + w) * inv - 1.0

        full = jnp.where(works & (c_end >= 1), ratio(worst[None, :, cols]), jnp.inf)
        seen = in_last_cycle(kind, kind_end, ph.u, u_end)[:, None, None]
        part_start = jnp.where(jnp.isfinite(partial_start), partial_start, 0.0)[:, cols]
        part = jnp.where(works & seen, ratio(part_start[None]), jnp.inf)
        low = jnp.minimum(jnp.min(full, axis=0), jnp.min(part, axis=0))
        # Between the samples: each working piece's least ratio on its interpolants (a
        # shallow dip between two nodes is not missed), for the worst full cycle and for
        # the cycle under way at the end (where it reaches the piece's least).
        in_full, _ = _piece_least(ph, cols, worst[:, cols], works & (c_end >= 1))
        in_part, u_pa = _piece_least(ph, cols, part_start, works & seen)
        reached = in_last_cycle(kind, kind_end, u_pa, u_end)
        low = jnp.minimum(low, in_full)
        low = jnp.minimum(low, jnp.where(reached, in_part, jnp.inf))
        margin = margin.at[:, cols].min(low)

    rest_time = by_schedule(
        sch.has_rest, lambda: nb_end * sch.rest + elapsed, lambda: jnp.zeros(())
    )
    return Outcome(cem_final, risk, risk_cycles, margin, rest_time)


def outcome_with_lunch(
    cyc: Cycle,
    duration: Float[Array, ""],
    every: Float[Array, ""],
    rest: Float[Array, ""],
    lunch_after: int,
    lunch: Float[Array, ""],
    **options,
) -> Outcome:
    """[`outcome`][] of a shift with a lunch of `lunch` s after `lunch_after` cycles (static;
    see [`jaxfatigue.Task`][]): the morning from rest, the lunch's recovery towards the Γ_MVC
    at `p0` (`M + (C − M) e^{−R L}`), then the afternoon, which starts the schedule afresh
    from that capacity. A schedule whose rests push the lunch past the shift's end has no
    lunch (and no afternoon) within the shift."""
    every = jnp.asarray(every, float)
    rests = jnp.where(every > 0, jnp.floor((lunch_after - 1) / jnp.maximum(every, 1.0)), 0.0)
    rests = jnp.where(rest > 0, rests, 0.0)
    start = lunch_after * (cyc.t_push + cyc.t_pull) + rests * rest
    morning_length = jnp.minimum(start, duration)
    morning = outcome(cyc, morning_length, every, rest, **options)
    capacity = cyc.mvc_rest + (morning.cem_final - cyc.mvc_rest) * jnp.exp(-cyc.r * lunch)
    afternoon_length = duration - start - lunch
    has_afternoon = afternoon_length > 0
    afternoon = outcome(
        eqx.tree_at(lambda c: c.mvc0, cyc, capacity),
        jnp.where(has_afternoon, afternoon_length, 1.0),
        every,
        rest,
        **options,
    )
    in_morning = jnp.isfinite(morning.risk_time)
    late = has_afternoon & ~in_morning
    return Outcome(
        cem_final=jnp.where(has_afternoon, afternoon.cem_final, capacity),
        risk_time=jnp.where(late, start + lunch + afternoon.risk_time, morning.risk_time),
        risk_cycles=jnp.where(late, lunch_after + afternoon.risk_cycles, morning.risk_cycles),
        margin=jnp.where(
            has_afternoon, jnp.minimum(morning.margin, afternoon.margin), morning.margin
        ),
        rest_time=morning.rest_time + jnp.where(has_afternoon, afternoon.rest_time, 0.0),
    )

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

from ._fatigue import MaRecovery
from ._quadrature import cumulative_integral, first_fall, horner, lobatto_tables
from ._trajectory import PULL, PUSH, REST

_CROSSING_STEPS = 8  # Illinois steps for a risk crossing within a sample interval


class _RPhase(eqx.Module):
    """One phase kind's running integrals from the cycle's start, at the samples of
    `periodic._Phase` (`S`), and per piece the monomial coefficients (in the piece's local
    `s ∈ [−1, 1]`) of `a`, `w = e^{A_loc} b` and the loads, for values between samples.
    `A = a0 + A_loc`, `W = w0 + e0 W_loc` with `A_loc`, `W_loc` from the phase's start."""

    b: Float[Array, " P+1"]
    u: Float[Array, " S"]
    load: Float[Array, "S 2 2"]
    works: Float[Array, "S 2 2"]
    a_loc: Float[Array, "S 2 2"]
    w_loc: Float[Array, "S 2 2"]
    ca: Float[Array, "P N 2 2"]
    cw: Float[Array, "P N 2 2"]
    cl: Float[Array, "P N 2 2"]
    a0: Float[Array, "2 2"]
    w0: Float[Array, "2 2"]
    e0: Float[Array, "2 2"]

    def at(self, u):
        """`(A, W, Γ_joint)` (each `(2, 2)`) at normalised time `u` of the phase."""
        n_p = self.b.shape[0] - 1
        nodes = self.ca.shape[1]
        piece = jnp.clip(jnp.searchsorted(self.b, u, side="right") - 1, 0, n_p - 1)
        lo, hi = self.b[piece], self.b[piece + 1]
        half = jnp.maximum((hi - lo) / 2, 1e-300)
        s = jnp.clip((u - lo) / half - 1.0, -1.0, 1.0)
        powers = np.arange(nodes).reshape(-1, 1, 1)
        start = piece * (nodes - 1)

        def integral(c, cum):
            prim = c[piece] / (powers + 1)
            prim_0 = jnp.sum(prim * (-1.0) ** (powers + 1), axis=0)
            return cum[start] + half * (horner(prim, s) * s - prim_0)

        a_loc = integral(self.ca, self.a_loc)
        w_loc = integral(self.cw, self.w_loc)
        return self.a0 + a_loc, self.w0 + self.e0 * w_loc, horner(self.cl[piece], s)

    @property
    def a(self):
        return self.a0 + self.a_loc

    @property
    def w(self):
        return self.w0 + self.e0 * self.w_loc


def recovery_phase(ph, duration, k, r, rww: bool, nodes: int, a0, w0) -> _RPhase:
    """The running integrals of a phase (`ph`, a `periodic._Phase`) of `duration` s, for
    rates `k`, `r` (s⁻¹, `(2, 1)`), starting from the cycle's `A = a0`, `W = w0`."""
    vinv = lobatto_tables(nodes)[2]
    n_p = ph.b.shape[0] - 1
    node_idx = (np.arange(n_p)[:, None] * (nodes - 1) + np.arange(nodes)[None, :]).reshape(-1)
    half = (ph.b[1:] - ph.b[:-1]) / 2
    # Whether a group works is constant on a piece (pieces end at the torque zeros): read it
    # at an interior node, not at the ends, where a torque may be exactly zero.
    active = ph.active[node_idx].reshape(n_p, nodes, 2, 2)[:, 1:2]
    recovering = (~active) | rww
    mvc_nodes = ph.mvc[node_idx].reshape(n_p, nodes, 2, 2)
    a_nodes = duration * (k * ph.g_nodes + jnp.where(recovering, r, 0.0))
    b_nodes = duration * jnp.where(recovering, r * mvc_nodes, 0.0)
    _, a_loc = cumulative_integral(a_nodes, half, nodes)
    w_nodes = jnp.exp(a_loc[node_idx].reshape(n_p, nodes, 2, 2)) * b_nodes
    _, w_loc = cumulative_integral(w_nodes, half, nodes)
    coef = jnp.asarray(vinv)
    works = ph.active & (ph.load > 0)
    return _RPhase(
        b=ph.b,
        u=ph.u,
        load=ph.load,
        works=works,
        a_loc=a_loc,
        w_loc=w_loc,
        ca=jnp.einsum("kn,pnjg->pkjg", coef, a_nodes),
        cw=jnp.einsum("kn,pnjg->pkjg", coef, w_nodes),
        cl=jnp.einsum("kn,pnjg->pkjg", coef, ph.load_nodes),
        a0=a0,
        w0=w0,
        e0=jnp.exp(a0),
    )


class Cycle(eqx.Module):
    """One cycle of a MaRecovery task, independent of the rest schedule and the shift's
    length: the two phases' running integrals, the cycle map `C ↦ e^{−Λ} (C + W_c)`, the
    capacity at t = 0, the Γ_MVC at the rest posture and the recovery rates (s⁻¹)."""

    push: _RPhase
    pull: _RPhase
    log_decay: Float[Array, "2 2"]  # Λ
    w_cycle: Float[Array, "2 2"]  # W_c
    mvc0: Float[Array, "2 2"]
    mvc_rest: Float[Array, "2 2"]
    r: Float[Array, "2 1"]
    t_push: Float[Array, ""]
    t_pull: Float[Array, ""]


def cycle(push_ph, pull_ph, task, model: MaRecovery, mvc0, mvc_rest, nodes) -> Cycle:
    """The [`Cycle`][] from the two phases' samples (`periodic._Phase`)."""
    k = jnp.stack([model.k_shoulder, model.k_elbow])[:, None] / 60.0
    r = jnp.stack([model.R_shoulder, model.R_elbow])[:, None] / 60.0
    rww = model.recover_while_working
    zero = jnp.zeros((2, 2))
    push = recovery_phase(push_ph, task.t_push, k, r, rww, nodes, zero, zero)
    pull = recovery_phase(pull_ph, task.t_pull, k, r, rww, nodes, push.a[-1], push.w[-1])
    return Cycle(push, pull, pull.a[-1], pull.w[-1], mvc0, mvc_rest, r, task.t_push, task.t_pull)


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
    real-valued, `0` for none), for a [`Cycle`][]."""

    cyc: Cycle
    every: Float[Array, ""]
    rest: Float[Array, ""]

    @property
    def has_rest(self):
        return (self.every > 0) & (self.rest > 0)

    @property
    def m(self):
        return jnp.where(self.has_rest, self.every, 1.0)

    @property
    def delta(self):
        """The cycle map's offset `δ = e^{−Λ} W_c`."""
        return jnp.exp(-self.cyc.log_decay) * self.cyc.w_cycle

    @property
    def rho(self):
        return jnp.exp(-self.cyc.r * jnp.where(self.has_rest, self.rest, 0.0))

    def block(self):
        """The block map (`every` cycles then a rest) as `(γ_b, δ_b)`."""
        lam, m, rho = self.cyc.log_decay, self.m, self.rho
        delta_m = power(0.0, lam, self.delta, m)
        gamma = m * lam + self.cyc.r * jnp.where(self.has_rest, self.rest, 0.0)
        return gamma, rho * delta_m + (1.0 - rho) * self.cyc.mvc_rest

    def block_start(self, nb):
        gamma, delta = self.block()
        return power(self.cyc.mvc0, gamma, delta, nb)

    def start(self, c):
        """Γcem (N·m) at the start of cycle `c` (`c` cycles completed, rests included)."""
        lam = self.cyc.log_decay
        no_rest = power(self.cyc.mvc0, lam, self.delta, c)
        nb = jnp.floor(c / self.m)
        with_rest = power(self.block_start(nb), lam, self.delta, c - nb * self.m)
        return jnp.where(self.has_rest, with_rest, no_rest)

    def cycle_start_time(self, c):
        return c * (self.cyc.t_push + self.cyc.t_pull) + jnp.where(
            self.has_rest, jnp.floor(c / self.m) * self.rest, 0.0
        )

    def first_cycle(self, theta):
        """The first cycle (an integer-valued float, `inf` if never) whose start capacity is
        `≤ theta`, and a real-valued count for optimisation (piecewise smooth with rests)."""
        lam, c0, delta = self.cyc.log_decay, self.cyc.mvc0, self.delta
        c_real = first_below(c0, lam, delta, theta)
        no_rest = (jnp.ceil(c_real), c_real)
        # With rests the block start falls (or rises) monotonically, and within a block the
        # cycle starts too: a block crosses first at its first or its last cycle.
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
        c_r = jnp.where(finite, nb * m + j_real, jnp.inf)
        rest = (c, c_r)
        return tuple(jnp.where(self.has_rest, a, b) for a, b in zip(rest, no_rest, strict=True))

    def locate(self, t):
        """At time `t` (s): completed cycles, phase kind, normalised time in the phase, the
        cycles completed in the current block and the time spent in the current rest."""
        period = self.cyc.t_push + self.cyc.t_pull
        m = self.m
        block = m * period + self.rest
        nb = jnp.floor(t / block)
        r_b = t - nb * block
        in_rest = self.has_rest & (r_b >= m * period)
        cb = jnp.where(in_rest, m, jnp.floor(r_b / period))
        c_rest = nb * m + cb
        c_plain = jnp.floor(t / period)
        c = jnp.where(self.has_rest, c_rest, c_plain)
        r = jnp.where(self.has_rest, jnp.where(in_rest, 0.0, r_b - cb * period), t - c * period)
        elapsed = jnp.where(in_rest, r_b - m * period, 0.0)
        push = r < self.cyc.t_push
        kind = jnp.where(in_rest, REST, jnp.where(push, PUSH, PULL))
        u = jnp.where(push, r / self.cyc.t_push, (r - self.cyc.t_push) / self.cyc.t_pull)
        u = jnp.clip(jnp.where(in_rest, 0.0, u), 0.0, 1.0)
        return c, kind, u, nb, cb, elapsed


class Outcome(eqx.Module):
    """A MaRecovery shift's outcome per joint × group (`(2, 2)`), see
    [`jaxfatigue.PeriodicSummary`][]; `margin` is the least `Γcem/Γ_joint − 1` over the
    working samples of the shift (`inf` for a group that never works)."""

    cem_final: Float[Array, "2 2"]
    risk_time: Float[Array, "2 2"]
    risk_cycles: Float[Array, "2 2"]
    margin: Float[Array, "2 2"]
    rest_time: Float[Array, ""]


def _crossing(ph: _RPhase, lo, hi, c_start, factor, j, g):
    """Normalised time in `[lo, hi]` (one sample interval, so one piece) where
    `log(C + W) − A − log(f Γ_joint)` of group `(j, g)` falls to 0: bracketed secant steps
    on the piece's polynomials of that group alone."""
    n_p, nodes = ph.b.shape[0] - 1, ph.ca.shape[1]
    piece = jnp.clip(jnp.searchsorted(ph.b, 0.5 * (lo + hi), side="right") - 1, 0, n_p - 1)
    a_p = ph.b[piece]
    half = jnp.maximum((ph.b[piece + 1] - a_p) / 2, 1e-300)
    powers = np.arange(nodes)
    sign = (-1.0) ** (powers + 1)
    start = piece * (nodes - 1)
    prim_a = ph.ca[piece, :, j, g] / (powers + 1)
    prim_w = ph.cw[piece, :, j, g] / (powers + 1)
    cl = ph.cl[piece, :, j, g]
    a_start = ph.a0[j, g] + ph.a_loc[start, j, g] - half * jnp.sum(prim_a * sign)
    w_start = ph.w_loc[start, j, g] - half * jnp.sum(prim_w * sign)
    cap0 = c_start + ph.w0[j, g]
    e0 = ph.e0[j, g]

    def margin(uu):
        s = jnp.clip((uu - a_p) / half - 1.0, -1.0, 1.0)
        a = a_start + half * horner(prim_a, s) * s
        cap = jnp.maximum(cap0 + e0 * (w_start + half * horner(prim_w, s) * s), 1e-300)
        return jnp.log(cap) - a - jnp.log(jnp.maximum(factor * horner(cl, s), 1e-300))

    return first_fall(margin, lo, hi, _CROSSING_STEPS)


def outcome(
    cyc: Cycle,
    duration: Float[Array, ""],
    every: Float[Array, ""],
    rest: Float[Array, ""],
    *,
    load_factor: Float[Array, ""] = 1.0,
    refine: bool = True,
    mode: str = "torque_direction",
) -> Outcome:
    """The shift's outcome for a schedule (a rest of `rest` s after every `every` cycles;
    `every = 0`: none) and a load factor (risk where `Γcem ≤ load_factor · Γ_joint`).
    `refine=False` (static) skips the crossing's secant steps and takes the first sample at
    risk (cheaper to compile; the risk time is then late by up to one sample interval).
    `mode` (static) says which groups can work in which phase (`phase`, `phase_signed`:
    the phase's own; `torque_direction`, the default: any), so that only their crossings
    are located."""
    sch = Schedule(cyc, jnp.asarray(every, float), jnp.asarray(rest, float))
    c_end, kind_end, u_end, nb_end, cb_end, elapsed = sch.locate(duration)

    # Γcem at the end of the shift.
    pre = power(sch.block_start(nb_end), cyc.log_decay, sch.delta, cb_end)
    pre = jnp.where(sch.has_rest, pre, sch.start(c_end))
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
    worst = jnp.where(
        sch.has_rest & (prev_block_end >= 0),
        jnp.minimum(worst, sch.start(jnp.maximum(prev_block_end, 0.0))),
        worst,
    )
    partial_start = jnp.where(in_rest, jnp.inf, sch.start(c_end))

    risk = jnp.full((2, 2), jnp.inf)
    risk_cycles = jnp.full((2, 2), jnp.inf)
    margin = jnp.full((2, 2), jnp.inf)
    order = {PUSH: 0, PULL: 1}
    for kind, ph in ((PUSH, cyc.push), (PULL, cyc.pull)):
        # Every group at once; a group that cannot work in this phase has no working sample.
        dur = cyc.t_push if kind == PUSH else cyc.t_pull
        works = ph.works
        load = jnp.where(works, ph.load, 1.0)
        a, w = ph.a, ph.w
        # Cycle-start capacity below which this sample is at risk: f Γ_joint e^{A} − W.
        theta_s = jnp.where(works, load_factor * load * jnp.exp(a) - w, -jnp.inf)
        theta = jnp.max(theta_s, axis=0)  # (2, 2)
        any_work = jnp.any(works, axis=0)
        c_star, c_real = sch.first_cycle(jnp.where(any_work, theta, 0.0))
        c_star = jnp.where(any_work, c_star, jnp.inf)
        c_fin = jnp.where(jnp.isfinite(c_star), c_star, 0.0)
        c_cap = sch.start(c_fin)  # (2, 2)
        hit = theta_s >= c_cap
        hit = jnp.where(jnp.any(hit, axis=0), hit, theta_s == theta)  # rounding at the max
        first = jnp.argmax(hit, axis=0)  # (2, 2)
        u_hi = ph.u[first]
        u_lo = ph.u[jnp.maximum(first - 1, 0)]
        if refine:
            cols = [0, 1] if mode == "torque_direction" else [kind]
            jj = np.repeat(np.arange(2), len(cols))
            gg = np.tile(np.asarray(cols), 2)

            def cross(lo, hi, c, j, g, ph=ph):
                return _crossing(ph, lo, hi, c, load_factor, j, g)

            found = jax.vmap(cross)(u_lo[jj, gg], u_hi[jj, gg], c_cap[jj, gg], jj, gg)
            u_star = u_hi.at[jj, gg].set(found)
        else:
            u_star = u_hi
        u_star = jnp.where(first == 0, 0.0, u_star)
        t_star = sch.cycle_start_time(c_fin) + jnp.where(kind == PULL, cyc.t_push, 0.0)
        t_star = t_star + u_star * dur
        in_time = (t_star < duration) | ((t_star <= duration) & (u_star > 0))
        reached = jnp.isfinite(c_star) & in_time
        risk = jnp.minimum(risk, jnp.where(reached, t_star, jnp.inf))
        risk_cycles = jnp.minimum(risk_cycles, jnp.where(any_work, c_real, jnp.inf))

        # Least Γcem/Γ_joint − 1 over the working samples of the shift.
        def ratio(c_start, a=a, w=w, load=load):
            return jnp.exp(-a) * (c_start + w) / load - 1.0

        full = jnp.where(works & (c_end >= 1), ratio(worst[None]), jnp.inf)
        seen = (order[kind] < jnp.where(in_rest, 2, kind_end)) | (
            (kind_end == kind) & (ph.u <= u_end)
        )
        part_start = jnp.where(jnp.isfinite(partial_start), partial_start, 0.0)
        part = jnp.where(works & seen[:, None, None] & ~in_rest, ratio(part_start[None]), jnp.inf)
        margin = jnp.minimum(margin, jnp.minimum(jnp.min(full, axis=0), jnp.min(part, axis=0)))

    n_rests = jnp.where(sch.has_rest, nb_end, 0.0)
    rest_time = jnp.where(sch.has_rest, n_rests * sch.rest + elapsed, 0.0)
    return Outcome(cem_final, risk, risk_cycles, margin, rest_time)

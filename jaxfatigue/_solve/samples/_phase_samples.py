"""What the fast paths share: one phase kind's samples (breakpoints cut at the torque
zeros, Gauss–Lobatto nodes per piece, the loads, Γ_MVC and working groups there), where a
time falls in the shift, and the groups' peak loads."""

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Bool, Float, Int

from ..._task._clock import locate as clock_locate
from ..._task._groups import group_loads, working_groups
from ..._task._trajectory import PULL, PUSH, REST, Task
from .._summary import FLAG_MVC, FLAG_ROOTS
from ._node_motion import end_start, shift_nodes
from ._quadrature import cumulative_integral, sign_scans

#: Default quadrature: uniform pieces per phase and Gauss–Lobatto nodes per piece (ends
#: included and shared with the neighbours, so 5 new samples a piece; exact to degree 9). With
#: these the per-cycle integrals agree with a 64-piece, 16-node rule to better than 1e-9
#: relative on 800 random layouts (6e-10 at worst; tests/test_periodic.py checks 1e-8). Fewer
#: samples miss 1e-9: 3 pieces of 6 nodes give 1.5e-9 to 2e-8, 4 pieces of 5 nodes 4e-8 to 9e-8.
#: `MAX_ROOTS`: torque zeros per phase, both joints together, that cut it (as many as two
#: per joint).
PIECES, NODES, MAX_ROOTS = 4, 6, 4


class PhaseSamples(eqx.Module):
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
    flags: Int[Array, ""]


def phase_samples(b, u, tau, q, too_many, strength, kind, mode, mvc_c, nodes):
    """A phase's [`PhaseSamples`][] from its breakpoints `b`, samples `u`, and the torques
    `tau` and angles `q` there, as [`shift_nodes`][] gives them."""
    half = (b[1:] - b[:-1]) / 2
    n_p = b.shape[0] - 1
    load, mvc, active = jax.vmap(lambda t, a: at_sample(t, a, strength, kind, mode, mvc_c))(tau, q)
    g = jnp.where(active, load / mvc, 0.0)
    g_nodes, load_nodes = piece_nodes(g, n_p, nodes), piece_nodes(load, n_p, nodes)
    cum_b, cum = cumulative_integral(g_nodes, half, nodes)
    flags = jnp.where(too_many, FLAG_ROOTS, 0) | jnp.where(jnp.any(mvc <= 0), FLAG_MVC, 0)
    return PhaseSamples(b, u, load, mvc, active, g_nodes, load_nodes, cum, cum_b[-1], flags)


def both_phases(task, operator, strength, mode, mvc_c, pieces, nodes, max_roots):
    """The push's and the pull's [`PhaseSamples`][] (see [`shift_samples`][])."""
    return shift_samples(task, operator, strength, mode, mvc_c, pieces, nodes, max_roots)[0]


def shift_samples(task, operator, strength, mode, mvc_c, pieces, nodes, max_roots, end=None):
    """The push's and the pull's [`PhaseSamples`][], their sign scans from one evaluation of
    the kinematics ([`sign_scans`][]), and, if `end = (kind_end, u_end)` (from
    [`locate`][]) is given, the shift's [`EndPiece`][] (else None). The kinematics at all
    their samples come from one [`shift_nodes`][], whose derivative is one forward-mode
    pass over all of them."""
    scans = sign_scans(task, operator)
    per_phase, end_nodes = shift_nodes(task, operator, pieces, nodes, max_roots, scans, end)
    phases = tuple(
        phase_samples(*n, strength, kind, mode, mvc_c, nodes)
        for kind, n in zip((PUSH, PULL), per_phase, strict=True)
    )
    if end is None:
        return phases, None
    return phases, end_piece(strength, phases, *end, end_nodes, mode, mvc_c, nodes)


def at_sample(tau, q, strength, kind, mode, mvc_c):
    """The groups' loads (N·m), Γ_MVC (N·m) and working mask (`(2, 2)` each) at a sample of
    a phase of `kind` (static or traced), from the joint torques `tau` (N·m) and angles `q`
    (rad) there."""
    mvc = strength(q) if mvc_c is None else mvc_c
    return group_loads(tau, mode=mode), mvc, working_groups(tau, kind, mode=mode)


class EndPiece(eqx.Module):
    """The shift's last phase from its last breakpoint at or before the shift's end to the
    end (`kind_end`, `u_end` from [`locate`][]): at that piece's Gauss–Lobatto nodes `u`
    (N), the loads, Γ_MVC and working mask, and `cum`, the phase's ∫₀^u g du."""

    u: Float[Array, " N"]
    load: Float[Array, "N 2 2"]
    mvc: Float[Array, "N 2 2"]
    active: Bool[Array, "N 2 2"]
    cum: Float[Array, "N 2 2"]

    @property
    def at_end(self) -> Float[Array, "2 2"]:
        """∫₀^u_end g du of the shift's last phase."""
        return self.cum[-1]


def end_piece(strength, phases, kind_end, u_end, end_nodes, mode, mvc_c, nodes):
    """The [`EndPiece`][] of `phases` (push, pull; their samples cut at the torque zeros
    only), from the kinematics `end_nodes = (x, tau, q)` at its nodes ([`shift_nodes`][]).
    The phase's integral to `u_end` is its integral to the piece's start plus a
    Gauss–Lobatto rule on the rest: the integrand is smooth there, so this is as exact as
    a breakpoint at `u_end` in both phases' samples, for 6 samples of one phase instead of 5
    in each phase (under `vmap` every case pays for every phase). A shift that ends in a
    rest gives a piece of zero width at the phase's start, where no group works."""
    push, pull = phases
    x, tau, q = end_nodes
    hot, a = end_start(push.b, pull.b, kind_end, u_end)
    cum_b = jnp.where(kind_end == PUSH, push.cum[:: nodes - 1], pull.cum[:: nodes - 1])
    cum_a = jnp.sum(jnp.where(hot[:, None, None], cum_b[:-1], 0.0), axis=0)  # (2, 2)
    half = (u_end - a) / 2
    at = jax.vmap(lambda t, angles: at_sample(t, angles, strength, kind_end, mode, mvc_c))
    load, mvc, active = at(tau, q)
    g = jnp.where(active, load / mvc, 0.0)
    _, cum = cumulative_integral(g[None], half[None], nodes)
    return EndPiece(x, load, mvc, active, cum_a + cum)


def piece_nodes(samples, n_p: int, nodes: int):
    """The samples `(S, ...)` (each piece's nodes but its last, then the last breakpoint)
    as each piece's nodes `(n_p, nodes, ...)`, its last node the next piece's first. By
    reshape and slices: an indexing by a constant array is a gather, which XLA's CPU backend
    follows with a transposed copy of the batch."""
    inner = samples[:-1].reshape(n_p, nodes - 1, *samples.shape[1:])
    ends = samples[nodes - 1 :: nodes - 1][:, None]
    return jnp.concatenate([inner, ends], axis=1)


def locate(task: Task, t, every=None):
    """Completed cycles before time `t` (s), the phase kind at `t` and its normalised time
    (`_task._clock.locate`, the phase clock, for a task without lunch). `every`: the cycles
    between rests, traced, in place of the static `task.rest_every` (which is then > 0)."""
    m = task.rest_every
    c, kind, u, _, _, _ = clock_locate(
        t, task.t_push, task.t_pull, m if every is None else every, task.rest_duration,
        has_rest=m != 0,
    )  # fmt: skip
    return c, kind, u


def columns(kind, mode):
    """The groups that can work in a phase: its own (static) unless they follow the
    torque's direction."""
    return [0, 1] if mode == "torque_direction" else [kind]


def in_last_cycle(kind, kind_end, u, u_end):
    """Whether the samples `u` (S,) of a phase of `kind` are reached in the cycle under way
    at the shift's end (the one after `c_end` completed cycles; ends at `kind_end`, `u_end`,
    from [`locate`][]): the earlier phases of that cycle, and its last phase up to `u_end`.
    None when the shift ends in a rest (that cycle has not begun). A phase that would begin
    exactly at the shift's end (`u_end = 0`: the shift ends on a phase boundary) does not
    happen: none of its samples is reached."""
    begun = (kind_end == kind) & (u <= u_end) & (u_end > 0)
    return (kind_end != REST) & ((kind < kind_end) | begun)


def peaks(phases, c_end, kind_end, u_end, mode, end: EndPiece | None = None):
    """The largest relative load and torque (N·m) of each group while it works within the
    shift (`(2, 2)` each, 0 for a group that never works), over the phases' samples and
    those of the `end` piece, if given."""
    peak = jnp.full((2, 2), -jnp.inf)
    peak_torque = jnp.full((2, 2), -jnp.inf)
    if end is not None:  # (not a phase that would begin exactly at the end)
        on = end.active & (u_end > 0)
        peak = jnp.max(jnp.where(on, end.load / end.mvc, -jnp.inf), axis=0)
        peak_torque = jnp.max(jnp.where(on, end.load, -jnp.inf), axis=0)
    for kind, ph in zip((PUSH, PULL), phases, strict=True):
        cols = columns(kind, mode)
        # Samples inside the shift (matters only for a shift shorter than a cycle; a shift
        # that ends in a rest has completed a cycle).
        in_shift = (c_end >= 1) | in_last_cycle(kind, kind_end, ph.u, u_end)  # (S,)
        load, active = ph.load[:, :, cols], ph.active[:, :, cols]
        seen = active & in_shift[:, None, None]
        pk = jnp.max(jnp.where(seen, load / ph.mvc[:, :, cols], -jnp.inf), axis=0)
        peak = peak.at[:, cols].max(pk)
        peak_torque = peak_torque.at[:, cols].max(jnp.max(jnp.where(seen, load, -jnp.inf), axis=0))
    finite = jnp.isfinite(peak)
    return jnp.where(finite, peak, 0.0), jnp.where(finite, peak_torque, 0.0)

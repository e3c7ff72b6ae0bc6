"""One cycle of a [`jaxfatigue.MaRecovery`][] task, for its exact periodic fast path
(`_recovery_periodic`): per phase the running integrals `A = ∫ a` and `W = ∫ e^{A} b` at the
samples of the fast paths' quadrature, and the cycle's affine map of Γcem."""

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ..._fatigue._ma import MaRecovery
from ..samples._quadrature import cumulative_integral, horner, lobatto_tables


class RecoveryPhase(eqx.Module):
    """One phase kind's running integrals from the cycle's start, at the samples of
    `periodic._Phase` (`S`): `A`, `e^{A}` and `W`; and at each piece's nodes the integrands
    `a` and `w = e^{A_loc} b` and the loads, whose interpolating polynomials give values
    between samples. `A = a0 + A_loc`, `W = w0 + e0 W_loc` with `A_loc`, `W_loc` from the
    phase's start and `e0 = e^{a0}`."""

    b: Float[Array, " P+1"]
    u: Float[Array, " S"]
    load: Float[Array, "S 2 2"]
    works: Float[Array, "S 2 2"]
    a_loc: Float[Array, "S 2 2"]
    ea_loc: Float[Array, "S 2 2"]
    w_loc: Float[Array, "S 2 2"]
    a_nodes: Float[Array, "P N 2 2"]
    w_nodes: Float[Array, "P N 2 2"]
    load_nodes: Float[Array, "P N 2 2"]
    a0: Float[Array, "2 2"]
    w0: Float[Array, "2 2"]
    e0: Float[Array, "2 2"]

    def piece(self, u):
        """The piece holding normalised time `u`, its start, half-length and local `s`."""
        # (A count rather than `searchsorted`, which is a while loop under `vmap`.)
        piece = jnp.sum(self.b[1:-1] <= u)
        return self.piece_bounds(piece)

    def piece_bounds(self, piece):
        """Piece `piece`'s index, start and half-length."""
        lo, hi = self.b[piece], self.b[piece + 1]
        half = jnp.maximum((hi - lo) / 2, 1e-300)
        return piece, lo, half

    def primitives(self, piece, half, *idx):
        """On `piece`: the monomial coefficients of the loads, and for `A_loc`, `W_loc`
        their values at the piece's start and the coefficients of their primitives
        (`F(s) = start + half · s · Σ prim_k s^k`), for the groups `idx` (all if none)."""
        nodes = self.a_nodes.shape[1]
        vinv = jnp.asarray(lobatto_tables(nodes)[2])
        powers = np.arange(nodes).reshape((-1,) + (1,) * (2 - len(idx)))
        sign = (-1.0) ** (powers + 1)
        start = piece * (nodes - 1)

        def sel(x):  # the groups asked for (static), before the piece's gather
            return x[(Ellipsis, *idx)] if idx else x

        out = []
        for vals, cum in ((self.a_nodes, self.a_loc), (self.w_nodes, self.w_loc)):
            prim = jnp.tensordot(vinv, sel(vals)[piece], axes=1) / (powers + 1)
            out.append((sel(cum)[start] - half * jnp.sum(prim * sign, axis=0), prim))
        cl = jnp.tensordot(vinv, sel(self.load_nodes)[piece], axes=1)
        return cl, out[0], out[1]

    def at(self, u):
        """`(A, W, Γ_joint)` (each `(2, 2)`) at normalised time `u` of the phase."""
        piece, lo, half = self.piece(u)
        s = jnp.clip((u - lo) / half - 1.0, -1.0, 1.0)
        cl, (a_st, prim_a), (w_st, prim_w) = self.primitives(piece, half)
        a_loc = a_st + half * horner(prim_a, s) * s
        w_loc = w_st + half * horner(prim_w, s) * s
        return self.a0 + a_loc, self.w0 + self.e0 * w_loc, horner(cl, s)

    @property
    def a(self):
        return self.a0 + self.a_loc

    @property
    def ea(self):
        return self.e0 * self.ea_loc

    @property
    def w(self):
        return self.w0 + self.e0 * self.w_loc


def _to_nodes(samples, n_p: int, nodes: int):
    """`(S, ...)` sample values → `(P, N, ...)` per piece's nodes (each piece's last node is
    the next one's first), by slices (cheaper than a gather under `vmap` on CPU)."""
    body = samples[:-1].reshape(n_p, nodes - 1, *samples.shape[1:])
    ends = samples[nodes - 1 :: nodes - 1][:, None]
    return jnp.concatenate([body, ends], axis=1)


def _to_samples(per_piece, nodes: int):
    """`(P, ...)` piecewise-constant values → `(S, ...)` at the samples (a sample at a
    breakpoint takes the piece it starts; the last one the last piece)."""
    return jnp.concatenate([jnp.repeat(per_piece, nodes - 1, axis=0), per_piece[-1:]])


def recovery_phase(ph, duration, k, r, rww: bool, nodes: int, a0, w0) -> RecoveryPhase:
    """The running integrals of a phase (`ph`, a `periodic._Phase`) of `duration` s, for
    rates `k`, `r` (s⁻¹, `(2, 1)`), starting from the cycle's `A = a0`, `W = w0`."""
    n_p = ph.b.shape[0] - 1
    half = (ph.b[1:] - ph.b[:-1]) / 2
    # Whether a group works is constant on a piece (pieces end at the torque zeros): read it
    # at an interior node, not at the ends, where a torque may be exactly zero.
    active = ph.active[1 : -1 : nodes - 1]  # (P, 2, 2), each piece's second node
    recovering = ((~active) | rww).astype(ph.cum.dtype)
    # A_loc = T (k ∫ g + r ∫ recovering): the first integral is the phase's own, the second
    # is piecewise linear.
    per_piece = 2 * half[:, None, None] * recovering
    rec_b = jnp.cumsum(per_piece, axis=0) - per_piece  # from the phase's start to each piece's
    offset = (ph.u - _to_samples(ph.b[:-1], nodes))[:, None, None]
    rec_cum = _to_samples(rec_b, nodes) + offset * _to_samples(recovering, nodes)
    a_loc = duration * (k * ph.cum + r * rec_cum)
    ea_loc = jnp.exp(a_loc)
    a_nodes = duration * (k * ph.g_nodes + r * recovering[:, None])
    b_nodes = duration * r * recovering[:, None] * _to_nodes(ph.mvc, n_p, nodes)
    w_nodes = _to_nodes(ea_loc, n_p, nodes) * b_nodes
    _, w_loc = cumulative_integral(w_nodes, half, nodes)
    return RecoveryPhase(
        b=ph.b,
        u=ph.u,
        load=ph.load,
        works=ph.active & (ph.load > 0),
        a_loc=a_loc,
        ea_loc=ea_loc,
        w_loc=w_loc,
        a_nodes=a_nodes,
        w_nodes=w_nodes,
        load_nodes=ph.load_nodes,
        a0=a0,
        w0=w0,
        e0=jnp.exp(a0),
    )


class Cycle(eqx.Module):
    """One cycle of a MaRecovery task, independent of the rest schedule and the shift's
    length: the two phases' running integrals, the cycle map `C ↦ e^{−Λ} (C + W_c)`, the
    capacity at t = 0, the Γ_MVC at the rest posture and the recovery rates (s⁻¹)."""

    push: RecoveryPhase
    pull: RecoveryPhase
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

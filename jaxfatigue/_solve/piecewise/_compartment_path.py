"""Exact piecewise-linear integration of the three-compartment model over a whole shift.

With equal controller gains (`LD = LR = L`) the 3CC controller of
[`jaxfatigue.ThreeCompartment`][] is one formula, `C = L min(TL − MA, MR)`, so that per group
(with `MR = 1 − MA − MF`, `λ = L + F`)

- while `TL ≤ 1 − MF` (the load can be met: regime D),
  `MA' = −λ MA + L TL(t)`, `MF' = F MA − R_eff MF`;
- while `TL > 1 − MF` (the load exceeds the capacity: regime M, past the risk),
  `MA' = −λ MA − L MF + L`, `MF' = F MA − R MF`.

Under the `"rest"` rule `R_eff` (`R`, or `r R` where the group carries no load) changes only
where the load starts or stops, which are piece ends. Each regime is a linear ODE with
constant coefficients, so each is solved in closed form: regime D by exponential integrators
(`φ_k` functions of the 2×2 triangular matrix) with `TL` interpolated by the piece's
polynomial through its Gauss–Lobatto nodes (the pieces of [`jaxfatigue.periodic_summary`][],
cut at the torque zeros), regime M by the 2×2 matrix exponential. The switches between the
regimes (where `TL = 1 − MF`; the first one of a working group is its risk time) are located
by Newton steps on the closed forms. No step size depends on the controller's 0.1 s
time constant: a phase costs the same whatever its length, and the result is exact up to the
interpolation of the load and rounding.

Until the first switch (any group) a shift is affine phase by phase: one associative scan of
the phases' maps gives every phase's start, and the nodes' maps the first phase that
switches. From there the pieces are advanced one by one (`lax.scan`, or `lax.while_loop` for
a sweep), switches located only in the pieces whose nodes show one. Records of every piece's
segments give the state at any time afterwards.

References: T. Xia, L. A. Frey-Law, J. Biomech. 41(14):3046-3052, 2008,
doi:10.1016/j.jbiomech.2008.07.013 (the model); M. Hochbruck, A. Ostermann, *Exponential
integrators*, Acta Numerica 19:209-286, 2010, doi:10.1017/S0962492910000048 (the φ
functions).
"""

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float, Int

from ..._body._pointwise import phase_torque
from ..._task._trajectory import PULL, PUSH, REST, phase_durations, phase_kind, phase_starts
from .._engine import elbow_displacement
from .._summary import FLAG_ENGINE, FLAG_SWITCHES, Summary, result_from_flags
from ..samples._phase_samples import both_phases, locate, peaks
from ..samples._quadrature import horner, lobatto_tables, secant_point

#: Regime switches located per piece and group (a third one raises `FLAG_SWITCHES`).
SLOTS = 2
_NEWTON_STEPS = 4  # from the secant point of a node interval: quadratic convergence
_SERIES_TERMS = 24  # |z| < 2: 2²⁴/24! < 3e-17


def _series_table(n):
    """`C[m, k−1] = 1/(m + k)!`: `φ_k(z) = Σ_m z^m C[m, k−1]`."""
    return np.array(
        [[1.0 / math.factorial(m + k) for k in range(1, n + 1)] for m in range(_SERIES_TERMS)]
    )


def phis(z: Float[Array, "*s"], n: int) -> Float[Array, "*s n"]:
    """`φ_1(z) … φ_n(z)`, `φ_k(z) = Σ_m z^m / (m + k)!` (`φ_1(z) = (e^z − 1)/z`): the Taylor
    series where `|z| < 2`, else the recurrence `φ_k = (φ_{k−1} − 1/(k−1)!)/z` from
    `φ_0 = e^z` (stable there: errors shrink by `1/|z|` a step)."""
    small = jnp.abs(z) < 2.0
    zs = jnp.where(small, z, 0.0)
    zl = jnp.where(small, -2.0, z)
    powers = jnp.cumprod(
        jnp.concatenate(
            [jnp.ones((*zs.shape, 1)), jnp.repeat(zs[..., None], _SERIES_TERMS - 1, -1)], -1
        ),
        axis=-1,
    )  # z^0 … z^{M−1}
    series = powers @ jnp.asarray(_series_table(n))
    out = []
    phi = jnp.exp(zl)
    for i in range(1, n + 1):
        phi = (phi - 1.0 / math.factorial(i - 1)) / zl
        out.append(phi)
    return jnp.where(small[..., None], series, jnp.stack(out, axis=-1))


class Group(eqx.Module):
    """One group's rates (s⁻¹): `lam = L + F`, and regime M's matrix exponential
    `e^{A t} = e^{μ1 t} P1 + e^{μ2 t} P2` with its equilibrium `x_eq` (`(MA, MF)`)."""

    L: Float[Array, ""]
    F: Float[Array, ""]
    R: Float[Array, ""]
    R_rest: Float[Array, ""]
    lam: Float[Array, ""]
    mu: Float[Array, " 2"]
    P: Float[Array, "2 2 2"]
    x_eq: Float[Array, " 2"]
    real: Bool[Array, ""]  # distinct real eigenvalues (always for realistic rates)


def group(L, F, R, R_rest) -> Group:
    lam = L + F
    a = jnp.array([[-lam, -L], [F, -R]])
    tau = -(lam + R) / 2
    disc = ((lam - R) / 2) ** 2 - L * F
    real = disc > 0
    delta = jnp.sqrt(jnp.where(real, disc, 1.0))
    mu1, mu2 = tau + delta, tau - delta
    eye = jnp.eye(2)
    p1 = (a - mu2 * eye) / (mu1 - mu2)
    p2 = (a - mu1 * eye) / (mu2 - mu1)
    x_eq = jnp.stack([R * L, F * L]) / (lam * R + L * F)
    return Group(L, F, R, R_rest, lam, jnp.stack([mu1, mu2]), jnp.stack([p1, p2]), x_eq, real)


class Piece(eqx.Module):
    """One piece of a phase for one group: `h` seconds per unit of the local `s ∈ [−1, 1]`,
    the load `TL` as monomial coefficients `c` in `s` and its derivatives `d` at `s = −1`,
    whether the group carries a load (`works`), its `R_eff` there, and at the piece's
    Gauss–Lobatto nodes `TL` and regime D's particular solution `w` (from 0 at `s = −1`)."""

    h: Float[Array, ""]
    c: Float[Array, " N"]
    d: Float[Array, " N"]
    works: Bool[Array, ""]
    rd: Float[Array, ""]
    tl_nodes: Float[Array, " N"]
    w_nodes: Float[Array, "N 2"]


def _w(pc: Piece, g: Group, s):
    """Regime D's particular solution `(MA, MF)` at `s` (zero state at `s = −1`):
    `Σ_k L h d_k (s+1)^{k+1} φ_{k+1}(hΔ A_D) e₁`, with the triangular `A_D`'s functions
    `φ(−λΔ)` on the diagonal and `F (φ(−λΔ) − φ(−R_eff Δ)) / (R_eff − λ)` below it."""
    n = pc.c.shape[0]
    x = s + 1.0
    delta = x * pc.h
    ph_a = phis(-g.lam * delta, n)
    ph_f = phis(-pc.rd * delta, n)
    coef = g.L * pc.h * pc.d * x ** (np.arange(n) + 1.0)
    wa = jnp.sum(coef * ph_a)
    wf = jnp.sum(coef * (ph_a - ph_f)) * g.F / (pc.rd - g.lam)
    return jnp.stack([wa, wf])


def _hom_d(pc: Piece, g: Group, dt, y):
    """`e^{A_D dt} y` for regime D (lower triangular)."""
    e1, e2 = jnp.exp(-g.lam * dt), jnp.exp(-pc.rd * dt)
    return jnp.stack([e1 * y[0], g.F * (e1 - e2) / (pc.rd - g.lam) * y[0] + e2 * y[1]])


def _hom_m(g: Group, dt, y):
    """`e^{A_M dt} y` for regime M."""
    e = jnp.exp(g.mu[:, None, None] * dt)
    return jnp.einsum("kij,j->i", e * g.P, y)


def state(pc: Piece, g: Group, s, m, sa, ya, w_s=None):
    """`(MA, MF)` at `s` on the segment that starts at `sa` in regime `m` (True: M) with
    coefficient `ya` (the state minus the regime's particular solution at `sa`)."""
    dt = (s - sa) * pc.h
    w_s = _w(pc, g, s) if w_s is None else w_s
    return jnp.where(m, g.x_eq + _hom_m(g, dt, ya), w_s + _hom_d(pc, g, dt, ya))


def _sigma(pc: Piece, tl, x):
    """`TL − (1 − MF)`: > 0 in regime M (only where the group carries a load)."""
    return jnp.where(pc.works, tl - 1.0 + x[1], -1.0)


class Record(eqx.Module):
    """A piece's segments for one group: the regime at its start and the coefficient of the
    first segment, then per switch slot whether it happened, where (`s`) and the new
    segment's coefficient."""

    m0: Bool[Array, ""]
    y0: Float[Array, " 2"]
    found: Bool[Array, " K"]
    s: Float[Array, " K"]
    y: Float[Array, "K 2"]


def _coefficient(pc, g, s, m, x, w_s=None):
    w_s = _w(pc, g, s) if w_s is None else w_s
    return jnp.where(m, x - g.x_eq, x - w_s)


def _node_states(pc: Piece, g: Group, m, sa, y, s_nodes):
    """`(MA, MF)` (`(2, N)`) at the piece's nodes on the segment `(m, sa, y)`."""
    dt = (s_nodes - sa) * pc.h
    return jnp.where(
        m,
        g.x_eq[:, None] + jax.vmap(lambda t: _hom_m(g, t, y), out_axes=1)(dt),
        pc.w_nodes.T + jax.vmap(lambda t: _hom_d(pc, g, t, y), out_axes=1)(dt),
    )


def _changes(pc: Piece, g: Group, m, sa, y, s_nodes):
    """The nodes past `sa` where the segment's regime no longer holds, and the node states."""
    xs = _node_states(pc, g, m, sa, y, s_nodes)
    sig = _sigma(pc, pc.tl_nodes, xs)
    return (s_nodes > sa) & jnp.where(m, sig <= 0, sig > 0), xs


def _start(pc: Piece, g: Group, x0):
    """The regime at the piece's start, the first segment's coefficient and the time of the
    first entry into regime M if already there."""
    m0 = _sigma(pc, pc.tl_nodes[0], x0) > 0
    y0 = _coefficient(pc, g, -1.0, m0, x0, w_s=jnp.zeros(2))
    return m0, y0, jnp.where(m0, -1.0, jnp.inf)


def _quiet(pc: Piece, g: Group, x0, s_nodes):
    """`_segments` for a piece without a switch: its end state, `Record`, first entry into
    regime M and whether a switch was found after all (then `_segments` is needed)."""
    m0, y0, first_m = _start(pc, g, x0)
    change, xs = _changes(pc, g, m0, -1.0, y0, s_nodes)
    rec = Record(m0, y0, jnp.zeros(SLOTS, bool), jnp.full(SLOTS, jnp.inf), jnp.zeros((SLOTS, 2)))
    return xs[:, -1], rec, first_m, jnp.any(change)


def _switch(pc: Piece, g: Group, m, sa, y, lo, hi, xs_lo=None):
    """Where `σ = TL − (1 − MF)` crosses 0 in `[lo, hi]` on the segment `(m, sa, y)`:
    Newton steps on the closed form, with the exact slope `dσ/ds = TL'(s) + h MF'(s)`
    (`MF' = F MA − R MF`), from the secant point of the bracket and kept inside it."""
    dc = pc.c[1:] * np.arange(1, pc.c.shape[0])
    rate = jnp.where(m, g.R, pc.rd)

    def sigma_and_slope(s):
        x = state(pc, g, s, m, sa, y)
        sig = _sigma(pc, horner(pc.c, s), x)
        return sig, horner(dc, s) + pc.h * (g.F * x[0] - rate * x[1])

    f_lo, _ = sigma_and_slope(lo)
    f_hi, _ = sigma_and_slope(hi)
    s0 = secant_point(lo, hi, f_lo, f_hi)

    def newton(s, _):
        f, df = sigma_and_slope(s)
        step = f / jnp.where(df != 0, df, 1.0)
        return jnp.clip(jnp.where(df != 0, s - step, s), lo, hi), None

    s_star, _ = jax.lax.scan(newton, s0, None, length=_NEWTON_STEPS)
    return s_star


def _segments(pc: Piece, g: Group, x0, s_nodes):
    """Advance one group over one piece from state `x0`: the state at its end, its
    `Record`, the time of its first entry into regime M (`s`, `inf` if none) and whether a
    switch was left unlocated."""

    def changes(m, sa, y):
        return _changes(pc, g, m, sa, y, s_nodes)[0]

    def node_states(m, sa, y):
        return _node_states(pc, g, m, sa, y, s_nodes)

    def slot(carry, _):
        m, sa, y, first_m = carry
        change = changes(m, sa, y)
        found = jnp.any(change)
        i = jnp.argmax(change)
        hi = s_nodes[i]
        lo = jnp.maximum(s_nodes[jnp.maximum(i - 1, 0)], sa)
        s_star = _switch(pc, g, m, sa, y, lo, hi, xs_lo=None)
        w_star = _w(pc, g, s_star)
        x_star = state(pc, g, s_star, m, sa, y, w_s=w_star)
        y_new = _coefficient(pc, g, s_star, ~m, x_star, w_s=w_star)
        first_m = jnp.where(found & ~m & jnp.isinf(first_m), s_star, first_m)
        out = (found, jnp.where(found, s_star, jnp.inf), y_new)
        carry = (
            jnp.where(found, ~m, m),
            jnp.where(found, s_star, sa),
            jnp.where(found, y_new, y),
            first_m,
        )
        return carry, out

    m0, y0, first_m0 = _start(pc, g, x0)
    init = (m0, jnp.asarray(-1.0), y0, first_m0)
    (m, sa, y, first_m), (founds, ss, ys) = jax.lax.scan(slot, init, None, length=SLOTS)
    x_end = node_states(m, sa, y)[:, -1]
    missed = jnp.any(changes(m, sa, y))
    return x_end, Record(m0, y0, founds, ss, ys), first_m, missed


def evaluate(pc: Piece, g: Group, rec: Record, s):
    """`(MA, MF)` at `s` of a recorded piece."""
    passed = rec.found & (rec.s <= s)
    count = jnp.sum(passed)
    m = rec.m0 ^ (count % 2 == 1)
    idx = jnp.maximum(count - 1, 0)
    sa = jnp.where(count > 0, rec.s[idx], -1.0)
    y = jnp.where(count > 0, rec.y[idx], rec.y0)
    return state(pc, g, s, m, sa, y)


# --- Tables of a task's pieces ---------------------------------------------------------------


def _derivative_matrix(n):
    """`T` with `(T c)_k = p^{(k)}(−1)` for `p(s) = Σ_m c_m s^m`."""
    t = np.zeros((n, n))
    for k in range(n):
        for m in range(k, n):
            t[k, m] = math.factorial(m) / math.factorial(m - k) * (-1.0) ** (m - k)
    return t


def pieces_table(b, tl_nodes, works, duration, g: Group, nodes: int) -> Piece:
    """The `Piece`s of one phase kind (leading axis `P`) for one group, from its breakpoints
    `b` (`P+1`, in normalised time), the load `TL` at each piece's nodes (`P, N`), whether
    the group carries a load on each piece (`P`) and the phase's `duration` (s)."""
    xi, _, vinv = lobatto_tables(nodes)
    h = (b[1:] - b[:-1]) / 2 * duration
    tl_nodes = jnp.where(works[:, None], tl_nodes, 0.0)
    c = tl_nodes @ jnp.asarray(vinv).T
    d = c @ jnp.asarray(_derivative_matrix(nodes)).T
    rd = jnp.where(works, g.R, g.R_rest)
    pcs = Piece(h, c, d, works, rd, tl_nodes, jnp.zeros((*tl_nodes.shape, 2)))
    s_nodes = jnp.asarray(xi)
    w_nodes = jax.vmap(lambda pc: jax.vmap(lambda s: _w(pc, g, s))(s_nodes))(pcs)
    return eqx.tree_at(lambda p: p.w_nodes, pcs, w_nodes)


class Shift(eqx.Module):
    """A shift integrated phase by phase: per phase kind (push, pull, rest) and group the
    pieces (`Piece`, leading axes `(3, 4, P)`), the groups (`(4,)`), every phase's piece
    records (`(n, 4, P)`), the state at each phase's start (`(n, 4, 2)`), the first entry
    into regime M of each group (s, `inf` if none) and the count of unlocated switches."""

    b: Float[Array, "3 P+1"]
    pieces: Piece
    groups: Group
    records: Record
    starts: Float[Array, "n 4 2"]
    risk: Float[Array, " 4"]
    missed: Int[Array, ""]


def _d_map(pc: Piece, g: Group, dt):
    """Regime D's homogeneous map `e^{A_D dt}` as a 2×2 matrix."""
    e1, e2 = jnp.exp(-g.lam * dt), jnp.exp(-pc.rd * dt)
    return jnp.array([[e1, 0.0], [g.F * (e1 - e2) / (pc.rd - g.lam), e2]])


def _kind_maps(pc_row: Piece, g: Group, s_nodes):
    """For one kind and group, assuming regime D throughout: the affine maps `(Φ, w)` from
    the phase's start to each piece's start (`P+1`, the last one the whole phase) and to
    each piece's nodes (`P, N`)."""

    def piece(carry, pc):
        phi, w = carry
        node_phi = jax.vmap(lambda s: _d_map(pc, g, (s + 1.0) * pc.h))(s_nodes)  # (N, 2, 2)
        nodes = (node_phi @ phi, node_phi @ w + pc.w_nodes)
        return (nodes[0][-1], nodes[1][-1]), ((phi, w), nodes)

    init = (jnp.eye(2), jnp.zeros(2))
    last, (starts, nodes) = jax.lax.scan(piece, init, pc_row)
    starts = jax.tree_util.tree_map(lambda a, b: jnp.concatenate([a, b[None]]), starts, last)
    return starts, nodes


def _compose(a, b):
    """`b ∘ a` for affine maps `(Φ, w)` (batched)."""
    return b[0] @ a[0], jnp.einsum("...ij,...j->...i", b[0], a[1]) + b[1]


def regime_d(pcs: Piece, groups: Group, kinds, nodes: int):
    """Every phase of kinds `kinds` (`n`) from `MA = MF = 0` assuming regime D throughout
    (exact until the first switch): the maps from a phase's start to its pieces' starts
    (per kind), every phase's start state `(n, 4, 2)`, and at every node `(n, 4, P, N)` the
    switching function `TL − (1 − MF)` where the group works (−1 elsewhere; a positive
    value is a node past the risk) and `TL` (0 where the group does not work)."""
    s_nodes = jnp.asarray(lobatto_tables(nodes)[0])
    maps = jax.vmap(jax.vmap(_kind_maps, in_axes=(0, 0, None)), in_axes=(0, None, None))
    starts_m, nodes_m = maps(pcs, groups, s_nodes)  # (3, 4, P+1 | P, N, ...)
    phase_maps = jax.tree_util.tree_map(lambda a: a[:, :, -1][kinds], starts_m)  # (n, 4, ...)
    cum = jax.lax.associative_scan(_compose, phase_maps)
    x_starts = jnp.concatenate([jnp.zeros((1, 4, 2)), cum[1][:-1]])  # from MA = MF = 0

    def phase_mf(x, kind):  # MF at the nodes of a phase of kind `kind` starting at `x`
        phi, w = nodes_m[0][kind][..., 1, :], nodes_m[1][kind][..., 1]  # (4, P, N, (2))
        return jnp.einsum("gpnj,gj->gpn", phi, x) + w

    mf_nodes = jax.vmap(phase_mf)(x_starts, kinds)  # (n, 4, P, N)
    pc_k = jax.tree_util.tree_map(lambda a: a[kinds], pcs)  # (n, 4, P, ...)
    sig = jnp.where(pc_k.works[..., None], pc_k.tl_nodes - 1.0 + mf_nodes, -1.0)
    return starts_m, x_starts, sig, pc_k.tl_nodes


def integrate(
    b, pcs: Piece, groups: Group, kinds, t_starts, durations, nodes, n_needed, *, loop="scan"
) -> Shift:  # fmt: skip
    """Integrate from `MA = MF = 0` over phases of kinds `kinds` (`n`, 0 push / 1 pull /
    2 rest) starting at `t_starts` (s) with `durations` (s); phases from `n_needed` on are
    not integrated. `loop` (static): `"scan"` (reverse-mode differentiable) or `"while"`
    (cheaper under `vmap`, forward mode only).

    Until the first switch into regime M (any group) the shift is affine, phase by phase:
    the phase starts come from one associative scan of the phases' maps, and the first
    phase with a node past the switch from the nodes' maps. From that phase on, the pieces
    are advanced one by one with their switches located (`_segments`)."""
    s_nodes = jnp.asarray(lobatto_tables(nodes)[0])
    n = kinds.shape[0]
    starts_m, x_starts, sig, _ = regime_d(pcs, groups, kinds, nodes)
    switching = jnp.any(sig > 0, axis=(1, 2, 3)) & (jnp.arange(n) < n_needed)
    j_star = jnp.where(jnp.any(switching), jnp.argmax(switching), n)
    y_starts = jax.vmap(
        lambda x, kind: (
            jnp.einsum("gpij,gj->gpi", starts_m[0][kind, :, :-1], x) + starts_m[1][kind, :, :-1]
        )
    )(x_starts, kinds)  # (n, 4, P, 2): in regime D the coefficient is the state itself
    n_p = b.shape[1] - 1
    records = Record(
        jnp.zeros((n, 4, n_p), bool),
        y_starts,
        jnp.zeros((n, 4, n_p, SLOTS), bool),
        jnp.full((n, 4, n_p, SLOTS), jnp.inf),
        jnp.zeros((n, 4, n_p, SLOTS, 2)),
    )

    each = jax.vmap(_segments, in_axes=(0, 0, 0, None))
    quiet = jax.vmap(_quiet, in_axes=(0, 0, 0, None))

    def phase(x, j):
        """Advance every group over phase `j` piece by piece, switches located."""
        kind = kinds[j]
        pc_kind = jax.tree_util.tree_map(lambda a: a[kind], pcs)  # (4, P, ...)
        bk, t0, dur = b[kind], t_starts[j], durations[j]

        def piece(x, p):
            pc = jax.tree_util.tree_map(lambda a: a[:, p], pc_kind)
            out = quiet(pc, groups, x, s_nodes)
            # Locate switches only in the pieces that have one (skipped when not batched).
            out = jax.lax.cond(
                jnp.any(out[3]), lambda x: each(pc, groups, x, s_nodes), lambda x: out, x
            )
            x_end, rec, first_m, miss = out
            t = t0 + dur * (bk[p] + (first_m + 1.0) * (bk[p + 1] - bk[p]) / 2)
            return x_end, (rec, jnp.where(jnp.isfinite(first_m), t, jnp.inf), miss)

        x_new, (recs, r, m) = jax.lax.scan(piece, x, jnp.arange(n_p))
        recs = jax.tree_util.tree_map(lambda a: jnp.moveaxis(a, 0, 1), recs)  # (4, P, ...)
        return x_new, recs, jnp.min(r, axis=0), jnp.sum(m)

    stop = jnp.minimum(n_needed, n)
    if loop == "while":
        # Batched (a sweep): run only from the first switching phase of the batch.
        def body(carry):
            j, x, risk, missed, records, starts = carry
            x_new, recs, r, m = phase(x, j)
            records = jax.tree_util.tree_map(lambda a, v: a.at[j].set(v), records, recs)
            return j + 1, x_new, jnp.minimum(risk, r), missed + m, records, starts.at[j].set(x)

        x0 = x_starts[jnp.minimum(j_star, n - 1)]
        init = (j_star, x0, jnp.full(4, jnp.inf), jnp.asarray(0), records, x_starts)
        _, _, risk, missed, records, starts = jax.lax.while_loop(lambda c: c[0] < stop, body, init)
    else:
        # A scan (reverse-mode differentiable): phases before the first switch are skipped.
        x_next = jnp.concatenate([x_starts[1:], x_starts[-1:]])

        def step(carry, inp):
            x, risk, missed = carry
            j, rec_pre, x_pre = inp

            def run(x):
                return phase(x, j)

            def skip(x):
                return x_pre, rec_pre, jnp.full(4, jnp.inf), jnp.asarray(0)

            x_new, recs, r, m = jax.lax.cond((j >= j_star) & (j < stop), run, skip, x)
            return (x_new, jnp.minimum(risk, r), missed + m), (recs, x)

        init = (jnp.zeros((4, 2)), jnp.full(4, jnp.inf), jnp.asarray(0))
        (_, risk, missed), (records, starts) = jax.lax.scan(
            step, init, (jnp.arange(n), records, x_next)
        )
    return Shift(b, pcs, groups, records, starts, risk, missed)


def state_at(shift: Shift, j, kind, u) -> Float[Array, "4 2"]:
    """`(MA, MF)` of every group at normalised time `u` of phase `j` (of kind `kind`)."""
    b = shift.b[kind]
    n_p = b.shape[0] - 1
    p = jnp.clip(jnp.searchsorted(b, u, side="right") - 1, 0, n_p - 1)
    half = (b[p + 1] - b[p]) / 2
    s = jnp.clip(
        jnp.where(half > 0, (u - b[p]) / jnp.where(half > 0, half, 1.0) - 1.0, 1.0), -1, 1
    )

    def one(gi):
        pc = jax.tree_util.tree_map(lambda a: a[kind, gi, p], shift.pieces)
        g = jax.tree_util.tree_map(lambda a: a[gi], shift.groups)
        rec = jax.tree_util.tree_map(lambda a: a[j, gi, p], shift.records)
        return evaluate(pc, g, rec, s)

    return jax.vmap(one)(jnp.arange(4))


def tables(task, operator, model, strength, *, mode, mvc_c, pieces, nodes, max_roots):
    """The pieces of the three phase kinds for a [`jaxfatigue.ThreeCompartment`][] model:
    breakpoints `b` `(3, P+1)`, the `Piece`s `(3, 4, P)` (push, pull, rest of
    `task.rest_duration`), the groups `(4,)`, and the push and pull phases' samples."""
    push, pull = both_phases(task, operator, strength, mode, mvc_c, pieces, nodes, max_roots)
    n_p = push.b.shape[0] - 1
    per_joint = lambda s, e: jnp.stack([s, s, e, e])  # noqa: E731 (groups joint-major)
    f = per_joint(model.F_shoulder, model.F_elbow)
    r = per_joint(model.R_shoulder, model.R_elbow)
    mult = per_joint(model.r_shoulder, model.r_elbow)
    groups = jax.vmap(group)(jnp.broadcast_to(model.LD, (4,)), f, r, mult * r)
    node_idx = (np.arange(n_p)[:, None] * (nodes - 1) + np.arange(nodes)[None, :]).reshape(-1)

    def kind_table(ph, duration):
        active = ph.active[node_idx].reshape(n_p, nodes, 2, 2)[:, 1]  # interior node
        load = ph.load[node_idx].reshape(n_p, nodes, 2, 2)[:, 1]
        works = (active & (load > 0)).reshape(n_p, 4).T  # (4, P)
        tl = jnp.moveaxis(ph.g_nodes.reshape(n_p, nodes, 4), 2, 0)  # (4, P, N)
        return jax.vmap(pieces_table, in_axes=(None, 0, 0, None, 0, None))(
            ph.b, tl, works, duration, groups, nodes
        )

    b_rest = jnp.linspace(0.0, 1.0, n_p + 1)
    rest = rest_table(b_rest, groups, task.rest_duration, nodes)
    tables = [kind_table(push, task.t_push), kind_table(pull, task.t_pull), rest]
    pcs = jax.tree_util.tree_map(lambda *a: jnp.stack(a), *tables)
    return jnp.stack([push.b, pull.b, b_rest]), pcs, groups, push, pull


def rest_table(b_rest, groups: Group, duration, nodes: int) -> Piece:
    """The `Piece`s `(4, P)` of a rest of `duration` s (no load) on breakpoints `b_rest`."""
    n_p = b_rest.shape[0] - 1
    return jax.vmap(pieces_table, in_axes=(None, None, None, None, 0, None))(
        b_rest, jnp.zeros((n_p, nodes)), jnp.zeros(n_p, bool), duration, groups, nodes
    )


def shift(
    task, operator, model, strength, *, mode, mvc_c, n, pieces, nodes, max_roots, n_needed=None,
    loop="scan",
):  # fmt: skip
    """Integrate a task's first `n` phases for a [`jaxfatigue.ThreeCompartment`][] model
    (`LD = LR`, `r_rule="rest"`): the `Shift` and the push and pull phases' samples."""
    b, pcs, groups, push, pull = tables(
        task, operator, model, strength, mode=mode, mvc_c=mvc_c, pieces=pieces, nodes=nodes,
        max_roots=max_roots,
    )  # fmt: skip
    idx = jnp.arange(n)
    out = integrate(
        b,
        pcs,
        groups,
        phase_kind(task, idx),
        phase_starts(task, n)[:n],
        phase_durations(task, n),
        nodes,
        n if n_needed is None else n_needed,
        loop=loop,
    )
    return out, push, pull


def _least_margin(sh: Shift, kinds, last_j, u_last, nodes) -> Float[Array, "2 2"]:
    """Per group the least `Γcem/Γ_joint − 1 = (1 − MF)/TL − 1` over the working nodes of
    the shift (phases `0 … last_j`, the last one up to `u_last`), from regime D's closed forms
    at every node (`regime_d`: each group's own, exact until that group's first switch, so
    for a group that does not reach its risk), `inf` for a group that never works."""
    _, _, sig, tl = regime_d(sh.pieces, sh.groups, kinds, nodes)  # (n, 4, P, N)
    s_nodes = jnp.asarray(lobatto_tables(nodes)[0])
    bk = sh.b[kinds]  # (n, P+1)
    u = bk[:, :-1, None] + (s_nodes + 1.0) / 2 * (bk[:, 1:, None] - bk[:, :-1, None])
    j = jnp.arange(kinds.shape[0])[:, None, None]
    inside = (j < last_j) | ((j == last_j) & (u <= u_last))  # (n, P, N)
    seen = inside[:, None] & (tl > 0)
    # TL − sig = 1 − MF: the margin is −sig/TL.
    margin = jnp.where(seen, -sig / jnp.where(seen, tl, 1.0), jnp.inf)
    return jnp.min(margin, axis=(0, 2, 3)).reshape(2, 2)


def summary(
    task, operator, model, strength, *, mode, mvc_c, n, pieces, nodes, max_roots, loop="scan"
) -> Summary:  # fmt: skip
    """The shift's outcome for a [`jaxfatigue.ThreeCompartment`][] model (see `shift`),
    as a [`jaxfatigue.Summary`][]: the risk time is the first entry into regime M
    (Γcem = Γ_joint), located on the closed forms; `risk_cycles` counts the cycles before
    it (`inf` if not within the shift: beyond it the 3CC is not extrapolated)."""
    c_end, kind_end, u_end = locate(task, task.duration)
    starts = phase_starts(task, n)
    last_j = jnp.clip(jnp.searchsorted(starts, task.duration, "left") - 1, 0, n - 1)
    sh, push, pull = shift(
        task, operator, model, strength, mode=mode, mvc_c=mvc_c, n=n, pieces=pieces,
        nodes=nodes, max_roots=max_roots, n_needed=last_j + 1, loop=loop,
    )  # fmt: skip
    kind_last = phase_kind(task, last_j)
    u_last = jnp.clip((task.duration - starts[last_j]) / phase_durations(task, n)[last_j], 0, 1)
    mf_end = state_at(sh, last_j, kind_last, u_last)[:, 1].reshape(2, 2)
    if mvc_c is None:
        _, q_push = phase_torque(task, operator, PUSH, u_last, angles=True)
        _, q_pull = phase_torque(task, operator, PULL, u_last, angles=True)
        mvc_end = jnp.where(kind_last == PULL, strength(q_pull), strength(q_push))
        mvc_end = jnp.where(kind_last == REST, push.mvc[0], mvc_end)
        mvc0 = push.mvc[0]
    else:
        mvc_end = mvc0 = mvc_c
    risk = sh.risk.reshape(2, 2)
    risk = jnp.where(risk <= task.duration, risk, jnp.inf)
    peak, peak_torque = peaks((push, pull), c_end, kind_end, u_end, mode)
    c_risk, _, _ = locate(task, jnp.where(jnp.isfinite(risk), risk, 0.0))
    least = _least_margin(sh, phase_kind(task, jnp.arange(n)), last_j, u_last, nodes)
    least = jnp.where(jnp.isfinite(risk), jnp.nan, least)
    missed = jnp.where(sh.missed > 0, FLAG_SWITCHES, 0)
    engine = jnp.where((model.LD == model.LR) & jnp.all(sh.groups.real), 0, FLAG_ENGINE)
    return Summary(
        mvc_initial=mvc0,
        cem_final=(1.0 - mf_end) * mvc_end,
        torque_peak=peak_torque,
        risk_time=risk,
        elbow_displacement=elbow_displacement(task, operator, check=False),
        least_margin=least,
        peak_load=peak,
        cycle_integral=task.t_push * push.total + task.t_pull * pull.total,
        risk_cycles=jnp.where(jnp.isfinite(risk), c_risk, jnp.inf),
        result=result_from_flags(push.flags | pull.flags | missed | engine),
    )

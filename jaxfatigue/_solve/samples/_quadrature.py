"""Numerical pieces of the periodic fast path: Gauss–Lobatto tables, the torque zeros that
cut a phase into smooth pieces, and small helpers written to vectorise well under `vmap` on
CPU (no sorts, no data-dependent loops)."""

import functools

import jax
import jax.numpy as jnp
import numpy as np

from ..._body._pointwise import phase_torque
from ..._task._trajectory import PUSH

COARSE = 17  # sign-scan points per phase for the torque zeros
SECANT = 8  # bracketed secant steps per torque zero


def lobatto_tables(n: int):
    """Gauss–Lobatto nodes ξ (both ends included) and weights on [−1, 1], and the inverse
    Vandermonde matrix of the nodes (node values → monomial coefficients), as NumPy float64.
    Exact for polynomials of degree 2n − 3."""
    p = np.polynomial.legendre.Legendre.basis(n - 1)
    xi = np.concatenate([[-1.0], np.sort(p.deriv().roots().real), [1.0]])
    w = 2.0 / (n * (n - 1) * p(xi) ** 2)
    vinv = np.linalg.inv(np.vander(xi, n, increasing=True))
    return xi, w, vinv


def integration_matrix(n: int) -> np.ndarray:
    """`(n, n)`: row m maps the values at the `n` Gauss–Lobatto nodes to the integral over
    `[−1, ξ_m]` of their interpolating polynomial (NumPy float64)."""
    xi, _, vinv = lobatto_tables(n)
    powers = np.arange(n)
    prim = (xi[:, None] ** (powers + 1) - (-1.0) ** (powers + 1)) / (powers + 1)
    return prim @ vinv


def cumulative_integral(values, half, nodes: int):
    """The running integral of a piecewise function from its values at each piece's
    Gauss–Lobatto nodes.

    **Arguments:** `values` `(P, N, ...)` at the nodes of `P` pieces (`N = nodes`, ends
    included), `half` `(P,)` the pieces' half-lengths.

    **Returns:** `(cum_b, cum)`: the integral from the first breakpoint to each breakpoint
    `(P + 1, ...)`, and to each sample `(P (N − 1) + 1, ...)` (each piece's nodes but its
    last, then the last breakpoint).
    """
    _, w, _ = lobatto_tables(nodes)
    qmat = integration_matrix(nodes)
    shape = values.shape[2:]
    hb = half.reshape(half.shape + (1,) * len(shape))
    # The weights as unrolled multiply-adds rather than `einsum`s: under `vmap` a small
    # contraction over the nodes axis costs XLA two transposes of the whole batch on CPU.
    cols = [values[:, n] for n in range(nodes)]

    def weighted(weights):
        return sum(float(c) * v for c, v in zip(weights, cols, strict=True))

    piece_int = hb * weighted(w)
    cum_b = jnp.concatenate([jnp.zeros((1, *shape)), jnp.cumsum(piece_int, axis=0)])
    inner = jnp.stack([weighted(q) for q in qmat[:-1]], axis=1)  # (P, N − 1, ...)
    cum_x = cum_b[:-1, None] + hb[:, None] * inner
    return cum_b, jnp.concatenate([cum_x.reshape(-1, *shape), cum_b[-1:]])


def sign_scans(task, operator):
    """The joint torques `(COARSE, 2)` of the push and of the pull phase at the sign scan's
    points (`COARSE` evenly spaced normalised times, ends included), from one evaluation of
    the kinematics: the pull at `u` puts the hand where the push does at `1 − u`. On
    gradient-stopped inputs (the scan only brackets the roots)."""
    task_c, operator_c = stop_gradients(task), stop_gradients(operator)
    u = jnp.linspace(0.0, 1.0, COARSE)
    push, pull = jax.vmap(lambda ui: phase_torque(task_c, operator_c, PUSH, ui, mirror=True))(u)
    return push, pull[::-1]


def torque_zeros(task, operator, kind, max_roots, scan=None):
    """Up to `max_roots` zeros in (0, 1) of the joint torques in a phase, both joints
    together, in the order of the sign scan's intervals (padded with 1), and whether there
    were more sign changes than that. A slot is a quadrature piece in every case of a batch,
    so the joints share them: a phase has rarely more than one zero of either joint.
    `scan`: the phase's torques at the scan's points, if known (see [`sign_scans`][]).
    Differentiable: each zero's derivative is the implicit function theorem's."""
    guess, joint, found, too_many = zero_guesses(task, operator, kind, max_roots, scan)
    if not max_roots:
        return guess, too_many
    # As a float: `implicit_root` hoists the float values its function closes over (a
    # traced integer would escape it).
    elbow = joint.astype(jnp.result_type(float))

    def torque(x):  # each slot's joint torque at its point x (R,)
        t = jax.vmap(lambda v: phase_torque(task, operator, kind, v)[0])(x)
        return jnp.where(elbow > 0, t[:, 1], t[:, 0])

    return jnp.where(found, implicit_root(torque, guess), 1.0), too_many


def zero_guesses(task, operator, kind, max_roots, scan=None):
    """The torque zeros of [`torque_zeros`][] as located, not differentiable: `(guess,
    joint, found, too_many)`, per slot `(max_roots,)` the zero (1 where `found` is false),
    its joint (0 shoulder, 1 elbow) and whether the slot holds a zero, and whether the phase
    had more sign changes than `max_roots`."""
    # The sign scan and the secant steps see constant inputs: their derivatives are not the
    # root's, and in reverse mode they would be linearised, stored and transposed for
    # nothing.
    task_c, operator_c = stop_gradients(task), stop_gradients(operator)
    u = jnp.linspace(0.0, 1.0, COARSE)
    tau = scan  # (G, 2)
    if tau is None:
        tau = jax.vmap(lambda ui: phase_torque(task_c, operator_c, kind, ui)[0])(u)
    tau = jax.lax.stop_gradient(tau)
    change = (tau[:-1] * tau[1:] < 0).reshape(-1)  # (2 (G-1),): interval-major, then joint
    total = jnp.sum(change)
    too_many = total > max_roots
    if not max_roots:
        return jnp.zeros((0,)), jnp.zeros((0,), int), jnp.zeros((0,), bool), too_many
    # The first `max_roots` sign changes along the phase (argmax, not a sort: cheaper), all
    # refined at once: one copy of the torque in the program for the steps.
    r = np.arange(1, max_roots + 1)
    pick = jnp.argmax(change[None, :] & (jnp.cumsum(change)[None, :] == r[:, None]), axis=1)
    interval, joint = pick // 2, pick % 2
    lo, hi = u[interval], u[interval + 1]
    flo, fhi = tau[interval, joint], tau[interval + 1, joint]

    def torque(x):
        t = jax.vmap(lambda v: phase_torque(task_c, operator_c, kind, v)[0])(x)
        return jnp.where(joint > 0, t[:, 1], t[:, 0])

    found = total >= r
    guess = bracketed_secant(torque, lo, hi, flo, fhi, SECANT)
    return jnp.where(found, guess, 1.0), joint, found, too_many


def sorted_small(v):
    """`v` (short, 1-D) in ascending order, by ranks and a one-hot sum: vectorises under
    `vmap`, where XLA's CPU sort of many short rows is slow."""
    idx = np.arange(v.shape[0])
    before = (v[None, :] < v[:, None]) | (
        (v[None, :] == v[:, None]) & (idx[None, :] < idx[:, None])
    )
    rank = jnp.sum(before, axis=1)  # position of each element in the sorted order
    return jnp.sum(jnp.where(rank[None, :] == idx[:, None], v[None, :], 0.0), axis=1)


def horner(c, s):
    """Σ c_k s^k for coefficients on the first axis of `c`."""
    out = jnp.zeros_like(c[0])
    for k in range(c.shape[0] - 1, -1, -1):
        out = out * s + c[k]
    return out


def implicit_root(f, x):
    """`x`, a root of `f` (`f(x) = 0`, elementwise in `x`) located by iteration, with the
    implicit function theorem's derivatives `dx = −(∂f/∂θ · dθ) / (∂f/∂x)`, θ the traced
    values `f` closes over. The iteration that found `x` is not differentiated (its steps
    would be: slow to compile, and not the root's derivative), so differentiate through this
    instead; every order works (the rule uses the differentiable root itself), and reverse
    mode too (the rule is linear in the tangents). Where `∂f/∂x = 0` the derivative is 0."""
    x = jax.lax.stop_gradient(x)
    conv, consts = jax.closure_convert(f, x)
    return _implicit(conv, x, *consts)


@functools.partial(jax.custom_jvp, nondiff_argnums=(0,))
def _implicit(f, x, *consts):
    return x


@_implicit.defjvp
def _implicit_jvp(f, primals, tangents):
    x, *consts = primals
    x = _implicit(f, x, *consts)  # so that a higher derivative sees x's own dependence
    _, f_theta = jax.jvp(lambda *c: f(x, *c), tuple(consts), tuple(tangents[1:]))
    _, f_x = jax.jvp(lambda xx: f(xx, *consts), (x,), (jnp.ones_like(x),))
    return x, implicit_tangent(f_theta, f_x)


def implicit_tangent(f_theta, f_x, located=True):
    """The implicit function theorem's tangent of a root `x` of `f`: `dx = −(∂f/∂θ · dθ) /
    (∂f/∂x)` from `f_theta = ∂f/∂θ · dθ` and `f_x = ∂f/∂x` at the root; 0 where the root
    was not `located`, or `∂f/∂x` is 0 or not finite. The one rule behind
    [`implicit_root`][] and the torque zeros' motion (`_node_motion`)."""
    ok = located & jnp.isfinite(f_x) & (f_x != 0)
    return jnp.where(ok, -f_theta / jnp.where(ok, f_x, 1.0), 0.0)


def first_fall(margin, lo, hi, steps: int, *, unroll: bool = True):
    """Where a smooth `margin` falls through 0 in `[lo, hi]` (`margin(lo) > 0 ≥ margin(hi)`
    expected): `steps` bracketed secant steps (Illinois variant), unrolled; `lo` if the margin
    is not positive there. `unroll=False` keeps one copy of `margin` in the program (for
    an expensive margin inside a loop). Its derivatives are the root's
    ([`implicit_root`][]), not those of the steps."""
    lo0 = lo
    # The steps see the margin's inputs as constants (see `torque_zeros`).
    conv, consts = jax.closure_convert(margin, lo)
    consts = stop_gradients(consts)

    stop = jax.lax.stop_gradient
    m_lo = conv(stop(lo), *consts)
    guess = bracketed_secant(
        lambda x: conv(x, *consts), stop(lo), stop(hi), m_lo, conv(stop(hi), *consts), steps,
        unroll=unroll,
    )  # fmt: skip
    root = implicit_root(margin, guess)
    return jnp.where(m_lo > 0, root, lo0)


def bracketed_secant(f, lo, hi, f_lo, f_hi, steps: int, *, unroll: bool | int = 1):
    """The secant point of the bracket left by `steps` bracketed secant steps (Illinois
    variant) on `f`, elementwise: `[lo, hi]` with values `f_lo`, `f_hi` of opposite signs.
    Each step keeps the sub-bracket that still changes sign, and halves the value at the end
    kept twice running (Illinois), so that the bracket closes from both sides. Not meant to
    be differentiated: pass gradient-stopped inputs, and return the root through
    [`implicit_root`][]."""

    def step(c, _):
        lo, hi, f_lo, f_hi, side = c
        x = secant_point(lo, hi, f_lo, f_hi)
        f_x = f(x)
        left = jnp.where(f_lo > 0, f_x > 0, f_x < 0)  # same sign as at lo: root in [x, hi]
        lo2, f_lo2 = jnp.where(left, x, lo), jnp.where(left, f_x, f_lo)
        hi2, f_hi2 = jnp.where(left, hi, x), jnp.where(left, f_hi, f_x)
        f_hi2 = jnp.where(left & (side == 1), f_hi2 / 2, f_hi2)
        f_lo2 = jnp.where(~left & (side == -1), f_lo2 / 2, f_lo2)
        return (lo2, hi2, f_lo2, f_hi2, jnp.where(left, 1, -1)), None

    init = (lo, hi, f_lo, f_hi, jnp.zeros(jnp.shape(lo), dtype=int))
    (lo, hi, f_lo, f_hi, _), _ = jax.lax.scan(step, init, None, length=steps, unroll=unroll)
    return secant_point(lo, hi, f_lo, f_hi)


def stop_gradients(tree):
    """`tree` with `jax.lax.stop_gradient` on its array leaves (others kept)."""
    return jax.tree_util.tree_map(
        lambda leaf: jax.lax.stop_gradient(leaf) if isinstance(leaf, jax.Array) else leaf, tree
    )


def secant_point(lo, hi, f_lo, f_hi):
    """The secant root of a bracket, kept inside it (and its midpoint if f_lo = f_hi)."""
    denom = f_hi - f_lo
    x = (lo * f_hi - hi * f_lo) / jnp.where(denom != 0, denom, 1.0)
    x = jnp.where(denom != 0, x, 0.5 * (lo + hi))
    return jnp.clip(x, jnp.minimum(lo, hi), jnp.maximum(lo, hi))


def piece_interpolant(values):
    """The interpolating polynomial through each piece's Gauss–Lobatto nodes: `values`
    `(P, N, ...)` → `f(s)`, `s` `(P, ...)` the pieces' local coordinate in `[−1, 1]`."""
    c = _coefficients(values)
    return lambda s: horner(c, s)


def piece_running_integral(values, start, half):
    """`start + ∫ f du` from each piece's start to its local coordinate `s`, `f` the
    interpolant of `values` `(P, N, ...)`; `start` `(P, ...)` the integral at the pieces'
    starts, `half` their half-lengths (broadcastable)."""
    powers = np.arange(values.shape[1]).reshape((-1,) + (1,) * (values.ndim - 1))
    prim = _coefficients(values) / (powers + 1)
    prim_0 = jnp.sum(prim * (-1.0) ** (powers + 1), axis=0)
    return lambda s: start + half * (horner(prim, s) * s - prim_0)


def _coefficients(values):
    """Node values `(P, N, ...)` → monomial coefficients `(N, P, ...)` (the product with the
    inverse Vandermonde matrix unrolled: under `vmap` a small contraction costs XLA
    transposes of the batch)."""
    vinv = lobatto_tables(values.shape[1])[2]
    return jnp.stack([sum(float(v) * values[:, n] for n, v in enumerate(row)) for row in vinv])


_PEAK_STEPS = 3  # Newton steps on φ' per piece (from its best node; quadratic convergence)


def piece_peak(make_phi, per_piece, shared, s_nodes, phi_nodes, ok, score=None):
    """The largest value of a smooth function over pieces, located between their nodes on
    the piece that holds it.

    **Arguments:**

    - `make_phi`: `make_phi(*per_piece, *shared)` gives `phi(s)`, elementwise on the
      pieces' local coordinate `s ∈ [−1, 1]` (an interpolating polynomial, smooth on each
      piece); `per_piece` are arrays `(P, ...)` of the `P` pieces, `shared` the others.
    - `s_nodes` `(N,)` (NumPy), `phi_nodes` `(N, P, *B)`: the nodes and the values there.
    - `ok` `(P, *B)`: the pieces that count.
    - `score` `(N, P, *B)`: what picks the piece to refine, at the nodes (default
      `phi_nodes`; a caller whose pieces differ by a constant offset passes the offset
      values, e.g. a margin's cycle).

    **Returns:** `(peak, s, hot)`: per batch element `(*B)` the largest `φ` on the piece with
    the best `score` at its nodes (`max(φ at its nodes, φ(s*))`, `-inf` where no piece
    counts), where it is in that piece's `s`, and which piece `(P, *B)` (one-hot). `s*`
    comes from Newton steps on `φ'(s) = 0` started at the piece's best node (a step only
    where `φ'' < 0`, clipped to the piece). Only that piece is refined: another piece could
    hold a larger interior value only if its nodes were within the interpolant's
    between-node excess of the best node (≈ h²|φ''|/8), and it is the piece's cost that
    every case of a sweep pays. `s*` is not differentiated: at an interior maximum
    `φ'(s*) = 0`, so the peak's first derivative is `∂φ/∂θ` at fixed `s*` (the envelope
    theorem), which `phi(s*)` gives; at a node the peak is the node's value.
    """
    n_p = phi_nodes.shape[1]
    score = phi_nodes if score is None else score
    per = jnp.max(jnp.where(ok[None], score, -jnp.inf), axis=0)  # (P, *B)
    top = jnp.argmax(per, axis=0)
    hot = np.arange(n_p).reshape((-1,) + (1,) * top.ndim) == top  # (P, *B)

    def pick(x):  # (P, ...) → (1, ...): the top piece, a one-hot sum (no gather)
        h = hot.reshape(hot.shape[:1] + (1,) * (x.ndim - hot.ndim) + hot.shape[1:])
        return jnp.sum(jnp.where(h, x, 0.0), axis=0, keepdims=True)

    args = (*(pick(x) for x in per_piece), *shared)
    at_nodes = jnp.sum(jnp.where(hot[None], phi_nodes, 0.0), axis=1)  # (N, *B)
    good = jnp.any(hot & ok, axis=0)
    nodes = np.asarray(s_nodes, dtype=float).reshape((-1,) + (1,) * top.ndim)
    best = jnp.argmax(at_nodes, axis=0)
    node_best = jnp.max(at_nodes, axis=0)
    s_best = jnp.sum(jnp.where(np.arange(len(s_nodes)).reshape(nodes.shape) == best, nodes, 0.0),
                     axis=0)[None]  # fmt: skip
    located = make_phi(*jax.lax.stop_gradient(args))

    def slope(x):
        return jax.jvp(located, (x,), (jnp.ones_like(x),))[1]

    def newton(_, s):  # (a loop, not unrolled: one copy of the program)
        d1, d2 = jax.jvp(slope, (s,), (jnp.ones_like(s),))
        concave = d2 < 0
        step = jnp.where(concave, -d1 / jnp.where(concave, d2, -1.0), 0.0)
        return jnp.clip(s + step, -1.0, 1.0)

    s = jax.lax.stop_gradient(jax.lax.fori_loop(0, _PEAK_STEPS, newton, s_best))
    inner = make_phi(*args)(jnp.where(good[None], s, 0.0))[0]
    wins = good & (inner > node_best)
    peak = jnp.where(good, jnp.where(wins, inner, node_best), -jnp.inf)
    return peak, jnp.where(wins, s[0], s_best[0]), hot

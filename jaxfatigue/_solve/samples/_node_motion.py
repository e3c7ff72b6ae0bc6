"""The joint torques and angles at a shift's samples (both phases', and the end piece's),
with their derivative written out: one forward-mode pass of the kinematics over every
sample and every direction at once.

The samples sit at Gauss–Lobatto nodes of pieces cut at the torque zeros, so they move when
the layout does. Differentiated step by step, that is the kinematics' derivative along the
samples' motion (itself from each zero's implicit derivative, a separate evaluation of the
torque's derivative in the layout at the zero, and of its slope there), combined with the
derivative at fixed samples, once per phase and once more for the end piece, and in reverse
mode each run backwards. [`shift_nodes`][] writes the same derivative out:

- one `jax.jvp` of the kinematics, vmapped over the samples of both phases and of the end
  piece and over the directions (along the phase `u`, and along each float of the task and
  operator), gives `∂f/∂u` and the explicit Jacobian `∂f/∂θ`. The tangent at fixed samples
  is then a contraction `∂f/∂θ · dθ`, which reverse mode transposes by reading the stored
  Jacobian instead of running the chain backwards;
- a zero `x` of joint `j` (a sample: a breakpoint) moves by
  `dx = −(∂τ_j/∂θ · dθ) / (∂τ_j/∂u)` (the implicit function theorem), both read at the
  zero's sample;
- a sample moves with its piece's ends, linearly in the node's place (the end piece's with
  its start, a breakpoint, and the shift's end `u_end`), and changes by
  `∂f/∂θ · dθ + ∂f/∂u · du`.

That is the derivative of the computed function, exactly, at every order: the rule is
written with this function itself, and its breakpoints and samples come from a call of it,
so that differentiating the rule again moves them too. A zero's own torque has tangent 0 at
its sample, to rounding.
"""

import functools

import jax
import jax.numpy as jnp
import numpy as np
from jax.custom_derivatives import SymbolicZero
from jax.flatten_util import ravel_pytree

from ..._body._pointwise import phase_torque
from ..._task._trajectory import PULL, PUSH
from ._quadrature import implicit_tangent, lobatto_tables, sorted_small, zero_guesses

KINDS = (PUSH, PULL)


def shift_nodes(task, operator, pieces: int, nodes: int, max_roots: int, scans, end=None):
    """Both phases' breakpoints, samples, and the joint torques and angles there, and, if
    `end = (kind_end, u_end)` is given, the same at the end piece's nodes.

    **Arguments:** `task`, `operator`; `pieces` uniform pieces per phase, `nodes`
    Gauss–Lobatto nodes each, cut at up to `max_roots` torque zeros; `scans`, the push's
    and the pull's torques at the sign scan's points (see `sign_scans`), or `(None, None)`;
    `end`: the phase kind at the shift's end and its normalised time there (from
    `_phase_samples.locate`).

    **Returns:** `(phases, end_nodes)`. `phases`: per phase (push, pull) `(b, u, tau, q,
    too_many)`: the breakpoints `(P + 1,)` (the uniform ones and the zeros, sorted;
    `P = pieces + max_roots`), the samples `(S,)` (each piece's nodes but its last, then
    `b_P`; `S = P (nodes − 1) + 1`), the torques `[τs, τe]` (N·m) and angles `[θs, θe]`
    (rad) there `(S, 2)` each, and whether the phase had more sign changes than
    `max_roots`. `end_nodes`: `(x, tau, q)` at the `nodes` Gauss–Lobatto nodes of
    [`end_start`][]'s piece from its start to `u_end` (None without `end`).
    """
    zeros = [
        zero_guesses(task, operator, k, max_roots, s) for k, s in zip(KINDS, scans, strict=True)
    ]
    guess, joint, found, too_many = (jnp.stack(z) for z in zip(*zeros, strict=True))
    joint = joint.astype(jnp.result_type(float))  # hoisted by the rule as a float
    with_end = end is not None
    kind_end, u_end = end if with_end else (jnp.asarray(PUSH), jnp.asarray(0.0))
    out = _shift(pieces, nodes, with_end, guess, joint, found, kind_end, u_end, task, operator)
    phases = tuple((*out[i], too_many[i]) for i in range(2))
    return phases, (out[2] if with_end else None)


def breakpoints(roots, pieces: int):
    """The uniform breakpoints and `roots` (in [0, 1]; 1 for an empty slot), sorted."""
    return sorted_small(jnp.concatenate([jnp.linspace(0.0, 1.0, pieces + 1), roots]))


def samples_of(b, nodes: int):
    """Each piece's Gauss–Lobatto nodes but its last, then the last breakpoint `(S,)`
    (linear in the breakpoints `b`)."""
    xi = jnp.asarray(lobatto_tables(nodes)[0])
    half = (b[1:] - b[:-1]) / 2
    x = b[:-1, None] + half[:, None] * (xi[None, :] + 1.0)  # (P, N), x[:, 0] = b[:-1]
    return jnp.concatenate([x[:, :-1].reshape(-1), b[-1:]])


def end_start(b_push, b_pull, kind_end, u_end):
    """The piece of the shift's last phase that holds `u_end`: a one-hot `(P,)` over the
    pieces of that phase's breakpoints `b` `(P + 1,)` (the pull's for a shift that ends in
    a rest), and its start `b_p` (picked by one-hot sums: see `_crossings`)."""
    b = jnp.where(kind_end == PUSH, b_push, b_pull)
    hot = np.arange(b.shape[0] - 1) == jnp.sum(b[1:-1] <= u_end)
    return hot, jnp.sum(jnp.where(hot, b[:-1], 0.0))


def end_samples(a, u_end, nodes: int):
    """The Gauss–Lobatto nodes `(nodes,)` of `[a, u_end]` (linear in both ends)."""
    return a + (u_end - a) / 2 * (jnp.asarray(lobatto_tables(nodes)[0]) + 1.0)


def _kinematics(u, kinds, task, operator):
    """The torques and angles `(S, 2)` each at samples `u` `(S,)` of phase kind `kinds`:
    one, static (a Python int) or traced, or one per sample `(S,)`."""
    if jnp.ndim(kinds) == 0:
        return jax.vmap(lambda v: phase_torque(task, operator, kinds, v, angles=True))(u)
    return jax.vmap(lambda v, k: phase_torque(task, operator, k, v, angles=True))(u, kinds)


@functools.partial(jax.custom_jvp, nondiff_argnums=(0, 1, 2))
def _shift(pieces, nodes, with_end, guess, joint, found, kind_end, u_end, task, operator):
    places = _places(pieces, nodes, with_end, guess, joint, found, kind_end, u_end, task, operator)
    kinds = (*KINDS, kind_end)
    return tuple(
        (*p, *_kinematics(p[-1], k, task, operator)) if p else ()
        for p, k in zip(places, kinds, strict=True)
    )


@functools.partial(jax.custom_jvp, nondiff_argnums=(0, 1, 2))
def _places(pieces, nodes, with_end, guess, joint, found, kind_end, u_end, task, operator):
    """`((b, u) push, (b, u) pull, (x,) end)`: the breakpoints and samples (the end
    piece's nodes; none without the end). The same derivative as [`_shift`][]'s; a
    function of its own so that `_shift`'s rule can call it for places that the second
    order moves, without the kinematics there again."""
    phases = []
    for i in range(len(KINDS)):
        b = breakpoints(guess[i], pieces)  # `guess` is 1 in the empty slots
        phases.append((b, samples_of(b, nodes)))
    if not with_end:
        return (*phases, ())
    a = end_start(phases[0][0], phases[1][0], kind_end, u_end)[1]
    return (*phases, (end_samples(a, u_end, nodes),))


@functools.partial(_shift.defjvp, symbolic_zeros=True)
def _shift_jvp(pieces, nodes, with_end, primals, tangents):
    places, d_places, f, d_f = _motion(pieces, nodes, with_end, primals, tangents)
    out = tuple((*p, *fi) for p, fi in zip(places, f, strict=True))
    return out, tuple((*dp, *dfi) for dp, dfi in zip(d_places, d_f, strict=True))


@functools.partial(_places.defjvp, symbolic_zeros=True)
def _places_jvp(pieces, nodes, with_end, primals, tangents):
    places, d_places, _, _ = _motion(pieces, nodes, with_end, primals, tangents)
    return places, d_places


def _motion(pieces, nodes, with_end, primals, tangents):
    """The places (breakpoints, samples, end nodes) and their tangents, and the torques
    and angles there and theirs: per sample set (push, pull, end) a tuple each (the end's
    empty without the end)."""
    guess, joint, found, kind_end, u_end, task, operator = primals
    d_u_end, d_task, d_operator = tangents[4:]
    if isinstance(d_u_end, SymbolicZero):
        d_u_end = jnp.zeros_like(u_end)
    # The places from the function itself, so that differentiating this rule again (second
    # order) moves them with the zeros.
    places = _places(pieces, nodes, with_end, *primals)
    u_all = [p[-1] for p in places if p]
    kinds = (*KINDS, kind_end)[: len(u_all)]
    kinds = jnp.concatenate([jnp.full(u.shape, k) for u, k in zip(u_all, kinds, strict=True)])
    f, f_u, f_c = _two_directions(
        lambda v, t, o: _kinematics(v, kinds, t, o), jnp.concatenate(u_all), (task, operator),
        (d_task, d_operator),
    )  # fmt: skip
    split = np.cumsum([u.shape[0] for u in u_all])[:-1]
    f, f_u, f_c = ([jnp.split(a, split) for a in parts] for parts in (f, f_u, f_c))

    d_places = []
    for i, (b, _) in enumerate(places[:2]):
        db = _breakpoint_motion(b, guess[i], joint[i], found[i], f_c[0][i], f_u[0][i], nodes)
        d_places.append((db, samples_of(db, nodes)))  # the samples are linear in `b`
    if with_end:
        hot, _ = end_start(places[0][0], places[1][0], kind_end, u_end)
        d_b = jnp.where(kind_end == PUSH, d_places[0][0], d_places[1][0])
        d_a = jnp.sum(jnp.where(hot, d_b[:-1], 0.0))
        d_places.append((end_samples(d_a, d_u_end, nodes),))  # linear in both ends
    else:
        d_places.append(())
    n = len(u_all)
    d_f = [_moved(f_c, f_u, i, d_places[i][-1]) for i in range(n)] + [()] * (3 - n)
    f = [(f[0][i], f[1][i]) for i in range(n)] + [()] * (3 - n)
    return places, tuple(d_places), f, d_f


def _breakpoint_motion(b, guess, joint, found, dtau, tau_u, nodes):
    """The breakpoints' tangent `(P + 1,)`: each zero's `dx = −dτ_j / (∂τ_j/∂u)` at its
    sample (the start of the piece of nonzero width that begins at it), 0 elsewhere."""
    n_p = b.shape[0] - 1
    wide = b[1:] > b[:-1]
    hot = (b[None, :-1] == guess[:, None]) & wide[None, :] & found[:, None]  # (R, P)
    elbow = (joint > 0)[:, None]
    starts = dtau[: n_p * (nodes - 1) : nodes - 1]  # (P, 2): the θ-part at each b_p
    d_start = jnp.where(elbow, starts[None, :, 1], starts[None, :, 0])  # (R, P)
    slopes = tau_u[: n_p * (nodes - 1) : nodes - 1]  # (P, 2): ∂τ/∂u at each b_p
    s_start = jnp.where(elbow, slopes[None, :, 1], slopes[None, :, 0])
    d_root = jnp.sum(jnp.where(hot, d_start, 0.0), axis=1)
    s_root = jnp.sum(jnp.where(hot, s_start, 0.0), axis=1)
    dx = implicit_tangent(d_root, s_root, jnp.any(hot, axis=1))  # (R,)
    return jnp.concatenate([jnp.sum(jnp.where(hot, dx[:, None], 0.0), axis=0), jnp.zeros(1)])


def _moved(f_c, f_u, i, du):
    """The tangents of the torques and angles of sample set `i`: at fixed samples, plus
    their slope along the phase times the samples' motion `du`."""
    return tuple(c[i] + s[i] * du[:, None] for c, s in zip(f_c, f_u, strict=True))


def _two_directions(fn, u, params, d_params):
    """`fn(u, *params)` (vectorised over the samples `u` `(S,)`; a tuple of arrays
    `(S, ...)`), its derivative along the samples `∂f/∂u` (each sample's own), and its
    change along the tangents `d_params` at fixed samples `∂f/∂θ · dθ`, from one
    forward-mode pass over every direction at once: `u`'s and each float scalar's of
    `params`.

    The Jacobian `∂f/∂θ` is explicit `(S, ..., n)`, so the tangent is a contraction: in
    reverse mode its transpose reads that stored array instead of running each sample's
    computation backwards (which XLA forms again inside each consumer of the cotangents).
    `n`, the float scalars of `params` that move (of the 20 of a task and an operator:
    those whose tangent is not a symbolic zero, 4 when only the hand's path moves), sets
    only the width of the pass, not the size of the program."""
    leaves, treedef = jax.tree.flatten(params)
    d_leaves = treedef.flatten_up_to(d_params)
    floats = [  # the directions that move: a float leaf whose tangent is not a known zero
        i for i, (x, d) in enumerate(zip(leaves, d_leaves, strict=True))
        if jnp.issubdtype(jnp.result_type(x), jnp.inexact) and not isinstance(d, SymbolicZero)
    ]  # fmt: skip
    flat, unravel = ravel_pytree([leaves[i] for i in floats])
    d_flat, _ = ravel_pytree([d_leaves[i] for i in floats])

    def f(v, c):
        full = list(leaves)
        for i, x in zip(floats, unravel(c), strict=True):
            full[i] = x
        return fn(v, *jax.tree.unflatten(treedef, full))

    def direction(d_u, d_c):
        return jax.jvp(f, (u, flat), (jnp.full_like(u, d_u), d_c))

    units = jnp.eye(flat.shape[0] + 1, dtype=flat.dtype)  # row 0: along u; 1 + i: scalar i
    out, cols = jax.vmap(direction, out_axes=(None, -1))(units[:, 0], units[:, 1:])
    return out, tuple(c[..., 0] for c in cols), tuple(c[..., 1:] @ d_flat for c in cols)

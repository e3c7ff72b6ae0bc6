"""A phase's joint torques and angles at its samples, differentiated in one pass of the
kinematics per direction instead of three.

The samples sit at Gauss–Lobatto nodes of pieces cut at the torque zeros, so they move when
the layout does. Differentiated step by step, that is the kinematics' derivative along the
samples' motion (itself from each zero's implicit derivative, a separate evaluation of the
torque's derivative in the layout at the zero, and of its slope there), combined with the
derivative at fixed samples. [`phase_nodes`][] writes the same derivative out from two
passes over the samples:

- `∂f/∂θ · dθ` at fixed samples (the layout's direction), and `∂f/∂u` (the slope along the
  phase; in reverse mode a stored residual, not transposed);
- a zero `x` of joint `j` (a sample: a breakpoint) moves by
  `dx = −(∂τ_j/∂θ · dθ) / (∂τ_j/∂u)` (the implicit function theorem), both read from those
  passes at the zero's sample;
- a sample moves with its piece's ends, linearly in the node's place, and changes by
  `∂f/∂θ · dθ + ∂f/∂u · du`.

That is the derivative of the computed function, exactly (every order: the rule is written
with this function itself), for about 20 % fewer instructions in the reverse-mode program of
`periodic_summary` than differentiating the steps. A zero's own torque has tangent 0 at its
sample, to rounding.
"""

import functools

import jax
import jax.numpy as jnp

from .._body._pointwise import phase_torque
from ._quadrature import lobatto_tables, sorted_small, zero_guesses


def phase_nodes(task, operator, kind, pieces: int, nodes: int, max_roots: int, scan=None):
    """A phase's breakpoints, samples, and the joint torques and angles there.

    **Arguments:** `task`, `operator`; `kind` (static: push or pull); `pieces` uniform pieces,
    `nodes` Gauss–Lobatto nodes each, cut at up to `max_roots` torque zeros; `scan`, the
    phase's torques at the sign scan's points (see `sign_scans`), if known.

    **Returns:** `(b, u, tau, q, too_many)`: the breakpoints `(P + 1,)` (the uniform ones
    and the zeros, sorted; `P = pieces + max_roots`), the samples `(S,)` (each piece's nodes
    but its last, then `b_P`; `S = P (nodes − 1) + 1`), the torques `[τs, τe]` (N·m) and
    angles `[θs, θe]` (rad) there `(S, 2)` each, and whether the phase had more sign changes
    than `max_roots`.
    """
    guess, joint, found, too_many = zero_guesses(task, operator, kind, max_roots, scan)

    def kinematics(u):
        return jax.vmap(lambda v: phase_torque(task, operator, kind, v, angles=True))(u)

    n_samples = (pieces + max_roots) * (nodes - 1) + 1
    conv, consts = jax.closure_convert(kinematics, jnp.zeros(n_samples))  # for the shape
    joint = joint.astype(jnp.result_type(float))  # hoisted by the rule as a float
    b, u, tau, q = _nodes(conv, pieces, nodes, guess, joint, found, *consts)
    return b, u, tau, q, too_many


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


@functools.partial(jax.custom_jvp, nondiff_argnums=(0, 1, 2))
def _nodes(conv, pieces, nodes, guess, joint, found, *consts):
    b = breakpoints(guess, pieces)  # `guess` is 1 in the empty slots
    u = samples_of(b, nodes)
    tau, q = conv(u, *consts)
    return b, u, tau, q


@_nodes.defjvp
def _nodes_jvp(conv, pieces, nodes, primals, tangents):
    guess, joint, found, *consts = primals
    b, u, tau, q = _nodes(conv, pieces, nodes, guess, joint, found, *consts)
    _, (dtau, dq) = jax.jvp(lambda *c: conv(u, *c), tuple(consts), tuple(tangents[3:]))

    n_p = b.shape[0] - 1
    half = (b[1:] - b[:-1]) / 2  # (P,)
    wide = half > 0
    _, (tau_u, q_u) = jax.jvp(lambda v: conv(v, *consts), (u,), (jnp.ones_like(u),))
    # Each zero's piece (the one that starts at it, of nonzero width) and its joint.
    hot = (b[None, :-1] == guess[:, None]) & wide[None, :] & found[:, None]  # (R, P)
    elbow = (joint > 0)[:, None]
    starts = dtau[: n_p * (nodes - 1) : nodes - 1]  # (P, 2): the θ-part at each b_p
    d_start = jnp.where(elbow, starts[None, :, 1], starts[None, :, 0])  # (R, P)
    slopes = tau_u[: n_p * (nodes - 1) : nodes - 1]  # (P, 2): ∂τ/∂u at each b_p
    s_start = jnp.where(elbow, slopes[None, :, 1], slopes[None, :, 0])
    d_root = jnp.sum(jnp.where(hot, d_start, 0.0), axis=1)
    s_root = jnp.sum(jnp.where(hot, s_start, 0.0), axis=1)
    ok = jnp.any(hot, axis=1) & jnp.isfinite(s_root) & (s_root != 0)
    dx = jnp.where(ok, -d_root / jnp.where(ok, s_root, 1.0), 0.0)  # (R,)
    db = jnp.concatenate([jnp.sum(jnp.where(hot, dx[:, None], 0.0), axis=0), jnp.zeros(1)])
    du = samples_of(db, nodes)  # the samples are linear in the breakpoints
    dtau = dtau + tau_u * du[:, None]
    dq = dq + q_u * du[:, None]
    return (b, u, tau, q), (db, du, dtau, dq)

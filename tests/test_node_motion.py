"""`_node_motion.shift_nodes`: a shift's samples (both phases', the end piece's) and the
kinematics there, with the derivative written out. References: the torques at the samples
from `phase_torque` point by point, the zeros from brentq, the derivative of the same
computation differentiated step by step (`torque_zeros`' implicit roots, then JAX through
the samples), and central differences."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.optimize import brentq

import jaxfatigue as jf
from jaxfatigue._body._pointwise import phase_torque
from jaxfatigue._solve.samples._node_motion import (
    breakpoints,
    end_samples,
    end_start,
    samples_of,
    shift_nodes,
)
from jaxfatigue._solve.samples._quadrature import lobatto_tables, torque_zeros

PIECES, NODES, ROOTS = 4, 6, 4
OPERATOR = jf.winter_operator()
# θ: hand start x (m), push force (N), push duration (s). At θ0 the elbow torque changes
# sign inside the push (u ≈ 0.4497) and the pull has no zero.
THETA0 = np.array([0.35, 5.0, 3.0])
DIRECTIONS = [([1.0, 0, 0], 1e-6), ([0, 1.0, 0], 1e-4), ([0.3, -2.0, 0.5], 1e-5)]


def task_of(theta):
    return jf.Task(
        p0=jnp.stack([theta[0], 0.2]), pf=jnp.stack([theta[0] + 0.2, 0.2]),
        push_force=theta[1], pull_force=5.0, t_push=theta[2], tool_mass=0.5,
    )  # fmt: skip


def end_of(theta):
    """The shift's end, moving with θ: in the push past its torque zero for kind 0."""
    return 0.3 + 0.5 * theta[0]


def nodes_of(theta, kind, kind_end=0, operator=OPERATOR, u_end=None):
    """Phase `kind`'s `(b, u, tau, q)` and the end piece's `(x, tau, q)` (the shift ending
    in a phase of `kind_end` at `u_end`, by default `end_of(θ)`)."""
    end = (jnp.asarray(kind_end), end_of(theta) if u_end is None else u_end)
    phases, end_nodes = shift_nodes(task_of(theta), operator, PIECES, NODES, ROOTS,
                                    (None, None), end)  # fmt: skip
    return phases[kind][:4], end_nodes


def stepwise(theta, kind, kind_end=0, operator=OPERATOR, u_end=None):
    """The same outputs, differentiated by JAX step by step."""
    task = task_of(theta)
    u_end = end_of(theta) if u_end is None else u_end

    def at(u, k):
        return jax.vmap(lambda v: phase_torque(task, operator, k, v, angles=True))(u)

    bs = [breakpoints(torque_zeros(task, operator, k, ROOTS)[0], PIECES) for k in (0, 1)]
    u = samples_of(bs[kind], NODES)
    x = end_samples(end_start(*bs, kind_end, u_end)[1], u_end, NODES)
    return (bs[kind], u, *at(u, kind)), (x, *at(x, kind_end))


@pytest.fixture(scope="module")
def jitted():
    def jvp_of(fn):
        return jax.jit(lambda th, v, kind, kind_end: jax.jvp(
            lambda t: fn(t, kind, kind_end), (th,), (v,)), static_argnums=2)  # fmt: skip

    return jax.jit(nodes_of, static_argnums=1), jvp_of(nodes_of), jvp_of(stepwise)


def test_samples_are_the_kinematics_at_the_nodes_between_the_zeros(jitted):
    """The breakpoints are the uniform ones and the torque zeros (brentq), sorted; the
    samples each piece's Lobatto nodes; the end piece's nodes those of [b_p, u_end], b_p the
    last breakpoint of the shift's last phase at or before u_end (the pull's for a shift
    that ends in a rest); the torques and angles `phase_torque`'s there."""
    f = jitted[0]
    xi = lobatto_tables(NODES)[0]
    task = task_of(jnp.asarray(THETA0))
    u_end = float(end_of(THETA0))
    bs = []
    for kind in (0, 1):
        point = jax.jit(lambda v, kind=kind: phase_torque(task, OPERATOR, kind, v, angles=True))
        for kind_end in (0, 1, 2):
            (b, u, tau, q), (x, tau_x, q_x) = (
                [np.asarray(a) for a in part] for part in f(jnp.asarray(THETA0), kind, kind_end)
            )  # fmt: skip
            if min(kind_end, 1) == kind:  # a rest (2) takes the pull's breakpoints
                p = np.sum(b[1:-1] <= u_end)
                np.testing.assert_allclose(x, b[p] + (u_end - b[p]) / 2 * (xi + 1), atol=1e-15)
                for xj, tj, qj in zip(x, tau_x, q_x, strict=True):
                    t_ref, q_ref = point(xj)
                    np.testing.assert_allclose(tj, np.asarray(t_ref), rtol=1e-13, atol=1e-12)
                    np.testing.assert_allclose(qj, np.asarray(q_ref), rtol=1e-13, atol=1e-13)
        bs.append(b)
        grid = np.linspace(0, 1, 201)
        on_grid = np.stack([np.asarray(point(v)[0]) for v in grid])
        zeros = []
        for j in (0, 1):
            for i in np.flatnonzero(on_grid[:-1, j] * on_grid[1:, j] < 0):
                fj = lambda v, j=j, p=point: float(p(v)[0][j])  # noqa: E731
                zeros.append(brentq(fj, grid[i], grid[i + 1], xtol=1e-15))
        assert len(zeros) == (1 if kind == 0 else 0)
        want_b = np.sort(np.concatenate([np.linspace(0, 1, PIECES + 1), zeros,
                                         np.ones(ROOTS - len(zeros))]))  # fmt: skip
        np.testing.assert_allclose(b, want_b, rtol=0, atol=1e-14)
        x = b[:-1, None] + (b[1:] - b[:-1])[:, None] / 2 * (xi[None, :] + 1)
        np.testing.assert_allclose(u, np.concatenate([x[:, :-1].ravel(), b[-1:]]), atol=1e-15)
        for ui, ti, qi in zip(u, tau, q, strict=True):
            t_ref, q_ref = point(ui)
            np.testing.assert_allclose(ti, np.asarray(t_ref), rtol=1e-13, atol=1e-12)
            np.testing.assert_allclose(qi, np.asarray(q_ref), rtol=1e-13, atol=1e-13)
    assert np.sum((bs[0] > 0.3) & (bs[0] < u_end)) == 1  # the push's end piece starts at a zero


@pytest.mark.parametrize(
    "kind, kind_end",
    [
        (0, 0),
        pytest.param(1, 1, marks=pytest.mark.slow),
        pytest.param(1, 2, marks=pytest.mark.slow),
    ],
)  # the pull's program with the slow set (default suite < 3 min)
def test_tangents_are_the_stepwise_derivative(jitted, kind, kind_end):
    """Forward-mode tangents along three directions, of a phase's outputs and of the end
    piece's (ending in the push, at a moving zero; in the pull; in a rest): equal to JAX's
    step-by-step derivative of the same computation (1e-10 of each output's scale), and to
    central differences of the primal (which moves the samples with the zero) to 1e-7."""
    f, jvp, jvp_stepwise = jitted
    th = jnp.asarray(THETA0)
    for v, h in DIRECTIONS:
        v = jnp.asarray(v)
        (_, got), (_, want) = jvp(th, v, kind, kind_end), jvp_stepwise(th, v, kind, kind_end)
        hi, lo = f(th + h * v, kind, kind_end), f(th - h * v, kind, kind_end)
        names = "b u tau q x tau_x q_x".split()
        flat = (jax.tree.leaves(t) for t in (got, want, hi, lo))
        for name, a, b, p, m in zip(names, *flat, strict=True):
            a, b = np.asarray(a), np.asarray(b)
            fd = (np.asarray(p) - np.asarray(m)) / (2 * h)
            scale = np.max(np.abs(b), axis=0) + 1e-3
            assert np.all(np.abs(a - b) <= 1e-10 * scale), name
            assert np.all(np.abs(a - fd) <= 1e-7 * scale), name
        if kind == 0:  # the zero moves, and with it the samples of its two pieces
            assert np.sum(np.abs(np.asarray(got[0][0])) > 1e-3) == 1
            assert np.sum(np.abs(np.asarray(got[0][1])) > 1e-3) >= 2 * (NODES - 1) - 1
        if kind_end == 0 and v[0] != 0:  # the end piece's start is the moving zero
            assert abs(float(got[1][0][0])) > 1e-3


def test_a_zero_s_own_torque_does_not_move(jitted):
    """At the sample on the elbow-torque zero the torque stays 0 as the layout changes: its
    tangent is 0 (to rounding), while the shoulder's there is not."""
    f, jvp, _ = jitted
    th = jnp.asarray(THETA0)
    _, u, tau, _ = (np.asarray(a) for a in f(th, 0, 0)[0])
    i = int(np.argmin(np.abs(tau[:, 1])))
    assert abs(tau[i, 1]) < 1e-10 and 0 < u[i] < 1
    for v in np.eye(3):
        dtau = np.asarray(jvp(th, jnp.asarray(v), 0, 0)[1][0][2])
        assert abs(dtau[i, 1]) <= 1e-12 * np.max(np.abs(dtau[:, 1]))
        assert abs(dtau[i, 0]) > 1e-6 * np.max(np.abs(dtau[:, 0]))


@pytest.mark.slow  # a second-order program: ≈ 15 s to compile
def test_reverse_mode_and_second_order():
    """`jax.grad` of a scalar of the outputs (a phase's and the end piece's) equals
    `jax.jacfwd`; its Jacobian (forward over reverse) equals central differences of the
    gradient to 1e-6, and is symmetric."""
    rng = np.random.default_rng(0)
    w = rng.standard_normal(((PIECES + ROOTS) * (NODES - 1) + 1, 2))
    w_end = rng.standard_normal((NODES, 2))

    def scalar(theta):
        (_, u, tau, q), (x, tau_x, q_x) = nodes_of(theta, 0)
        return (jnp.sum(w * tau) + jnp.sum(jnp.cos(q)) + jnp.sum(u**2)
                + jnp.sum(w_end * tau_x) + jnp.sum(jnp.sin(q_x)) + jnp.sum(x**3))  # fmt: skip

    th = jnp.asarray(THETA0)
    g = jax.jit(jax.grad(scalar))
    np.testing.assert_allclose(g(th), jax.jit(jax.jacfwd(scalar))(th), rtol=1e-12)
    hess = np.asarray(jax.jit(jax.jacfwd(jax.grad(scalar)))(th))
    h = np.array([1e-6, 1e-4, 1e-5])
    fd = np.stack([(g(th.at[i].add(h[i])) - g(th.at[i].add(-h[i]))) / (2 * h[i])
                   for i in range(3)])  # fmt: skip
    scale = np.max(np.abs(fd))
    np.testing.assert_allclose(hess, fd, rtol=1e-6, atol=1e-7 * scale)
    np.testing.assert_allclose(hess, hess.T, rtol=0, atol=1e-10 * scale)


def test_vmap_equals_a_loop(jitted):
    """Primal and tangents of a batch of layouts, with and without a zero, as one by one."""
    jvp = jitted[1]
    thetas = jnp.asarray(THETA0 + np.array([[0, 0, 0], [0.05, 20.0, 1.0], [-0.02, 2.0, -0.5]]))
    v = jnp.asarray([1.0, 0.5, -0.2])
    batched = jax.jit(jax.vmap(lambda t: jax.jvp(lambda s: nodes_of(s, 0), (t,), (v,))))(thetas)
    for i, th in enumerate(thetas):
        for a, b in zip(jax.tree.leaves(batched), jax.tree.leaves(jvp(th, v, 0, 0)), strict=True):
            np.testing.assert_allclose(np.asarray(a)[i], np.asarray(b), rtol=1e-13, atol=1e-13)


@pytest.mark.slow  # compile-heavy (default suite < 3 min); end to end: test_transforms' grads
def test_tangents_in_the_arm_and_in_the_shift_s_end_alone():
    """The Jacobian pass has a column only for the floats that move (the others' tangents
    are symbolic zeros): moving only the arm (its upper length and forearm mass), and only
    the shift's end, gives the step-by-step derivative too (1e-10 of scale)."""
    import equinox as eqx

    th = jnp.asarray(THETA0)

    def moved(s, which, fn):
        operator, u_end = OPERATOR, end_of(th) + (0.2 * s if which == "end" else 0.0)
        if which == "arm":
            arm = eqx.tree_at(lambda a: (a.upper_length, a.fore_mass), OPERATOR.arm,
                              (OPERATOR.arm.upper_length + 0.1 * s,
                               OPERATOR.arm.fore_mass * (1 + s)))  # fmt: skip
            operator = eqx.tree_at(lambda o: o.arm, OPERATOR, arm)
        return fn(th, 0, 0, operator=operator, u_end=u_end)

    for which in ("arm", "end"):
        got, want = (jax.jit(lambda s, w=which, f=f: jax.jvp(lambda t: moved(t, w, f), (s,),
                                                             (1.0,))[1])(0.0)
                     for f in (nodes_of, stepwise))  # fmt: skip
        for a, b in zip(jax.tree.leaves(got), jax.tree.leaves(want), strict=True):
            a, b = np.asarray(a), np.asarray(b)
            assert np.all(np.abs(a - b) <= 1e-10 * (np.max(np.abs(b), axis=0) + 1e-3)), which
        assert np.max(np.abs(np.asarray(got[1][0]))) > 1e-3  # the end's nodes move

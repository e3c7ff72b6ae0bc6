"""`_node_motion.phase_nodes`: a phase's samples and the kinematics there, with the
derivative written out. References: the torques at the samples from `phase_torque` point by
point, the zeros from brentq, the derivative of the same computation differentiated step by
step (`torque_zeros`' implicit roots, then JAX through the samples), and central
differences."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.optimize import brentq

import jaxfatigue as jf
from jaxfatigue._body._pointwise import phase_torque
from jaxfatigue._solve._node_motion import breakpoints, phase_nodes, samples_of
from jaxfatigue._solve._quadrature import lobatto_tables, torque_zeros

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


def nodes_of(theta, kind):
    b, u, tau, q, _ = phase_nodes(task_of(theta), OPERATOR, kind, PIECES, NODES, ROOTS)
    return b, u, tau, q


def stepwise(theta, kind):
    """The same outputs, differentiated by JAX step by step."""
    task = task_of(theta)
    b = breakpoints(torque_zeros(task, OPERATOR, kind, ROOTS)[0], PIECES)
    u = samples_of(b, NODES)
    tau, q = jax.vmap(lambda v: phase_torque(task, OPERATOR, kind, v, angles=True))(u)
    return b, u, tau, q


@pytest.fixture(scope="module")
def jitted():
    def jvp_of(fn):
        return jax.jit(lambda th, v, kind: jax.jvp(lambda t: fn(t, kind), (th,), (v,)),
                       static_argnums=2)  # fmt: skip

    return jax.jit(nodes_of, static_argnums=1), jvp_of(nodes_of), jvp_of(stepwise)


def test_samples_are_the_kinematics_at_the_nodes_between_the_zeros(jitted):
    """The breakpoints are the uniform ones and the torque zeros (brentq), sorted; the
    samples each piece's Lobatto nodes; the torques and angles `phase_torque`'s there."""
    f = jitted[0]
    xi = lobatto_tables(NODES)[0]
    task = task_of(jnp.asarray(THETA0))
    for kind in (0, 1):
        b, u, tau, q = (np.asarray(a) for a in f(jnp.asarray(THETA0), kind))
        point = jax.jit(lambda v, kind=kind: phase_torque(task, OPERATOR, kind, v, angles=True))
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


@pytest.mark.parametrize("kind", [0, 1])
def test_tangents_are_the_stepwise_derivative(jitted, kind):
    """Forward-mode tangents along three directions: equal to JAX's step-by-step derivative
    of the same computation (1e-10 of each output's scale), and to central differences of
    the primal (which moves the samples with the zero) to 1e-7."""
    f, jvp, jvp_stepwise = jitted
    th = jnp.asarray(THETA0)
    for v, h in DIRECTIONS:
        v = jnp.asarray(v)
        (_, got), (_, want) = jvp(th, v, kind), jvp_stepwise(th, v, kind)
        hi, lo = f(th + h * v, kind), f(th - h * v, kind)
        for name, a, b, p, m in zip("b u tau q".split(), got, want, hi, lo, strict=True):
            a, b = np.asarray(a), np.asarray(b)
            fd = (np.asarray(p) - np.asarray(m)) / (2 * h)
            scale = np.max(np.abs(b), axis=0) + 1e-3
            assert np.all(np.abs(a - b) <= 1e-10 * scale), name
            assert np.all(np.abs(a - fd) <= 1e-7 * scale), name
        if kind == 0:  # the zero moves, and with it the samples of its two pieces
            assert np.sum(np.abs(np.asarray(got[0])) > 1e-3) == 1
            assert np.sum(np.abs(np.asarray(got[1])) > 1e-3) >= 2 * (NODES - 1) - 1


def test_a_zero_s_own_torque_does_not_move(jitted):
    """At the sample on the elbow-torque zero the torque stays 0 as the layout changes: its
    tangent is 0 (to rounding), while the shoulder's there is not."""
    f, jvp, _ = jitted
    th = jnp.asarray(THETA0)
    _, u, tau, _ = (np.asarray(a) for a in f(th, 0))
    i = int(np.argmin(np.abs(tau[:, 1])))
    assert abs(tau[i, 1]) < 1e-10 and 0 < u[i] < 1
    for v in np.eye(3):
        dtau = np.asarray(jvp(th, jnp.asarray(v), 0)[1][2])
        assert abs(dtau[i, 1]) <= 1e-12 * np.max(np.abs(dtau[:, 1]))
        assert abs(dtau[i, 0]) > 1e-6 * np.max(np.abs(dtau[:, 0]))


@pytest.mark.slow  # a second-order program: ≈ 15 s to compile
def test_reverse_mode_and_second_order():
    """`jax.grad` of a scalar of the outputs equals `jax.jacfwd`; its Jacobian (forward over
    reverse) equals central differences of the gradient to 1e-6, and is symmetric."""
    w = np.random.default_rng(0).standard_normal(((PIECES + ROOTS) * (NODES - 1) + 1, 2))

    def scalar(theta):
        _, u, tau, q = nodes_of(theta, 0)
        return jnp.sum(w * tau) + jnp.sum(jnp.cos(q)) + jnp.sum(u**2)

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
        for a, b in zip(jax.tree.leaves(batched), jax.tree.leaves(jvp(th, v, 0)), strict=True):
            np.testing.assert_allclose(np.asarray(a)[i], np.asarray(b), rtol=1e-13, atol=1e-13)

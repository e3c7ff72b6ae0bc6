"""The fast path's numerical pieces: Gauss–Lobatto tables against their closed forms, the
torque zeros against brentq, and the vectorised helpers against NumPy."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.optimize import brentq

import jaxfatigue as jf
from jaxfatigue._body._pointwise import phase_torque
from jaxfatigue._solve.samples._quadrature import (
    first_fall,
    horner,
    implicit_root,
    lobatto_tables,
    secant_point,
    sign_scans,
    sorted_small,
    torque_zeros,
)


def test_lobatto_five_points_closed_form():
    """Nodes ±1, ±√(3/7), 0 and weights 1/10, 49/90, 32/45 (Abramowitz & Stegun 25.4.32)."""
    xi, w, _ = lobatto_tables(5)
    np.testing.assert_allclose(xi, [-1, -np.sqrt(3 / 7), 0, np.sqrt(3 / 7), 1], atol=1e-15)
    np.testing.assert_allclose(w, [1 / 10, 49 / 90, 32 / 45, 49 / 90, 1 / 10], rtol=1e-14)


@pytest.mark.parametrize("n", [3, 4, 6, 9, 16])
def test_lobatto_exact_to_degree_2n_minus_3(n):
    xi, w, vinv = lobatto_tables(n)
    for deg in range(2 * n - 2):
        exact = (1 - (-1) ** (deg + 1)) / (deg + 1)  # ∫_{-1}^{1} x^deg dx
        assert np.sum(w * xi**deg) == pytest.approx(exact, abs=1e-13)
    deg = 2 * n - 2  # the first degree it does not integrate exactly
    assert abs(np.sum(w * xi**deg) - 2 / (deg + 1)) > 1e-11
    # The inverse Vandermonde maps node values to monomial coefficients.
    coeffs = np.arange(1.0, n + 1)
    np.testing.assert_allclose(vinv @ np.polyval(coeffs[::-1], xi), coeffs, rtol=1e-9)


def test_sorted_small_equals_numpy_sort_with_ties():
    rng = np.random.default_rng(0)
    rows = rng.integers(0, 5, size=(50, 14)).astype(float) / 4  # many ties
    got = jax.vmap(sorted_small)(jnp.asarray(rows))
    np.testing.assert_array_equal(got, np.sort(rows, axis=1))


def test_horner_and_secant_point():
    c = jnp.array([1.0, -2.0, 0.5, 3.0])
    s = jnp.linspace(-1, 1, 7)
    np.testing.assert_allclose(horner(c, s), np.polyval(np.asarray(c)[::-1], s), rtol=1e-14)
    # Exact for a straight line, clipped to the bracket, the midpoint when flat.
    assert float(secant_point(0.0, 1.0, -1.0, 3.0)) == pytest.approx(0.25)
    assert float(secant_point(0.0, 1.0, 1.0, 3.0)) == 0.0
    assert float(secant_point(0.2, 0.6, 2.0, 2.0)) == pytest.approx(0.4)


def test_torque_zeros_match_brentq(operator):
    """The phase is cut where a joint torque changes sign: the zeros found by the sign scan
    and secant steps agree with scipy's brentq on the same torque to 1e-10, with the phase's
    own scan and with the scan both phases share (`sign_scans`: the pull's from the push's
    kinematics), here with unequal push and pull durations and forces."""
    torque = jax.jit(lambda t, u, kind: phase_torque(t, operator, kind, u)[0], static_argnums=2)
    zeros = jax.jit(lambda t, kind: torque_zeros(t, operator, kind, 4), static_argnums=1)
    shared = jax.jit(
        lambda t, kind: torque_zeros(t, operator, kind, 4, sign_scans(t, operator)[kind]),
        static_argnums=1,
    )
    rng = np.random.default_rng(11)
    found = 0
    for _ in range(30):
        x, z, a = rng.uniform(0.3, 0.45), rng.uniform(-0.2, 0.2), rng.uniform(0.1, 0.2)
        task = jf.Task(
            p0=(x, z),
            pf=(x + a, z),
            push_force=rng.uniform(5, 40),
            pull_force=rng.uniform(0, 30),
            t_push=rng.uniform(3, 7),
            t_pull=rng.uniform(3, 7),
        )
        for kind in (0, 1):
            roots, too_many = zeros(task, kind)
            roots_shared, too_many_shared = shared(task, kind)
            assert not too_many and not too_many_shared
            np.testing.assert_allclose(roots_shared, roots, rtol=0, atol=1e-14)
            ref = []
            for j in (0, 1):

                def tau(u, j=j, kind=kind, task=task):
                    return float(torque(task, u, kind)[j])

                grid = np.linspace(0.0, 1.0, 17)
                vals = [tau(u) for u in grid]
                ref += [
                    brentq(tau, grid[i], grid[i + 1], xtol=1e-14)
                    for i in range(16)
                    if vals[i] * vals[i + 1] < 0
                ]
            got = sorted(r for r in np.asarray(roots) if r < 1.0)  # both joints together
            assert len(got) == len(ref)
            np.testing.assert_allclose(got, sorted(ref), atol=1e-10)
            found += len(ref)
    assert found >= 5  # the cases do cross zero


def test_implicit_root_has_every_derivative_of_the_root():
    """x(a) = a^(1/3), the root of x³ − a located by bisection (not differentiable), carries
    the closed form's first, second and third derivatives in forward and reverse mode, under
    vmap and jit."""

    def root(a):
        lo, hi = jnp.zeros_like(a), jnp.maximum(a, 1.0)
        for _ in range(60):  # bisection: its steps have no useful derivative
            mid = 0.5 * (lo + hi)
            above = mid**3 - a > 0
            lo, hi = jnp.where(above, lo, mid), jnp.where(above, mid, hi)
        return implicit_root(lambda x: x**3 - a, 0.5 * (lo + hi))

    a = 2.7
    d1, d2, d3 = a ** (-2 / 3) / 3, -2 / 9 * a ** (-5 / 3), 10 / 27 * a ** (-8 / 3)
    np.testing.assert_allclose(root(a), a ** (1 / 3), rtol=1e-14)
    np.testing.assert_allclose(jax.grad(root)(a), d1, rtol=1e-12)
    np.testing.assert_allclose(jax.jacfwd(root)(a), d1, rtol=1e-12)
    np.testing.assert_allclose(jax.hessian(root)(a), d2, rtol=1e-12)
    np.testing.assert_allclose(jax.grad(jax.grad(root))(a), d2, rtol=1e-12)
    np.testing.assert_allclose(jax.jacfwd(jax.jacfwd(jax.jacfwd(root)))(a), d3, rtol=1e-11)
    xs = jnp.array([0.5, 2.7, 9.0])
    np.testing.assert_allclose(
        jax.jit(jax.vmap(jax.grad(root)))(xs), np.asarray(xs) ** (-2 / 3) / 3, rtol=1e-12
    )


def test_first_fall_differentiates_the_crossing_not_its_steps():
    """The crossing of m(u) = c − u² in [0, 2] is √c (d/dc = 1/(2√c)); where the margin is not
    positive at `lo` the answer is `lo`, with `lo`'s derivative."""

    def cross(c, lo):
        return first_fall(lambda u: c - u**2, lo, 2.0, 8)

    c = 1.7
    np.testing.assert_allclose(cross(c, 0.0), np.sqrt(c), rtol=1e-13)
    g_c, g_lo = jax.grad(cross, argnums=(0, 1))(c, 0.0)
    np.testing.assert_allclose([g_c, g_lo], [0.5 / np.sqrt(c), 0.0], rtol=1e-12)
    np.testing.assert_allclose(jax.hessian(cross)(c, 0.0), -0.25 * c**-1.5, rtol=1e-10)
    g_c, g_lo = jax.grad(cross, argnums=(0, 1))(c, 1.5)  # margin(1.5) < 0: the answer is lo
    assert cross(c, 1.5) == 1.5 and (g_c, g_lo) == (0.0, 1.0)

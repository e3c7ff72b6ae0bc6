"""The fast path's numerical pieces: Gauss–Lobatto tables against their closed forms, the
torque zeros against brentq, and the vectorised helpers against NumPy."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.optimize import brentq

import jaxfatigue as jf
from jaxfatigue._body._pointwise import phase_torque
from jaxfatigue._solve._quadrature import (
    horner,
    lobatto_tables,
    secant_point,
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
    and secant steps agree with scipy's brentq on the same torque to 1e-10."""
    torque = jax.jit(lambda t, u, kind: phase_torque(t, operator, kind, u)[0], static_argnums=2)
    zeros = jax.jit(lambda t, kind: torque_zeros(t, operator, kind, 2), static_argnums=1)
    rng = np.random.default_rng(11)
    found = 0
    for _ in range(20):
        x, z, a = rng.uniform(0.3, 0.45), rng.uniform(-0.2, 0.2), rng.uniform(0.1, 0.2)
        task = jf.Task(p0=(x, z), pf=(x + a, z), push_force=rng.uniform(5, 40))
        for kind in (0, 1):
            roots, too_many = zeros(task, kind)
            assert not too_many
            for j in (0, 1):

                def tau(u, j=j, kind=kind, task=task):
                    return float(torque(task, u, kind)[j])

                grid = np.linspace(0.0, 1.0, 17)
                vals = [tau(u) for u in grid]
                ref = [
                    brentq(tau, grid[i], grid[i + 1], xtol=1e-14)
                    for i in range(16)
                    if vals[i] * vals[i + 1] < 0
                ]
                got = sorted(r for r in np.asarray(roots[2 * j : 2 * j + 2]) if r < 1.0)
                assert len(got) == len(ref)
                np.testing.assert_allclose(got, ref, atol=1e-10)
                found += len(ref)
    assert found >= 5  # the cases do cross zero

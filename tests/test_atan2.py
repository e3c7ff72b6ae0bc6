"""`_atan2.atan2`, the joint angles' polynomial `atan2`: against NumPy's in every quadrant
and at the signed zeros, and its derivatives against the closed form and finite
differences."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.test_util import check_grads

from jaxfatigue._body._atan2 import _P, _TAN_PI_8, atan2

EPS = np.finfo(np.float64).eps


@pytest.fixture(scope="module")
def compiled():
    return jax.jit(atan2)


def test_within_a_few_ulps_of_numpy_all_round(compiled):
    rng = np.random.default_rng(0)
    n = 400_000
    angle = rng.uniform(-np.pi, np.pi, n)
    radius = 10.0 ** rng.uniform(-12, 12, n)
    y, x = radius * np.sin(angle), radius * np.cos(angle)
    got = np.asarray(compiled(jnp.asarray(y), jnp.asarray(x)))
    want = np.arctan2(y, x)
    assert np.max(np.abs(got - want)) <= 4 * EPS
    tiny = np.abs(want) < 1e-3  # near 0 the error is relative
    assert np.max(np.abs(got - want)[tiny] / np.abs(want[tiny])) <= 4 * EPS


def test_polynomial_is_within_one_ulp_of_arctan_on_the_reduced_interval():
    z = np.linspace(-_TAN_PI_8, _TAN_PI_8, 200_001)
    w = z * z
    p = np.full_like(w, _P[-1])
    for c in _P[-2::-1]:
        p = p * w + c
    approx = z + z * (w * p)
    want = np.arctan(z)
    nonzero = want != 0
    assert np.max(np.abs(approx - want)[nonzero] / np.abs(want[nonzero])) <= 1.5 * EPS


@pytest.mark.parametrize(
    "y, x",
    [
        (0.0, 1.0), (-0.0, 1.0), (0.0, -1.0), (-0.0, -1.0), (1.0, 0.0), (-1.0, 0.0),
        (0.0, 0.0), (-0.0, -0.0), (1e-300, -1.0), (1.0, 1.0), (-1.0, -1.0), (3.0, -3.0),
        (1e300, 1e-300), (1e-200, 1.0),
    ],
)  # fmt: skip
def test_special_points_equal_numpy(compiled, y, x):
    got = float(compiled(jnp.float64(y), jnp.float64(x)))
    want = float(np.arctan2(y, x))
    assert got == pytest.approx(want, rel=2 * EPS, abs=0)
    assert np.signbit(got) == np.signbit(want)


def test_derivatives_are_the_closed_form():
    y, x = jnp.float64(0.3), jnp.float64(-0.7)
    dy, dx = jax.grad(atan2, argnums=(0, 1))(y, x)
    r2 = 0.3**2 + 0.7**2
    assert float(dy) == pytest.approx(-0.7 / r2, rel=1e-15)
    assert float(dx) == pytest.approx(-0.3 / r2, rel=1e-15)
    check_grads(atan2, (y, x), order=2, modes=["fwd", "rev"])
    assert jax.grad(atan2, argnums=(0, 1))(0.0, 0.0) == (0.0, 0.0)  # no NaN at the origin


def test_vmap_equals_a_loop(compiled):
    y = jnp.asarray([0.2, -1.5, 3.0, -0.0])
    x = jnp.asarray([-0.9, 0.4, 0.0, -2.0])
    looped = [float(compiled(a, b)) for a, b in zip(y, x, strict=True)]
    np.testing.assert_array_equal(np.asarray(jax.vmap(atan2)(y, x)), looped)

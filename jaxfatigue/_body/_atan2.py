"""`atan2` from multiply-adds: the joint angles' one transcendental function, vectorised.

XLA's CPU `atan2` in float64 costs ≈ 12 ns per element here against ≈ 0.6 ns for twenty
multiply-adds: it does not vectorise. The fast path evaluates two angles at every quadrature
node (≈ 100 per case), so this one function was a sixth of a sweep's time. Here the
argument is reduced to `|z| ≤ tan(π/8)` and `atan z = z + z w P(w)`, `w = z²`, with `P` a
polynomial of degree 10: within one unit in the last place of NumPy's `arctan` on that
interval (tests/test_atan2.py), so the angles move by a few ulps at most.
"""

import jax
import jax.numpy as jnp
import numpy as np

_TAN_PI_8 = float(np.tan(np.pi / 8))
# P(w) ≈ (atan √w / √w − 1) / w on [0, tan²(π/8)], lowest order first: the least-squares
# polynomial through 4,000 Chebyshev points of that interval (NumPy's `polyfit`, with the
# function from NumPy's `arctan`, its Taylor series below w = 1e-3). The leading coefficient
# is the series' −1/3; the error in `atan z` is then below 1 ulp (tests/test_atan2.py).
_P = (
    -0.33333333333333387,
    0.19999999999967977,
    -0.14285714280435416,
    0.11111110764053989,
    -0.09090896729554598,
    0.0769203774030165,
    -0.06662828014335,
    0.05845845063060585,
    -0.05030229322912229,
    0.03784168891797575,
    -0.017674049414713053,
)


@jax.custom_jvp
def atan2(y, x):
    """The angle of the point `(x, y)` from the positive x axis, in `[−π, π]` (rad), as
    `jnp.arctan2` (also its signed zeros: `atan2(±0, x < 0) = ±π`), within a few ulps, and
    with the exact derivative `(x dy − y dx) / (x² + y²)` (0 at the origin).

    **Arguments:** `y`, `x`: arrays of one shape (broadcast), float.

    **Returns:** the angle, of their shape.
    """
    ax, ay = jnp.abs(x), jnp.abs(y)
    big, small = jnp.maximum(ax, ay), jnp.minimum(ax, ay)
    t = small / jnp.where(big > 0, big, 1.0)  # in [0, 1]
    shift = t > _TAN_PI_8  # atan t = π/4 + atan((t − 1)/(t + 1))
    z = jnp.where(shift, (t - 1.0) / (t + 1.0), t)
    w = z * z
    p = jnp.full_like(w, _P[-1])
    for c in _P[-2::-1]:
        p = p * w + c
    a = z + z * (w * p) + jnp.where(shift, np.pi / 4, 0.0)
    a = jnp.where(ay > ax, np.pi / 2 - a, a)
    a = jnp.where(jnp.signbit(x), np.pi - a, a)
    return jnp.where(jnp.signbit(y), -a, a)


@atan2.defjvp
def _atan2_jvp(primals, tangents):
    y, x = primals
    dy, dx = tangents
    r2 = x * x + y * y
    ok = r2 > 0
    d = jnp.where(ok, (x * dy - y * dx) / jnp.where(ok, r2, 1.0), 0.0)
    return atan2(y, x), d

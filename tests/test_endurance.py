import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.test_util import check_grads

import jaxfatigue as jf


def met(k, f):
    """Ma et al. 2009: MET = −ln f / (k f), k in min⁻¹, MET in s."""
    return -np.log(f) / (k / 60.0 * f)


@pytest.mark.parametrize("joint, j", [("shoulder", 0), ("elbow", 1)])
@pytest.mark.parametrize("f", [0.05, 0.3, 0.75, 0.99])
def test_matches_the_closed_form(joint, j, f):
    k = (1.3, 0.6)
    model = jf.Ma2009(*k)
    np.testing.assert_allclose(jf.endurance_time(model, joint, f), met(k[j], f), rtol=1e-8)
    np.testing.assert_allclose(jf.endurance_time(model, j, f), met(k[j], f), rtol=1e-8)


def test_derivatives_match_the_closed_form():
    """dMET/dk = −MET/k; dMET/df = (ln f − 1)/(k f²) (×60 for s and min⁻¹)."""
    k, f = 1.1, 0.35

    def et(k, f):
        return jf.endurance_time(jf.Ma2009(k, 0.5), "shoulder", f)

    gk, gf = jax.grad(et, argnums=(0, 1))(k, f)
    np.testing.assert_allclose(gk, -met(k, f) / k, rtol=1e-7)
    np.testing.assert_allclose(gf, 60.0 * (np.log(f) - 1) / (k * f**2), rtol=1e-7)

    def et_fwd(k, f):
        return jf.endurance_time(jf.Ma2009(k, 0.5), "shoulder", f, adjoint=diffrax.ForwardMode())

    np.testing.assert_allclose(jax.jacfwd(et_fwd)(k, f), -met(k, f) / k, rtol=1e-7)
    np.testing.assert_allclose(
        jax.jacfwd(jax.jacfwd(et_fwd))(k, f), 2 * met(k, f) / k**2, rtol=1e-5
    )


def test_gradient_through_diffrax_matches_finite_differences():
    def et(k):
        return jf.endurance_time(jf.Ma2009(0.4, k), "elbow", 0.45)

    check_grads(et, (0.8,), order=1, modes=["rev"], eps=1e-4, rtol=1e-5)


def test_full_load_fails_at_once_and_horizon_gives_inf():
    model = jf.Ma2009(1.0, 1.0)
    assert float(jf.endurance_time(model, "elbow", 1.0)) == 0.0
    assert float(jf.endurance_time(model, "elbow", 0.01, horizon=60.0)) == np.inf


def test_vmap_equals_loop_and_no_recompilation():
    model = jf.Ma2009(0.9, 1.4)
    fs = jnp.array([0.2, 0.5, 0.8])
    js = jnp.array([0, 1, 1])
    batched = jax.vmap(lambda j, f: jf.endurance_time(model, j, f))(js, fs)
    loop = [jf.endurance_time(model, int(j), float(f)) for j, f in zip(js, fs, strict=True)]
    np.testing.assert_allclose(batched, loop, rtol=1e-12)
    from jaxfatigue._endurance import _endurance_time

    before = _endurance_time._cached._cache_size()
    jf.endurance_time(jf.Ma2009(2.0, 3.0), "shoulder", 0.37)
    assert _endurance_time._cached._cache_size() == before


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(joint="knee", relative_load=0.5), "joint must be 'shoulder' or 'elbow'"),
        (dict(joint=3, relative_load=0.5), "joint must be"),
        (dict(joint="elbow", relative_load=0.0), r"relative_load must be in \(0, 1\], got 0.0"),
        (dict(joint="elbow", relative_load=float("nan")), "relative_load must be in"),
        (dict(joint="elbow", relative_load=1.2), r"relative_load must be in \(0, 1\], got 1.2"),
    ],
)
def test_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        jf.endurance_time(jf.Ma2009(), **kwargs)


def test_bad_horizon():
    with pytest.raises(ValueError, match="horizon must be > 0"):
        jf.endurance_time(jf.Ma2009(), "elbow", 0.5, horizon=-1.0)

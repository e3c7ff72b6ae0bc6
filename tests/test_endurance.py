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
    # A horizon far longer than the hold: still the closed form (a first step of 1 % of a
    # 10,000-h horizon once returned horizon / 100 = 3.6e5 s).
    long = jf.endurance_time(model, joint, f, horizon=3.6e7)
    np.testing.assert_allclose(long, met(k[j], f), rtol=1e-8)


@pytest.mark.slow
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
    from jaxfatigue._solve.ode._endurance import endurance_time_compiled

    before = endurance_time_compiled._cached._cache_size()
    jf.endurance_time(jf.Ma2009(2.0, 3.0), "shoulder", 0.37)
    assert endurance_time_compiled._cached._cache_size() == before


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


def _ma_recovery_et(k, r, f):
    """Closed form of dC/dt = −k f C + R (1 − C), C(0) = 1 (rates in min⁻¹, t in s): C
    relaxes to C* = R/(k f + R) at rate k f + R; the hold fails when C = f."""
    a = (k * f + r) / 60.0
    c_star = r / (k * f + r)
    if c_star >= f:
        return np.inf
    return -np.log((f - c_star) / (1 - c_star)) / a


@pytest.mark.parametrize("f", [0.3, 0.45, 0.59, 0.75, 0.95])
def test_ma_recovery_while_working_matches_its_closed_form(f):
    # k 1.19, R 1.0, f 0.59: 180.12 s; a first step of 1 % of the horizon used to fail here.
    model = jf.MaRecovery(1.19, 1.19, 1.0, 1.0, recover_while_working=True)
    want = _ma_recovery_et(1.19, 1.0, f)
    got = float(jf.endurance_time(model, "shoulder", f))
    if np.isinf(want):
        assert got == np.inf
    else:
        assert got == pytest.approx(want, rel=1e-8)


def _three_cc_reference(F, R, f, LD=10.0):
    from scipy.integrate import solve_ivp

    def rhs(t, y):
        ma, mr, mf = y
        c = LD * min(f - ma, mr) if ma < f else LD * (f - ma)
        return [c - F * ma, -c + R * mf, F * ma - R * mf]

    def failed(t, y):
        return y[0] + y[1] - f

    failed.terminal = True
    sol = solve_ivp(rhs, (0, 86400.0), [0, 1, 0], method="LSODA", rtol=1e-11, atol=1e-13,
                    events=failed)  # fmt: skip
    return sol.t_events[0][0] if len(sol.t_events[0]) else np.inf


def test_three_compartment_just_above_the_ode_threshold_fails_after_hours():
    # The ODE's threshold is R/(R + F LD/(LD + F)), not R/(F + R): just above it the hold
    # lasts ~6050 s, which a "state no longer moves" detector called indefinite.
    F, R, LD = 0.01820, 0.00168, 10.0  # Frey-Law et al. 2012, shoulder
    threshold = R / (R + F * LD / (LD + F))
    model = jf.ThreeCompartment()
    f = threshold + 3e-6
    want = _three_cc_reference(F, R, f)
    assert 5000 < want < 7000
    assert float(jf.endurance_time(model, "shoulder", f)) == pytest.approx(want, rel=1e-5)
    assert float(jf.endurance_time(model, "shoulder", threshold - 1e-3)) == np.inf
    eq = model.sustained_capacity(jnp.full((2, 1), threshold))
    assert float(eq[0, 0]) == pytest.approx(threshold, rel=1e-12)


def test_an_infinite_horizon_is_refused():
    with pytest.raises(ValueError, match=r"horizon must be finite \(> 0 s\), got inf"):
        jf.endurance_time(jf.Ma2009(), "shoulder", 0.5, horizon=float("inf"))


# --- the models' exact hold endurance times (method="exact") -----------------------------


def _rk4_hold_3cc(model, j, tl, dt=2e-3, t_max=5000.0):
    """An independent fixed-step RK4 integration of the 3CC ODE (NumPy) under a sustained
    target load, stepping until MA + MR < TL; the crossing interpolated linearly."""
    F = float((model.F_shoulder, model.F_elbow)[j])
    R = float((model.R_shoulder, model.R_elbow)[j])
    LD, LR = float(model.LD), float(model.LR)

    def rhs(y):
        ma, mr, mf = y
        c = LD * min(tl - ma, mr) if ma < tl else LR * (tl - ma)
        return np.array([c - F * ma, -c + R * mf, F * ma - R * mf])

    y, t = np.array([0.0, 1.0, 0.0]), 0.0
    while t < t_max:
        k1 = rhs(y)
        k2 = rhs(y + 0.5 * dt * k1)
        k3 = rhs(y + 0.5 * dt * k2)
        k4 = rhs(y + dt * k3)
        y_new = y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        g0, g1 = y[0] + y[1] - tl, y_new[0] + y_new[1] - tl
        if g1 < 0:
            return t + dt * g0 / (g0 - g1)
        y, t = y_new, t + dt
    return np.inf


@pytest.mark.parametrize("tl", [0.3, 0.7])
def test_three_compartment_hold_matches_an_independent_rk4(tl):
    model = jf.ThreeCompartment()
    exact = float(model.hold_endurance_time(1, tl))
    assert exact == pytest.approx(_rk4_hold_3cc(model, 1, tl), rel=1e-6)


MODELS_WITH_HOLDS = [
    jf.Ma2009(1.3, 0.7),
    pytest.param(jf.MaRecovery(k_shoulder=1.1, R_elbow=0.2), marks=pytest.mark.slow),
    jf.MaRecovery(recover_while_working=True),
    jf.ThreeCompartment(),
    pytest.param(jf.ThreeCompartment.rakshit_2021(), marks=pytest.mark.slow),
]


@pytest.mark.parametrize("model", MODELS_WITH_HOLDS, ids=["ma", "marec", "rww", "3cc", "3ccr"])
@pytest.mark.parametrize("j", [0, 1])
def test_exact_hold_equals_the_ode(model, j):
    for f in (0.12, 0.35, 0.6, 0.9, 1.0):
        exact = float(jf.endurance_time(model, j, f, method="exact"))
        ode = float(jf.endurance_time(model, j, f))
        if np.isinf(ode):
            assert np.isinf(exact), (f, exact)
        else:
            assert exact == pytest.approx(ode, rel=1e-8, abs=1e-9), f


def test_exact_hold_is_held_where_the_equilibrium_says_so():
    model = jf.ThreeCompartment()
    threshold = float(model.sustained_capacity(jnp.full((2, 1), 0.5))[0, 0])
    # Loads a little below / above the ODE's threshold TL* (where TL = capacity at rest).
    lo, hi = 0.0, 1.0
    for _ in range(60):  # TL* solves TL = sustained_capacity(TL)
        mid = 0.5 * (lo + hi)
        cap = float(model.sustained_capacity(jnp.full((2, 1), mid))[0, 0])
        lo, hi = (mid, hi) if cap > mid else (lo, mid)
    assert threshold > 0
    assert np.isinf(float(model.hold_endurance_time(0, lo * (1 - 1e-6))))
    assert np.isfinite(float(model.hold_endurance_time(0, hi * (1 + 1e-3))))


def test_exact_hold_gradients_match_finite_differences():
    def et_3cc(F, R, tl):
        return jf.ThreeCompartment(F_elbow=F, R_elbow=R).hold_endurance_time(1, tl)

    check_grads(et_3cc, (0.01, 0.0012, 0.3), order=1, modes=["fwd", "rev"], eps=1e-7, rtol=1e-5)

    def et_rec(k, R, f):
        m = jf.MaRecovery(k_shoulder=k, R_shoulder=R, recover_while_working=True)
        return m.hold_endurance_time(0, f)

    check_grads(et_rec, (1.0, 0.3, 0.6), order=1, modes=["fwd", "rev"], eps=1e-6, rtol=1e-5)


def test_exact_hold_under_jit_and_vmap_equals_a_loop():
    model = jf.ThreeCompartment()
    fs = jnp.array([0.2, 0.4, 0.8])
    batched = jax.jit(jax.vmap(lambda f: model.hold_endurance_time(0, f)))(fs)
    loop = [float(model.hold_endurance_time(0, f)) for f in fs]
    np.testing.assert_allclose(np.asarray(batched), loop, rtol=1e-14)


def test_exact_method_errors():
    class NoClosedForm(jf.AbstractFatigueModel):
        def initial_state(self, mvc0):
            return mvc0

        def vector_field(self, state, load, mvc, active):
            return -state

        def capacity(self, state, mvc):
            return state

    with pytest.raises(ValueError, match="NoClosedForm has no closed-form"):
        jf.endurance_time(NoClosedForm(), 0, 0.5, method="exact")
    with pytest.raises(ValueError, match="method must be one of"):
        jf.endurance_time(jf.Ma2009(), 0, 0.5, method="closed")
    with pytest.raises(ValueError, match="relative_load"):
        jf.endurance_time(jf.Ma2009(), 0, 1.5, method="exact")


@pytest.mark.slow
def test_supported_second_order_modes_are_the_documented_ones():
    """The docstring's list: `jacfwd(jacfwd)` with ForwardMode and every mode of
    method="exact" give d²MET/dk² = 2 MET / k²; `jax.hessian` of the ODE raises."""
    k, f = 1.1, 0.35
    want = 2 * met(k, f) / k**2

    def et(k, **kw):
        return jf.endurance_time(jf.Ma2009(k, 0.5), "shoulder", f, **kw)

    exact = jax.jit(jax.hessian(lambda k: et(k, method="exact")))(k)
    np.testing.assert_allclose(exact, want, rtol=1e-12)
    rev = jax.jacrev(jax.jacrev(lambda k: et(k, method="exact")))(k)
    np.testing.assert_allclose(rev, want, rtol=1e-12)
    with pytest.raises(TypeError, match="forward-mode"):
        jax.hessian(et)(k)
    with pytest.raises(ValueError, match="Reverse-mode"):
        jax.jacrev(jax.jacrev(et))(k)

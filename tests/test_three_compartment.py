import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

import jaxfatigue as jf

# Frey-Law, Looft & Heitsman 2012 (Table 1), s⁻¹, and the model endurance times (s) published
# from them, as transcribed in shared/spec/LITERATURE.md.
FR = {"shoulder": (0.01820, 0.00168), "elbow": (0.00912, 0.00094)}
TABLE = {
    "shoulder": [1059, 274, 144, 88.8, 57.7, 37.9, 24.1, 13.9, 6.2],
    "elbow": [2796, 566, 293, 179, 116, 75.8, 48.1, 27.8, 12.3],
}
LOADS = np.round(np.linspace(0.1, 0.9, 9), 1)


@pytest.mark.parametrize("joint", ["shoulder", "elbow"])
def test_endurance_reproduces_the_published_table_within_1_percent(joint):
    model = jf.ThreeCompartment.frey_law_2012()
    et = jax.vmap(lambda f: jf.endurance_time(model, joint, f))(jnp.asarray(LOADS))
    np.testing.assert_allclose(et, TABLE[joint], rtol=0.01)


@pytest.mark.parametrize("joint", ["shoulder", "elbow"])
def test_endurance_matches_the_closed_form(joint):
    """The closed form holds MA = TL from t = 0; the controller needs about 1/LD = 0.1 s to get
    there, and lets MA sag as MR runs out, so the ODE lasts slightly longer."""
    model = jf.ThreeCompartment.frey_law_2012()
    F, R = FR[joint]
    et = np.asarray(jax.vmap(lambda f: jf.endurance_time(model, joint, f))(jnp.asarray(LOADS)))
    cf = np.asarray(jf.fatigue.three_compartment_endurance_time(F, R, LOADS))
    assert np.all(et >= cf - 1e-6)
    assert np.all(et - cf <= 0.01 * cf + 2 / 10.0)
    # Below TL = R / (F + R) the load is held indefinitely.
    low = 0.5 * R / (F + R)
    assert float(jf.fatigue.three_compartment_endurance_time(F, R, low)) == np.inf
    assert float(jf.endurance_time(model, joint, low, horizon=6 * 3600.0)) == np.inf


@pytest.mark.slow
def test_endurance_gradient_is_finite_and_matches_finite_differences():
    def et(F):
        return jf.endurance_time(jf.ThreeCompartment(F_shoulder=F), "shoulder", 0.5)

    g = jax.grad(et)(0.0182)
    h = 1e-6
    fd = (et(0.0182 + h) - et(0.0182 - h)) / (2 * h)
    assert np.isfinite(g)
    np.testing.assert_allclose(g, fd, rtol=1e-3)


def _integrate(model, tl, t_end, y0=None):
    """scipy reference: one group under a constant target load (TL = 0: rest)."""
    active = tl > 0

    def rhs(t, y):
        state = jf.fatigue.CompartmentState(*(jnp.full((2, 1), v) for v in y))
        d = model.vector_field(
            state, jnp.full((2, 1), tl), jnp.ones((2, 1)), jnp.full((2, 1), active)
        )
        return [float(d.active[0, 0]), float(d.resting[0, 0]), float(d.fatigued[0, 0])]

    y0 = [0.0, 1.0, 0.0] if y0 is None else y0
    return solve_ivp(rhs, (0, t_end), y0, method="LSODA", rtol=1e-8, atol=1e-10, dense_output=True)


@pytest.mark.slow
@settings(max_examples=12, deadline=None)
@given(
    tl=st.floats(0.05, 0.95),
    F=st.floats(0.002, 0.05),
    R=st.floats(0.0002, 0.005),
    r=st.floats(1.0, 20.0),
)
def test_mass_conservation_bounds_and_monotone_capacity(tl, F, R, r):
    model = jf.ThreeCompartment(F_shoulder=F, R_shoulder=R, r_shoulder=r)
    work = _integrate(model, tl, 120.0)
    y = work.sol(np.linspace(0, 120.0, 241))
    np.testing.assert_allclose(y.sum(axis=0), 1.0, atol=1e-7)
    assert np.all(y > -1e-7) and np.all(y < 1 + 1e-7)
    capacity = y[0] + y[1]
    assert np.all(np.diff(capacity) <= 1e-7)  # fatigue under a constant load
    rest = _integrate(model, 0.0, 120.0, y0=list(work.y[:, -1]))
    # Recovery at rest, once the active units have been released (C = −LR MA: ~5/LR = 0.5 s;
    # until then they still fatigue at F MA, a dip of at most F MA / LR).
    cap_rest = rest.sol(np.linspace(1.0, 120.0, 239))
    assert np.all(np.diff(cap_rest[0] + cap_rest[1]) >= -1e-7)


def test_rest_multiplier_speeds_recovery_and_its_rule_is_switchable():
    base = jf.ThreeCompartment()
    ma, mr, mf = _integrate(base, 0.6, 60.0).y[:, -1]
    fatigued = [0.0, ma + mr, mf]  # active units released: at rest only MF → MR remains
    plain = _integrate(base, 0.0, 60.0, fatigued).y[:, -1]
    boosted = _integrate(jf.ThreeCompartment.looft_2018(), 0.0, 60.0, fatigued).y[:, -1]
    assert boosted[2] < plain[2]  # less fatigued after the same rest
    # MF then decays as exp(−r R t).
    np.testing.assert_allclose(plain[2], fatigued[2] * np.exp(-0.00168 * 60), rtol=1e-3)
    np.testing.assert_allclose(boosted[2], fatigued[2] * np.exp(-15 * 0.00168 * 60), rtol=1e-3)
    # "recovering": r also applies while working whenever MA ≥ TL, e.g. after the load drops
    # from 0.3 to 0.1; under "rest" it does not (TL > 0).
    out = {}
    for rule in ("rest", "recovering"):
        model = jf.ThreeCompartment.looft_2018(rule)
        y = _integrate(model, 0.3, 60.0).y[:, -1]
        out[rule] = _integrate(model, 0.1, 30.0, list(y)).y[:, -1]
    assert out["recovering"][2] < out["rest"][2]


def test_presets_carry_citations():
    for preset in (
        jf.ThreeCompartment.frey_law_2012(),
        jf.ThreeCompartment.looft_2018(),
        jf.ThreeCompartment.rakshit_2021(),
    ):
        assert "doi" in preset.citation or "J. Biomech." in preset.citation
    assert float(jf.ThreeCompartment.rakshit_2021().r_elbow) == 4.93
    assert float(jf.ThreeCompartment.looft_2018().r_shoulder) == 15.0


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(F_shoulder=0.0), "F_shoulder must be > 0 s⁻¹, got 0.0"),
        (dict(R_elbow=-1.0), "R_elbow must be > 0"),
        (dict(r_elbow=float("nan")), "r_elbow must be > 0"),
        (dict(r_rule="always"), "r_rule must be 'rest' or 'recovering'"),
    ],
)
def test_bad_parameters(kwargs, match):
    with pytest.raises(ValueError, match=match):
        jf.ThreeCompartment(**kwargs)


@pytest.mark.slow
def test_simulate_accepts_the_model():
    sim = jf.simulate(
        jf.Task(duration=30.0), model=jf.ThreeCompartment.looft_2018(), samples_per_phase=9
    )
    valid = np.asarray(sim.valid)
    frac = np.asarray(sim.cem / sim.mvc)[valid]
    assert np.all(frac <= 1 + 1e-9) and np.all(frac > 0.5)
    assert np.all(np.asarray(sim.summary.cem_final) < np.asarray(sim.summary.mvc_initial) + 1e-9)


def test_ma_recovery_vector_field_closed_forms():
    """At rest Γcem → Γ_MVC − (Γ_MVC − Γ0) e^{−R t}; working, it decays as Ma2009."""
    m = jf.MaRecovery(k_shoulder=1.2, R_shoulder=0.5)
    mvc = 80.0

    def rhs(t, y, active, load):
        d = m.vector_field(
            jnp.full((2, 1), y[0]),
            jnp.full((2, 1), load),
            jnp.full((2, 1), mvc),
            jnp.full((2, 1), active),
        )
        return [float(d[0, 0])]

    g0 = 50.0
    rest = solve_ivp(rhs, (0, 300), [np.log(g0)], args=(False, 0.0), rtol=1e-10, atol=1e-12)
    want = mvc - (mvc - g0) * np.exp(-0.5 / 60 * 300)
    np.testing.assert_allclose(np.exp(rest.y[0, -1]), want, rtol=1e-7)
    work = solve_ivp(rhs, (0, 300), [np.log(mvc)], args=(True, 20.0), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(
        np.exp(work.y[0, -1]), mvc * np.exp(-1.2 / 60 * 20 / mvc * 300), rtol=1e-7
    )
    both = jf.MaRecovery(k_shoulder=1.2, R_shoulder=0.5, recover_while_working=True)
    m = both
    steady = solve_ivp(rhs, (0, 1e5), [np.log(mvc)], args=(True, 20.0), rtol=1e-10, atol=1e-12)
    # −k f Γ + R (Γ_MVC − Γ) = 0 → Γ* = R Γ_MVC / (R + k f)
    np.testing.assert_allclose(
        np.exp(steady.y[0, -1]), 0.5 * mvc / (0.5 + 1.2 * 20 / mvc), rtol=1e-6
    )
    with pytest.raises(ValueError, match="R_elbow must be > 0 min⁻¹"):
        jf.MaRecovery(R_elbow=0.0)


@pytest.mark.slow
def test_fit_recovers_three_compartment_rates():
    """Noise-free endurance times from known F, R (shoulder), refitted from the defaults."""
    truth = jf.ThreeCompartment(F_shoulder=0.025, R_shoulder=0.003)
    loads = np.array([0.3, 0.45, 0.6, 0.75, 0.9])
    et = jax.vmap(
        lambda f: jf.endurance_time(truth, "shoulder", f, tolerances=jf.Tolerances(1e-9, 1e-9))
    )(jnp.asarray(loads))
    data = jf.EnduranceData(["shoulder"] * len(loads), loads, np.asarray(et))
    res = jf.fit(
        jf.ThreeCompartment(),
        data,
        params=["F_shoulder", "R_shoulder"],
        tolerances=jf.Tolerances(1e-9, 1e-9),
    )
    np.testing.assert_allclose(res.value[0], [0.025, 0.003], rtol=1e-4)

"""The three-compartment model's exact piecewise-linear engine (`_compartment_path`): its
closed forms against their definitions and scipy, and whole simulations against a tight
diffrax solve of the ODE (`method="ode"`)."""

from decimal import Decimal, getcontext

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

import jaxfatigue as jf
from jaxfatigue._solve.ode._simulate import resolve_method
from jaxfatigue._solve.piecewise import _compartment_path as cp

OPERATOR = jf.winter_operator()
STRENGTH = jf.ChaffinStrength("male")


def _phi_reference(k, z):
    """φ_k(z) = (e^z − Σ_{m<k} z^m/m!) / z^k in 150-digit decimal arithmetic (at z = −1e-8
    the head cancels all but 10⁻⁵⁰ of e^z)."""
    getcontext().prec = 150
    zd = Decimal(repr(float(z)))
    if zd == 0:
        return 1.0 / float(np.prod(np.arange(1, k + 1)))
    term, head = Decimal(1), Decimal(0)
    for m in range(k):
        head += term
        term = term * zd / (m + 1)
    return float((zd.exp() - head) / zd**k)


def test_phi_functions_match_their_definition():
    zs = np.concatenate([-np.logspace(-8, np.log10(400.0), 40), np.linspace(-2.5, 2.5, 21)])
    got = np.asarray(cp.phis(jnp.asarray(zs), 6))
    want = np.array([[_phi_reference(k, z) for k in range(1, 7)] for z in zs])
    np.testing.assert_allclose(got, want, rtol=2e-13, atol=0)


def _group(L=10.0, F=0.05, R=0.004, R_rest=0.06):
    return cp.group(*(jnp.asarray(v) for v in (L, F, R, R_rest)))


def test_regime_d_particular_solution_against_scipy():
    # A piece of 1.3 s on which TL is a cubic in the local s ∈ [−1, 1].
    g = _group()
    h = 0.65
    c = np.array([0.3, 0.1, -0.05, 0.02, 0.0, 0.0])
    d = np.asarray(cp._derivative_matrix(6)) @ c
    pc = cp.Piece(
        jnp.asarray(h), jnp.asarray(c), jnp.asarray(d), jnp.asarray(True), g.R,
        jnp.zeros(6), jnp.zeros((6, 2)),
    )  # fmt: skip
    lam, L, F, R = (float(v) for v in (g.lam, g.L, g.F, g.R))

    def rhs(t, x):
        s = t / h - 1.0
        tl = np.polynomial.polynomial.polyval(s, c)
        return [-lam * x[0] + L * tl, F * x[0] - R * x[1]]

    ts = np.array([1e-3, 0.2, 0.77, 1.3])
    sol = scipy.integrate.solve_ivp(rhs, (0, 1.3), [0, 0], t_eval=ts, rtol=1e-13, atol=1e-15)
    got = np.array([np.asarray(cp._w(pc, g, t / h - 1.0)) for t in ts])
    np.testing.assert_allclose(got, sol.y.T, rtol=1e-10, atol=1e-15)


def test_regime_m_exponential_and_equilibrium():
    g = _group()
    lam, L, F, R = (float(v) for v in (g.lam, g.L, g.F, g.R))
    a = np.array([[-lam, -L], [F, -R]])
    y = np.array([0.3, -0.2])
    for t in (0.0, 0.05, 1.0, 37.0):
        np.testing.assert_allclose(
            np.asarray(cp._hom_m(g, t, jnp.asarray(y))), scipy.linalg.expm(a * t) @ y,
            rtol=1e-12, atol=1e-16,
        )  # fmt: skip
    # x_eq is where regime M's field vanishes: A x + (L, 0) = 0.
    np.testing.assert_allclose(a @ np.asarray(g.x_eq) + [L, 0.0], 0.0, atol=1e-15)


def test_method_choice():
    three = jf.ThreeCompartment()
    assert resolve_method(three, "auto") == "piecewise"
    assert resolve_method(jf.ThreeCompartment(r_rule="recovering"), "auto") == "ode"
    assert resolve_method(jf.ThreeCompartment(LR=5.0), "auto") == "ode"
    assert resolve_method(jf.Ma2009(), "auto") == "ode"
    with pytest.raises(ValueError, match=r"LD == LR, got ThreeCompartment \(r_rule='rest', LD=10"):
        jf.simulate(jf.Task(duration=10.0), model=jf.ThreeCompartment(LR=5.0), method="piecewise")
    with pytest.raises(ValueError, match="got Ma2009: use method='ode'"):
        jf.simulate(jf.Task(duration=10.0), method="piecewise")
    with pytest.raises(ValueError, match="method must be one of"):
        jf.simulate(jf.Task(duration=10.0), method="euler")
    with pytest.raises(ValueError, match="r_rule='recovering'"):
        jf.periodic_summary(
            jf.Task(duration=10.0), OPERATOR, jf.ThreeCompartment(r_rule="recovering"), STRENGTH
        )


# --- Whole simulations against diffrax ------------------------------------------------------

# (task, model, mode, mvc): a 3CC-r shift with rests that stays safe, and a fast-fatiguing
# 3CC that crosses its risk (regime M, switches every cycle), in three assignment modes.
CASES = {
    "3cc-r rests": (
        jf.Task(duration=150.0, rest_every=2, rest_duration=8.0),
        jf.ThreeCompartment.looft_2018(),
        "phase",
        "variable",
    ),
    "failing torque_direction": (
        jf.Task(duration=120.0, push_force=40.0),
        jf.ThreeCompartment(F_shoulder=0.2, F_elbow=0.1, R_shoulder=0.01, r_shoulder=5.0),
        "torque_direction",
        "variable",
    ),
    "failing phase_signed constant": (
        jf.Task(duration=120.0, push_force=40.0, rest_every=3, rest_duration=5.0),
        jf.ThreeCompartment(F_shoulder=0.2, F_elbow=0.15, R_elbow=0.01),
        "phase_signed",
        "constant",
    ),
}


@pytest.mark.slow
@pytest.mark.parametrize("name", list(CASES))
def test_piecewise_engine_matches_a_tight_ode_solve(name):
    task, model, mode, mvc = CASES[name]
    # 257 samples per phase: dense enough for the least margin's reference below, so one tight
    # ODE solve (one compile) serves every comparison.
    kw = dict(assignment=jf.Assignment(mode, mvc), samples_per_phase=257)
    fast = jf.simulate(task, OPERATOR, model, method="piecewise", **kw)
    ode = jf.simulate(
        task, OPERATOR, model, method="ode", tolerances=jf.Tolerances(1e-12, 1e-12, 400_000), **kw
    )
    v = np.asarray(fast.valid)
    cem, ref = np.asarray(fast.cem)[v], np.asarray(ode.cem)[v]
    np.testing.assert_allclose(cem, ref, rtol=1e-8)
    np.testing.assert_allclose(fast.summary.risk_time, ode.summary.risk_time, rtol=1e-8)
    if name.startswith("failing"):
        assert np.isfinite(np.asarray(ode.summary.risk_time)).any()  # the risk is crossed
    # The summary path: the same final capacity, and the exact crossing times, which the
    # samples' linear interpolation brackets to within one sample interval.
    s = jf.periodic_summary(task, OPERATOR, model, STRENGTH, assignment=jf.Assignment(mode, mvc))
    np.testing.assert_allclose(s.cem_final, ode.summary.cem_final, rtol=1e-8)
    r_exact, r_samples = np.asarray(s.risk_time), np.asarray(ode.summary.risk_time)
    assert np.array_equal(np.isfinite(r_exact), np.isfinite(r_samples))
    finite = np.isfinite(r_exact)
    assert np.all(np.abs(r_exact[finite] - r_samples[finite]) < task.t_push / 8)
    # The least margin at the nodes (closed forms) against the ODE's 257 samples per phase,
    # for the groups that stay safe; NaN for those past their risk (ranked by risk time).
    least = np.asarray(s.least_margin)
    assert np.array_equal(np.isnan(least), finite)
    dense = np.asarray(ode.summary.least_margin)
    np.testing.assert_allclose(least[~finite], dense[~finite], atol=1e-3)


@pytest.mark.slow
def test_exact_crossing_against_a_finely_sampled_ode():
    _, model, mode, _ = CASES["failing torque_direction"]
    task = jf.Task(duration=60.0, push_force=40.0)
    s = jf.periodic_summary(task, OPERATOR, model, STRENGTH, assignment=jf.Assignment(mode))
    ode = jf.simulate(
        task, OPERATOR, model, method="ode", assignment=jf.Assignment(mode),
        tolerances=jf.Tolerances(1e-12, 1e-12, 400_000), samples_per_phase=2049,
    )  # fmt: skip
    finite = np.isfinite(np.asarray(s.risk_time))
    assert finite.any()
    # Linear interpolation between samples 2.4 ms apart: within 1e-4 s of the crossing.
    np.testing.assert_allclose(
        np.asarray(s.risk_time)[finite], np.asarray(ode.summary.risk_time)[finite], atol=1e-4
    )


@pytest.mark.slow
def test_gradients_match_finite_differences():
    base = jf.Task(duration=45.0, push_force=40.0)

    def f(theta):
        f_s, p0x, force = theta
        model = jf.ThreeCompartment(F_shoulder=f_s, F_elbow=0.1, R_shoulder=0.01)
        task = eqx_replace(base, p0=jnp.stack([p0x, base.p0[1]]), push_force=force)
        s = jf.periodic_summary(task, OPERATOR, model, STRENGTH, max_phases=10)
        return s.cem_final[0, 0] + s.cem_final[1, 0] + 0.01 * s.risk_time[0, 0]

    theta = jnp.array([0.2, 0.4, 40.0])
    assert np.isfinite(float(f(theta)))
    g = jax.jit(jax.grad(f))(theta)  # one program (an eager grad compiles two)
    eps = np.array([1e-5, 1e-5, 1e-4])
    for i in range(3):
        e = jnp.zeros(3).at[i].set(eps[i])
        fd = (f(theta + e) - f(theta - e)) / (2 * eps[i])
        np.testing.assert_allclose(g[i], fd, rtol=1e-5, atol=1e-9)
    assert np.all(np.asarray(g) != 0)


def eqx_replace(task, **changes):
    import equinox as eqx

    return eqx.tree_at(
        lambda t: [getattr(t, k) for k in changes],
        task,
        [jnp.asarray(v) for v in changes.values()],
    )


@pytest.mark.slow
def test_vmap_equals_loop_and_no_recompilation():
    task = jf.Task(duration=40.0, push_force=40.0)
    rates = jnp.array([0.05, 0.2, 0.4])

    @jax.jit
    def one(f_s):
        model = jf.ThreeCompartment(F_shoulder=f_s, F_elbow=0.1)
        return jf.periodic_summary(task, OPERATOR, model, STRENGTH, max_phases=8)

    batched = jax.vmap(one)(rates)
    for i in range(3):
        single = one(rates[i])
        np.testing.assert_allclose(batched.cem_final[i], single.cem_final, rtol=1e-12)
        np.testing.assert_allclose(batched.risk_time[i], single.risk_time, rtol=1e-12)
    assert one._cache_size() == 1


@pytest.mark.slow
def test_sweep_uses_the_piecewise_engine():
    axes = {"p0_x": [0.38, 0.42], "push_force": [10.0, 40.0]}
    res = jf.sweep(axes, fixed={"minutes": 1.5}, model="3cc")
    assert res.method == "piecewise"
    task = jf.Task(p0=(0.42, 0.1), push_force=40.0, duration=90.0)
    s = jf.periodic_summary(task, OPERATOR, jf.ThreeCompartment.frey_law_2012(), STRENGTH)
    i = 3  # grid order: p0_x major
    np.testing.assert_allclose(res.cem_final[i], s.cem_final, rtol=1e-10)
    np.testing.assert_allclose(res.risk_time[i], s.risk_time, rtol=1e-10)
    # A name built at run time (the CLI's, from argv) and a model object take the same
    # engine and give the same cases.
    for model in ("".join(["3", "cc"]), jf.ThreeCompartment.frey_law_2012()):
        again = jf.sweep(axes, fixed={"minutes": 1.5}, model=model)
        assert again.method == "piecewise"
        np.testing.assert_array_equal(again.cem_final, res.cem_final)

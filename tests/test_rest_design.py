"""`design_rest`: the least rest against its closed form at a static posture, its
verification by `simulate`, the fixed-rest family, and its errors."""

import dataclasses
import math

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest

import jaxfatigue as jf
from jaxfatigue._rest import _design
from jaxfatigue._solve.ode._simulate import point_state

STRENGTH = jf.ChaffinStrength()


def _steady_state_rest(task, operator, model, every):
    """The least rest r after every `every` cycles that keeps a static posture (p0 = pf)
    safe in the block-periodic steady state, in closed form (written here).

    With constant loads per phase a group's capacity decays by `a = e^{−k f T_work}` in its
    own phase and recovers `C ↦ M + (C − M) ρ` (ρ = e^{−R t}) in the other phase and the
    rest. From the cycle's start: `C ↦ α C + β` per cycle. The block (every cycles, then the
    rest) has the fixed point `B(ρ_r) = [M (1 − ρ_r) + ρ_r C* (1 − α^c)] / (1 − α^c ρ_r)`
    (`C* = β/(1 − α)`); the block is safe when the capacity at the end of its last working
    phase is the load, `B ≥ B_need`, which is linear in ρ_r."""
    ps = point_state(task, operator, STRENGTH, jnp.asarray(0), jnp.asarray(0.5))
    pl = point_state(task, operator, STRENGTH, jnp.asarray(1), jnp.asarray(0.5))
    mvc = np.asarray(ps.mvc)
    k = np.array([float(model.k_shoulder), float(model.k_elbow)]) / 60
    r = np.array([float(model.R_shoulder), float(model.R_elbow)]) / 60
    tp, tl = float(task.t_push), float(task.t_pull)
    rests = np.zeros((2, 2))
    for j in range(2):
        for g, (load_ps, t_work, t_rec) in enumerate(
            ((np.asarray(ps.load)[j, 0], tp, tl), (np.asarray(pl.load)[j, 1], tl, tp))
        ):
            m = mvc[j, g]
            a = math.exp(-k[j] * load_ps / m * t_work)
            rho = math.exp(-r[j] * t_rec)
            if g == 0:  # push group: works, then recovers in the pull phase
                alpha, beta = a * rho, m * (1 - rho)
                need = load_ps / a  # cycle-start capacity at which the push phase ends at the load
            else:  # pull group: recovers in the push phase, then works
                alpha, beta = rho * a, m * (1 - rho) * a
                need = (load_ps / a - m) / rho + m
            c_star = beta / (1 - alpha)
            b_need = c_star + (need - c_star) / alpha ** (every - 1)
            ac = alpha**every
            rho_r = (b_need - m) / (b_need * ac - m + c_star * (1 - ac))
            rests[j, g] = -math.log(rho_r) / r[j] if 0 < rho_r < 1 else 0.0
    return rests.max()


@pytest.fixture(scope="module")
def static_case(operator):
    task = jf.Task(
        p0=(0.45, 0.05), pf=(0.45, 0.05), push_force=80.0, pull_force=60.0, t_push=4.0,
        t_pull=3.0, duration=4 * 3600.0,
    )  # fmt: skip
    model = jf.MaRecovery(6.0, 5.0, 0.5, 0.6)
    return task, model


@pytest.mark.slow
def test_least_rest_equals_the_closed_form(operator, static_case):
    task, model = static_case
    d = jf.design_rest(task, operator, model, every_cycles=12, verify=False, range_of_motion=False)
    expected = _steady_state_rest(task, operator, model, 12)
    assert expected > 1.0  # the case needs rest
    # A 4-h shift is in the block-periodic steady state to far better than this.
    assert d.rest_bound_s == pytest.approx(expected, rel=1e-6)
    assert d.rest_s == math.ceil(expected)
    assert d.every_cycles == 12 and d.every_s == pytest.approx(12 * 7.0)
    d2 = jf.design_rest(task, operator, model, every_s=12 * 7.0 + 3.0, verify=False,
                        range_of_motion=False)  # fmt: skip
    assert d2.every_cycles == 12 and d2.rest_s == d.rest_s


@pytest.mark.slow
def test_fixed_rest_gives_the_most_cycles_between_rests(operator):
    task = jf.Task(push_force=70.0, pull_force=30.0, duration=1800.0)
    model = jf.MaRecovery(2.0, 2.0, 0.2, 0.2)
    d = jf.design_rest(task, operator, model, rest_s=30.0, verify=False)
    c = d.every_cycles
    assert c >= 1 and d.rest_s == 30.0

    def risk(every):
        t = dataclasses.replace(task, rest_every=every, rest_duration=30.0)
        return jf.periodic_summary(t, operator, model, STRENGTH).risk_time

    assert np.all(np.isinf(risk(c))) and np.any(np.isfinite(risk(c + 1)))


@pytest.mark.slow  # compile-heavy: with the slow set (default suite < 5 min)
def test_no_rest_needed(operator):
    d = jf.design_rest(jf.Task(duration=600.0), operator, jf.MaRecovery(), verify=False)
    assert d.rest_s == 0.0 and d.every_cycles == 0 and "no rest needed" in d.note
    assert d.to_dict()["rest"] == "none"


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"model": jf.Ma2009()}, "rest cannot help Ma2009"),
        ({"model": jf.ThreeCompartment(LD=10.0, LR=20.0)}, r"LD == LR and r_rule='rest'"),
        ({"model": jf.ThreeCompartment(r_rule="recovering")}, "r_rule='recovering'"),
        ({"margin": -0.1}, "margin must be >= 0"),
        ({"resolution": 0.0}, "resolution must be > 0 s"),
        ({"every_cycles": 0}, "every_cycles must be an int >= 1"),
        ({"every_cycles": 3, "every_s": 30.0}, "not both"),
        ({"rest_s": -5.0}, "rest_s must be a finite number > 0 s"),
        ({"every_s": 3.0}, "shorter than one cycle"),
        ({"max_every_cycles": 10_000}, "max_every_cycles must be <= 4096"),
        ({"task": jf.Task(p0=(0.9, 0.5))}, r"p0 \[0.9, 0.5\] m is out of reach"),
        ({"assignment": "both"}, "assignment must be a jaxfatigue.Assignment"),
    ],
)
def test_bad_requests(operator, kw, match):
    args = {"task": jf.Task(), "model": jf.MaRecovery(), **kw}
    task, model = args.pop("task"), args.pop("model")
    with pytest.raises((ValueError, TypeError), match=match):
        jf.design_rest(task, operator, model, verify=False, **args)


@pytest.mark.slow  # compile-heavy: with the slow set (default suite < 5 min)
def test_infeasible_requests(operator):
    heavy = jf.Task(push_force=150.0, duration=1800.0)
    model = jf.MaRecovery(20.0, 20.0, 0.2, 0.2)
    with pytest.raises(ValueError, match="infeasible: a rested operator reaches the risk"):
        jf.design_rest(heavy, operator, model, every_cycles=5, verify=False)
    with pytest.raises(ValueError, match="infeasible: even with a rest of 5 s after every cycle"):
        jf.design_rest(heavy, operator, model, rest_s=5.0, verify=False)


@pytest.mark.slow
def test_schedule_with_a_lunch_keeps_the_steady_state_rest_and_is_safe_in_the_ode(
    operator, static_case, monkeypatch
):
    """With a lunch after 2 h the afternoon starts from a rested capacity and reaches the
    same block-periodic steady state within the 4-h shift: the least rest is still the
    closed form's (the search runs on the morning, the lunch and the afternoon). `simulate`
    replays it through the lunch (the ODE's phase clock): safe, and 10 % less rest is not;
    with a margin the rest grows and the margin holds in the simulation, and the search
    does not compile again (the margin is a traced input of its programs)."""
    task, model = static_case
    lunch = dataclasses.replace(task, **jf.lunch_break("30min after 2h", task))
    d = jf.design_rest(lunch, operator, model, every_cycles=12, range_of_motion=False)
    assert d.rest_bound_s == pytest.approx(_steady_state_rest(task, operator, model, 12), rel=1e-6)
    assert d.task.lunch_after == lunch.lunch_after and d.task.rest_every == 12
    assert d.verified is True and d.less_rest_at_risk is True
    assert d.less_rest_s == pytest.approx(0.9 * d.rest_s)  # below what it recommends
    assert d.rest_s >= d.rest_bound_s and d.margin_min >= 0
    assert (d.task.rest_every, float(d.task.rest_duration)) == (12, d.rest_s)
    out = d.to_dict()
    assert out["rest"] == f"{d.rest_s:g}s every 12 cycles"
    assert jf.rest_schedule(out["rest"], task) == {"rest_duration": d.rest_s, "rest_every": 12}
    assert out["rest_min_per_hour"] == pytest.approx(60 * out["rest_fraction"])
    traces = []
    evaluate = _design._evaluate
    monkeypatch.setattr(
        _design, "_evaluate", lambda *a, **k: traces.append(1) or evaluate(*a, **k)
    )
    dm = jf.design_rest(lunch, operator, model, every_cycles=12, margin=0.1,
                        range_of_motion=False)  # fmt: skip
    assert traces == []
    assert dm.rest_s > d.rest_s and dm.verified and dm.margin_min >= 0.1 - 1e-6


@pytest.mark.slow  # ≈ 32–48 s of compiles: with the slow set (default suite < 5 min)
def test_fast_schedule_outcome_with_a_lunch_equals_the_periodic_path(operator):
    """`outcome_with_lunch` (the search's closed forms, the lunch start from its own
    formula) against `periodic_summary` of the Task with that schedule and lunch, mid-block."""
    from jaxfatigue._solve.periodic import _recovery_periodic as rp
    from jaxfatigue._solve.periodic._periodic import recovery_cycle

    model = jf.MaRecovery(k_shoulder=3.5, k_elbow=4.5)
    task = jf.Task(
        t_push=4.0, t_pull=3.0, duration=900.3, rest_every=8, rest_duration=10.0,
        lunch_after=30, lunch_duration=240.0,
    )  # fmt: skip
    plain = dataclasses.replace(
        task, rest_every=0, rest_duration=0.0, lunch_after=0, lunch_duration=0.0
    )
    # Each under one jit (run eagerly, their hundreds of small operations compile one by one).
    cycle = eqx.filter_jit(lambda t: recovery_cycle(t, operator, model, STRENGTH, mode="phase",
                                                    mvc="variable")[0])  # fmt: skip
    cyc = cycle(plain)
    out = eqx.filter_jit(rp.outcome_with_lunch)(cyc, 900.3, 8.0, 10.0, 30, 240.0, mode="phase")
    ref = jf.periodic_summary(task, operator, model, STRENGTH)
    np.testing.assert_allclose(out.cem_final, ref.cem_final, rtol=1e-12)
    np.testing.assert_allclose(out.risk_time, ref.risk_time, rtol=1e-12)
    assert np.isfinite(ref.risk_time).any() and (ref.risk_time > 480).any()  # afternoon
    np.testing.assert_allclose(out.margin, ref.least_margin, rtol=1e-12)


def test_traced_inputs_are_refused_with_a_clear_error():
    """A rest design is a search over concrete schedules (a RestDesign of Python numbers),
    not a differentiable component: traced inputs get a TypeError saying so, before any
    work, instead of JAX's concretization error from deep inside the search."""
    import jax

    task = jf.Task(duration=600.0)
    op = jf.winter_operator()
    with pytest.raises(TypeError, match=r"design_rest cannot run under jax\.jit"):
        jax.jit(lambda k: jf.design_rest(task, op, jf.MaRecovery(k, 1.0)).rest_s)(1.2)

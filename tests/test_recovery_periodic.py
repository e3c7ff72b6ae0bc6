"""The MaRecovery fast path (`periodic_summary` with a MaRecovery model) against closed forms
written here, iteration of the affine maps, diffrax (`simulate`/`capacity_at` at tight
tolerance) and finite differences."""

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxfatigue as jf
from jaxfatigue._solve.ode._simulate import point_state
from jaxfatigue._solve.periodic import _recovery_periodic as rp
from jaxfatigue._solve.periodic._periodic import _periodic_summary_jit, recovery_cycle

STRENGTH = jf.ChaffinStrength()
FAST = eqx.filter_jit(jf.periodic_summary)


def test_affine_powers_and_first_crossing_match_iteration():
    rng = np.random.default_rng(0)
    for _ in range(200):
        x0 = rng.uniform(10, 100)
        gamma = rng.choice([rng.uniform(-0.05, 0.3), 0.0])
        delta = rng.uniform(-5, 5)
        theta = rng.uniform(0, 120)
        xs = [x0]
        for _ in range(400):
            xs.append(np.exp(-gamma) * xs[-1] + delta)
        xs = np.array(xs)
        n = np.arange(len(xs), dtype=float)
        np.testing.assert_allclose(rp.power(x0, gamma, delta, n), xs, rtol=1e-10, atol=1e-9)
        below = np.nonzero(xs <= theta)[0]
        first = float(np.ceil(rp.first_below(x0, gamma, delta, theta)))
        if below.size and below[0] < 399:
            assert first == below[0]
        elif not below.size:
            # Monotone sequence: never below within 400 steps means beyond them or never.
            assert first > 399


def _static_reference(task, operator, model, rww):
    """Γcem at the end and the risk times of a static posture (p0 = pf), written here: the
    loads are constant per phase, so each phase is `dC/dt = −(k f + R_w) C + R_w M` (R_w = R
    where the group recovers) with the closed form `C∞ + (C − C∞) e^{−(k f + R_w) t}`."""
    ps_push = point_state(task, operator, STRENGTH, jnp.asarray(0), jnp.asarray(0.5))
    ps_pull = point_state(task, operator, STRENGTH, jnp.asarray(1), jnp.asarray(0.5))
    mvc = np.asarray(ps_push.mvc)  # the same posture throughout
    loads = (np.asarray(ps_push.load), np.asarray(ps_pull.load))
    k = np.array([float(model.k_shoulder), float(model.k_elbow)])[:, None] / 60
    r = np.array([float(model.R_shoulder), float(model.R_elbow)])[:, None] / 60
    t_push, t_pull = float(task.t_push), float(task.t_pull)
    m, rest = task.rest_every, float(task.rest_duration)

    def phase(c, t, working, load):
        rate = np.where(working, k * load / mvc + (r if rww else 0.0), r)
        target = np.where(working, (r if rww else 0.0) * mvc, r * mvc) / rate
        return target + (c - target) * np.exp(-rate * t), rate, target

    c = mvc.copy()
    t, end = 0.0, float(task.duration)
    risk = np.full((2, 2), np.inf)
    least = np.full((2, 2), np.inf)  # C is monotone within a phase: its least at an end
    cycles = 0
    while t < end:
        for kind, dur in ((0, t_push), (1, t_pull)):
            working = np.zeros((2, 2), bool)
            working[:, kind] = True
            step = min(dur, end - t)
            new, rate, target = phase(c, step, working, loads[kind])
            # Risk: C(t) = load while working (C falls monotonically towards `target`).
            lvl = loads[kind]
            with np.errstate(divide="ignore", invalid="ignore"):
                tau = -np.log((lvl - target) / (c - target)) / rate
            hit = working & (c > lvl) & (new <= lvl) & np.isinf(risk)
            risk = np.where(hit, t + tau, risk)
            risk = np.where(working & (c <= lvl) & np.isinf(risk), t, risk)
            least = np.where(working, np.minimum(least, np.minimum(c, new) / lvl - 1.0), least)
            c, t = new, t + step
            if t >= end:
                break
        cycles += 1
        if m and cycles % m == 0 and t < end:
            step = min(rest, end - t)
            c = mvc + (c - mvc) * np.exp(-r * step)
            t += step
    return c, risk, least


@pytest.mark.slow
@pytest.mark.parametrize("rww", [False, True])
def test_static_posture_matches_its_closed_form(operator, rww):
    task = jf.Task(
        p0=(0.45, 0.05), pf=(0.45, 0.05), push_force=100.0, pull_force=75.0, t_push=4.0,
        t_pull=3.0, duration=1234.5, rest_every=6, rest_duration=17.0,
    )  # fmt: skip
    model = jf.MaRecovery(30.0, 24.0, 0.8, 1.3, recover_while_working=rww)
    s = FAST(task, operator, model, STRENGTH, range_of_motion=False)
    cem, risk, least = _static_reference(task, operator, model, rww)
    np.testing.assert_allclose(s.cem_final, cem, rtol=1e-10)
    np.testing.assert_allclose(s.least_margin, least, rtol=1e-10, atol=1e-12)
    assert np.array_equal(np.isfinite(s.risk_time), np.isfinite(risk))
    assert np.isfinite(risk).any()  # the comparison covers actual crossings
    fin = np.isfinite(risk)
    np.testing.assert_allclose(np.asarray(s.risk_time)[fin], risk[fin], rtol=1e-9)


#: Rest schedules (cycles between rests, static), one per assignment mode: each distinct
#: (mode, schedule, recover_while_working) is one compiled program per engine (each ~15 s
#: here), so the random cases take each mode, each schedule and both recovery rules once
#: (3 programs per engine); the rules' closed forms are checked in both ways above.
_SCHEDULES = (0, 2, 5)


def _random_case(rng, i):
    x, z = rng.uniform(0.25, 0.45), rng.uniform(-0.15, 0.2)
    amp = rng.uniform(0.08, 0.2)
    m = _SCHEDULES[i % 3]
    task = jf.Task(
        p0=(x, z),
        pf=(x + amp, z + rng.uniform(-0.05, 0.05)),
        push_force=rng.uniform(5, 40),
        pull_force=rng.uniform(5, 30),
        t_push=rng.uniform(2, 6),
        t_pull=rng.uniform(2, 6),
        duration=300.0 + rng.uniform(0, 60),
        tool_mass=rng.uniform(0, 3),
        rest_every=m,
        rest_duration=rng.uniform(5, 30) if m else 0.0,
    )
    model = jf.MaRecovery(
        rng.uniform(10, 30), rng.uniform(10, 30), rng.uniform(0.5, 3), rng.uniform(0.5, 3),
        recover_while_working=bool(i % 2),
    )  # fmt: skip
    return task, model, ("phase", "torque_direction", "phase_signed")[i % 3]


def _load_at(task, operator, t, mode):
    """Γ_joint at time t (s), located here from the schedule's arithmetic."""
    period, m = float(task.period), task.rest_every
    if m:
        block = m * period + float(task.rest_duration)
        t = t - np.floor(t / block) * block
    t = t - np.floor(t / period) * period
    kind, u = (0, t / float(task.t_push)) if t < float(task.t_push) else (1, None)
    if kind == 1:
        u = (t - float(task.t_push)) / float(task.t_pull)
    ps = point_state(task, operator, STRENGTH, jnp.asarray(kind), jnp.asarray(u), mode=mode)
    return np.asarray(ps.load)


def _compare_with_diffrax(operator, task, model, mode):
    s = FAST(
        task, operator, model, STRENGTH, assignment=jf.Assignment(mode), range_of_motion=False
    )
    sim = jf.simulate(
        task, operator, model, assignment=jf.Assignment(mode), samples_per_phase=129,
        tolerances=jf.Tolerances(1e-12, 1e-12), range_of_motion=False,
    ).summary  # fmt: skip
    np.testing.assert_allclose(s.mvc_initial, sim.mvc_initial, rtol=1e-12)
    np.testing.assert_allclose(s.cem_final, sim.cem_final, rtol=1e-8)
    assert np.array_equal(np.isfinite(s.risk_time), np.isfinite(sim.risk_time))
    risk = np.asarray(s.risk_time)
    fin = np.isfinite(risk)
    # The simulation's risk time interpolates between its samples: close, not exact...
    np.testing.assert_allclose(risk[fin], np.asarray(sim.risk_time)[fin], rtol=1e-4)
    # ... so the crossing itself is checked with diffrax's capacity at the fast path's time.
    for j, g in zip(*np.nonzero(fin), strict=True):
        cap = jf.capacity_at(
            task, operator, model, jnp.array([risk[j, g]]), assignment=jf.Assignment(mode),
            tolerances=jf.Tolerances(1e-12, 1e-12), range_of_motion=False,
        )[0]  # fmt: skip
        load = _load_at(task, operator, risk[j, g], mode)
        # (Γcem/Γ_joint changes by ~1e-4 per ms here: 1e-7 is well under a microsecond.)
        assert abs(float(cap[j, g]) / load[j, g] - 1.0) < 1e-7
    return int(fin.sum())


@pytest.mark.slow
def test_random_layouts_and_schedules_equal_diffrax(operator):
    # Seed 9: two of the three cases reach the risk (with and without rests, two modes), so
    # the crossings are compared too (seed 0's six cases had crossings in two).
    rng = np.random.default_rng(9)
    reached = 0
    for i in range(3):  # each mode, each schedule, both recover_while_working
        task, model, mode = _random_case(rng, i)
        reached += _compare_with_diffrax(operator, task, model, mode)
    assert reached >= 3


@pytest.mark.slow
def test_vmap_equals_loop_and_no_recompilation(operator):
    rng = np.random.default_rng(3)
    cases = []
    for _ in range(4):  # one schedule (static), random layouts, rests and rates
        task, model, _ = _random_case(rng, 0)
        cases.append((dataclasses.replace(task, rest_every=3, rest_duration=12.0), model))
    tasks = jax.tree_util.tree_map(lambda *x: jnp.stack(x), *[c[0] for c in cases])
    models = jax.tree_util.tree_map(lambda *x: jnp.stack(x), *[c[1] for c in cases])
    batched = jax.vmap(lambda t, m: jf.periodic_summary(t, operator, m, STRENGTH))(tasks, models)
    for i, (task, model) in enumerate(cases):
        one = jf.periodic_summary(task, operator, model, STRENGTH, range_of_motion=False)
        np.testing.assert_allclose(batched.cem_final[i], one.cem_final, rtol=1e-12)
        np.testing.assert_allclose(batched.risk_time[i], one.risk_time, rtol=1e-12)
    before = _periodic_summary_jit._cached._cache_size()
    task, model = cases[1]
    jf.periodic_summary(task, operator, model, STRENGTH, range_of_motion=False)
    model2 = jf.MaRecovery(3.0, 4.0, 0.7, 0.9)
    jf.periodic_summary(task, operator, model2, STRENGTH, range_of_motion=False)
    assert _periodic_summary_jit._cached._cache_size() == before


@pytest.mark.slow
def test_gradients_match_central_differences(operator):
    task = jf.Task(push_force=60.0, duration=900.0, rest_every=10, rest_duration=30.0)
    model = jf.MaRecovery(15.0, 6.0, 1.0, 1.5)

    def f(x):
        t = eqx.tree_at(lambda t: (t.p0, t.push_force, t.rest_duration), task,
                        (jnp.stack([x[0], 0.1]), x[1], x[2]))  # fmt: skip
        m = eqx.tree_at(lambda m: (m.k_shoulder, m.R_elbow), model, (x[3], x[4]))
        s = jf.periodic_summary(t, operator, m, STRENGTH)
        return jnp.stack([jnp.sum(s.cem_final), s.risk_time[0, 0]])

    x = jnp.array([0.4, 60.0, 30.0, 15.0, 1.5])
    fx = f(x)
    assert np.isfinite(fx).all()  # a finite risk time, so its gradient is not zero by definition
    jac = jax.jit(jax.jacfwd(f))(x)
    h = np.array([1e-5, 1e-4, 1e-4, 1e-5, 1e-5])
    fd = np.stack([(f(x.at[i].add(h[i])) - f(x.at[i].add(-h[i]))) / (2 * h[i]) for i in range(5)])
    np.testing.assert_allclose(jac, fd.T, rtol=2e-5, atol=1e-7)
    assert np.all(np.abs(np.asarray(jac)[1, [0, 1, 3]]) > 0)


@pytest.mark.slow
def test_sweep_uses_the_fast_path_for_ma_recovery():
    axes = {"push_force": [20.0, 70.0]}
    fixed = {"minutes": 30, "k_shoulder": 2.0, "k_elbow": 2.0, "rest": "20s every 5 cycles"}
    res = jf.sweep(axes, fixed=fixed, model="ma-recovery")
    assert res.method == "periodic"
    op = jf.winter_operator()
    for i, force in enumerate(axes["push_force"]):
        task = jf.Task(push_force=force, duration=1800.0, rest_every=5, rest_duration=20.0)
        model = jf.MaRecovery(2.0, 2.0)
        s = jf.periodic_summary(task, op, model, STRENGTH, range_of_motion=False)
        np.testing.assert_allclose(res.cem_final[i], s.cem_final, rtol=1e-12)
        np.testing.assert_allclose(res.risk_time[i], s.risk_time, rtol=1e-12)


@pytest.mark.slow  # 22 s: the default suite's budget
def test_static_schedule_equals_the_traced_one(operator):
    """A schedule known when tracing (the layout search, `simulate`'s exact derivatives)
    compiles only its own closed forms; one traced (`periodic_summary`, the sweep, the rest
    search) selects between them: the same outcome."""
    task = jf.Task(push_force=60.0, duration=1000.0)
    model = jf.MaRecovery(15.0, 6.0, 1.0, 1.5)
    cyc, _, _ = recovery_cycle(task, operator, model, STRENGTH, mode="phase", mvc="variable")
    traced = jax.jit(lambda e, r: rp.outcome(cyc, task.duration, e, r, mode="phase"))
    static = {
        every: jax.jit(lambda r, e=every: rp.outcome(cyc, task.duration, e, r, mode="phase"))
        for every in (0.0, 7.0)
    }
    for every, rest in ((0.0, 0.0), (7.0, 3.0), (7.0, 0.0)):
        fixed = static[every](jnp.asarray(rest))
        dynamic = traced(jnp.asarray(every), jnp.asarray(rest))
        assert np.isfinite(np.asarray(fixed.risk_time)).any()  # a risk inside the shift
        for field in ("cem_final", "risk_time", "risk_cycles", "margin", "rest_time"):
            np.testing.assert_allclose(
                getattr(fixed, field), getattr(dynamic, field), rtol=1e-12, err_msg=field
            )


@pytest.mark.slow
def test_least_margin_between_the_nodes_matches_a_dense_ode(operator):
    # With recovery as without (test_periodic): the margin dips between the nodes here,
    # read at the nodes only 2.734091 (3e-4 high, the size of the miss that left a rest
    # design's bound 0.34 % short); located on the pieces' interpolants it is the dense
    # ODE's to its sampling, and never above it.
    kw = dict(p0=[0.3061, -0.0044], pf=[0.4215, 0.1064], push_force=44.86, pull_force=34.77)
    task, model = jf.Task(duration=300.0, **kw), jf.MaRecovery(1.0, 1.0, 0.3, 0.3)
    fast = FAST(task, operator, model, STRENGTH).least_margin
    ode = jf.simulate(
        task,
        operator,
        model,
        strength=STRENGTH,
        samples_per_phase=257,
        tolerances=jf.Tolerances(1e-12, 1e-12),
    ).summary.least_margin
    np.testing.assert_allclose(fast, ode, rtol=0, atol=2e-6)
    assert np.all(np.asarray(fast) <= np.asarray(ode) + 1e-9)

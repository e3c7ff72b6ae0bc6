"""The exact periodic fast path against diffrax (`simulate` at tight tolerance), its own
quadrature refined, finite differences, and short shifts."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.test_util import check_grads

import jaxfatigue as jf
from jaxfatigue._solve.periodic._periodic import _periodic_summary_jit

STRENGTH = jf.ChaffinStrength()
FAST = eqx.filter_jit(jf.periodic_summary)


def _random_cases(seed, n):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        x, z = rng.uniform(0.25, 0.45), rng.uniform(-0.15, 0.2)
        amp = rng.uniform(0.08, 0.2)
        task = jf.Task(
            p0=(x, z),
            pf=(x + amp, z + rng.uniform(-0.05, 0.05)),
            push_force=rng.uniform(5, 40),
            pull_force=rng.uniform(5, 30),
            t_push=rng.uniform(2, 6),
            t_pull=rng.uniform(2, 6),
            duration=300.0 + rng.uniform(0, 60),
            tool_mass=rng.uniform(0, 3),
        )
        model = jf.Ma2009(rng.uniform(2, 6), rng.uniform(2, 6))  # risk reached within 6 min
        out.append((task, model))
    return out


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["phase", "torque_direction"])
def test_fast_path_equals_diffrax_on_random_cases(operator, mode):
    """Γcem at the end, the risk times and Γcem(0) agree with diffrax to 1e-6 relative."""
    fast = jax.jit(
        lambda t, m: jf.periodic_summary(t, operator, m, STRENGTH, assignment=jf.Assignment(mode))
    )
    reached = 0
    for task, model in _random_cases(1, 3):
        ps = fast(task, model)
        sim = jf.simulate(
            task,
            operator,
            model,
            assignment=jf.Assignment(mode),
            samples_per_phase=257,
            max_phases=150,
            tolerances=jf.Tolerances(1e-12, 1e-12),
        ).summary
        np.testing.assert_allclose(ps.mvc_initial, sim.mvc_initial, rtol=1e-12)
        np.testing.assert_allclose(ps.cem_final, sim.cem_final, rtol=1e-6)
        assert np.array_equal(np.isfinite(ps.risk_time), np.isfinite(sim.risk_time))
        finite = np.isfinite(sim.risk_time)
        reached += finite.sum()
        np.testing.assert_allclose(ps.risk_time[finite], sim.risk_time[finite], rtol=1e-6)
        # Peaks are sampled (66 vs 257 points per phase): second-order close.
        np.testing.assert_allclose(ps.torque_peak, sim.torque_peak, rtol=1e-3, atol=1e-9)
        # So is the least margin (≈ 45 Gauss–Lobatto nodes vs 257 uniform samples).
        np.testing.assert_allclose(ps.least_margin, sim.least_margin, rtol=0, atol=1e-3)
        np.testing.assert_allclose(ps.elbow_displacement, sim.elbow_displacement, rtol=1e-12)
        np.testing.assert_allclose(ps.peak_load, sim.peak_load, rtol=1e-3, atol=1e-9)
        assert ps.result == jf.RESULTS.successful
    assert reached >= 3  # the comparison covered actual crossings


@pytest.mark.slow
def test_fast_path_with_rests_and_a_partial_last_cycle(operator):
    task = jf.Task(duration=437.3, rest_duration=20.0, rest_every=4, t_push=4.0, t_pull=3.0)
    model = jf.Ma2009(4.0, 5.0)
    ps = FAST(task, operator, model, STRENGTH)
    sim = jf.simulate(
        task, operator, model, samples_per_phase=257, tolerances=jf.Tolerances(1e-12, 1e-12)
    )
    np.testing.assert_allclose(ps.cem_final, sim.summary.cem_final, rtol=1e-6)
    finite = np.isfinite(sim.summary.risk_time)
    assert finite.any()
    np.testing.assert_allclose(ps.risk_time[finite], sim.summary.risk_time[finite], rtol=1e-6)
    np.testing.assert_allclose(ps.least_margin, sim.summary.least_margin, rtol=0, atol=1e-3)


@pytest.mark.slow
def test_shift_shorter_than_one_cycle(operator):
    task = jf.Task(duration=7.5)  # push, then half the pull
    ps = FAST(task, operator, jf.Ma2009(), STRENGTH)
    sim = jf.simulate(
        task, operator, samples_per_phase=257, tolerances=jf.Tolerances(1e-12, 1e-12)
    )
    np.testing.assert_allclose(ps.cem_final, sim.summary.cem_final, rtol=1e-9)


@pytest.mark.slow
def test_quadrature_converged_at_defaults(operator):
    """The default rule (4 pieces + torque zeros, 6 Gauss–Lobatto nodes) against 64 pieces ×
    16 nodes: the per-cycle integrals agree to 1e-8 relative on random layouts and both
    modes."""

    def integrals(x, z, a, pieces, nodes, mode):
        task = jf.Task(p0=jnp.stack([x, z]), pf=jnp.stack([x + a, z]))
        kw = {} if pieces is None else {"pieces": pieces, "nodes": nodes}
        s = jf.periodic_summary(
            task, operator, jf.Ma2009(), STRENGTH, assignment=jf.Assignment(mode), **kw
        )
        return s.cycle_integral

    rng = np.random.default_rng(3)
    x, z, a = rng.uniform(0.2, 0.45, 80), rng.uniform(-0.3, 0.3, 80), rng.uniform(0.05, 0.2, 80)
    for mode in ("phase", "torque_direction"):
        coarse = jax.jit(jax.vmap(lambda *v, m=mode: integrals(*v, None, None, m)))(x, z, a)
        fine = jax.jit(jax.vmap(lambda *v, m=mode: integrals(*v, 64, 16, m)))(x, z, a)
        pos = fine > 0
        err = np.max(np.abs(coarse[pos] / fine[pos] - 1))
        assert err < 1e-8


@pytest.mark.slow  # compile-heavy: with the slow set (default suite < 5 min)
def test_vmap_equals_loop(operator):
    cases = _random_cases(5, 3)
    tasks = jax.tree_util.tree_map(lambda *v: jnp.stack(v), *[t for t, _ in cases])
    models = jax.tree_util.tree_map(lambda *v: jnp.stack(v), *[m for _, m in cases])
    f = jax.jit(jax.vmap(lambda t, m: jf.periodic_summary(t, operator, m, STRENGTH)))
    batched = f(tasks, models)
    for i, (t, m) in enumerate(cases):
        one = FAST(t, operator, m, STRENGTH)
        np.testing.assert_allclose(batched.cem_final[i], one.cem_final, rtol=1e-12)
        np.testing.assert_allclose(batched.risk_time[i], one.risk_time, rtol=1e-12)


@pytest.mark.slow
def test_gradients_match_finite_differences(operator):
    """Γcem at the end and the objective of `optimize_layout` (risk cycles) are
    differentiable in the layout; checked against central differences."""

    def f(p):
        task = jf.Task(p0=p, pf=p + jnp.array([0.2, 0.0]))
        s = jf.periodic_summary(task, operator, jf.Ma2009(1.2, 0.7), STRENGTH)
        return jnp.min(s.risk_cycles) + jnp.sum(s.cem_final)

    check_grads(
        jax.jit(f), (jnp.array([0.38, 0.05]),), order=1, modes=["rev"], eps=1e-6, rtol=1e-5
    )


class _Linear(jf.AbstractFatigueModel):
    """A model of the library's interface that no fast path knows."""

    def initial_state(self, mvc0):
        return mvc0

    def vector_field(self, state, load, mvc, active):
        return -state * 0.0

    def capacity(self, state, mvc):
        return state


def test_needs_a_model_with_a_fast_path(operator):
    with pytest.raises(
        TypeError, match=r"Ma2009, MaRecovery or ThreeCompartment model, got _Linear"
    ):
        jf.periodic_summary(jf.Task(), operator, _Linear(), STRENGTH)
    with pytest.raises(ValueError, match=r"r_rule='recovering'.*use method='ode'"):
        jf.periodic_summary(
            jf.Task(), operator, jf.ThreeCompartment(r_rule="recovering"), STRENGTH
        )


def test_closed_form_dynamics_equals_lagrangian(operator):
    rng = np.random.default_rng(0)
    for _ in range(5):
        q, qd, qdd, force = rng.normal(size=(4, 2))
        a = jf.body.inverse_dynamics(q, qd, qdd, operator.arm, tool_mass=1.5, hand_force=force)
        b = jf.body.closed_form_dynamics(q, qd, qdd, operator.arm, tool_mass=1.5, hand_force=force)
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"pieces": 0}, "pieces must be an int >= 1, got 0"),
        ({"nodes": 2}, "nodes must be an int >= 3, got 2"),
        ({"max_roots": -1}, "max_roots must be an int >= 0, got -1"),
        ({"nodes": 4.0}, "nodes must be an int >= 3, got 4.0"),
    ],
)
def test_bad_quadrature_options(operator, kw, match):
    with pytest.raises(ValueError, match=match):
        jf.periodic_summary(jf.Task(), operator, jf.Ma2009(), STRENGTH, **kw)


@pytest.mark.parametrize(
    "task, kw, match",
    [
        (jf.Task(p0=(0.9, 0.1)), {}, r"p0 \[0.9, 0.1\] m is out of reach"),
        (jf.Task(pf=(0.9, 0.1)), {}, r"pf \[0.9, 0.1\] m is out of reach"),
        (
            jf.Task(p0=(0.1, 0.0), pf=(-0.1, 0.0)),
            {},
            r"passes 0.0000 m from the shoulder, inside the arm's unreachable inner disc",
        ),
    ],
)
def test_public_fast_path_checks_its_inputs(operator, task, kw, match):
    with pytest.raises(ValueError, match=match):
        jf.periodic_summary(task, operator, jf.Ma2009(), STRENGTH, **kw)


def test_checks_are_compiled_in_under_jit(operator):
    far = jnp.array([0.9, 0.1])
    f = jax.jit(lambda p: jf.periodic_summary(jf.Task(p0=p), operator, jf.Ma2009(), STRENGTH))
    with pytest.raises(Exception, match="p0 is out of the arm's reach"):
        jax.block_until_ready(f(far).cem_final)


def _static_least_margin(task, operator, model):
    """The least Γcem/Γ_joint − 1 of a static posture (p0 = pf) under Ma2009, written here:
    each group's load L and Γ_MVC M are constant, so Γcem = M exp(−k (L/M) T_w) falls only
    while the group works, and its least margin is at the end of its last working stretch:
    `M exp(−k L T_w / M) / L − 1`, with `T_w` its working time within the shift."""
    from jaxfatigue._solve.ode._simulate import point_state

    ps = [point_state(task, operator, STRENGTH, jnp.asarray(k), jnp.asarray(0.5)) for k in (0, 1)]
    mvc = np.asarray(ps[0].mvc)
    k = np.array([float(model.k_shoulder), float(model.k_elbow)])[:, None] / 60.0
    t_push, t_pull, end = float(task.t_push), float(task.t_pull), float(task.duration)
    m, rest = task.rest_every, float(task.rest_duration)
    worked = np.zeros(2)  # push, pull groups' working time
    t, cycles = 0.0, 0
    while t < end:
        for g, dur in ((0, t_push), (1, t_pull)):
            step = min(dur, end - t)
            worked[g] += max(step, 0.0)
            t += dur
        cycles += 1
        if m and cycles % m == 0:
            t += rest
    least = np.empty((2, 2))
    for g in (0, 1):
        load = np.asarray(ps[g].load)[:, g]
        f = load / mvc[:, g]
        least[:, g] = mvc[:, g] * np.exp(-k[:, 0] * f * worked[g]) / load - 1.0
    return least


@pytest.mark.parametrize(
    "duration, every, rest",
    [
        pytest.param(1234.5, 0, 0.0, marks=pytest.mark.slow),  # (default suite < 3 min)
        (1236.0, 6, 17.0),
        pytest.param(2.5, 0, 0.0, marks=pytest.mark.slow),
    ],
)
def test_least_margin_of_a_static_posture_matches_its_closed_form(operator, duration, every, rest):
    """A shift ending inside a push, inside a pull, and within the first push (the pull
    group then never works: `inf`)."""
    task = jf.Task(
        p0=(0.45, 0.05), pf=(0.45, 0.05), push_force=60.0, pull_force=45.0, t_push=4.0,
        t_pull=3.0, duration=duration, rest_every=every, rest_duration=rest,
    )  # fmt: skip
    model = jf.Ma2009(1.3, 0.9)
    s = FAST(task, operator, model, STRENGTH, range_of_motion=False)
    want = _static_least_margin(task, operator, model)
    if duration < 4.0:
        want[:, 1] = np.inf
    np.testing.assert_allclose(s.least_margin, want, rtol=1e-11)
    assert np.all(np.asarray(s.least_margin)[:, 0] < np.asarray(s.cem_final)[:, 0] / 1e-9)


# --- a lunch break ---------------------------------------------------------------------------

_LIGHT = {"p0": (0.3, 0.1), "pf": (0.4, 0.1), "push_force": 10.0, "pull_force": 5.0}


@pytest.mark.parametrize(
    ("rest", "replaced"),
    [
        ({}, 0.0),
        # ≈ 20 s more: with the slow set (default suite < 5 min)
        pytest.param({"rest_every": 100, "rest_duration": 120.0}, 120.0, marks=pytest.mark.slow),
    ],
)
def test_ma2009_lunch_only_pauses_the_shift(operator, rest, replaced):
    """Ma2009 does not recover, and a lunch at the end of a cycle (or of a block, where it
    takes the rest's place) is followed by the same cycles: the shift with a lunch of L s is
    the lunch-free shift L − (the replaced rest) s shorter, its risk times after the lunch
    shifted by that much. Both numbers come from lunch-free shifts of the fast path."""
    lunch, duration = 1800.0, 5 * 3600.0
    shift = lunch - replaced
    plain = jf.Task(duration=duration - shift, **_LIGHT, **rest)
    without = jf.periodic_summary(plain, operator, jf.Ma2009(), STRENGTH)
    assert np.isfinite(without.risk_time[0]).all()
    for after in (600, 300):  # the second reuses the first's program: the count is traced
        task = jf.Task(
            duration=duration, lunch_after=after, lunch_duration=lunch, **_LIGHT, **rest
        )
        compiled = _periodic_summary_jit._cached._cache_size()
        with_lunch = jf.periodic_summary(task, operator, jf.Ma2009(), STRENGTH)
        assert after == 600 or _periodic_summary_jit._cached._cache_size() == compiled
        for field in ("cem_final", "least_margin", "peak_load", "torque_peak", "mvc_initial"):
            np.testing.assert_allclose(
                getattr(with_lunch, field), getattr(without, field), rtol=1e-12, err_msg=field
            )
        start = float(task.lunch_start)
        assert start == after * 10.0 + (replaced and (after // 100 - 1) * 120.0)
        late = without.risk_time >= start
        assert late[0].all()  # the shoulder's risks come after the lunch
        expected = np.where(late, without.risk_time + shift, without.risk_time)
        np.testing.assert_allclose(with_lunch.risk_time, expected, rtol=1e-12)
        np.testing.assert_allclose(
            with_lunch.risk_cycles, without.risk_cycles, rtol=1e-12
        )  # the same cycles of work


@pytest.mark.slow
@pytest.mark.parametrize(
    ("model", "rest"),
    [
        (jf.Ma2009(1.5, 2.0), {"rest_every": 8, "rest_duration": 20.0}),  # lunch mid-block
        (jf.MaRecovery(k_shoulder=3.0, k_elbow=4.0), {}),
        # the lunch mid-block, and in a rest's place (after 30 cycles)
        (jf.MaRecovery(k_shoulder=3.5, k_elbow=4.5), {"rest_every": 8, "rest_duration": 10.0}),
        (jf.MaRecovery(k_shoulder=3.5, k_elbow=4.5), {"rest_every": 10, "rest_duration": 10.0}),
    ],
)
def test_lunch_matches_diffrax(operator, model, rest):
    """The fast path's morning + lunch + afternoon against diffrax through the lunch (the
    ODE engine sees the lunch as one more rest phase of its clock)."""
    task = jf.Task(
        t_push=4.0, t_pull=3.0, duration=900.3, lunch_after=30, lunch_duration=240.0, **rest
    )
    ps = FAST(task, operator, model, STRENGTH)
    sim = jf.simulate(
        task, operator, model, samples_per_phase=257, tolerances=jf.Tolerances(1e-12, 1e-12)
    ).summary
    np.testing.assert_allclose(ps.cem_final, sim.cem_final, rtol=1e-7)
    finite = np.isfinite(sim.risk_time)
    assert np.array_equal(np.isfinite(ps.risk_time), finite)
    after = sim.risk_time[finite] > float(task.lunch_start) + 240.0
    assert after.any()  # a crossing in the afternoon
    np.testing.assert_allclose(ps.risk_time[finite], sim.risk_time[finite], rtol=1e-6)
    np.testing.assert_allclose(ps.least_margin, sim.least_margin, rtol=0, atol=1e-3)
    np.testing.assert_allclose(ps.torque_peak, sim.torque_peak, rtol=1e-3, atol=1e-9)


def test_lunch_refused_where_not_built(operator):
    task = jf.Task(duration=3600.0, lunch_after=100, lunch_duration=600.0)
    with pytest.raises(ValueError, match="takes no lunch break"):
        jf.periodic_summary(task, operator, jf.ThreeCompartment(), STRENGTH)
    with pytest.raises(ValueError, match="method='piecewise' takes no lunch break"):
        jf.simulate(task, operator, jf.ThreeCompartment(), method="piecewise")
    with pytest.raises(ValueError, match="three-compartment model takes no lunch break"):
        jf.design_rest(task, operator, jf.ThreeCompartment())
    lunch = {"lunch": "10min after 10min", "minutes": 60.0}
    with pytest.raises(ValueError, match="method='piecewise' takes no lunch break"):
        jf.sweep({"p0_x": [0.4]}, fixed=lunch, model="3cc", method="piecewise")
    with pytest.raises(ValueError, match=r"method='piecewise' needs .* without a lunch break"):
        jf.population_risk(task, jf.Population(), jf.ThreeCompartment(), method="piecewise")
    with pytest.raises(ValueError, match="give the lunch as 'lunch'"):
        jf.sweep({"p0_x": [0.4]}, fixed={"lunch_after": 10})


@pytest.mark.slow
def test_lunch_gradients_match_finite_differences(operator):
    """Reverse mode through the morning, the lunch's recovery and the afternoon (MaRecovery,
    risk reached after the lunch) against central differences."""
    task = jf.Task(t_push=4.0, t_pull=3.0, duration=900.3, lunch_after=30, lunch_duration=240.0)
    model = jf.MaRecovery(k_shoulder=3.0, k_elbow=4.0)

    def risk(x):
        t = eqx.tree_at(lambda t: (t.push_force, t.lunch_duration), task, (x[0], x[1]))
        m = eqx.tree_at(lambda m: m.R_shoulder, model, x[2])
        s = jf.periodic_summary(t, operator, m, STRENGTH)
        return s.risk_time[0, 0] + s.cem_final[0, 0]

    x = jnp.array([20.0, 240.0, float(model.R_shoulder)])
    assert float(risk(x)) > float(task.lunch_start) + 240.0
    check_grads(risk, (x,), order=1, modes=("rev",), eps=1e-4, atol=1e-5, rtol=1e-5)


@pytest.mark.slow
def test_omitted_inputs_are_simulates_defaults():
    """`periodic_summary()` takes `simulate`'s defaults: the paper's task, Winter's operator,
    `Ma2009()`, and Chaffin's strength of the operator's sex (a female operator's own)."""
    female = jf.winter_operator(1.65, 60.0, sex="female")
    for operator in (None, female):
        op = jf.winter_operator() if operator is None else operator
        explicit = jf.periodic_summary(jf.Task(), op, jf.Ma2009(), jf.ChaffinStrength(op.sex))
        implicit = jf.periodic_summary(None, operator)
        leaves = jax.tree_util.tree_leaves
        for a, b in zip(leaves(implicit), leaves(explicit), strict=True):
            np.testing.assert_array_equal(a, b)
    male = jf.periodic_summary(None, female, None, jf.ChaffinStrength("male"))
    assert not np.array_equal(male.cem_final, implicit.cem_final)


def test_a_shift_ending_on_a_cycle_boundary_has_no_phantom_push(operator):
    # The shift ends exactly where cycle 100 would begin: that push never happens, so the
    # least margin is the limit of shifts that end just before it. (It once paired the
    # end-of-shift capacity with the push's start: 0.0112 against 0.0267 here.)
    kw = dict(p0=[0.3592, -0.0921], pf=[0.2215, -0.2371], push_force=49.73, pull_force=55.2)
    period = float(jf.Task(**kw).period)
    model = jf.Ma2009(1.0, 1.0)
    on = FAST(jf.Task(duration=100 * period, **kw), operator, model, STRENGTH)
    before = FAST(jf.Task(duration=100 * period * (1 - 1e-12), **kw), operator, model, STRENGTH)
    np.testing.assert_allclose(on.least_margin, before.least_margin, rtol=0, atol=1e-9)
    np.testing.assert_allclose(on.peak_load, before.peak_load, rtol=0, atol=1e-12)


@pytest.mark.slow
def test_least_margin_between_the_nodes_matches_a_dense_ode(operator):
    # The margin dips between the quadrature's nodes here: read at the nodes only, the
    # shoulder pull's least margin was 2.311771 (3e-4 high). Located on each piece's
    # interpolant it is the dense ODE's to its sampling, and never above it.
    kw = dict(p0=[0.3061, -0.0044], pf=[0.4215, 0.1064], push_force=44.86, pull_force=34.77)
    task, model = jf.Task(duration=300.0, **kw), jf.Ma2009(1.0, 1.0)
    fast = FAST(task, operator, model, STRENGTH).least_margin
    ode = jf.simulate(task, operator, model, strength=STRENGTH, samples_per_phase=257,
                      tolerances=jf.Tolerances(1e-12, 1e-12)).summary.least_margin  # fmt: skip
    np.testing.assert_allclose(fast, ode, rtol=0, atol=2e-6)
    assert np.all(np.asarray(fast) <= np.asarray(ode) + 1e-9)

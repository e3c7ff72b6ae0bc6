import jax
import jax.numpy as jnp
import numpy as np
import pytest
import reference as ref
from jax.test_util import check_grads

import jaxfatigue as jf
import jaxfatigue._solve.ode._simulate as simulate_module

SHORT = jf.Task(duration=20.0)


@pytest.mark.parametrize("which, want", [("20cm", (0.07, 0.10)), ("10cm", (0.03, 0.03))])
def test_paper_elbow_displacements_within_1cm(which, want):
    # Sakka et al. 2015 §4.1: 0.4→0.6 m moves the elbow ~7 cm forward and ~10 cm up;
    # 0.3→0.4 m about 3 cm and 3 cm.
    task = jf.paper_task(which)
    sim = jf.simulate(jf.Task(p0=task.p0, pf=task.pf, duration=10.0), samples_per_phase=5)
    np.testing.assert_allclose(sim.summary.elbow_displacement, want, atol=0.01)


@pytest.mark.slow
def test_summary_is_consistent_with_the_series():
    sim = jf.simulate(SHORT, model=jf.Ma2009(3.0, 3.0), samples_per_phase=5)
    s = sim.summary
    np.testing.assert_allclose(s.mvc_initial, sim.cem[0])
    np.testing.assert_allclose(s.cem_final, sim.cem[-1])
    assert float(sim.t[-1]) == 20.0
    push = np.asarray(sim.phase) == 0
    np.testing.assert_allclose(s.torque_peak[:, 0], np.max(np.asarray(sim.load)[push, :, 0], 0))
    # Γcem(0) is Chaffin at P0 for push groups and at Pf for pull groups.
    q0, qf = (
        jf.body.inverse_kinematics(p, jf.winter_operator().arm) for p in (SHORT.p0, SHORT.pf)
    )
    np.testing.assert_allclose(s.mvc_initial[:, 0], jf.ChaffinStrength()(q0)[:, 0])
    np.testing.assert_allclose(s.mvc_initial[:, 1], jf.ChaffinStrength()(qf)[:, 1])


@pytest.mark.slow
def test_constant_mvc_fatigues_more():
    # (5 samples per phase, as the other 20-s tasks here: one compiled program for all)
    var = jf.simulate(SHORT, samples_per_phase=5)
    const = jf.simulate(SHORT, assignment=jf.Assignment(mvc="constant"), samples_per_phase=5)
    mvc = np.asarray(const.mvc)
    np.testing.assert_allclose(mvc, np.broadcast_to(mvc[:1], mvc.shape))  # constant in time
    np.testing.assert_allclose(mvc[0, :, 0], mvc[0, :, 1])  # both groups of a joint
    assert np.all(mvc[0][:, :, None] <= np.asarray(var.mvc).transpose(1, 2, 0) + 1e-9)
    assert np.all(const.remaining[-1] <= var.remaining[-1])


def final_capacity(k_shoulder, p0x, push_force):
    task = jf.Task(p0=jnp.stack([p0x, 0.1]), push_force=push_force, duration=20.0)
    sim = jf.simulate(task, model=jf.Ma2009(k_shoulder, 3.0), samples_per_phase=5)
    # Shoulder push and elbow pull: their loads keep one sign, so the integrand is smooth in the
    # parameters (|Γ| of the elbow push group has a kink where its torque crosses zero, which
    # makes finite differences of an adaptive solve noisy, not the gradient wrong).
    return sim.summary.cem_final[0, 0] + sim.summary.cem_final[1, 1]


@pytest.mark.slow
def test_check_grads_final_capacity():
    check_grads(
        final_capacity, (2.0, 0.4, 20.0), order=1, modes=["rev"], eps=1e-4, atol=1e-6, rtol=1e-6
    )


@pytest.mark.slow
def test_gradient_wrt_k_matches_closed_form_at_static_posture():
    task = jf.Task(p0=(0.4, 0.1), pf=(0.4, 0.1), duration=20.0)

    def cem_push_shoulder(k):
        return jf.simulate(task, model=jf.Ma2009(k, 1.0), samples_per_phase=5).summary.cem_final[
            0, 0
        ]

    sim = jf.simulate(task, model=jf.Ma2009(2.0, 1.0), samples_per_phase=5)
    f = sim.load[0, 0, 0] / sim.mvc[0, 0, 0]
    # Γcem = Γ_MVC exp(−k f t/60), t = 10 s of pushing → dΓ/dk = −f t/60 Γcem.
    np.testing.assert_allclose(
        jax.grad(cem_push_shoulder)(2.0), -f * 10.0 / 60 * sim.summary.cem_final[0, 0], rtol=1e-8
    )


@pytest.mark.slow
def test_traced_durations_need_and_accept_max_phases():
    def f(t_push, max_phases):
        return jf.simulate(
            jf.Task(t_push=t_push, duration=20.0),
            max_phases=max_phases,
            samples_per_phase=5,
            # tight, so that the finite difference is not solver noise
            tolerances=jf.Tolerances(rtol=1e-12, atol=1e-12),
        ).summary.cem_final[0, 0]

    with pytest.raises(ValueError, match="pass max_phases="):
        jax.grad(f)(5.0, None)
    # At t_push = 4.3 s the 20 s of work end inside the third push phase (no kink nearby).
    g = jax.grad(f)(4.3, 6)
    h = 1e-3
    fd = (f(4.3 + h, 6) - f(4.3 - h, 6)) / (2 * h)
    np.testing.assert_allclose(g, fd, rtol=1e-5)
    np.testing.assert_allclose(f(4.3, 6), f(4.3, None), rtol=1e-9)


@pytest.mark.slow
def test_vmap_equals_loop():
    ks = jnp.array([0.5, 1.0, 2.0])
    p0x = jnp.array([0.38, 0.4, 0.42])

    def one(k, x):
        task = jf.Task(p0=jnp.stack([x, 0.1]), duration=20.0)
        return jf.simulate(task, model=jf.Ma2009(k, k), samples_per_phase=5).summary

    batched = jax.vmap(one)(ks, p0x)
    for i in range(3):
        single = one(ks[i], p0x[i])
        for name in ("cem_final", "torque_peak", "mvc_initial", "elbow_displacement"):
            # Batched and single solves may place an adaptive step a rounding error apart
            # (near the elbow-push kink |τ_e| this moves Γcem by ~1e-9): agreement to the
            # solver's accuracy, not to the last bit. A batching bug would differ at O(1).
            np.testing.assert_allclose(getattr(batched, name)[i], getattr(single, name), rtol=1e-7)


def test_no_recompilation_on_second_call(monkeypatch):
    traces = []
    original = simulate_module.point_state
    monkeypatch.setattr(
        simulate_module, "point_state", lambda *a, **k: traces.append(1) or original(*a, **k)
    )
    jf.simulate(SHORT, model=jf.Ma2009(1.0, 1.0), samples_per_phase=7)
    first = len(traces)
    assert first > 0
    jf.simulate(
        jf.Task(p0=(0.41, 0.1), push_force=25.0, duration=20.0),
        model=jf.Ma2009(2.0, 1.5),
        samples_per_phase=7,
    )
    assert len(traces) == first


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(task=jf.Task(p0=(1.5, 0.1))), r"p0 \[1.5, 0.1\] m is out of reach"),
        (dict(task=jf.Task(pf=(0.0, 0.9))), r"pf \[0.0, 0.9\] m is out of reach"),
        (dict(samples_per_phase=1), "samples_per_phase must be an int >= 2"),
    ],
)
def test_bad_inputs_raise_before_work(kwargs, match):
    with pytest.raises(ValueError, match=match):
        jf.simulate(**kwargs)


@pytest.mark.slow
def test_unreachable_under_jit_raises():
    """Under `jit` the compiled reach check names the culprit (p0, pf, or the path through
    the inner disc), not a later posture check the same input trips: the solve waits for it."""
    f = jax.jit(
        lambda p0, pf: (
            jf.simulate(
                jf.Task(p0=p0, pf=pf, duration=20.0), max_phases=4, samples_per_phase=5
            ).summary.cem_final
        )
    )
    for p0, pf, match in [
        ((1.5, 0.1), (0.6, 0.1), "p0 is out of the arm's reach"),
        ((0.4, 0.1), (0.4, 1.5), "pf is out of the arm's reach"),
        ((-0.3, 0.02), (0.3, 0.02), "passes through the arm's unreachable inner disc"),
    ]:
        with pytest.raises(Exception, match=match):
            jax.block_until_ready(f(jnp.asarray(p0), jnp.asarray(pf)))


def _static_ratios(force_push=20.0, force_pull=10.0):
    """Independent torques and Chaffin capacities at the fixed posture (0.4, 0.1)."""
    a = ref.winter()
    q = ref.ik_newton(np.array([0.4, 0.1]), a)
    mvc = ref.chaffin(q)
    taus = [
        ref.torques(q, np.zeros(2), np.zeros(2), a, 2.0, np.array(f))
        for f in ([force_push, 0.0], [-force_pull, 0.0])
    ]
    return mvc, taus


def test_rest_breaks_stop_fatigue_closed_form():
    """Fixed posture, 2 cycles then 13 s of rest: Ma's Γcem = Γ_MVC exp(−k f t_work), where
    t_work counts only the group's own working time (none during rests)."""
    task = jf.Task(p0=(0.4, 0.1), pf=(0.4, 0.1), duration=71.0, rest_duration=13.0, rest_every=2)
    k = np.array([2.0, 3.0])
    sim = jf.simulate(task, model=jf.Ma2009(*k), samples_per_phase=5)
    mvc, taus = _static_ratios()
    f = np.stack([np.abs(taus[0]) / mvc[:, 0], np.abs(taus[1]) / mvc[:, 1]], axis=1)
    t = np.asarray(sim.t)
    work = np.zeros((len(t), 2))  # push, pull working time: walk the schedule
    for i, ti in enumerate(t):
        clock, acc = 0.0, [0.0, 0.0]
        for kind in [0, 1, 0, 1, 2] * 10:
            d = 13.0 if kind == 2 else 5.0
            if kind < 2:
                acc[kind] += max(0.0, min(ti - clock, d))
            clock += d
            if clock >= ti:
                break
        work[i] = acc
    want = mvc[None] * np.exp(-(k[:, None] / 60.0)[None] * f[None] * work[:, None, :])
    np.testing.assert_allclose(sim.cem, want, rtol=1e-8)
    assert set(np.asarray(sim.phase).tolist()) == {0, 1, 2}


@pytest.mark.slow
def test_torque_direction_assigns_groups_by_torque_sign():
    """Fixed posture: in each phase the group producing each joint's torque works, with |Γ|."""
    task = jf.Task(p0=(0.4, 0.1), pf=(0.4, 0.1), duration=20.0)
    k = np.array([2.0, 3.0])
    sim = jf.simulate(task, model=jf.Ma2009(*k), assignment=jf.Assignment("torque_direction"),
                      samples_per_phase=5)  # fmt: skip
    mvc, taus = _static_ratios()
    rate = np.zeros((2, 2))  # accumulated k f per second of each phase kind → per cycle
    for tau in taus:  # 5 s of push, then 5 s of pull
        for j, (flexor_col, extensor_col) in enumerate(((0, 1), (1, 0))):
            col = flexor_col if tau[j] > 0 else extensor_col
            rate[j, col] += 5.0 * abs(tau[j]) / mvc[j, col]
    # 2 full cycles: Γcem/Γ_MVC = exp(−k/60 × accumulated f t)
    np.testing.assert_allclose(
        sim.summary.cem_final, mvc * np.exp(-(k[:, None] / 60.0) * 2 * rate), rtol=1e-8
    )


# --- hardening: never a wrong number with exit 0 ------------------------------------------


@pytest.mark.slow
def test_max_phases_smaller_than_the_work_is_an_error(operator):
    with pytest.raises(ValueError, match=r"max_phases=10 is smaller than the 120 phases"):
        jf.simulate(jf.Task(duration=600.0), operator, max_phases=10)
    # Traced durations: the same check compiled in.
    f = jax.jit(lambda d: jf.simulate(jf.Task(duration=d), operator, max_phases=10).summary)
    with pytest.raises(Exception, match="max_phases is smaller than the number of phases"):
        jax.block_until_ready(f(600.0))
    # Enough phases: the traced run equals the eager one.
    s = f(40.0)  # 8 phases
    np.testing.assert_allclose(s.cem_final, jf.simulate(jf.Task(duration=40.0)).summary.cem_final)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(max_phases=2.5), "max_phases must be an int >= 1, got 2.5"),
        (dict(samples_per_phase=1.5), r"samples_per_phase must be an int >= 2, got 1.5"),
    ],
)
def test_bad_solver_options_name_themselves(kwargs, match):
    with pytest.raises(ValueError, match=match):
        jf.simulate(SHORT, **kwargs)


def test_tiny_phases_are_refused_up_front():
    with pytest.raises(ValueError, match=r"the task needs 22,200,000 phases"):
        jf.simulate(jf.Task(t_push=1e-4, t_pull=1e-4))


@pytest.mark.slow
def test_jit_with_closed_over_concrete_inputs(operator):
    # The most common way to use a library component: concrete task and operator closed over,
    # the model's rate traced (the reach check used to fail with TracerBoolConversionError).
    task = jf.Task(duration=60.0)
    f = jax.jit(lambda k: jf.simulate(task, operator, jf.Ma2009(k, 0.24)).summary.cem_final)
    want = jf.simulate(task, operator, jf.Ma2009(0.3, 0.24)).summary.cem_final
    np.testing.assert_allclose(f(0.3), want, rtol=1e-9)  # the solver's own tolerance: 1e-10
    # Everything closed over, nothing traced: still works, and still checks.
    g = jax.jit(lambda: jf.simulate(task, operator).summary.cem_final)
    np.testing.assert_allclose(g(), jf.simulate(task, operator).summary.cem_final, rtol=1e-9)
    far = jf.Task(p0=(0.9, 0.1), pf=(0.95, 0.1), duration=60.0)
    with pytest.raises(ValueError, match=r"p0 \[0.9, 0.1\] m is out of reach"):
        jax.jit(lambda: jf.simulate(far, operator).summary.cem_final)()


def test_float32_warns_once():
    import subprocess
    import sys

    code = (
        "import warnings, jaxfatigue as jf\n"
        "with warnings.catch_warnings(record=True) as w:\n"
        "    warnings.simplefilter('always')\n"
        "    jf.endurance_time(jf.Ma2009(), 'shoulder', 0.5)\n"
        "    jf.endurance_time(jf.Ma2009(), 'shoulder', 0.4)\n"
        "print(sum(issubclass(x.category, jf.Float32Warning) for x in w))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=True
    )
    assert out.stdout.strip() == "1"


def test_path_through_the_inner_disc_is_named(operator):
    # p0 and pf are reachable, the straight path between them is not (it passes the shoulder).
    with pytest.raises(ValueError, match=r"passes 0.0000 m from the shoulder, inside the arm's"):
        jf.simulate(jf.Task(p0=(0.1, 0.0), pf=(-0.1, 0.0), duration=20.0), operator)
    with pytest.raises(ValueError, match="unreachable inner disc"):
        jf.check_inputs(jf.Task(p0=(0.1, 0.0), pf=(-0.1, 0.0)), operator)


@pytest.mark.slow
def test_forward_mode_adjoint_gives_the_reverse_mode_gradient():
    import diffrax

    task = jf.Task(duration=60.0)
    op = jf.winter_operator()

    def cem_end(k, adjoint=None):
        sim = jf.simulate(task, op, jf.Ma2009(k, 0.24), max_phases=12, adjoint=adjoint)
        return sim.summary.cem_final[0, 0]

    rev = jax.grad(cem_end)(0.5)
    fwd = jax.jacfwd(lambda k: cem_end(k, diffrax.ForwardMode()))(0.5)
    assert float(fwd) == pytest.approx(float(rev), rel=1e-8)
    # Closed form of Ma's model: Γcem(end) = Γcem(0) exp(−k/60 ∫ g), so d/dk = −Γcem ∫g/60.
    sim = jf.simulate(task, op, jf.Ma2009(0.5, 0.24), max_phases=12)
    integral = -60.0 * np.log(sim.summary.cem_final[0, 0] / sim.summary.mvc_initial[0, 0]) / 0.5
    want = -float(sim.summary.cem_final[0, 0]) * integral / 60.0
    assert float(fwd) == pytest.approx(want, rel=1e-6)

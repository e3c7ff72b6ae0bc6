import jax.numpy as jnp
import numpy as np
import pytest
import reference as ref

import jaxfatigue as jf

K = (2.0, 3.0)  # min⁻¹: large enough that a short test shows real decay


def static_task(duration):
    return jf.Task(p0=(0.4, 0.1), pf=(0.4, 0.1), duration=duration)


def test_closed_form_constant_relative_load():
    """At a fixed posture the load ratio f is constant per group, so Γcem = Γ_MVC exp(−k f t)
    with t the group's accumulated working time (the static model)."""
    task = static_task(123.0)  # 12 cycles and a partial push
    sim = jf.simulate(task, model=jf.Ma2009(*K), samples_per_phase=9)
    a = ref.winter()
    q = ref.ik_newton(np.array([0.4, 0.1]), a)
    mvc = ref.chaffin(q)
    f = np.zeros((2, 2))
    for g, force in enumerate(([20.0, 0.0], [-10.0, 0.0])):
        tau = ref.torques(q, np.zeros(2), np.zeros(2), a, 2.0, np.array(force))
        f[:, g] = np.abs([tau[0], tau[1]]) / mvc[:, g]
    t = np.asarray(sim.t)
    cyc, rem = np.floor(t / 10.0), np.mod(t, 10.0)
    t_active = np.stack([cyc * 5 + np.minimum(rem, 5.0), cyc * 5 + np.maximum(rem - 5.0, 0.0)], 1)
    k = np.array(K)[:, None] / 60.0
    want = mvc[None] * np.exp(-k[None] * f[None] * t_active[:, None, :])
    np.testing.assert_allclose(sim.cem, want, rtol=1e-8)
    np.testing.assert_allclose(sim.remaining, want / mvc, rtol=1e-8)
    np.testing.assert_allclose(
        jf.fatigue.ma_remaining_fraction(K[0], f[0, 0], t_active[-1, 0]),
        want[-1, 0, 0] / mvc[0, 0],
    )


@pytest.mark.slow  # compile-heavy: with the slow set (default suite < 5 min)
def test_static_risk_time_is_the_maximum_endurance_time():
    """Γcem meets Γ_joint = f Γ_MVC when the working time reaches MET = −ln f / (k f)."""
    k = jf.Ma2009(6.0, 8.0)
    sim = jf.simulate(static_task(400.0), model=k, samples_per_phase=65)
    i_pull = int(np.argmax(np.asarray(sim.phase) == 1))
    f = np.stack(
        [sim.load[0, :, 0] / sim.mvc[0, :, 0], sim.load[i_pull, :, 1] / sim.mvc[0, :, 1]], 1
    )
    met = -np.log(f) / (np.array([6.0, 8.0])[:, None] / 60 * f)  # working seconds
    # working time t_w of a group maps to wall time: push t_w → 10·⌊t_w/5⌋ + t_w mod 5.
    wall = 10.0 * np.floor(met / 5.0) + np.mod(met, 5.0) + np.array([0.0, 5.0])[None]
    reached = np.isfinite(sim.summary.risk_time)
    assert reached.sum() >= 3
    np.testing.assert_array_equal(reached, wall < 400.0)
    np.testing.assert_allclose(sim.summary.risk_time[reached], wall[reached], rtol=1e-6)


@pytest.mark.parametrize(
    "which, mode",
    [pytest.param("20cm", "phase", marks=pytest.mark.slow), ("10cm", "phase_signed")],
)
def test_switching_task_equals_scipy_solve_ivp(which, mode):
    base = jf.paper_task(which)
    task = jf.Task(p0=base.p0, pf=base.pf, duration=40.0)
    sim = jf.simulate(
        task, model=jf.Ma2009(*K), assignment=jf.Assignment(mode), samples_per_phase=9
    )
    path = (np.asarray(base.p0), np.asarray(base.pf), 5.0, 5.0, 20.0, 10.0)
    _, ys = ref.simulate_scipy(
        {"path": path, "tool_mass": 2.0}, ref.winter(), K, 8, signed=mode == "phase_signed"
    )
    ours = np.concatenate([sim.cem[:1], sim.cem[8::9]])
    np.testing.assert_allclose(ours, ys, rtol=1e-6)


@pytest.mark.slow
def test_groups_rest_outside_their_phase():
    sim = jf.simulate(jf.Task(duration=20.0), model=jf.Ma2009(*K), samples_per_phase=9)
    d = np.diff(np.asarray(sim.cem), axis=0)
    pull_phase = np.asarray(sim.phase[1:]) == 1
    same_phase = np.asarray(sim.phase[1:]) == np.asarray(sim.phase[:-1])
    np.testing.assert_array_equal(d[pull_phase & same_phase][:, :, 0], 0.0)
    assert np.all(d[~pull_phase & same_phase][:, :, 0] < 0)


@pytest.mark.slow
def test_phase_signed_capacity_grows_under_negative_load():
    # Shoulder pull group: the shoulder torque stays in flexion while pulling, so the paper's
    # literal reading makes the pull group's capacity grow.
    sim = jf.simulate(
        jf.Task(duration=20.0), assignment=jf.Assignment("phase_signed"), samples_per_phase=9
    )
    assert sim.summary.torque_peak[0, 1] < 0
    assert sim.summary.cem_final[0, 1] > sim.summary.mvc_initial[0, 1]


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(k_shoulder=0.0), "k_shoulder must be > 0"),
        (dict(k_elbow=-0.1), "k_elbow must be > 0 min⁻¹, got -0.1"),
    ],
)
def test_bad_rates(kw, match):
    with pytest.raises(ValueError, match=match):
        jf.Ma2009(**kw)


def test_vector_field_is_zero_when_inactive():
    """dΓcem/dt = −k (Γ_joint/Γ_MVC) Γcem for working groups, 0 for resting ones (the state
    is log Γcem, so dΓcem/dt = Γcem · d(state)/dt)."""
    m = jf.Ma2009()
    y = m.initial_state(jnp.full((2, 2), 50.0))
    np.testing.assert_allclose(m.capacity(y), 50.0)
    dy = m.capacity(y) * m.vector_field(
        y,
        jnp.full((2, 2), 10.0),
        jnp.full((2, 2), 60.0),
        jnp.array([[True, False], [True, False]]),
    )
    np.testing.assert_allclose(dy[:, 1], 0.0)
    np.testing.assert_allclose(dy[:, 0], [-0.17 / 60 * 10 / 60 * 50, -0.24 / 60 * 10 / 60 * 50])


def test_infinite_rate_is_refused():
    with pytest.raises(ValueError, match=r"^k_shoulder must be finite \(> 0 min⁻¹\), got inf"):
        jf.Ma2009(k_shoulder=float("inf"))


def test_registry_entry_names_a_model_object_and_reads_its_rates():
    """The registry's view of a model (what `sweep` and `build_report` build from): its
    name and rates; a name has the preset's. Objects with options of no registered model
    are refused with the caller named, before any work (population_risk, build_report)."""
    name, rates = jf.fatigue.registry_entry(jf.MaRecovery(2.0, 3.0, 0.4, 0.5))
    assert name == "ma-recovery"
    assert rates == {"k_shoulder": 2.0, "k_elbow": 3.0, "R_shoulder": 0.4, "R_elbow": 0.5}
    assert jf.fatigue.registry_entry("3cc") == ("3cc", {})
    cc = jf.fatigue.get_model("3cc-r").preset(F_shoulder=0.02)
    name, rates = jf.fatigue.registry_entry(cc)
    assert name == "3cc-r" and rates["F_shoulder"] == 0.02
    odd = jf.MaRecovery(recover_while_working=True)
    with pytest.raises(ValueError, match=r"^population_risk: a MaRecovery with the options of no"):
        jf.population_risk(jf.Task(), jf.Population(), odd)
    from jaxfatigue.reporting import build_report

    with pytest.raises(ValueError, match=r"^build_report: a MaRecovery with the options of no"):
        build_report(jf.Task(), odd)
    with pytest.raises(TypeError, match=r"^registry_entry: model must be a fatigue model"):
        jf.fatigue.registry_entry(0.17)

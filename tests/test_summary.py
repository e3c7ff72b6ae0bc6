"""The one result type of both engines (`jaxfatigue.Summary`) and its `RESULTS`."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxfatigue as jf
from jaxfatigue._solve import _summary

SHORT = jf.Task(duration=120.0)  # 12 cycles: cheap to simulate


@pytest.fixture(scope="module")
def both(operator):
    """The same task's summary from the ODE engine and from the periodic path."""
    sim = jf.simulate(SHORT, operator, method="ode").summary
    return sim, jf.periodic_summary(SHORT, operator)


def test_both_engines_return_one_type(both):
    sim, per = both
    assert type(sim) is jf.Summary and type(per) is jf.Summary
    assert sim.result == jf.RESULTS.successful and per.result == jf.RESULTS.successful


def test_shared_fields_agree_between_engines(both, operator):
    sim, per = both
    np.testing.assert_allclose(per.elbow_displacement, sim.elbow_displacement, rtol=1e-12)
    # Closed form: the elbow is at l1 (sin q1, −cos q1) (z up, shoulder at the origin).
    l1 = float(operator.arm.upper_length)
    q0, qf = (jf.body.inverse_kinematics(p, operator.arm) for p in (SHORT.p0, SHORT.pf))
    elbow = [l1 * np.array([np.sin(q[0]), -np.cos(q[0])]) for q in (q0, qf)]
    np.testing.assert_allclose(sim.elbow_displacement, elbow[1] - elbow[0], rtol=1e-12)
    np.testing.assert_allclose(per.mvc_initial, sim.mvc_initial, rtol=1e-12)
    np.testing.assert_allclose(per.cem_final, sim.cem_final, rtol=1e-8)
    # Sampled maxima (65 uniform samples against ≈ 45 Gauss–Lobatto nodes per phase).
    np.testing.assert_allclose(per.peak_load, sim.peak_load, rtol=2e-3)


def test_peak_load_is_the_sampled_largest_relative_load(operator):
    sim = jf.simulate(SHORT, operator, method="ode")
    mask = np.asarray(sim.active) & np.asarray(sim.valid)[:, None, None]
    rel = np.where(mask, np.asarray(sim.load) / np.asarray(sim.mvc), -np.inf).max(axis=0)
    np.testing.assert_array_equal(sim.summary.peak_load, np.where(mask.any(0), rel, 0.0))


def test_fields_the_ode_engine_cannot_give_are_nan(both):
    sim, per = both
    assert np.all(np.isnan(sim.cycle_integral)) and np.all(np.isnan(sim.risk_cycles))
    assert np.all(np.isfinite(per.cycle_integral)) and np.all(per.cycle_integral > 0)


def test_periodic_problem_is_raised_or_returned(operator):
    with pytest.raises(ValueError, match=r"changes sign .*\(max_roots=0\)"):
        jf.periodic_summary(SHORT, operator, max_roots=0)
    s = jf.periodic_summary(SHORT, operator, max_roots=0, throw=False)
    assert s.result == jf.RESULTS.torque_zeros
    assert "raise max_roots" in jf.RESULTS[s.result]


@pytest.mark.slow  # ≈ 22–29 s, two ODE programs: with the slow set (default suite < 5 min)
def test_ode_problem_is_raised_or_returned(operator):
    with pytest.raises(ValueError, match="maximum number of solver steps"):
        jf.simulate(SHORT, operator, method="ode", tolerances=jf.Tolerances(max_steps=4))
    sim = jf.simulate(
        SHORT, operator, method="ode", tolerances=jf.Tolerances(max_steps=4), throw=False
    )
    assert sim.summary.result == jf.RESULTS.max_steps_reached


def test_traced_problem_is_a_runtime_error_unless_throw_false(operator):
    def risk(push_force, throw):
        task = eqx.tree_at(lambda t: t.push_force, SHORT, push_force)
        return jf.periodic_summary(task, operator, max_roots=0, throw=throw).result

    with pytest.raises(Exception, match="changes sign"):
        jax.jit(lambda f: risk(f, True))(jnp.asarray(20.0))
    assert jax.jit(lambda f: risk(f, False))(jnp.asarray(20.0)) == jf.RESULTS.torque_zeros


# compile-heavy: with the slow set (default suite < 3 min); vmap: test_transforms
@pytest.mark.slow
def test_result_under_vmap_is_per_case(operator):
    """A batch with one case beyond the quadrature (a push force of 20 N makes a joint torque
    change sign within a phase, 5 N and 40 N do not; `max_roots=0` cuts at no zero):
    `result` flags that case alone, and the others equal a loop."""

    def one(push_force):
        task = eqx.tree_at(lambda t: t.push_force, SHORT, push_force)
        return jf.periodic_summary(task, operator, max_roots=0, throw=False)

    forces = jnp.array([5.0, 20.0, 40.0])
    out = jax.vmap(one)(forces)
    np.testing.assert_array_equal(out.result == jf.RESULTS.successful, [True, False, True])
    np.testing.assert_array_equal(out.result == jf.RESULTS.torque_zeros, [False, True, False])
    for i in (0, 2):
        np.testing.assert_allclose(out.cem_final[i], one(forces[i]).cem_final, rtol=1e-14)


def test_problem_bits_map_to_results_in_precedence():
    f = _summary
    cases = [
        (0, "successful"),
        (f.FLAG_MVC, "mvc_path"),
        (f.FLAG_ROOTS, "torque_zeros"),
        (f.FLAG_ENGINE, "piecewise_model"),
        (f.FLAG_SWITCHES, "piecewise_switches"),
        (f.FLAG_MVC | f.FLAG_ROOTS | f.FLAG_SWITCHES, "mvc_path"),
        (f.FLAG_SWITCHES | f.FLAG_ENGINE, "piecewise_model"),
    ]
    for flags, name in cases:
        assert f.result_name(f.result_from_flags(jnp.asarray(flags))) == name
    first = f.first_result(
        (jf.RESULTS.mvc_start, jnp.asarray(False)), (jf.RESULTS.max_steps_reached, True)
    )
    assert first == jf.RESULTS.max_steps_reached
    assert f.either(jf.RESULTS.mvc_path, first) == jf.RESULTS.mvc_path
    assert f.either(jf.RESULTS.successful, first) == jf.RESULTS.max_steps_reached


def test_every_result_has_a_name_and_a_message():
    assert len(jf.RESULTS) == len(_summary.RESULT_NAMES)
    for name in _summary.RESULT_NAMES:
        message = jf.RESULTS[getattr(jf.RESULTS, name)]
        assert (message == "") == (name == "successful")
    assert repr(jf.RESULTS.successful) == "jaxfatigue.RESULTS<>"

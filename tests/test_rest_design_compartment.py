"""`design_rest` for the three-compartment models: the phase sequence of a traced schedule
against the task's own, the least rest against the full piecewise engine
(`periodic_summary`, which also locates switches between nodes) and diffrax, the fixed-rest
family, and the errors."""

import dataclasses

import jax.numpy as jnp
import numpy as np
import pytest

import jaxfatigue as jf
from jaxfatigue._rest import _compartment as rdc
from jaxfatigue._task._trajectory import phase_durations, phase_kind, phase_starts

STRENGTH = jf.ChaffinStrength()
DURATION = 600.0  # s: short, so that the engine compiles and runs quickly
N_MAX = rdc.max_phases(jf.Task(duration=DURATION))


@pytest.fixture(scope="module")
def model():
    return jf.fatigue.get_model("3cc").preset()  # reaches its risk at 414 s on the paper's task


@pytest.fixture(scope="module")
def task():
    return jf.Task(duration=DURATION)


def _at_risk(task, operator, model, every, rest):
    """Whether the full engine finds a risk within the shift with this schedule."""
    scheduled = dataclasses.replace(task, rest_every=int(every), rest_duration=float(rest))
    s = jf.periodic_summary(scheduled, operator, model, STRENGTH, max_phases=N_MAX)
    return bool(np.any(np.isfinite(np.asarray(s.risk_time))))


@pytest.mark.parametrize("every, rest", [(1, 4.0), (3, 25.0), (7, 61.5)])
def test_phase_sequence_equals_the_tasks(every, rest):
    task = jf.Task(rest_every=every, rest_duration=rest)
    n = 40
    kinds, starts, durations = rdc.phase_sequence(
        task.t_push, task.t_pull, jnp.asarray(every), jnp.asarray(rest), n
    )
    np.testing.assert_array_equal(kinds, phase_kind(task, jnp.arange(n)))
    np.testing.assert_allclose(starts, phase_starts(task, n), rtol=0, atol=1e-12)
    np.testing.assert_allclose(durations, phase_durations(task, n), rtol=0, atol=0)
    # `every` beyond the phases: no rest at all.
    plain = jf.Task()
    kinds, starts, _ = rdc.phase_sequence(plain.t_push, plain.t_pull, n, 0.0, n)
    np.testing.assert_array_equal(kinds, phase_kind(plain, jnp.arange(n)))
    np.testing.assert_allclose(starts, phase_starts(plain, n), rtol=0, atol=1e-12)


@pytest.mark.slow  # ≈ 22–32 s: with the slow set (default suite < 5 min)
def test_least_rest_is_the_engines_bound(operator, task, model):
    d = jf.design_rest(task, operator, model, every_cycles=3, verify=False)
    assert d.every_cycles == 3 and d.rest_s == pytest.approx(np.ceil(d.rest_bound_s), abs=1.0)
    assert d.rest_s > 0 and d.margin_min >= 0
    # The full engine: safe with the rest found, at risk 2 % below the bound.
    assert not _at_risk(task, operator, model, 3, d.rest_s)
    assert _at_risk(task, operator, model, 3, 0.98 * d.rest_bound_s)
    # Rest in the shift: the rests that start within it (the last one may be cut).
    starts = np.asarray(phase_starts(d.task, N_MAX))
    kinds = np.asarray(phase_kind(d.task, jnp.arange(N_MAX)))
    in_shift = np.clip(DURATION - starts[:-1], 0.0, d.rest_s)
    assert d.total_rest_s == pytest.approx(float(np.sum(in_shift[kinds == 2])), abs=1e-9)


@pytest.mark.slow  # 21 s: the default suite's budget
def test_fixed_rest_gives_the_most_cycles(operator, task, model):
    d = jf.design_rest(task, operator, model, rest_s=40.0, verify=False)
    c = d.every_cycles
    assert c >= 1 and d.rest_s == 40.0
    assert not _at_risk(task, operator, model, c, 40.0)
    assert _at_risk(task, operator, model, c + 1, 40.0)


def test_least_total_rest_over_the_candidates(operator, task, model):
    d = jf.design_rest(task, operator, model, verify=False)
    assert d.every_cycles in rdc.candidates(task.period, 60, None)
    # No other candidate in the family needs less rest within the shift.
    for c in (1, 2, 4, 6):
        other = jf.design_rest(task, operator, model, every_cycles=c, verify=False)
        assert d.total_rest_s <= other.total_rest_s + 1e-9


def test_no_rest_needed(operator, task):
    d = jf.design_rest(task, operator, jf.fatigue.get_model("3cc-r").preset(), verify=False)
    assert d.rest_s == 0.0 and d.every_cycles == 0 and "no rest needed" in d.note


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"push_force": 400.0, "every_cycles": 5}, "infeasible: a rested operator reaches"),
        ({"push_force": 400.0, "rest_s": 5.0}, "infeasible: even with a rest of 5 s"),
    ],
)
def test_infeasible_requests(operator, task, model, kw, match):
    heavy = dataclasses.replace(task, push_force=kw.pop("push_force"))
    with pytest.raises(ValueError, match=match):
        jf.design_rest(heavy, operator, model, verify=False, **kw)


@pytest.mark.slow  # two diffrax solves of a stiff 3CC shift
def test_found_schedule_is_safe_and_tight_in_diffrax(operator, task, model):
    d = jf.design_rest(task, operator, model, every_cycles=3, margin=0.05)
    assert d.verified and d.less_rest_at_risk and d.margin_min >= 0.05 - 1e-6
    ode = jf.simulate(
        d.task, operator, model, method="ode", tolerances=jf.Tolerances(1e-10, 1e-10)
    )
    assert np.all(np.isinf(np.asarray(ode.summary.risk_time)))
    mask = np.asarray(ode.active) & np.asarray(ode.valid)[:, None, None]
    mask &= np.asarray(ode.load) > 0
    ratio = np.where(mask, np.asarray(ode.cem) / np.where(mask, np.asarray(ode.load), 1), np.inf)
    assert ratio.min() - 1.0 >= 0.05 - 1e-4  # the margin holds between the engine's nodes
    less = dataclasses.replace(d.task, rest_duration=0.9 * d.rest_s)
    worse = jf.simulate(
        less, operator, model, method="ode", tolerances=jf.Tolerances(1e-10, 1e-10)
    )
    w_mask = np.asarray(worse.active) & np.asarray(worse.valid)[:, None, None]
    w_mask &= np.asarray(worse.load) > 0
    w_ratio = np.where(
        w_mask, np.asarray(worse.cem) / np.where(w_mask, np.asarray(worse.load), 1), np.inf
    )
    assert w_ratio.min() - 1.0 < 0.05

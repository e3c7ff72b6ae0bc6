"""The phase clock (`_task/_clock.py`) against a walk through the schedule written here
phase by phase, for a static and a traced schedule."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxfatigue._task._clock import (
    PULL,
    PUSH,
    REST,
    cycle_start_time,
    locate,
    lunch_start_time,
    schedule_phase_kind,
    schedule_phase_start,
)


def _walk(t_push, t_pull, every, rest, n_phases):
    """`(kind, start, cycles completed before it)` of each phase, by adding durations."""
    out, clock, cycles, in_block = [], 0.0, 0, 0
    while len(out) < n_phases:
        for kind, d in ((PUSH, t_push), (PULL, t_pull)):
            out.append((kind, clock, cycles))
            clock += d
        cycles += 1
        in_block += 1
        if every and in_block == every:
            out.append((REST, clock, cycles))
            clock += rest
            in_block = 0
    return out[:n_phases]


SCHEDULES = [(5.0, 5.0, 0, 0.0), (4.0, 3.0, 3, 25.0), (2.5, 6.0, 1, 4.0)]


@pytest.mark.parametrize("t_push, t_pull, every, rest", SCHEDULES)
def test_phases_and_times_follow_the_schedule(t_push, t_pull, every, rest):
    walk = _walk(t_push, t_pull, every, rest, 40)
    j = np.arange(40)
    period = t_push + t_pull
    kinds = [w[0] for w in walk]
    starts = [w[1] for w in walk]
    # NumPy (the phase count) and JAX (the engines) give the walk's phases.
    np.testing.assert_array_equal(np.asarray(schedule_phase_kind(j, every)), kinds)
    np.testing.assert_allclose(schedule_phase_start(j, t_push, period, every, rest), starts)
    np.testing.assert_allclose(
        schedule_phase_start(jnp.asarray(j), t_push, period, every, rest), starts
    )
    # A time inside each phase: its kind, normalised time and the cycles before it; and
    # each cycle's start.
    durations = np.diff([*starts, starts[-1] + 1.0])
    rng = np.random.default_rng(0)
    frac = rng.uniform(0.05, 0.95, 39)
    t = np.array(starts[:-1]) + frac * durations[:-1]
    c, kind, u, _, _, elapsed = locate(
        jnp.asarray(t), t_push, t_pull, every, rest, has_rest=every != 0
    )
    np.testing.assert_array_equal(kind, kinds[:-1])
    np.testing.assert_array_equal(c, [w[2] for w in walk[:-1]])
    in_rest = np.array(kinds[:-1]) == REST
    np.testing.assert_allclose(np.where(in_rest, 0.0, frac), u, rtol=1e-12)
    np.testing.assert_allclose(np.where(in_rest, frac * rest, 0.0), elapsed, atol=1e-12)
    push_starts = [w[1] for w in walk if w[0] == PUSH]
    np.testing.assert_allclose(
        cycle_start_time(jnp.arange(len(push_starts)), period, every, rest, has_rest=every != 0),
        push_starts,
    )
    if every:  # a lunch after cycle n: the end of its pull, the rest due then not taken
        ends = [w[1] + t_pull for w in walk if w[0] == PULL]
        n = np.arange(1, len(ends) + 1)
        np.testing.assert_allclose(lunch_start_time(n, period, every, rest), ends)


def test_a_traced_schedule_equals_the_static_one():
    t = jnp.linspace(0.0, 300.0, 301)

    @jax.jit
    def traced(every, rest, has_rest):
        return locate(t, 4.0, 3.0, every, rest, has_rest=has_rest), cycle_start_time(
            jnp.arange(30.0), 7.0, every, rest, has_rest=has_rest
        )

    for every, rest in ((3, 25.0), (0, 0.0)):
        static = (
            locate(t, 4.0, 3.0, every, rest, has_rest=every != 0),
            cycle_start_time(jnp.arange(30.0), 7.0, every, rest, has_rest=every != 0),
        )
        got = traced(jnp.asarray(float(max(every, 1))), jnp.asarray(rest), jnp.asarray(every != 0))
        for a, b in zip(jax.tree.leaves(got), jax.tree.leaves(static), strict=True):
            np.testing.assert_array_equal(a, b)

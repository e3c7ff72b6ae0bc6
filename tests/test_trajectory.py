import jax
import numpy as np
import pytest

import jaxfatigue as jf
from jaxfatigue._task._trajectory import phase_durations, phase_kind, phase_starts


def test_cubic_time_law_is_rest_to_rest():
    p, dp, ddp = jf.task.cubic_time_law(np.array([0.0, 0.5, 1.0]))
    np.testing.assert_allclose(p, [0.0, 0.5, 1.0])
    np.testing.assert_allclose(dp, [0.0, 1.5, 0.0])
    np.testing.assert_allclose(ddp, [6.0, 0.0, -6.0])
    np.testing.assert_allclose(
        jax.grad(lambda u: jf.task.cubic_time_law(u)[0])(0.3), 6 * 0.3 - 6 * 0.09
    )


def test_hand_state_push_and_pull():
    task = jf.Task()
    push = jf.task.hand_state(task, 0, 0.5)
    np.testing.assert_allclose(push.p, [0.5, 0.1])
    np.testing.assert_allclose(push.v, [1.5 * 0.2 / 5.0, 0.0])
    np.testing.assert_allclose(push.force, [20.0, 0.0])
    pull = jf.task.hand_state(task, 1, 0.0)
    np.testing.assert_allclose(pull.p, [0.6, 0.1])
    np.testing.assert_allclose(pull.a, [-6 * 0.2 / 25.0, 0.0])
    np.testing.assert_allclose(pull.force, [-10.0, 0.0])


@pytest.mark.parametrize(
    "duration, t_push, t_pull, n",
    [
        (2220.0, 5.0, 5.0, 444),
        (3.0, 5.0, 5.0, 1),
        (7.0, 5.0, 5.0, 2),
        (10.0, 5.0, 5.0, 2),
        (12.0, 4.0, 6.0, 3),
    ],
)
def test_num_phases(duration, t_push, t_pull, n):
    task = jf.Task(duration=duration, t_push=t_push, t_pull=t_pull)
    assert jf.task.num_phases(task) == n
    np.testing.assert_allclose(phase_starts(task, 2)[:3], [0.0, t_push, t_push + t_pull])


def test_paper_tasks():
    assert float(jf.paper_task("10cm").duration) == 3600.0
    np.testing.assert_allclose(jf.paper_task("20cm").pf, [0.6, 0.1])
    with pytest.raises(ValueError, match="which must be"):
        jf.paper_task("5cm")


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(duration=-60.0), "duration must be > 0 s, got -60.0"),
        (dict(t_push=0.0), "t_push must be > 0 s, got 0.0"),
        (dict(pull_force=-1.0), "pull_force must be >= 0 N, got -1.0"),
        (dict(tool_mass=-2.0), "tool_mass must be >= 0 kg, got -2.0"),
        (dict(p0=(float("nan"), 0.1)), "p0 must be finite"),
        (dict(pf=(0.1, 0.2, 0.3)), "p0 and pf must be"),
    ],
)
def test_bad_task(kwargs, match):
    with pytest.raises(ValueError, match=match):
        jf.Task(**kwargs)


def test_rest_schedule_parses_and_rejects():
    assert jf.rest_schedule("10min every 50min") == {"rest_duration": 600.0, "rest_every": 300}
    assert jf.rest_schedule("30 s every 6 cycles") == {"rest_duration": 30.0, "rest_every": 6}
    assert jf.rest_schedule("none") == {"rest_duration": 0.0, "rest_every": 0}
    task = jf.Task(t_push=4.0, t_pull=3.0)
    assert jf.rest_schedule("1h every 1h", task)["rest_every"] == 514  # floor(3600 / 7)
    # words a supervisor writes: "every hour" is one hour of work
    assert jf.rest_schedule("10min every hour") == {"rest_duration": 600.0, "rest_every": 360}
    assert jf.rest_schedule("10 minutes every 2 hours")["rest_every"] == 720
    assert jf.rest_schedule("45 secs every cycle") == {"rest_duration": 45.0, "rest_every": 1}
    for bad in ("10 minutes", "every 5 cycles", "10s every 2.5 cycles", "5s every 3s"):
        with pytest.raises(ValueError, match="rest"):
            jf.rest_schedule(bad)


def test_phases_with_rests():
    task = jf.Task(duration=100.0, rest_duration=30.0, rest_every=2)
    kinds = np.asarray(phase_kind(task, np.arange(8)))
    np.testing.assert_array_equal(kinds, [0, 1, 0, 1, 2, 0, 1, 0])
    starts = np.asarray(phase_starts(task, 8))
    np.testing.assert_allclose(starts, [0, 5, 10, 15, 20, 50, 55, 60, 65])
    np.testing.assert_allclose(phase_durations(task, 6), [5, 5, 5, 5, 30, 5])
    assert jf.task.num_phases(task) == 10  # 4 work phases + a 30 s rest per 50 s block, twice
    rest = jf.task.hand_state(task, 2, 0.3)
    np.testing.assert_allclose(rest.p, task.p0)
    np.testing.assert_allclose(np.concatenate([rest.v, rest.a, rest.force]), 0.0)


def test_rest_arguments_are_checked():
    with pytest.raises(ValueError, match="rest_duration and rest_every go together"):
        jf.Task(rest_duration=30.0)
    with pytest.raises(ValueError, match="rest_duration and rest_every go together"):
        jf.Task(rest_every=3)
    with pytest.raises(ValueError, match="rest_every must be an int >= 0"):
        jf.Task(rest_every=-1, rest_duration=3.0)


@pytest.mark.parametrize("field", ["duration", "t_push", "t_pull", "push_force", "tool_mass"])
def test_infinite_values_name_the_parameter(field):
    with pytest.raises(ValueError, match=rf"^{field} must be finite \(.*\), got inf"):
        jf.Task(**{field: float("inf")})


@pytest.mark.parametrize(
    ("every", "after", "kinds", "starts"),
    [
        # no rests: two cycles, the lunch (60 s), then pushes and pulls afresh
        (0, 2, [0, 1, 0, 1, 2, 0, 1, 0], [0, 5, 10, 15, 20, 80, 85, 90, 95]),
        # a rest after every 2 cycles, the lunch after 3: the afternoon's schedule starts afresh
        (2, 3, [0, 1, 0, 1, 2, 0, 1, 2, 0, 1, 0, 1, 2], [0, 5, 10, 15, 20, 50, 55, 60, 120, 125]),
        # the lunch due with a rest (after 2 cycles) takes the rest's place
        (2, 2, [0, 1, 0, 1, 2, 0, 1, 0, 1, 2], [0, 5, 10, 15, 20, 80, 85, 90, 95, 100, 130]),
    ],
)
def test_phases_with_a_lunch(every, after, kinds, starts):
    rest = {"rest_every": every, "rest_duration": 30.0} if every else {}
    task = jf.Task(duration=400.0, lunch_after=after, lunch_duration=60.0, **rest)
    n = len(kinds)
    np.testing.assert_array_equal(np.asarray(phase_kind(task, np.arange(n))), kinds)
    np.testing.assert_allclose(np.asarray(phase_starts(task, n))[: len(starts)], starts)
    durations = np.asarray(phase_durations(task, n))
    expected = [5.0 if k < 2 else 30.0 for k in kinds]
    expected[task.lunch_phase] = 60.0
    np.testing.assert_allclose(durations, expected)
    lunch_start = after * 10.0 + ((after - 1) // every if every else 0) * 30.0
    assert float(task.lunch_start) == lunch_start
    assert float(phase_starts(task, n)[task.lunch_phase]) == lunch_start
    # the count: the morning, the lunch, and the afternoon's own count (a lunch-free shift)
    afternoon = task.without_lunch(400.0 - lunch_start - 60.0)
    assert jf.task.num_phases(task) == task.lunch_phase + 1 + jf.task.num_phases(afternoon)
    assert afternoon.lunch_after == 0 and afternoon.rest_every == every


def test_lunch_break_parses_and_rejects():
    assert jf.lunch_break("30min after 4h") == {"lunch_duration": 1800.0, "lunch_after": 1440}
    assert jf.lunch_break("45 minutes at 100 cycles") == {
        "lunch_duration": 2700.0,
        "lunch_after": 100,
    }
    assert jf.lunch_break("none") == {"lunch_duration": 0.0, "lunch_after": 0}
    # the last cycle finished by the stated time: 7 s cycles, 100 s -> 14 cycles (98 s)
    assert jf.lunch_break("60s after 100s", jf.Task(t_push=4.0, t_pull=3.0))["lunch_after"] == 14
    # with rests (10 min every 50 min of work): 4 h of clock time are 4 blocks of 300 cycles
    task = jf.Task(**jf.rest_schedule("10min every 50min"))
    assert jf.lunch_break("30min after 4h", task)["lunch_after"] == 1200
    # in the middle of the fifth block's rest (4 h 55 min): its 300 cycles are done
    assert jf.lunch_break("30min after 295min", task)["lunch_after"] == 1500
    for bad in ("30min", "after 4h", "30min after 2.5 cycles", "30min after 5s", "0s after 1h"):
        with pytest.raises(ValueError, match="lunch"):
            jf.lunch_break(bad)


def test_lunch_arguments_are_checked():
    with pytest.raises(ValueError, match="lunch_duration and lunch_after go together"):
        jf.Task(lunch_duration=600.0)
    with pytest.raises(ValueError, match="lunch_duration and lunch_after go together"):
        jf.Task(lunch_after=10)
    with pytest.raises(ValueError, match="lunch_after must be an int >= 0"):
        jf.Task(lunch_after=-1, lunch_duration=600.0)
    with pytest.raises(ValueError, match="lunch_duration must be >= 0 s"):
        jf.Task(lunch_after=10, lunch_duration=-5.0)
    # 200 cycles (2,000 s) and a 600 s lunch do not fit in the default 2,220 s shift
    with pytest.raises(ValueError, match=r"must end before the shift does \(duration=2220 s\)"):
        jf.Task(lunch_after=200, lunch_duration=600.0)


def test_lunch_end_is_checked_under_jit():
    def end(duration):
        task = jf.Task(duration=duration, lunch_after=10, lunch_duration=60.0).validated()
        return task.duration

    f = jax.jit(end)
    assert float(f(200.0)) == 200.0
    with pytest.raises(Exception, match="the lunch must end before the shift does"):
        jax.block_until_ready(f(150.0))


def test_a_lunch_task_rebuilt_under_jit_is_checked_in_python_numbers():
    """Rebuilding a Task with a lunch (`dataclasses.replace`) under `jit(grad(...))` from
    concrete durations: its lunch check computes the start in Python numbers (under the
    trace, arithmetic on the task's arrays is traced: a ConcretizationTypeError before), and
    a lunch that does not fit is still refused there, with its values."""
    import dataclasses

    import equinox as eqx

    task = jf.Task(duration=3600.0, lunch_after=120, lunch_duration=900.0)

    def force(x, after):
        t = eqx.tree_at(lambda t: t.push_force, task, x)
        return dataclasses.replace(t, lunch_after=after).push_force

    assert float(jax.jit(jax.grad(lambda x: force(x, 1)))(20.0)) == 1.0
    with pytest.raises(ValueError, match=r"from t = 2700 s\) must end before the shift"):
        jax.jit(jax.grad(lambda x: force(x, 270)))(20.0)


def test_num_phases_of_a_concrete_task_inside_a_callers_jit():
    """A task built outside a user's `jit` is concrete inside it: its phase count (which
    sizes every simulation) is found there too, rests and lunch included, as eagerly."""
    tasks = [
        jf.Task(duration=400.0, rest_every=3, rest_duration=20.0),
        jf.Task(
            duration=400.0, rest_every=3, rest_duration=20.0, lunch_after=5, lunch_duration=60.0
        ),
    ]
    seen = []

    @jax.jit
    def f(x):
        seen.extend(jf.task.num_phases(t) for t in tasks)
        return x

    f(1.0)
    assert seen == [jf.task.num_phases(t) for t in tasks]

import jax
import numpy as np
import pytest

import jaxfatigue as jf
from jaxfatigue._task._trajectory import phase_durations, phase_kind, phase_starts


def test_cubic_time_law_is_rest_to_rest():
    p, dp, ddp = jf.cubic_time_law(np.array([0.0, 0.5, 1.0]))
    np.testing.assert_allclose(p, [0.0, 0.5, 1.0])
    np.testing.assert_allclose(dp, [0.0, 1.5, 0.0])
    np.testing.assert_allclose(ddp, [6.0, 0.0, -6.0])
    np.testing.assert_allclose(
        jax.grad(lambda u: jf.cubic_time_law(u)[0])(0.3), 6 * 0.3 - 6 * 0.09
    )


def test_hand_state_push_and_pull():
    task = jf.Task()
    push = jf.hand_state(task, 0, 0.5)
    np.testing.assert_allclose(push.p, [0.5, 0.1])
    np.testing.assert_allclose(push.v, [1.5 * 0.2 / 5.0, 0.0])
    np.testing.assert_allclose(push.force, [20.0, 0.0])
    pull = jf.hand_state(task, 1, 0.0)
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
    assert jf.num_phases(task) == n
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
    assert jf.num_phases(task) == 10  # 4 work phases + a 30 s rest per 50 s block, twice
    rest = jf.hand_state(task, 2, 0.3)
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

import jax
import numpy as np
import pytest

import jaxfatigue as jf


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
    np.testing.assert_allclose(jf.phase_starts(task, 2)[:3], [0.0, t_push, t_push + t_pull])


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

"""`optimize_layout`: improves on the paper's layout, respects bounds and reach."""

import numpy as np
import pytest

import jaxfatigue as jf


@pytest.mark.slow
def test_optimizer_improves_the_paper_layout_within_bounds():
    bounds = {"p0_x": (0.25, 0.5), "p0_z": (-0.2, 0.2), "amplitude": (0.15, 0.25)}
    task = jf.Task(duration=8 * 3600.0)
    res = jf.optimize_layout(task, model=jf.Ma2009(1.191, 0.705), bounds=bounds, steps=60)
    assert res.risk_cycles > 1.5 * res.initial_risk_cycles
    assert res.risk_time > res.initial_risk_time
    for k, (lo, hi) in bounds.items():
        assert lo <= res.params[k] <= hi
    # The result is a reachable task whose summary agrees with the reported risk time.
    s = jf.periodic_summary(
        res.task, jf.winter_operator(), jf.Ma2009(1.191, 0.705), jf.ChaffinStrength()
    )
    assert float(np.min(s.risk_time)) == pytest.approx(res.risk_time)
    np.testing.assert_allclose(np.linalg.norm(res.task.pf - res.task.p0), res.params["amplitude"])


def test_layout_errors():
    with pytest.raises(ValueError, match="unknown 'p0_y'"):
        jf.optimize_layout(params=("p0_y",))
    with pytest.raises(ValueError, match="outside bounds"):
        jf.optimize_layout(bounds={"p0_x": (0.5, 0.6)})
    with pytest.raises(ValueError, match="low < high"):
        jf.optimize_layout(bounds={"p0_x": (0.6, 0.5)})


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(learning_rate=float("nan")), "learning_rate must be a finite number > 0, got nan"),
        (dict(learning_rate=0.0), "learning_rate must be a finite number > 0"),
        (dict(reach_margin=-0.1), "reach_margin must be a finite number >= 0 m"),
        (dict(steps=0), "steps must be an int >= 1, got 0"),
        (dict(params=()), "params must be a non-empty tuple"),
        (dict(bounds={"p0_y": (0, 1)}), "bounds: unknown 'p0_y'"),
        (dict(mode="phased"), "mode must be one of"),
    ],
)
def test_bad_options(kw, match):
    with pytest.raises(ValueError, match=match):
        jf.optimize_layout(jf.Task(), **kw)


@pytest.mark.slow
def test_optimum_stays_inside_the_range_of_motion(operator):
    # Without the limits the optimum moves towards p0 = [0.10, -0.02] m (elbow flexed 164°);
    # with them every posture of the path stays inside the AAOS ranges.
    from jaxfatigue._range_of_motion import path_postures

    bounds = {"p0_x": (0.1, 0.5), "p0_z": (-0.2, 0.2)}
    task = jf.Task(p0=(0.2, 0.0), pf=(0.4, 0.0), duration=8 * 3600.0)
    res = jf.optimize_layout(
        task, model=jf.Ma2009(1.191, 0.705), params=("p0_x", "p0_z"), bounds=bounds, steps=40
    )
    q = np.deg2rad(path_postures(res.task, operator))
    assert bool(np.all(jf.RangeOfMotion().contains(q)))

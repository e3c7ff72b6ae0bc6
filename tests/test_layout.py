"""`optimize_layout`: improves on the paper's layout, respects bounds and reach."""

import numpy as np
import pytest

import jaxfatigue as jf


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

"""`optimize_layout`: improves on the paper's layout, respects bounds and reach."""

import jax.numpy as jnp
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
    ],
)
def test_bad_options(kw, match):
    with pytest.raises(ValueError, match=match):
        jf.optimize_layout(jf.Task(), **kw)


@pytest.mark.slow
def test_optimum_stays_inside_the_range_of_motion(operator):
    # Without the limits the optimum moves towards p0 = [0.10, -0.02] m (elbow flexed 164°);
    # with them every posture of the path stays inside the AAOS ranges.
    from jaxfatigue._body._range_of_motion import path_postures

    bounds = {"p0_x": (0.1, 0.5), "p0_z": (-0.2, 0.2)}
    task = jf.Task(p0=(0.2, 0.0), pf=(0.4, 0.0), duration=8 * 3600.0)
    res = jf.optimize_layout(
        task, model=jf.Ma2009(1.191, 0.705), params=("p0_x", "p0_z"), bounds=bounds, steps=40
    )
    q = np.deg2rad(path_postures(res.task, operator))
    assert bool(np.all(jf.RangeOfMotion().contains(q)))


# --- designing for a workforce ----------------------------------------------------------------


def test_smooth_quantile_is_harrell_davis_and_differentiable():
    import scipy.stats.mstats
    from jax.test_util import check_grads

    from jaxfatigue._population._quantile import smooth_quantile

    x = np.random.default_rng(0).lognormal(size=41)
    for q in (0.1, 0.5, 0.9):
        want = scipy.stats.mstats.hdquantiles(x, prob=[q])[0]
        assert float(smooth_quantile(x, q)) == pytest.approx(want, rel=1e-12)
    check_grads(lambda v: smooth_quantile(v, 0.1), (jnp.asarray(x),), order=1, modes=["rev"])
    with pytest.raises(ValueError, match="quantile must be in"):
        smooth_quantile(x, 1.0)


@pytest.mark.slow
def test_layout_for_the_tenth_percentile_of_a_workforce():
    pop = jf.Population.preset("female")
    task = jf.Task(p0=(0.25, -0.1), pf=(0.45, -0.1), duration=8 * 3600.0)
    model = jf.Ma2009(1.02, 0.96)
    res = jf.optimize_layout(
        task, model=model, population=pop, quantile=0.1, n=128, steps=25, params=("p0_x", "p0_z")
    )
    assert res.risk_cycles > res.initial_risk_cycles
    # The reported quantile is population_risk's 10th percentile of the same operators.
    check = jf.population_risk(res.task, pop, model, n=128, key=0)
    assert res.risk_time == pytest.approx(check.percentiles["earliest"][10], rel=1e-9)
    start = jf.population_risk(task, pop, model, n=128, key=0)
    assert res.initial_risk_time == pytest.approx(start.percentiles["earliest"][10], rel=1e-9)
    assert check.unable_fraction <= 0.05
    with pytest.raises(ValueError, match="quantile must be in"):
        jf.optimize_layout(task, model=model, population=pop, quantile=0.0)
    with pytest.raises(ValueError, match="n must be an int >= 2"):
        jf.optimize_layout(task, model=model, population=pop, n=1)


@pytest.mark.slow
def test_a_start_on_a_bound_is_inside_in_float32():
    import warnings

    import jax

    with jax.enable_x64(False), warnings.catch_warnings():
        warnings.simplefilter("ignore", jf.Float32Warning)
        task = jf.paper_task("10cm")  # |pf − p0| = 0.099999994 m in float32: the bound 0.1
        assert float(jnp.linalg.norm(task.pf - task.p0)) < 0.1
        res = jf.optimize_layout(task, jf.winter_operator(), jf.Ma2009(), steps=3)
    amplitude = float(jnp.linalg.norm(res.task.pf - res.task.p0))
    assert 0.1 - 1e-6 <= amplitude <= 0.3 + 1e-6

"""Populations of operators: distributions, sampling, and the workforce risk."""

import json
import math

import numpy as np
import pytest
import scipy.stats

import jaxfatigue as jf

TASK = jf.Task()  # the paper's 20 cm task, 37 min


# --- distributions -------------------------------------------------------------------------


def test_lognormal_quantiles_match_scipy_with_the_variables_mean_and_sd():
    d = jf.LogNormal(1.02, 0.49)
    sigma = math.sqrt(math.log(1 + (0.49 / 1.02) ** 2))
    mu = math.log(1.02) - sigma**2 / 2
    u = np.linspace(0.001, 0.999, 101)
    ref = scipy.stats.lognorm(s=sigma, scale=math.exp(mu)).ppf(u)
    np.testing.assert_allclose(d.ppf(u), ref, rtol=1e-12)
    x = scipy.stats.lognorm(s=sigma, scale=math.exp(mu))
    assert x.mean() == pytest.approx(1.02) and x.std() == pytest.approx(0.49)


def test_truncated_normal_matches_scipy_truncnorm():
    d = jf.Normal(1.63, 0.064, low=1.55, high=1.80)
    ref = scipy.stats.truncnorm((1.55 - 1.63) / 0.064, (1.80 - 1.63) / 0.064, 1.63, 0.064)
    u = np.linspace(0.001, 0.999, 57)
    np.testing.assert_allclose(d.ppf(u), ref.ppf(u), rtol=1e-10)
    assert jf.Uniform(2.0, 4.0).ppf(0.25) == pytest.approx(2.5)


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: jf.Normal(1.0, -0.1), "sd must be > 0"),
        (lambda: jf.LogNormal(0.0, 0.3), "mean must be > 0"),
        (lambda: jf.LogNormal(-1.0, 0.3), "mean must be > 0"),
        (lambda: jf.Uniform(2.0, 1.0), "low must be < high"),
        (lambda: jf.Normal(1.0, 0.1, low=2.0, high=1.0), "low must be < high"),
        (lambda: jf.Normal(1.0, 0.1, low=5.0, high=6.0), "holds .almost. none"),
        (lambda: jf.Normal(float("nan"), 0.1), "must not be NaN"),
        (lambda: jf.Population(k_shoulder={"dist": "gamma", "mean": 1}), "dist must be one of"),
        (lambda: jf.Population(k_shoulder={"dist": "normal", "mean": 1}), "k_shoulder"),
        (lambda: jf.Population(sex="other"), "sex"),
        (
            lambda: jf.Population(
                stature=jf.Normal(1.7, 0.07), correlation={("stature", "mass"): 0.5}
            ),
            "'mass' is not a distributed parameter",
        ),
        (
            lambda: jf.Population(
                stature=jf.Normal(1.7, 0.07),
                mass=jf.Normal(80, 10),
                correlation={("stature", "mass"): 1.5},
            ),
            r"must be in \(-1, 1\)",
        ),
    ],
)
def test_bad_distributions_are_clear_errors(make, match):
    with pytest.raises((ValueError, TypeError), match=match):
        make()


def test_a_correlation_given_twice_is_an_error():
    # the same pair twice contradicts itself: refused, never "the last one wins"
    two = {("stature", "mass"): 0.5, ("mass", "stature"): -0.5}
    with pytest.raises(ValueError, match="correlation 'mass'–'stature' is given twice"):
        jf.Population(stature=jf.Normal(1.7, 0.07), mass=jf.Normal(80, 10), correlation=two)
    table = {
        "stature": {"dist": "normal", "mean": 1.7, "sd": 0.07},
        "mass": {"dist": "normal", "mean": 80, "sd": 10},
        "correlation": [["stature", "mass", 0.5], ["mass", "stature", 0.2]],
    }
    with pytest.raises(ValueError, match="correlation mass–stature is given twice"):
        jf.population_from_table(table)
    # the table's own pair replaces the preset's, in either order
    pop = jf.population_from_table({"preset": "survey", "correlation": [["mass", "stature", 0.2]]})
    assert dict(pop.correlation) == {("mass", "stature"): 0.2}


def test_correlation_and_marginals_of_the_survey_preset():
    pop = jf.Population.preset("female")
    s = pop.sample(40_000, key=3)
    r = dict(pop.correlation)[("stature", "mass")]
    # ANSUR II women: the regression of mass on stature gives r = b·SD(stature)/SD(mass).
    b, e, sd_s = 0.091278, 9.29, 64.2
    assert r == pytest.approx(b * sd_s / math.hypot(b * sd_s, e))
    got = np.corrcoef(s["stature"], s["mass"])[0, 1]
    assert abs(got - r) < 4 * (1 - r**2) / math.sqrt(40_000)
    assert np.mean(s["stature"]) == pytest.approx(1.6285, abs=4 * 0.0642 / 200)
    assert np.std(s["k_shoulder"]) == pytest.approx(0.49, rel=0.05)
    # The regression line: E[mass | stature] = a + b·stature (mm).
    slope = np.polyfit(s["stature"] * 1000, s["mass"], 1)[0]
    assert slope == pytest.approx(b, rel=0.05)


def test_samples_are_reproducible_by_key():
    pop = jf.Population.preset("male")
    a, b, c = pop.sample(50, key=7), pop.sample(50, key=7), pop.sample(50, key=8)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
    assert not np.allclose(a["stature"], c["stature"])


# --- population_risk -------------------------------------------------------------------------


@pytest.mark.slow
def test_fixed_population_equals_simulate():
    pop = jf.Population(
        stature=1.75, mass=80.0, k_shoulder=1.2, k_elbow=0.7, strength_shoulder=0.9
    )
    r = jf.population_risk(TASK, pop, n=2, key=0)
    op = jf.winter_operator(1.75, 80.0)
    strength = jf.ScaledStrength(jf.ChaffinStrength(), [0.9, 1.0])
    sim = jf.simulate(
        TASK, op, jf.Ma2009(1.2, 0.7), strength=strength, tolerances=jf.Tolerances(1e-12, 1e-12)
    )
    want = np.asarray(sim.summary.risk_time)
    # simulate locates a risk time by interpolating its saved samples (65 per 5-s phase):
    # good to ~1e-3 s; the periodic path inside population_risk is exact.
    for i in range(2):
        np.testing.assert_allclose(r.risk_time[i], want, rtol=0, atol=2e-3)
    assert r.valid.all() and r.unable_fraction == 0.0
    reached = np.isfinite(want)
    np.testing.assert_array_equal(r.at_risk_fraction, reached.astype(float))
    assert r.at_risk_se.max() == 0.0


@pytest.mark.slow
def test_three_compartment_population_takes_the_piecewise_engine():
    # F varies between operators; every one's risk time is its simulate's (diffrax) within
    # the latter's sample interpolation, and the same with method="ode".
    pop = jf.Population(F_shoulder=jf.LogNormal(0.2, 0.05))
    task = jf.Task(duration=60.0, push_force=40.0)
    model = jf.ThreeCompartment(F_elbow=0.1, R_shoulder=0.01)
    fast = jf.population_risk(task, pop, model, n=4, key=3)
    ode = jf.population_risk(task, pop, model, n=4, key=3, method="ode")
    np.testing.assert_allclose(fast.samples["F_shoulder"], ode.samples["F_shoulder"])
    finite = np.isfinite(ode.risk_time)
    assert finite.any()
    np.testing.assert_array_equal(np.isfinite(fast.risk_time), finite)
    np.testing.assert_allclose(fast.risk_time[finite], ode.risk_time[finite], atol=0.1)
    with pytest.raises(ValueError, match="method='piecewise' needs a three-compartment"):
        jf.population_risk(task, pop, jf.Ma2009(), n=4, method="piecewise")


SHORT = jf.Task(duration=420.0)  # 7 min: a fraction of the k's reach the risk


def _shoulder_push_risk(k):
    s = jf.periodic_summary(SHORT, jf.winter_operator(), jf.Ma2009(k, 0.24), jf.ChaffinStrength())
    return float(s.risk_time[0, 0])


@pytest.mark.slow
def test_at_risk_fraction_matches_the_lognormal_closed_form():
    # Only k_shoulder varies: the shoulder-push risk is reached before T iff k >= k*(T),
    # k* by bisection on the periodic path, so the fraction is 1 - F(k*).
    mean, sd = 1.02, 0.49
    pop = jf.Population(k_shoulder=jf.LogNormal(mean, sd))
    r = jf.population_risk(SHORT, pop, n=3000, key=11)
    lo, hi = 1e-3, 5.0
    assert math.isinf(_shoulder_push_risk(lo)) and math.isfinite(_shoulder_push_risk(hi))
    for _ in range(40):
        mid = math.sqrt(lo * hi)
        lo, hi = (lo, mid) if math.isfinite(_shoulder_push_risk(mid)) else (mid, hi)
    sigma = math.sqrt(math.log(1 + (sd / mean) ** 2))
    mu = math.log(mean) - sigma**2 / 2
    want = 1 - scipy.stats.norm.cdf((math.log(hi) - mu) / sigma)
    got, se = r.at_risk_fraction[0, 0], r.at_risk_se[0, 0]
    assert 0.05 < want < 0.95
    assert abs(got - want) < 4 * se
    # Percentiles against NumPy's of the samples (inf where not reached).
    col = r.risk_time[:, 0, 0]
    for p in (5, 25, 50):
        with np.errstate(invalid="ignore"):  # NumPy interpolates towards inf
            ref = np.percentile(col, p)
        if np.isfinite(ref):
            assert r.percentiles["shoulder_push"][p] == pytest.approx(ref, rel=1e-12)
    assert math.isinf(r.percentiles["shoulder_push"][95]) or want > 0.95
    # Percent capable is the share of operators with no group at risk yet.
    t = r.times[100]
    assert r.percent_capable[100] == pytest.approx(100 * np.mean(r.earliest_risk_time > t))
    assert r.percent_capable[0] == pytest.approx(100.0)
    assert np.all(np.diff(r.percent_capable) <= 0)


@pytest.mark.slow  # compile-heavy: with the slow set (default suite < 5 min)
def test_mix_weights_the_members_fractions():
    # Two fixed members, one at risk within the work (fast k) and one not: the workforce's
    # fraction is the weight of the first.
    fast = jf.Population(k_shoulder=3.0, k_elbow=3.0)
    slow = jf.Population(k_shoulder=1e-4, k_elbow=1e-4)
    mix = jf.PopulationMix([(0.3, fast), (0.7, slow)])
    assert mix.counts(10) == [3, 7]
    r = jf.population_risk(TASK, mix, n=10, key=0)
    assert r.any_at_risk_fraction == pytest.approx(0.3)
    assert r.any_at_risk_se == 0.0
    assert r.weight.sum() == pytest.approx(1.0)
    assert r.percent_capable[-1] == pytest.approx(70.0)


@pytest.mark.slow  # compile-heavy: with the slow set (default suite < 5 min)
def test_operators_who_cannot_reach_are_unable_not_silently_dropped(tmp_path):
    short = jf.Population(stature=1.40, mass=50.0, sex="female")
    r = jf.population_risk(TASK, short, n=3, key=0)
    assert not r.valid.any() and r.unable_fraction == 1.0
    assert "out of reach" in r.reason[0]
    assert np.all(r.risk_time == 0.0) and r.percent_capable[0] == 0.0
    path = tmp_path / "ops.csv"
    r.to_csv(path)
    lines = path.read_text().splitlines()
    assert len(lines) == 4 and lines[0].startswith("operator,sex,stature,mass,valid,reason")
    units = json.loads((tmp_path / "ops.csv.units.json").read_text(encoding="utf-8"))
    assert list(units["columns"]) == lines[0].split(",")
    assert units["columns"]["stature"] == "m" and units["columns"]["mass"] == "kg"
    assert units["columns"]["risk_time_elbow_pull_min"] == "min"


def test_bad_population_input_is_refused_before_work():
    with pytest.raises(ValueError, match="sampled k_shoulder must be > 0"):
        jf.population_risk(TASK, jf.Population(k_shoulder=jf.Normal(0.1, 1.0)), n=100)
    with pytest.raises(ValueError, match="'k_wrist' is not one of"):
        jf.population_risk(TASK, jf.Population(k_wrist=1.0), n=10)
    with pytest.raises(ValueError, match="n must be an int >= 1"):
        jf.population_risk(TASK, jf.Population(), n=0)
    with pytest.raises(TypeError, match="Population or PopulationMix"):
        jf.population_risk(TASK, {"k_shoulder": 1.0}, n=10)


# compile-heavy: with the slow set (default suite < 3 min); ScaledStrength: test_transforms
@pytest.mark.slow
def test_sweep_varies_strength_like_a_scaled_strength_model():
    res = jf.sweep({"strength_shoulder": [0.8, 1.25]}, fixed={"k_shoulder": 1.0})
    for i, f in enumerate((0.8, 1.25)):
        s = jf.periodic_summary(
            TASK,
            jf.winter_operator(),
            jf.Ma2009(1.0, 0.24),
            jf.ScaledStrength(jf.ChaffinStrength(), [f, 1.0]),
        )
        np.testing.assert_allclose(res.risk_time[i], np.asarray(s.risk_time), rtol=1e-12)
    with pytest.raises(ValueError, match="strength factor must be > 0"):
        jf.ScaledStrength(jf.ChaffinStrength(), [0.0, 1.0])


@pytest.mark.slow
def test_sweep_with_a_population_matches_population_risk_case_by_case():
    pop = jf.Population.preset("female")
    axes = {"p0_x": [0.1, 0.25]}
    fixed = {"minutes": 480.0, "amplitude": 0.2, "p0_z": -0.15}
    res = jf.sweep(axes, fixed=fixed, population=pop, n=200, key=5, quantile=0.25)
    assert res.population["quantile"] == 0.25
    for i, x in enumerate((0.1, 0.25)):
        task = jf.Task(p0=(x, -0.15), pf=(x + 0.2, -0.15), duration=8 * 3600.0)
        ref = jf.population_risk(task, pop, n=200, key=5)
        assert res.population["at_risk_fraction"][i] == pytest.approx(ref.any_at_risk_fraction)
        assert res.population["unable_fraction"][i] == pytest.approx(ref.unable_fraction)
        assert res.population["risk_time_quantile"][i] == pytest.approx(
            ref.percentiles["earliest"][25], rel=1e-12
        )
    rows = res.rows()
    assert rows[0]["risk_time_p25_min"] == pytest.approx(
        res.population["risk_time_quantile"][0] / 60.0
    )


def test_sweep_population_conflicts_are_refused():
    pop = jf.Population(stature=jf.Normal(1.7, 0.07))
    with pytest.raises(ValueError, match="stature: given by the population and by the sweep"):
        jf.sweep({"stature": [1.6, 1.8]}, population=pop)
    with pytest.raises(ValueError, match="sex: the population gives"):
        jf.sweep({"sex": ["male", "female"]}, population=pop)
    with pytest.raises(ValueError, match="quantile must be in"):
        jf.sweep({"p0_x": [0.3]}, population=pop, quantile=1.5)


@pytest.mark.slow  # compile-heavy (default suite < 3 min); one operator: test_periodic
def test_a_lunch_only_pauses_ma2009_for_every_operator():
    """Ma2009 does not recover: with a lunch of L s after whole cycles, every sampled
    operator's risk times are those of the lunch-free shift L s shorter, shifted by L where
    they fall after the lunch starts (the same operators: the same key)."""
    light = {"p0": (0.3, 0.1), "pf": (0.4, 0.1), "push_force": 10.0, "pull_force": 5.0}
    lunch = jf.Task(duration=3 * 3600.0, **light, **jf.lunch_break("30min after 1h"))
    plain = jf.Task(duration=3 * 3600.0 - 1800.0, **light)
    pop = jf.Population.preset("male")
    with_lunch = jf.population_risk(lunch, pop, n=64, key=3)
    without = jf.population_risk(plain, pop, n=64, key=3)
    late = without.risk_time >= 3600.0
    want = np.where(late, without.risk_time + 1800.0, without.risk_time)
    np.testing.assert_allclose(with_lunch.risk_time, want, rtol=1e-12)
    assert np.isfinite(want).any() and (late & np.isfinite(want)).any()
    np.testing.assert_array_equal(with_lunch.at_risk_fraction, without.at_risk_fraction)
    assert with_lunch.duration == 3 * 3600.0

"""Hierarchical fit (`fit_population`): recovery of a known population, calibration over
cohorts drawn from the prior, the pooled limit, reproducibility, the file round trip, the
population built from the posterior, and bad input."""

import jax
import numpy as np
import pytest
from scipy.special import ndtri

import jaxfatigue as jf


def ma_et(k, f):
    """Ma's MET (s), written here independently: ln(1/f) / (k/60 · f), k in 1/min."""
    return np.log(1.0 / f) / (k / 60.0 * f)


def cohort(seed, n_subjects, holds, *, mu=(0.0, 0.0), sigma=(0.4, 0.3), tau=0.15, joints=(0, 1)):
    """A synthetic cohort: log k_i ~ N(mu, sigma) per joint, `holds` loads per joint in
    [0.15, 0.8], log ET ~ N(log MET, tau). Returns the data and the true k `(S, 2)`."""
    rng = np.random.default_rng(seed)
    k = np.exp(np.asarray(mu) + np.asarray(sigma) * rng.standard_normal((n_subjects, 2)))
    rows = []
    for i in range(n_subjects):
        for j in joints:
            for f in rng.uniform(0.15, 0.8, holds):
                rows.append((f"s{i:02d}", j, f, ma_et(k[i, j], f) * np.exp(tau * rng.normal())))
    subject, joint, f, et = zip(*rows, strict=True)
    return jf.EnduranceData(np.array(joint), np.array(f), np.array(et), subject=list(subject)), k


SMALL = dict(num_warmup=300, num_samples=300, num_chains=2)
# The Ma2009 cohort whose diagnostics are asserted: 1000 + 1000 draws (after the compile,
# ~2 s a fit) at target_accept_prob 0.99. With 300 + 300 at the default 0.9 this informative
# cohort (3 holds per joint, tau = 0.15) gave 1-2 divergent transitions and R-hat up to 1.06
# (keys 1-4, jax 0.10.2 / numpyro 0.22); with these settings keys 1-4 gave none, R-hat
# <= 1.011 and a bulk ESS >= 286.
DIAGNOSED = dict(num_warmup=1000, num_samples=1000, num_chains=2, target_accept_prob=0.99)


@pytest.fixture(scope="module")
def fitted():
    data, k = cohort(0, 10, 3, mu=(np.log(1.02), np.log(0.96)), sigma=(0.45, 0.3))
    return data, k, jf.fit_population(jf.Ma2009(1.0, 1.0), data, key=1, **DIAGNOSED)


@pytest.mark.slow  # compile-heavy: with the slow set (default suite < 5 min)
def test_recovers_the_population_and_the_subjects(fitted):
    _, k, res = fitted
    assert res.names == ("k_shoulder", "k_elbow")
    assert res.theta.shape == (2, 1000, 10, 2)
    pop = res.population()
    for n, true in (("k_shoulder", 1.02), ("k_elbow", 0.96)):
        lo, hi = pop[n]["median_ci95"]
        assert lo < true < hi, (n, pop[n])
        assert lo < pop[n]["median"] < hi
    # Each subject's k: with 3 holds of noise τ = 0.15 (log s) per joint, log k is known to
    # about 0.15 / √3 ≈ 0.09; the posterior means are that close to the truth (RMS), and
    # none is off by more than 0.4 (a subject mixed up with another would be ~0.5 off).
    err = np.log(res.subject_mean()) - np.log(k)
    assert np.sqrt(np.mean(err**2)) < 0.15, err
    assert np.max(np.abs(err)) < 0.4, err
    assert res.r_hat_max < 1.05
    assert res.ess_bulk_min > 100
    assert res.divergences == 0
    assert not any("divergent" in w or "cannot be computed" in w for w in res.warnings())


@pytest.mark.slow  # compile-heavy: with the slow set (default suite < 5 min)
def test_curves_bracket_the_data_and_the_closed_form(fitted):
    data, _, res = fitted
    c = res.curves
    assert c.joints == ("shoulder", "elbow")
    assert c.median.shape == (2, 3, c.relative_load.size)
    assert np.all(c.median[:, 0] < c.median[:, 1]) and np.all(c.median[:, 1] < c.median[:, 2])
    # The median subject's curve is Ma's MET at the posterior median of exp(μ).
    pop = res.population()
    med_k = pop["k_shoulder"]["median"]
    np.testing.assert_allclose(c.median[0, 1], ma_et(med_k, c.relative_load), rtol=0.02)
    # The predictive band (a new subject) is wider than the median's credible band, and
    # holds most of the data.
    assert np.all(c.predictive[:, 2] - c.predictive[:, 0] > c.median[:, 2] - c.median[:, 0])
    f, et, j = (np.asarray(x) for x in (data.relative_load, data.endurance_time, data.joint))
    inside = []
    for i in range(len(f)):
        lo = np.interp(f[i], c.relative_load, c.predictive[j[i], 0])
        hi = np.interp(f[i], c.relative_load, c.predictive[j[i], 2])
        inside.append(lo <= et[i] <= hi)
    assert np.mean(inside) > 0.85


@pytest.mark.slow
def test_same_key_same_draws_and_another_key_others(fitted):
    data, _, res = fitted
    again = jf.fit_population(jf.Ma2009(1.0, 1.0), data, key=1, **DIAGNOSED)
    np.testing.assert_array_equal(again.mu, res.mu)
    other = jf.fit_population(jf.Ma2009(1.0, 1.0), data, key=jax.random.PRNGKey(2), **DIAGNOSED)
    assert not np.array_equal(other.mu, res.mu)


@pytest.mark.slow  # compile-heavy: with the slow set (default suite < 5 min)
def test_a_second_cohort_of_the_same_shapes_compiles_nothing(fitted, caplog):
    # The sampler is one program per settings and data shapes, the data its arguments: a
    # new cohort of the same shapes only runs it (NumPyro's MCMC driver compiled its loop
    # again at every run).
    other, _ = cohort(5, 10, 3, mu=(0.2, -0.1), sigma=(0.45, 0.3))
    with jax.log_compiles(), caplog.at_level("WARNING"):
        caplog.clear()
        res = jf.fit_population(jf.Ma2009(1.0, 1.0), other, key=3, **DIAGNOSED)
    compiled = [r.getMessage() for r in caplog.records if "Compiling" in r.getMessage()]
    assert compiled == []
    assert res.mu.shape == (2, 1000, 2) and np.all(np.isfinite(res.mu))


@pytest.mark.slow  # compile-heavy: with the slow set (default suite < 5 min)
def test_json_summary(fitted):
    _, _, res = fitted
    d = res.to_dict()
    assert set(d) == {"population", "subjects", "diagnostics", "units"}
    assert set(d["population"]["k_elbow"]) == {"median", "median_ci95", "gsd", "gsd_ci95"}
    assert set(d["subjects"]["s03"]["k_shoulder"]) == {"mean", "sd"}
    assert d["units"] == {"k_shoulder": "1/min", "k_elbow": "1/min"}
    assert d["diagnostics"]["divergences"] == 0


@pytest.mark.slow  # compile-heavy: with the slow set (default suite < 5 min)
def test_netcdf_round_trip_and_population_from_it(fitted, tmp_path):
    _, _, res = fitted
    path = res.to_netcdf(tmp_path / "post.nc")
    post = jf.io.load_posterior(path)
    assert post.names == res.names
    np.testing.assert_array_equal(post.mu["k_elbow"], res.mu[..., 1].ravel())
    np.testing.assert_array_equal(post.sigma["k_shoulder"], res.sigma[..., 0].ravel())
    pop = jf.Population.from_posterior(post, base=jf.Population.preset("female"))
    assert isinstance(pop.get("k_shoulder"), jf.PosteriorPredictive)
    assert isinstance(pop.get("stature"), jf.Normal)  # the base's other parameters stay
    # Sampled k: its median and log-spread follow the posterior predictive, computed here
    # from the draws directly.
    rng = np.random.default_rng(0)
    mu, sigma = res.mu[..., 0].ravel(), res.sigma[..., 0].ravel()
    direct = np.exp(
        mu[idx := rng.integers(0, mu.size, 200_000)] + sigma[idx] * rng.standard_normal(200_000)
    )
    sampled = pop.sample(50_000, 3)["k_shoulder"]
    for q in (0.1, 0.5, 0.9):
        assert np.quantile(sampled, q) == pytest.approx(np.quantile(direct, q), rel=0.02)


@pytest.mark.slow  # compile-heavy: with the slow set (default suite < 5 min)
def test_population_table_from_fit(fitted, tmp_path):
    _, _, res = fitted
    path = str(res.to_netcdf(tmp_path / "post.nc"))
    pop = jf.population_from_table({"sex": "male", "from_fit": path, "stature": 1.8})
    assert isinstance(pop.get("k_elbow"), jf.PosteriorPredictive)
    assert pop.get("stature") == 1.8
    with pytest.raises(ValueError, match="k_elbow is given both"):
        jf.population_from_table({"from_fit": path, "k_elbow": 1.0})
    with pytest.raises(FileNotFoundError, match="does not exist"):
        jf.population_from_table({"from_fit": str(tmp_path / "nope.nc")})
    (tmp_path / "bad.nc").write_text("not netcdf")
    with pytest.raises(ValueError, match="not a posterior"):
        jf.io.load_posterior(tmp_path / "bad.nc")


def test_posterior_predictive_of_one_draw_is_the_lognormal():
    d = jf.PosteriorPredictive([np.log(1.2)], [0.4])
    u = np.array([0.01, 0.2, 0.5, 0.8, 0.99])
    np.testing.assert_allclose(d.ppf(u), 1.2 * np.exp(0.4 * ndtri(u)), rtol=1e-4)
    with pytest.raises(ValueError, match="sigma > 0"):
        jf.PosteriorPredictive([0.0], [0.0])


@pytest.mark.slow
def test_equal_subjects_give_the_pooled_estimate():
    # σ → 0: every subject has the same k; the population median is the pooled fit's k.
    data, _ = cohort(5, 10, 3, mu=(np.log(1.1), np.log(0.8)), sigma=(0.0, 0.0), tau=0.15)
    res = jf.fit_population(jf.Ma2009(1.0, 1.0), data, key=0, **SMALL)
    pooled = jf.EnduranceData(data.joint, data.relative_load, data.endurance_time)
    single = jf.fit(jf.Ma2009(1.0, 1.0), pooled)
    pop = res.population()
    for i, n in enumerate(res.names):
        value, se = float(single.value[0, i]), float(single.stderr[0, i])
        assert abs(pop[n]["median"] - value) < se, (n, pop[n]["median"], value, se)
        assert pop[n]["gsd"] < 1.15  # no spread found


@pytest.mark.slow
def test_calibration_over_cohorts_drawn_from_the_prior():
    # Simulation-based calibration in miniature: 20 cohorts, each with (μ, σ, τ) drawn from
    # the default hyperpriors. With a correct sampler the true median lies in its 95 %
    # interval with probability 0.95: over 20 cohorts the count X ~ Binomial(20, 0.95), and
    # P(X <= 15) = 1.6 %; the central 50 % interval: X50 ~ Binomial(20, 0.5), and
    # P(X50 < 5 or X50 > 15) = 4.1 %.
    rng = np.random.default_rng(42)
    hits95 = hits50 = 0
    for c in range(20):
        mu = rng.normal(0.0, 2.0)  # prior centre log(1.0)
        sigma = abs(rng.normal(0.0, 1.0))
        tau = abs(rng.normal(0.0, 1.0))
        data, _ = cohort(100 + c, 8, 4, mu=(mu, 0.0), sigma=(sigma, 0.0), tau=tau, joints=(0,))
        res = jf.fit_population(
            jf.Ma2009(1.0, 1.0), data, params=["k_shoulder"], key=c,
            num_warmup=400, num_samples=400, num_chains=2,
        )  # fmt: skip
        draws = res.mu[..., 0].ravel()
        lo, hi = np.quantile(draws, [0.025, 0.975])
        q1, q3 = np.quantile(draws, [0.25, 0.75])
        hits95 += lo < mu < hi
        hits50 += q1 < mu < q3
    assert hits95 >= 16, hits95
    assert 5 <= hits50 <= 15, hits50


@pytest.mark.slow
def test_three_compartment_rates_are_identified():
    # 3CC elbow F and R per subject (the closed form of the ODE's hold), from holds at
    # several loads: the population median of F lies in its interval.
    rng = np.random.default_rng(3)
    rows = []
    for i in range(8):
        F = 0.00912 * np.exp(0.3 * rng.normal())
        m = jf.ThreeCompartment(F_elbow=F)
        for f in (0.2, 0.35, 0.5, 0.7, 0.9):
            et = float(m.hold_endurance_time(1, f)) * np.exp(0.05 * rng.normal())
            rows.append((f"s{i}", 1, f, et))
    s, j, f, et = zip(*rows, strict=True)
    data = jf.EnduranceData(np.array(j), np.array(f), np.array(et), subject=list(s))
    res = jf.fit_population(
        jf.ThreeCompartment(), data, params=["F_elbow", "R_elbow"], key=0, **SMALL
    )
    assert res.units == ("1/s", "1/s")
    lo, hi = res.population()["F_elbow"]["median_ci95"]
    assert lo < 0.00912 < hi


@pytest.mark.slow
def test_the_ode_predictor_equals_the_closed_form_with_its_gradient():
    # The forward-mode wrapped diffrax path (models without a closed form, capacity data)
    # against the closed form, in value and in jax.grad.
    from jaxfatigue._fit._fit import stack_data
    from jaxfatigue._hierarchical._likelihood import Predictor

    data, _ = cohort(7, 2, 3)
    d = jax.tree_util.tree_map(lambda x: x[0], stack_data(data)[0])
    names = ("k_shoulder", "k_elbow")
    exact = Predictor(names, "exact", ())
    ode = Predictor(names, "ode", (86400.0, 1e-11, 1e-11, 100_000))
    theta = jax.numpy.array([1.3, 0.7])
    base = jf.Ma2009()
    np.testing.assert_allclose(ode(base, theta, d), exact(base, theta, d), rtol=1e-9)

    def total(p, t):
        return jax.numpy.sum(p(base, t, d) ** 2)

    np.testing.assert_allclose(
        jax.grad(lambda t: total(ode, t))(theta),
        jax.grad(lambda t: total(exact, t))(theta),
        rtol=1e-7,
    )


@pytest.mark.parametrize(
    "change, match",
    [
        (dict(num_samples=0), "num_samples must be an int >= 4"),
        (dict(num_warmup=0), "num_warmup must be an int >= 1"),
        (dict(num_chains=0), "num_chains must be an int >= 1"),
        (dict(params=["k_knee"]), "has no scalar parameter 'k_knee'"),
        (dict(priors={"mu_k_knee": None}), "unknown site 'mu_k_knee'"),
        (dict(target_accept_prob=1.0), "target_accept_prob must be in"),
    ],
)
def test_bad_options(change, match):
    data, _ = cohort(0, 3, 2)
    with pytest.raises(ValueError, match=match):
        jf.fit_population(jf.Ma2009(), data, **{**SMALL, **change})


def test_bad_data_and_model():
    data, _ = cohort(0, 3, 2)
    one = jf.EnduranceData([0, 0, 1], [0.2, 0.4, 0.5], [300.0, 100.0, 80.0])
    with pytest.raises(ValueError, match="at least 2 subjects"):
        jf.fit_population(jf.Ma2009(), one)
    with pytest.raises(TypeError, match="model must be a fatigue model object"):
        jf.fit_population("ma2009", data)
    full = jf.EnduranceData([0, 0, 0, 0], [1.0, 0.5, 0.3, 0.4], [5.0, 80, 200, 150],
                            subject=["a", "a", "b", "b"])  # fmt: skip
    with pytest.raises(ValueError, match="cannot predict subject 'a'"):
        jf.fit_population(jf.Ma2009(), full, **SMALL)
    with pytest.raises(TypeError, match="numpyro distribution"):
        jf.fit_population(jf.Ma2009(), data, priors={"tau": 1.0}, **SMALL)


@pytest.mark.slow
def test_capacity_series_of_a_cohort():
    # Γcem series from `capacity_at` for 3 subjects (k differing) on a 40 s task, with
    # Gaussian noise of 0.2 N·m; a short NUTS run: finite draws, and the pooled median of
    # k_elbow (which the 20 cm task loads most) inside a factor of 1.5 of the truth's.
    task = jf.Task(duration=40.0)
    t = np.linspace(0.0, 40.0, 9)
    rng = np.random.default_rng(0)
    rows = []
    truth = [(1.2, 0.8), (1.0, 1.1), (0.8, 0.9)]
    for s, k in enumerate(truth):
        cem = np.asarray(jf.capacity_at(task, None, jf.Ma2009(*k), t))
        for i, ti in enumerate(t):
            for j in range(2):
                for g in range(2):
                    rows.append((j, g, ti, cem[i, j, g] + 0.2 * rng.normal(), f"s{s}"))
    j, g, ti, c, subject = zip(*rows, strict=True)
    data = jf.CapacityData(np.array(j), np.array(g), np.array(ti), np.array(c), list(subject))
    res = jf.fit_population(
        jf.Ma2009(1.0, 1.0), data, task=task, num_warmup=20, num_samples=10, num_chains=1,
        max_tree_depth=4, key=0,
    )  # fmt: skip
    assert res.kind == "capacity" and res.curves is None
    assert np.all(np.isfinite(res.theta)) and np.all(np.isfinite(res.tau))
    med = res.population()["k_elbow"]["median"]
    assert 0.93 / 1.5 < med < 0.93 * 1.5


@pytest.mark.slow
def test_the_samplers_capacity_predictor_rejects_a_failed_solve():
    """NUTS may leap into rates whose solve runs out of steps (R = 1e6 min⁻¹ here): the
    sampler's predictor gives NaN there (log-density -inf, a rejected divergence) instead of
    raising and ending the run; the starting-values check's predictor still raises."""
    import equinox as eqx
    import jax.numpy as jnp

    from jaxfatigue._hierarchical._likelihood import Predictor
    from jaxfatigue._solve.ode._simulate import simulation_options

    task = jf.Task(duration=60.0, rest_every=2, rest_duration=10.0)
    base = jf.MaRecovery()
    o = simulation_options(
        task, None, base, None, "phase", "variable", None, jf.Tolerances(1e-10, 1e-10)
    )
    static = ("phase", "variable", o.n, 1e-10, 1e-10, o.max_steps)
    d = {"t": jnp.array([0.0, 30.0, 60.0]), "joint": jnp.array([0, 0, 1])}
    d.update(group=jnp.array([0, 1, 0]), obs=jnp.ones(3))
    context = (o.task, o.operator, o.strength)

    def predict(throw):
        p = Predictor(("R_shoulder",), "capacity", static, throw)
        return eqx.filter_jit(lambda th: p(base, th, d, context))

    stiff = jnp.array([1e6])
    assert np.all(np.isnan(predict(False)(stiff)))
    with pytest.raises(Exception, match="maximum number of solver steps"):
        jax.block_until_ready(predict(True)(stiff))

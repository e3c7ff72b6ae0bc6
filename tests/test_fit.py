import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxfatigue as jf
from jaxfatigue._fit._fit import Residuals, _Problem, stack_data
from jaxfatigue._solve.ode._simulate import simulation_options

K_TRUE = (1.3, 0.7)  # min⁻¹


def met(k, f):
    """Ma et al. 2009: MET = −ln f / (k f), s for k in min⁻¹."""
    return -np.log(f) / (np.asarray(k) / 60.0 * f)


def endurance_data(ks, loads, sigma=0.0, seed=0):
    """One subject per row of `ks` (k_shoulder, k_elbow); log-normal noise of SD `sigma`."""
    rng = np.random.default_rng(seed)
    subj, joint, f, et = [], [], [], []
    for s, k in enumerate(np.atleast_2d(ks)):
        for j in range(2):
            noise = np.exp(sigma * rng.standard_normal(len(loads)))
            subj += [f"s{s}"] * len(loads)
            joint += [j] * len(loads)
            f += list(loads)
            et += list(met(k[j], np.asarray(loads)) * noise)
    return jf.EnduranceData(np.asarray(joint), f, et, subject=subj)


LOADS = np.linspace(0.1, 0.9, 9)


@pytest.mark.slow
def test_noise_free_data_are_recovered():
    data = endurance_data([K_TRUE], LOADS)
    for kwargs in (dict(), dict(loss="huber")):
        res = jf.fit(jf.Ma2009(), data, **kwargs)
        np.testing.assert_allclose(res.value[0], K_TRUE, rtol=1e-4)
        assert bool(res.converged[0])
        assert res.names == ("k_shoulder", "k_elbow")
        np.testing.assert_allclose(res.r2[0], 1.0, atol=1e-8)
        assert float(res.rmse[0]) < 1e-6
    fitted = res.subject_model(0)
    np.testing.assert_allclose([fitted.k_shoulder, fitted.k_elbow], K_TRUE, rtol=1e-4)
    assert res.params()["k_elbow"][0] == pytest.approx(K_TRUE[1], rel=1e-4)


@pytest.mark.slow
def test_standard_errors_rmse_and_r2_match_the_closed_form():
    """For Ma's model log MET = log(−ln f / f) − log(k/60): least squares in log time gives
    log k̂ = mean(log(−ln f/f) + log 60 − log ET) per joint, and the Laplace standard error
    SE(k̂) = k̂ σ̂ / √n_j with σ̂² = RSS / (n − p)."""
    data = endurance_data([K_TRUE], LOADS, sigma=0.3, seed=3)
    res = jf.fit(jf.Ma2009(), data)
    y = np.log(np.asarray(data.endurance_time))
    j = np.asarray(data.joint)
    c = np.log(-np.log(np.asarray(data.relative_load)) / np.asarray(data.relative_load) * 60.0)
    k_hat = np.array([np.exp(np.mean(c[j == i] - y[j == i])) for i in range(2)])
    r = c - np.log(k_hat[j]) - y
    sigma2 = np.sum(r**2) / (len(y) - 2)
    se = k_hat * np.sqrt(sigma2 / np.array([np.sum(j == 0), np.sum(j == 1)]))
    np.testing.assert_allclose(res.value[0], k_hat, rtol=1e-7)
    np.testing.assert_allclose(res.stderr[0], se, rtol=1e-5)
    np.testing.assert_allclose(res.rmse[0], np.sqrt(np.mean(r**2)), rtol=1e-6)
    np.testing.assert_allclose(
        res.r2[0], 1 - np.sum(r**2) / np.sum((y - y.mean()) ** 2), rtol=1e-6
    )


@pytest.mark.slow
def test_two_standard_errors_cover_the_truth_in_90_percent_of_50_repetitions():
    """50 seeded noisy data sets (log-normal, SD 0.25, 20 loads per joint), fitted as one
    cohort: k ± 2·SE must contain the true k in at least 45 of 50 for each joint."""
    reps = 50
    data = endurance_data(np.tile(K_TRUE, (reps, 1)), np.linspace(0.05, 0.95, 20), 0.25, 11)
    res = jf.fit(jf.Ma2009(), data)
    assert bool(np.all(res.converged))
    covered = np.abs(np.asarray(res.value) - np.array(K_TRUE)) <= 2 * np.asarray(res.stderr)
    assert np.all(covered.sum(axis=0) >= 45), covered.sum(axis=0)


@pytest.mark.slow
def test_cohort_fit_equals_per_subject_fits():
    ks = [(0.8, 1.9), (1.5, 0.4), (2.2, 1.1)]
    data = endurance_data(ks, LOADS, sigma=0.2, seed=5)
    cohort = jf.fit(jf.Ma2009(), data)
    assert cohort.subjects == ("s0", "s1", "s2")
    for s in range(3):
        mask = np.asarray(data.subject_index) == s
        one = jf.EnduranceData(
            np.asarray(data.joint)[mask],
            np.asarray(data.relative_load)[mask],
            np.asarray(data.endurance_time)[mask],
        )
        single = jf.fit(jf.Ma2009(), one)
        np.testing.assert_allclose(cohort.value[s], single.value[0], rtol=1e-7)
        np.testing.assert_allclose(cohort.stderr[s], single.stderr[0], rtol=1e-5)


@pytest.mark.slow
def test_loss_gradient_through_diffrax_matches_finite_differences():
    data = endurance_data([K_TRUE], LOADS, sigma=0.2, seed=1)
    stacked, _ = stack_data(data)
    d = {k: v[0] for k, v in stacked.items()}
    pb = _Problem(
        jf.Ma2009(),
        Residuals("endurance", {}, (86400.0, 1e-11, 1e-11, 4096)),
        ("k_shoulder", "k_elbow"),
        "least_squares",
        0.1,
    )
    u = jnp.log(jnp.array([0.9, 1.1]))
    _, g = pb.value_and_grad(u, d)
    h = 1e-5
    fd = [(pb.loss_u(u + h * e, d) - pb.loss_u(u - h * e, d)) / (2 * h) for e in jnp.eye(2)]
    np.testing.assert_allclose(g, fd, rtol=1e-6)


@pytest.mark.slow
def test_a_failed_trial_solve_is_a_rejected_point_not_an_error():
    """A line-search trial point with a stiff rate (R = 1e6 min⁻¹: the solver's step budget
    runs out) predicts NaN, a loss the search rejects, instead of raising and ending the whole
    fit; where the solve succeeds the prediction is the throwing one's (= `capacity_at`), and
    the throwing residuals (a fit's start) still raise with the solver's message."""
    task = jf.Task(duration=60.0, rest_every=2, rest_duration=10.0)
    o = simulation_options(
        task, None, jf.MaRecovery(), None, "phase", "variable", None, jf.Tolerances(1e-10, 1e-10)
    )
    opts = {"task": o.task, "operator": o.operator, "strength": o.strength}
    static = ("phase", "variable", o.n, 1e-10, 1e-10, o.max_steps)
    t = np.array([0.0, 30.0, 60.0])
    d = {"t": jnp.asarray(t), "joint": jnp.array([0, 0, 1]), "group": jnp.array([0, 1, 0])}
    d["obs"] = jnp.ones(3)
    searching = eqx.filter_jit(lambda m: Residuals("capacity", opts, static, False).predict(m, d))
    stiff, fine = jf.MaRecovery(R_shoulder=1e6), jf.MaRecovery(k_shoulder=1.3, R_elbow=0.2)
    assert np.all(np.isnan(searching(stiff)[0]))
    cem = np.asarray(jf.capacity_at(task, None, fine, t, tolerances=jf.Tolerances(1e-10, 1e-10)))
    np.testing.assert_allclose(searching(fine)[0], cem[[0, 1, 2], [0, 0, 1], [0, 1, 0]], rtol=1e-9)
    throwing = eqx.filter_jit(lambda m: Residuals("capacity", opts, static).predict(m, d))
    with pytest.raises(Exception, match="maximum number of solver steps"):
        jax.block_until_ready(throwing(stiff))


@pytest.mark.slow
def test_fixed_parameters_and_adam():
    data = endurance_data([K_TRUE], LOADS)
    res = jf.fit(jf.Ma2009(k_elbow=K_TRUE[1]), data, params=["k_shoulder"])
    assert res.names == ("k_shoulder",)
    np.testing.assert_allclose(res.value[0, 0], K_TRUE[0], rtol=1e-4)
    np.testing.assert_allclose(res.model.k_elbow, K_TRUE[1])
    adam = jf.fit(jf.Ma2009(), data, optimizer="adam", learning_rate=0.1, max_steps=150)
    hist = np.asarray(adam.loss_history[0])
    assert hist[-1] < 1e-3 * hist[0]
    np.testing.assert_allclose(adam.value[0], K_TRUE, rtol=1e-2)


@pytest.mark.slow
def test_progress_is_reported_per_chunk():
    seen = []
    jf.fit(
        jf.Ma2009(),
        endurance_data([K_TRUE], LOADS, 0.1),
        chunk=1,
        progress=lambda *a: seen.append(a),
    )
    assert seen and seen[0] == (1, 200) and all(b == 200 for _, b in seen)


@pytest.mark.slow
def test_capacity_series_are_recovered():
    """Synthetic Γcem series from `capacity_at` at known k, refitted from k = 0.17 / 0.24."""
    task = jf.Task(duration=40.0)
    t = np.linspace(0.0, 40.0, 17)
    model = jf.Ma2009(*K_TRUE)
    cem = np.asarray(jf.capacity_at(task, None, model, t))
    rows = [(j, g, ti, cem[i, j, g]) for i, ti in enumerate(t) for j in range(2) for g in range(2)]
    data = jf.CapacityData(*(np.asarray(c) for c in zip(*rows, strict=True)))
    res = jf.fit(jf.Ma2009(), data, task=task)
    np.testing.assert_allclose(res.value[0], K_TRUE, rtol=1e-4)
    assert bool(res.converged[0])


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(params=["k_knee"]), "has no scalar parameter 'k_knee'"),
        (dict(params=[]), "at least one parameter"),
        (dict(params=["k_elbow", "k_elbow"]), "must not repeat"),
        (dict(loss="l1"), "loss must be one of"),
        (dict(optimizer="sgd"), "optimizer must be one of"),
        (dict(huber_delta=0.0), "huber_delta must be > 0"),
        (dict(max_steps=0), "max_steps and chunk must be >= 1"),
    ],
)
def test_bad_options(kwargs, match):
    with pytest.raises(ValueError, match=match):
        jf.fit(jf.Ma2009(), endurance_data([K_TRUE], LOADS), **kwargs)


@pytest.mark.slow
def test_bad_data():
    shoulder_only = jf.EnduranceData(["shoulder"] * 3, [0.2, 0.5, 0.8], [300.0, 80.0, 20.0])
    with pytest.raises(ValueError, match="k_elbow cannot be identified: the data have no elbow"):
        jf.fit(jf.Ma2009(), shoulder_only, params=["k_shoulder", "k_elbow"])
    res = jf.fit(jf.Ma2009(), shoulder_only)  # default: only the joints present
    assert res.names == ("k_shoulder",)
    two = jf.EnduranceData(["shoulder"] * 2, [0.2, 0.5], [300.0, 80.0], subject=["a", "a"])
    with pytest.raises(ValueError, match="subject 'a' has 2 data points for 2 free"):
        jf.fit(
            jf.Ma2009(),
            jf.EnduranceData(["shoulder", "elbow"], [0.2, 0.5], [300.0, 80.0], subject=["a", "a"]),
        )
    assert two.subjects == ("a",)
    full = jf.EnduranceData(["shoulder"] * 3, [0.2, 0.5, 1.0], [300.0, 80.0, 5.0])
    with pytest.raises(ValueError, match="endurance time is 0 at relative_load = 1"):
        jf.fit(jf.Ma2009(), full)
    with pytest.raises(TypeError, match="data must be EnduranceData or CapacityData"):
        jf.fit(jf.Ma2009(), {"joint": [0]})


def test_small_spd_inverse_is_exact_and_flags_indefinite_matrices():
    from jaxfatigue._fit._fit import _spd_inverse

    rng = np.random.default_rng(0)
    for p in (1, 2, 3):
        m = rng.standard_normal((p, p))
        a = m @ m.T + p * np.eye(p)
        inv, pd = _spd_inverse(jnp.asarray(a))
        np.testing.assert_allclose(inv, np.linalg.inv(a), rtol=1e-12, atol=1e-14)
        assert bool(pd)
    assert not bool(_spd_inverse(jnp.array([[1.0, 2.0], [2.0, 1.0]]))[1])


@pytest.mark.slow
def test_repeated_rows_give_no_standard_error():
    # Four copies of one hold per joint: the fit is exact, but repeats carry nothing on
    # the residual variance, so the standard error cannot be estimated (it was ± 1.65e-14).
    one = endurance_data([K_TRUE], [0.4])
    data = jf.EnduranceData(
        np.repeat(np.asarray(one.joint), 4), np.repeat(np.asarray(one.relative_load), 4),
        np.repeat(np.asarray(one.endurance_time), 4),
    )  # fmt: skip
    with pytest.warns(UserWarning, match="standard errors cannot be estimated"):
        res = jf.fit(jf.Ma2009(), data)
    np.testing.assert_allclose(res.value[0], K_TRUE, rtol=1e-6)
    assert np.all(np.isnan(np.asarray(res.stderr[0])))

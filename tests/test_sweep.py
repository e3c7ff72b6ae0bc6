"""`sweep`: against a loop of `simulate`, invalid cases, chunking, sharding, export, errors."""

import dataclasses
import json
import os
import subprocess
import sys

import numpy as np
import pytest

import jaxfatigue as jf
from jaxfatigue._batch import _engine as _sweep_engine

CASES = {  # a list of cases (grid=False): random-ish but reachable, 2-minute shifts
    "p0_x": [0.35, 0.42, 0.3],
    "p0_z": [0.1, -0.05, 0.2],
    "amplitude": [0.15, 0.2, 0.1],
    "push_force": [25.0, 15.0, 30.0],
    "k_shoulder": [8.0, 10.0, 7.0],
    "k_elbow": [9.0, 6.0, 12.0],
    "mode": ["phase", "torque_direction", "phase"],
}
FIXED = {"minutes": 2.0}


def _simulate_loop(cases, operator, **kw):
    out = []
    for i in range(len(cases["p0_x"])):
        p0 = np.array([cases["p0_x"][i], cases["p0_z"][i]])
        task = jf.Task(
            p0=p0,
            pf=p0 + np.array([cases["amplitude"][i], 0.0]),
            push_force=cases["push_force"][i],
            duration=120.0,
        )
        model = jf.Ma2009(cases["k_shoulder"][i], cases["k_elbow"][i])
        out.append(
            jf.simulate(
                task, operator, model, assignment=jf.Assignment(cases["mode"][i]), **kw
            ).summary
        )
    return out


@pytest.mark.slow
def test_sweep_equals_a_loop_of_simulate(operator):
    ode = jf.sweep(CASES, fixed=FIXED, grid=False, method="ode")
    fast = jf.sweep(CASES, fixed=FIXED, grid=False)
    assert fast.method == "periodic" and ode.method == "ode"
    loop = _simulate_loop(CASES, operator)
    for i, s in enumerate(loop):
        # The ODE engine is simulate itself, batched (with more phases allocated, so the
        # solver's steps differ near the |Γ| kinks: 1e-7, as in test_simulate's vmap test).
        np.testing.assert_allclose(ode.cem_final[i], s.cem_final, rtol=1e-7)
        np.testing.assert_allclose(ode.risk_time[i], s.risk_time, rtol=1e-7)
        np.testing.assert_allclose(ode.torque_peak[i], s.torque_peak, rtol=1e-9)
        # The fast path: exact, so within simulate's own error (rtol 1e-10 per step; the
        # risk crossing interpolated linearly on 65 samples per phase).
        np.testing.assert_allclose(fast.cem_final[i], s.cem_final, rtol=1e-5)
        np.testing.assert_allclose(fast.risk_time[i], s.risk_time, rtol=1e-5)
        np.testing.assert_allclose(fast.mvc_initial[i], s.mvc_initial, rtol=1e-12)
    assert np.isfinite(fast.risk_time).sum() >= 2  # the comparison covers crossings
    assert fast.valid.all() and fast.reason == ("", "", "")


def test_invalid_cases_are_flagged_and_leave_the_others_intact():
    good = {"p0_x": [0.4, 0.35], "p0_z": [0.1, 0.0], "k_shoulder": [1.0, 1.5]}
    mixed = {
        "p0_x": [0.4, 0.9, 0.35, 0.4, 0.0, float("nan")],
        "p0_z": [0.1, 0.1, 0.0, 0.1, 0.0, 0.1],
        "k_shoulder": [1.0, 1.0, 1.5, -2.0, 1.0, 1.0],
    }
    a = jf.sweep(good, grid=False)
    b = jf.sweep(mixed, grid=False)
    np.testing.assert_array_equal(b.valid, [True, False, True, False, False, False])
    np.testing.assert_array_equal(b.cem_final[[0, 2]], a.cem_final)
    np.testing.assert_array_equal(b.risk_time[[0, 2]], a.risk_time)
    assert np.isnan(b.cem_final[~b.valid]).all()
    assert "p0 = [0.9, 0.1] m is out of reach" in b.reason[1]
    assert "k_shoulder=-2.0" in b.reason[3]
    assert "p0 = [0, 0] m is out of reach" in b.reason[4]
    assert "non-finite p0_x=nan" in b.reason[5]
    assert b.reason[0] == b.reason[2] == ""


def test_path_through_the_inner_disc_is_flagged():
    r = jf.sweep({"p0_x": [-0.3], "p0_z": [0.0], "pf_x": [0.3], "pf_z": [0.0]}, grid=False)
    assert not r.valid[0] and "inner disc" in r.reason[0]


def _count_traces(monkeypatch) -> list:
    """A list that grows by one each time the sweep's case function is traced."""
    traces = []
    inner = _sweep_engine.evaluate_case

    def counting(*a, **k):
        traces.append(1)
        return inner(*a, **k)

    monkeypatch.setattr(_sweep_engine, "evaluate_case", counting)
    return traces


def test_chunked_equals_unchunked_and_no_recompilation(monkeypatch):
    axes = {"p0_x": {"start": 0.3, "stop": 0.45, "num": 4}, "p0_z": [0.0, 0.1, 0.2]}
    whole = jf.sweep(axes)
    traces = _count_traces(monkeypatch)
    seen = []
    parts = jf.sweep(axes, chunk=5, progress=lambda d, n: seen.append((d, n)))
    assert seen == [(5, 12), (10, 12), (12, 12)]
    np.testing.assert_array_equal(parts.cem_final, whole.cem_final)
    np.testing.assert_array_equal(parts.risk_time, whole.risk_time)
    n_traces = len(traces)
    jf.sweep({"p0_x": {"start": 0.31, "stop": 0.44, "num": 4}, "p0_z": [0.05, 0.1, 0.15]}, chunk=5)
    assert len(traces) == n_traces  # same shapes, new values: no new trace


def test_grid_layout_csv_and_xarray(tmp_path):
    r = jf.sweep({"p0_x": [0.3, 0.4, 0.9], "push_force": [10.0, 20.0]})
    assert r.shape == (3, 2) and len(r) == 6
    np.testing.assert_array_equal(r.values["p0_x"], [0.3, 0.3, 0.4, 0.4, 0.9, 0.9])
    np.testing.assert_array_equal(r.values["push_force"], [10, 20, 10, 20, 10, 20])
    assert r.grid("earliest_risk_time").shape == (3, 2)
    assert not r.valid[4:].any()
    path = tmp_path / "out.csv"
    r.to_csv(path)
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    assert header[:6] == [
        "p0_x", "push_force", "valid", "reason", "limiting_group", "earliest_risk_time_min",
    ]  # fmt: skip
    assert header[6:10] == [f"{j}_{g}_risk_time_min" for j in jf.JOINTS for g in jf.GROUPS]
    assert header[10:14] == [f"{j}_{g}_cem_final" for j in jf.JOINTS for g in jf.GROUPS]
    assert header[18:22] == [f"{j}_{g}_end_margin" for j in jf.JOINTS for g in jf.GROUPS]
    assert header[22:26] == [f"{j}_{g}_least_margin" for j in jf.JOINTS for g in jf.GROUPS]
    assert set(header) == set(r.column_units())  # every column has its unit
    units = json.loads((tmp_path / "out.csv.units.json").read_text(encoding="utf-8"))
    assert list(units["columns"]) == header and units["csv"] == "out.csv"
    assert units["columns"]["p0_x"] == "m" and units["columns"]["push_force"] == "N"
    assert units["columns"]["shoulder_push_risk_time_min"] == "min"
    assert units["columns"]["elbow_pull_cem_final"] == "N·m"
    assert len(lines) == 7
    row = lines[1].split(",")
    assert row[2] == "True" and row[5] == "" and row[6] == ""  # paper's k: no risk in 37 min
    assert float(row[10]) == pytest.approx(r.cem_final[0, 0, 0])
    # no risk reached: the limiting group is the one with the least margin over the shift
    margin = r.cem_final[0] / r.torque_peak[0] - 1
    least = r.least_margin[0]
    assert np.all(least >= margin - 1e-12)  # Ma2009: the end margin is its lower bound
    j, g = np.unravel_index(np.argmin(least), (2, 2))
    assert row[4] == f"{jf.JOINTS[j]} {jf.GROUPS[g]}"
    assert float(row[18 + 2 * j + g]) == pytest.approx(margin[j, g], rel=1e-12)
    assert float(row[22 + 2 * j + g]) == pytest.approx(least[j, g], rel=1e-12)
    assert r.limiting_group[4] == "" and np.isnan(r.end_margin[4]).all()  # out of reach
    ds = r.to_xarray()
    assert ds["cem_final"].shape == (3, 2, 2, 2)
    assert ds["cem_final"].attrs["units"] == "N·m" and ds["risk_time"].attrs["units"] == "s"
    assert ds["p0_x"].attrs["units"] == "m" and ds["push_force"].attrs["units"] == "N"
    np.testing.assert_array_equal(ds["p0_x"].values, [0.3, 0.4, 0.9])
    ds.to_netcdf(tmp_path / "out.nc")
    assert r.best() in (0, 1, 2, 3)


@pytest.mark.parametrize(
    ("axes", "fixed", "match"),
    [
        ({"p0_y": [0.1]}, {}, "unknown axes parameter 'p0_y'"),
        ({"p0_x": []}, {}, "axis 'p0_x' is empty"),
        ({"p0_x": ["a"]}, {}, "p0_x values must be numbers"),
        ({"mode": ["sideways"]}, {}, "mode must be one of"),
        ({"p0_x": {"start": 0.1, "stop": 0.2}}, {}, "start, stop and num"),
        ({"p0_x": [0.3]}, {"p0_x": 0.4}, "both fixed and swept"),
        ({"amplitude": [0.1]}, {"pf_x": 0.5}, "either amplitude"),
        ({"F_shoulder": [0.1]}, {}, "unknown axes parameter 'F_shoulder'"),
    ],
)
def test_bad_axes(axes, fixed, match):
    with pytest.raises(ValueError, match=match):
        jf.sweep(axes, fixed=fixed)


def test_bad_options():
    with pytest.raises(ValueError, match="method must be one of"):
        jf.sweep({"p0_x": [0.3]}, method="fast")
    with pytest.raises(ValueError, match=r"needs a model linear in Γcem.*got '3cc'"):
        jf.sweep({"p0_x": [0.3]}, model="3cc", method="periodic")
    with pytest.raises(ValueError, match="a list of cases needs axes of equal length"):
        jf.sweep({"p0_x": [0.3, 0.4], "p0_z": [0.1]}, grid=False)


@pytest.mark.slow
def test_other_models_use_the_ode_engine():
    axes, fixed = {"R_shoulder": [0.1, 0.5]}, {"minutes": 1.0}
    r = jf.sweep(axes, fixed=fixed, model="ma-recovery", method="ode")
    assert r.method == "ode" and r.valid.all()
    assert np.all(r.cem_final[1, 0] > r.cem_final[0, 0])  # faster shoulder recovery
    np.testing.assert_allclose(r.cem_final[1, 1], r.cem_final[0, 1], rtol=1e-6)  # elbow: same
    # MaRecovery is linear in Γcem: by default it takes the exact periodic path, which agrees.
    p = jf.sweep(axes, fixed=fixed, model="ma-recovery")
    assert p.method == "periodic"
    np.testing.assert_allclose(p.cem_final, r.cem_final, rtol=1e-8)
    # The three-compartment models take the piecewise engine by default, which agrees.
    t = jf.sweep({"minutes": [0.2]}, model="3cc")
    o = jf.sweep({"minutes": [0.2]}, model="3cc", method="ode")
    assert t.method == "piecewise" and o.method == "ode" and t.valid.all()
    np.testing.assert_allclose(t.cem_final, o.cem_final, rtol=1e-8)
    # No risk within 12 s: the piecewise engine's least margin (its closed forms at the
    # nodes) is the ODE's (257 samples per phase), and the sweep ranks by it.
    assert np.isfinite(t.least_margin).all() and not np.isfinite(t.risk_time).any()
    np.testing.assert_allclose(t.least_margin, o.least_margin, rtol=0, atol=1e-3)
    np.testing.assert_array_equal(t.margin, t.least_margin)
    np.testing.assert_array_equal(o.margin, o.least_margin)
    with pytest.raises(ValueError, match="method='piecewise' needs a three-compartment"):
        jf.sweep({"minutes": [0.2]}, model="ma2009", method="piecewise")
    # Other controller gains: diffrax by default; the piecewise engine flags them.
    g = jf.sweep({"LR": [10.0, 5.0]}, fixed={"minutes": 0.2}, model="3cc")
    assert g.method == "ode" and g.valid.all()
    f = jf.sweep({"LR": [10.0, 5.0]}, fixed={"minutes": 0.2}, model="3cc", method="piecewise")
    assert f.valid.tolist() == [True, False]
    assert "LD == LR" in f.reason[1]
    np.testing.assert_allclose(f.cem_final[0], g.cem_final[0], rtol=1e-8)


_SHARDED = """
import json, sys
import jax, numpy as np
import jaxfatigue as jf
assert len(jax.devices()) == 4, jax.devices()
r = jf.sweep({"p0_x": [0.3, 0.35, 0.4, 0.9, 0.45], "p0_z": [0.0, 0.1]}, chunk=3)
print(json.dumps({"cem": np.nan_to_num(r.cem_final, nan=-1.0).tolist(),
                  "risk": np.nan_to_num(r.risk_time, nan=-1.0, posinf=-2.0).tolist(),
                  "valid": r.valid.tolist()}))
"""


@pytest.mark.slow
def test_sharded_equals_single_device():
    env = {
        **os.environ,
        "XLA_FLAGS": "--xla_force_host_platform_device_count=4",
        "JAX_ENABLE_X64": "1",
    }
    out = subprocess.run(
        [sys.executable, "-c", _SHARDED],
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
        check=True,
    )
    got = json.loads(out.stdout.strip().splitlines()[-1])
    r = jf.sweep({"p0_x": [0.3, 0.35, 0.4, 0.9, 0.45], "p0_z": [0.0, 0.1]})
    np.testing.assert_array_equal(got["valid"], r.valid)
    np.testing.assert_allclose(got["cem"], np.nan_to_num(r.cem_final, nan=-1.0), rtol=1e-12)
    np.testing.assert_allclose(
        got["risk"], np.nan_to_num(r.risk_time, nan=-1.0, posinf=-2.0), rtol=1e-12
    )


def test_part_splits_the_cases():
    axes = {"p0_x": [0.3, 0.35, 0.4], "p0_z": [0.0, 0.1]}
    whole = jf.sweep(axes)
    a, b = jf.sweep(axes, part=(0, 2)), jf.sweep(axes, part=(1, 2))
    np.testing.assert_array_equal(np.concatenate([a.cem_final, b.cem_final]), whole.cem_final)
    with pytest.raises(ValueError, match="part must be"):
        jf.sweep(axes, part=(2, 2))


def _work_time(duration, period, every, rest):
    """Seconds of work in a shift of `duration` s with a rest of `rest` s after every `every`
    cycles of `period` s: a walk through the blocks, written here."""
    t = work = 0.0
    while t < duration:
        block = min(every * period if every else duration, duration - t)
        work, t = work + block, t + block + (rest if every else 0.0)
    return work


@pytest.mark.slow
def test_rest_schedules_per_case(operator, monkeypatch):
    """Cases with different rest specs and cycle periods each get their own schedule
    (`rest_schedule` with that case's period). Ma2009 does not recover, so each case's
    shift equals the rest-free shift of its work time (counted here)."""
    cases = {
        "rest": ["none", "30s every 1min", "30s every 1min", "20s every 3 cycles"],
        "t_push": [5.0, 4.0, 6.0, 5.0],
        "k_shoulder": [6.0, 6.0, 6.0, 6.0],
        "k_elbow": [8.0, 8.0, 8.0, 8.0],
    }
    traces = _count_traces(monkeypatch)
    res = jf.sweep(cases, fixed={"minutes": 4.0}, grid=False)
    assert res.valid.all()
    # One compiled group without rests, one for every schedule with rests (counts traced).
    assert len(traces) == 2
    for i in range(4):
        tp = cases["t_push"][i]
        rest = jf.rest_schedule(cases["rest"][i], jf.Task(t_push=tp, duration=240.0))
        work = _work_time(240.0, tp + 5.0, rest.get("rest_every", 0), rest.get("rest_duration", 0))
        assert (work < 240.0) == (i > 0)
        plain = jf.Task(t_push=tp, duration=work)
        s = jf.periodic_summary(plain, operator, jf.Ma2009(6.0, 8.0), jf.ChaffinStrength())
        np.testing.assert_allclose(res.cem_final[i], s.cem_final, rtol=1e-10)
    # The schedules differ: 1 min of 9 s or 11 s cycles is 6 or 5 cycles before each rest.
    assert not np.allclose(res.cem_final[1], res.cem_final[2])


@pytest.mark.slow
def test_a_float32_process_sweeps_with_the_presets_values_as_written():
    # The model's default k must not pass through float32 on the way into the float64 sweep
    # (0.17 became 0.1700000018 and Γcem(end) moved by 7e-9 relative).
    import subprocess
    import sys

    code = """
import jax
import jaxfatigue as jf
assert not jax.config.jax_enable_x64
r = jf.sweep({"p0_x": [0.2]}, fixed={"minutes": 60, "amplitude": 0.2, "p0_z": -0.1})
print(repr(float(r.cem_final[0, 0, 0])))
"""
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=240, check=True
    )
    task = jf.Task(p0=(0.2, -0.1), pf=(0.4, -0.1), duration=3600.0)
    s = jf.periodic_summary(task, jf.winter_operator(), jf.Ma2009(), jf.ChaffinStrength())
    assert float(out.stdout.strip().splitlines()[-1]) == pytest.approx(
        float(s.cem_final[0, 0]), rel=1e-13
    )


def test_limiting_group_is_the_first_at_risk():
    r = jf.sweep({"push_force": [10.0]}, fixed={"minutes": 60})
    risk = r.risk_time[0]
    j, g = np.unravel_index(np.argmin(risk), (2, 2))
    assert np.isfinite(risk[j, g])
    assert r.limiting_group == (f"{jf.JOINTS[j]} {jf.GROUPS[g]}",)
    assert r.end_margin[0, j, g] < 0  # at risk before the end: the end margin is negative
    assert r.least_margin[0, j, g] < 0  # and so is the least margin over the shift


def test_best_breaks_ties_by_the_least_margin_and_flags_the_box_edge():
    # paper's k, 37 min: no case reaches risk, so all tie on the risk time
    r = jf.sweep({"push_force": [10.0, 20.0, 30.0], "p0_x": [0.35, 0.4]})
    assert np.isinf(r.earliest_risk_time).all()
    np.testing.assert_array_equal(r.margin, r.least_margin)  # Ma2009: computed, all loaded
    least = np.min(r.least_margin.reshape(len(r), -1), axis=1)
    assert r.best() == int(np.argmax(least))
    i = r.best()
    k, m = np.unravel_index(i, r.shape)
    expected = tuple(
        n for n, idx, size in zip(r.names, (k, m), r.shape, strict=True) if idx in (0, size - 1)
    )
    assert r.on_bound(i) == expected
    assert r.on_bound(2 * 1 + 0) == ("p0_x",)  # push_force 20 is inside, p0_x 0.35 an edge


@pytest.mark.slow  # compile-heavy (default suite < 3 min); the CSV by the CLI: test_cli_sweep
def test_csv_is_what_the_csv_module_writes_and_limiting_group_follows_its_rule(tmp_path):
    """The column-wise writer against `csv.DictWriter` over `rows()` (invalid cases, text
    with commas, empty cells), and the vectorised `limiting_group` against the rule written
    here case by case, on random risk times and margins."""
    import csv
    import dataclasses
    import io

    def limiting_group(risk, margin):  # the first at risk, else the least margin, else none
        if np.isfinite(risk).any():
            j, g = np.unravel_index(np.argmin(risk), (2, 2))
        elif np.isfinite(margin).any():
            j, g = np.unravel_index(np.nanargmin(margin), (2, 2))
        else:
            return None
        return f"{jf.JOINTS[j]} {jf.GROUPS[g]}"

    r = jf.sweep({"p0_x": [0.3, 0.9], "sex": ["male", "female"]}, fixed={"minutes": 90})
    assert not r.valid.all() and any("," in x for x in r.reason)
    rows = r.rows()

    def dict_writer(floats):  # what the csv module writes, floats formatted by `floats`
        buf = io.StringIO(newline="")
        writer = csv.DictWriter(buf, fieldnames=list(rows[0]))
        writer.writeheader()
        for row in rows:
            fields = {k: floats(v) if type(v) is float else v for k, v in row.items()}
            writer.writerow({k: "" if v is None else v for k, v in fields.items()})
        return buf.getvalue().encode("utf-8")

    path = tmp_path / "r.csv"
    r.to_csv(path, digits=None)  # repr: the shortest text that reads back to the same float
    assert path.read_bytes() == dict_writer(repr)
    r.to_csv(path)  # default: 12 significant digits
    assert path.read_bytes() == dict_writer(lambda v: format(v, ".12g"))
    r.to_csv(path, digits=4)
    assert path.read_bytes() == dict_writer(lambda v: format(v, ".4g"))
    assert any(len(t) > 6 for t in dict_writer(repr).decode().replace("\r\n", ",").split(","))
    with pytest.raises(ValueError, match=r"digits must be None or an int in 1\.\.15, got 16"):
        r.to_csv(tmp_path / "never.csv", digits=16)
    assert not (tmp_path / "never.csv").exists()

    rng = np.random.default_rng(3)
    n = 400
    risk = np.where(rng.random((n, 2, 2)) < 0.7, np.inf, rng.uniform(10, 100, (n, 2, 2)))
    least = np.where(rng.random((n, 2, 2)) < 0.2, np.nan, rng.uniform(-1, 2, (n, 2, 2)))
    least[:5] = np.inf  # no group loaded: no margin, nothing at risk
    risk[:5] = np.inf
    valid = rng.random(n) < 0.9
    fake = dataclasses.replace(
        r,
        names=("p0_x",),
        values={"p0_x": np.zeros(n)},
        shape=None,
        valid=valid,
        reason=("",) * n,
        flags=np.zeros(n, int),
        mvc_initial=np.ones((n, 2, 2)),
        cem_final=np.ones((n, 2, 2)),
        risk_time=risk,
        peak_load=np.ones((n, 2, 2)),
        torque_peak=np.ones((n, 2, 2)),
        least_margin=least,
        population={},
    )
    margin = fake.margin
    want = tuple((limiting_group(risk[i], margin[i]) or "") if valid[i] else "" for i in range(n))
    assert fake.limiting_group == want
    assert "" in want[:5] and len(set(want)) == 5  # all four groups, and none


@pytest.mark.slow  # compile-heavy (≈ 70–80 s): with the slow set (default suite < 5 min)
def test_lunch_per_case(operator):
    """A `lunch` axis: each case equals the periodic path of the Task with that lunch (parsed
    with that case's cycle), and a lunch that does not end before the shift is flagged for
    its case alone, with the reason."""
    from jaxfatigue._batch._engine import batch_program

    light = {"p0_x": 0.3, "p0_z": 0.1, "pf_x": 0.4, "pf_z": 0.1, "push_force": 10.0}
    compiled = batch_program.cache_info().misses
    res = jf.sweep(
        {
            # A clock-time lunch (parsed per case: 360 and 400 cycles) and a count of cycles
            # that ends after the shift.
            "lunch": ["none", "30min after 1h", "2h after 1000 cycles"],
            "t_push": [5.0, 4.0],
        },
        fixed={"minutes": 180.0, "pull_force": 5.0, **light},
        model="ma-recovery",
    )
    # The periodic engine takes each case's lunch cycles traced: one program for the cases
    # without a lunch, one for every lunch (not one per cycle count; fewer if another test
    # of this worker built one already).
    assert batch_program.cache_info().misses - compiled <= 2
    assert res.valid.sum() == 4
    for i in (4, 5):
        assert "the lunch" in res.reason[i] and "must end before the shift does" in res.reason[i]
    model = jf.MaRecovery()
    for i, (spec, tp) in enumerate((s, t) for s in ("none", "30min after 1h") for t in (5.0, 4.0)):
        base = jf.Task(
            p0=(0.3, 0.1), pf=(0.4, 0.1), push_force=10.0, pull_force=5.0, t_push=tp,
            duration=10800.0,
        )  # fmt: skip
        task = dataclasses.replace(base, **jf.lunch_break(spec, base))
        ref = jf.periodic_summary(task, operator, model, jf.ChaffinStrength())
        np.testing.assert_allclose(res.cem_final[i], ref.cem_final, rtol=1e-12)
        np.testing.assert_allclose(res.least_margin[i], ref.least_margin, rtol=1e-12)
    # the lunch's recovery shows: the end capacity is above the lunch-free shift's
    assert (res.cem_final[2] > res.cem_final[0]).all()


@pytest.mark.slow
def test_three_compartment_lunch_takes_the_ode(operator):
    """The 3CC fast engine has one rest length: a sweep with a lunch runs its cases through
    diffrax (method 'ode' under 'auto'), and each equals `simulate` of its Task."""
    res = jf.sweep(
        {"p0_x": [0.35, 0.4]},
        fixed={"minutes": 6.0, "lunch": "1min after 2min"},
        model="3cc",
    )
    assert res.method == "ode" and res.valid.all()
    for i, x in enumerate((0.35, 0.4)):
        task = jf.Task(p0=(x, 0.1), duration=360.0, lunch_after=12, lunch_duration=60.0)
        ref = jf.simulate(
            task, operator, jf.ThreeCompartment(), tolerances=jf.Tolerances(1e-10, 1e-10)
        )
        np.testing.assert_allclose(res.cem_final[i], ref.summary.cem_final, rtol=1e-8)


def test_cases_are_grouped_by_their_static_options_in_order_of_appearance():
    from jaxfatigue._sweep._sweep import group_cases

    rng = np.random.default_rng(3)
    n = 500
    sex = rng.choice(np.array(["male", "female"], dtype=object), n)
    mode = rng.choice(np.array(["phase", "torque_direction"], dtype=object), n)
    every = rng.choice([0, 3, 12], n)
    lunch = rng.choice([0, 1], n)
    groups = group_cases((sex, mode, every, lunch))
    expected = {}  # a plain loop over the cases
    for i in range(n):
        expected.setdefault((sex[i], mode[i], int(every[i]), int(lunch[i])), []).append(i)
    assert list(groups) == list(expected)
    for key, idx in expected.items():
        np.testing.assert_array_equal(groups[key], idx)
        assert all(type(v) in (str, int) for v in key)


@pytest.mark.slow  # ≈ 25–30 s, the second pass's program: with the slow set (default < 5 min)
def test_cases_with_more_torque_zeros_take_a_second_pass(monkeypatch):
    # Case 0: the push phase's elbow torque changes sign twice (found by a sign scan of
    # random layouts, ≈ 0.3 % of them); case 1: no torque zero at all.
    cases = {
        "p0_x": [0.42, 0.35],
        "p0_z": [-0.03, 0.1],
        "pf_x": [0.62, 0.5],
        "pf_z": [0.13, 0.1],
        "push_force": [32.24, 25.0],
        "pull_force": [4.17, 10.0],
        "t_push": [2.99, 5.0],
        "t_pull": [2.99, 5.0],
        "tool_mass": [2.71, 2.0],
    }
    passes = []
    inner = _sweep_engine._run_chunks

    def spy(matrix, keys, st, *a, **k):
        passes.append((st.max_roots, matrix.shape[1]))
        return inner(matrix, keys, st, *a, **k)

    monkeypatch.setattr(_sweep_engine, "_run_chunks", spy)
    r = jf.sweep(cases, grid=False, fixed=FIXED, range_of_motion=False)
    # All cases with one zero per joint and phase, then the one with two again.
    assert passes == [
        (_sweep_engine.FIRST_PASS_ROOTS, 2),
        (_sweep_engine.MAX_ROOTS, 1),  # periodic_summary's default
    ]
    assert r.valid.all(), r.reason
    for i in range(2):
        task = jf.Task(
            p0=np.array([cases["p0_x"][i], cases["p0_z"][i]]),
            pf=np.array([cases["pf_x"][i], cases["pf_z"][i]]),
            push_force=cases["push_force"][i],
            pull_force=cases["pull_force"][i],
            t_push=cases["t_push"][i],
            t_pull=cases["t_pull"][i],
            tool_mass=cases["tool_mass"][i],
            duration=120.0,
        )
        s = jf.periodic_summary(task, range_of_motion=False)  # one pass, default zeros
        for name in ("cem_final", "risk_time", "least_margin", "peak_load", "torque_peak"):
            np.testing.assert_allclose(getattr(r, name)[i], getattr(s, name), rtol=1e-13)


def test_reasons_are_a_tuple_and_one_pytree_leaf():
    import jax

    r = jf.sweep({"p0_x": [0.4, 0.9, 0.35]}, grid=False)
    assert r.reason == ("", r.reason[1], "") and "out of reach" in r.reason[1]
    assert isinstance(r.reason, tuple) and list(r.reason) == [r.reason[i] for i in range(3)]
    # One leaf, not one per case: building the result walks its leaves.
    assert sum(leaf is r.reason for leaf in jax.tree_util.tree_leaves(r)) == 1


def test_case_table_helpers_equal_numpy():
    from jaxfatigue._batch._cases import filled, unique

    for a in (
        np.array(["phase", "phase", "phase"], dtype=object),
        np.array(["b", "a", "b", "c"], dtype=object),
        np.array([[1.0, 2.0], [1.0, 2.0]]),
        np.array([[1.0, 2.0], [0.5, 2.0], [1.0, 2.0]]),
    ):
        axis = {} if a.ndim == 1 else {"axis": 0}
        ref = np.unique(a, return_index=True, return_inverse=True, **axis)
        got = unique(a)
        np.testing.assert_array_equal(got[0], ref[0])
        np.testing.assert_array_equal(got[1], ref[1])
        np.testing.assert_array_equal(got[2], ref[2].reshape(-1))
    np.testing.assert_array_equal(filled(3, "male"), np.full(3, "male", dtype=object))
    assert filled(3, "male").dtype == object and filled(2, 1.5).dtype == float
    np.testing.assert_array_equal(filled(2, 1.5), [1.5, 1.5])


def test_an_engine_s_reason_is_its_results_message():
    # One failure vocabulary: a case's engine bit reads as the RESULTS item's message.
    from jaxfatigue._batch._reasons import reason
    from jaxfatigue._solve._summary import RESULT_FLAGS

    case = {"p0_x": 0.4, "p0_z": 0.1, "pf_x": 0.6, "pf_z": 0.1}
    for name, bit in RESULT_FLAGS:
        message = jf.RESULTS[getattr(jf.RESULTS, name)]
        if name != "mvc_start":  # Γ_MVC <= 0 in a sweep case is said of the path
            assert reason(bit, case, 0.03, 0.73, ()).startswith(message), name
    (_, roots), (_, engine) = RESULT_FLAGS[2], RESULT_FLAGS[3]
    said = [reason(bit, case, 0.03, 0.73, ()) for bit in (roots, engine)]
    assert reason(roots | engine, case, 0.03, 0.73, ()) == "; ".join(said)  # in order


@pytest.mark.slow
def test_an_ode_case_past_the_phase_budget_is_flagged_not_fatal(monkeypatch):
    # A case that needs more phases than a simulation allocates (a 1e7-min shift against
    # MAX_PHASES; here a small budget stands in for it) is invalid with its reason, and the
    # other cases are computed as before.
    from jaxfatigue._batch import _reasons

    monkeypatch.setattr(_reasons, "MAX_PHASES", 60)
    r = jf.sweep({"minutes": [1.0, 10.0]}, model="ma-recovery", method="ode")
    assert r.valid.tolist() == [True, False]
    assert "phases the work needs (a sweep case allocates at most 60)" in r.reason[1]
    alone = jf.sweep({"minutes": [1.0]}, model="ma-recovery", method="ode")
    np.testing.assert_allclose(r.cem_final[0], alone.cem_final[0], rtol=1e-12)


def test_a_model_object_gives_the_cases_its_rates():
    """`model=` an object: its rates are every case's defaults (an axis or `fixed` replaces
    them), the same sweep as its name with those rates fixed; an object with options of no
    registered model, a batched one and a traced one are refused before any work."""
    import jax

    axes = {"p0_x": [0.3, 0.35, 0.4], "p0_z": [0.0, 0.1]}
    by_object = jf.sweep(axes, model=jf.Ma2009(1.3, 0.9))
    by_name = jf.sweep(axes, fixed={"k_shoulder": 1.3, "k_elbow": 0.9})
    assert by_object.model == "ma2009"
    np.testing.assert_array_equal(by_object.cem_final, by_name.cem_final)
    np.testing.assert_array_equal(by_object.risk_time, by_name.risk_time)
    swept = jf.sweep({"k_shoulder": [1.3, 2.0]}, model=jf.Ma2009(5.0, 0.9), fixed={"p0_x": 0.3})
    again = jf.sweep({"k_shoulder": [1.3, 2.0]}, fixed={"p0_x": 0.3, "k_elbow": 0.9})
    np.testing.assert_array_equal(swept.cem_final, again.cem_final)
    with pytest.raises(ValueError, match=r"^sweep: a MaRecovery with the options of no regis"):
        jf.sweep(axes, model=jf.MaRecovery(recover_while_working=True))
    with pytest.raises(ValueError, match="k_shoulder must be scalars"):
        jf.sweep(axes, model=jf.Ma2009(jax.numpy.array([1.0, 2.0]), 0.9))
    with pytest.raises(TypeError, match="sweep: model must be a fatigue model"):
        jf.sweep(axes, model=3)
    with pytest.raises(TypeError, match=r"sweep cannot run under jax\.jit"):
        jax.jit(lambda k: jf.sweep(axes, model=jf.Ma2009(k, 0.9)).cem_final)(1.0)

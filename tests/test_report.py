"""`jaxfatigue.reporting`: the report's numbers against independent computations, the HTML
page (self-contained, every section), headless Chromium's view of it, atomic writes."""

import dataclasses
import os
import re
import shutil
import subprocess

import jax
import numpy as np
import pytest

import jaxfatigue as jf
from jaxfatigue import reporting
from jaxfatigue._report import _figures

SECTIONS = ("summary", "task", "fatigue", "population", "change", "confidence", "standards")


def test_bad_options_are_errors_before_any_work():
    task = jf.Task()
    with pytest.raises(ValueError, match=r"box must be a half-width > 0 m, got -0\.1"):
        reporting.build_report(task, box=-0.1)
    with pytest.raises(ValueError, match="grid must be an odd int >= 3"):
        reporting.build_report(task, grid=2)
    # an even grid has no centre point: the current layout would not be on it
    with pytest.raises(ValueError, match=r"grid must be an odd int >= 3.*got 20"):
        reporting.build_report(task, grid=20)
    with pytest.raises(ValueError, match=r"params: \['k_knee'\] are not parameters of"):
        reporting.build_report(task, params={"k_knee": 1.0})
    with pytest.raises(ValueError, match="model must be one of ma2009"):
        reporting.build_report(task, "ma2010")
    with pytest.raises(ValueError, match="k_shoulder must be > 0"):
        reporting.build_report(task, params={"k_shoulder": -1.0})


def test_unreachable_hand_position_is_an_error():
    with pytest.raises(ValueError, match="out of reach"):
        reporting.build_report(jf.Task(p0=(0.9, 0.1), pf=(1.0, 0.1)))


@pytest.fixture(scope="module")
def report():
    return reporting.build_report(jf.Task(), grid=11)


@pytest.fixture(scope="module")
def html(report):
    return reporting.render_html(report)


@pytest.mark.slow
def test_fatigue_section_agrees_with_the_periodic_path(report, operator):
    strength = jf.ChaffinStrength()
    s = jf.periodic_summary(jf.Task(), operator, jf.Ma2009(), strength)
    groups = report.sections["fatigue"]["groups"]
    cem = np.array([g["cem_final"] for g in groups]).reshape(2, 2)
    np.testing.assert_allclose(cem, s.cem_final, rtol=1e-12)  # the summary is exact
    # diffrax, independently: Γcem at 37 min (the end of a pull phase, a sample of the 8-h
    # solve); no group at risk within the paper's 37 min; over 8 h the first one
    long = jf.simulate(dataclasses.replace(jf.Task(), duration=8 * 3600.0), operator, jf.Ma2009())
    at_37 = np.flatnonzero(np.asarray(long.t) == 37 * 60.0)
    assert len(at_37) >= 1
    np.testing.assert_allclose(cem, np.asarray(long.cem)[at_37[0]], rtol=1e-6)
    f = report.sections["fatigue"]
    assert f["limiting"] is None
    first = float(np.min(long.summary.risk_time))
    # (simulate's risk time interpolates linearly between its 65 samples per phase)
    assert f["extended_s"] == pytest.approx(first, rel=1e-5)
    assert f["extended_limiting"] == "shoulder push"
    margins = [g["margin"] for g in groups]
    assert f["least_margin"] == min(margins) > 0  # not at risk: capacity above every load


@pytest.mark.slow
def test_best_layout_is_the_best_of_the_grid_and_replays(report, operator):
    lay = report.sections["change"]["layout"]
    grid = report.series["layout"]
    valid, t = grid["valid"], grid["earliest"]
    best = lay["best"]
    assert best["rule"] == "latest risk time"
    assert best["risk_s"] == np.max(t[valid])
    assert best["risk_s"] > lay["current_s"]
    # the best start position, replayed by the public periodic path over 8 h
    task = jf.Task(p0=best["p0"], pf=best["pf"], duration=lay["horizon_s"])
    s = jf.periodic_summary(task, operator, jf.Ma2009(), jf.ChaffinStrength())
    assert float(np.min(s.risk_time)) == pytest.approx(best["risk_s"], rel=1e-9)
    on_edge = best["p0"][0] in lay["x_range"] or best["p0"][1] in lay["z_range"]
    assert best["on_bound"] == on_edge


@pytest.mark.slow
def test_force_changes_replay_and_the_trend_is_the_gradient(report, operator):
    fo = report.sections["change"]["forces"]
    assert fo["group"] == "shoulder push" and fo["step"] == 0.1
    strength = jf.ChaffinStrength()

    def first(**forces):
        task = jf.Task(duration=fo["horizon_s"], **forces)
        return float(np.min(jf.periodic_summary(task, operator, jf.Ma2009(), strength).risk_time))

    push = fo["push_force"]
    assert push["less_s"] == pytest.approx(first(push_force=18.0), rel=1e-12)
    assert push["more_s"] == pytest.approx(first(push_force=22.0), rel=1e-12)
    pull = fo["pull_force"]
    assert pull["more_s"] == pytest.approx(first(pull_force=11.0), rel=1e-12)

    # the trend from jax.grad of the smooth risk (cycles to the risk × the cycle's time)
    def smooth(push):
        task = jf.Task(push_force=push, duration=fo["horizon_s"])
        s = jf.periodic_summary(task, operator, jf.Ma2009(), strength)
        return float(s.risk_cycles[0, 0]) * 10.0

    d = (smooth(20.5) - smooth(19.5)) / 1.0
    assert push["trend_s_per_N"] == pytest.approx(d, rel=1e-5)
    assert pull["trend_s_per_N"] == 0.0  # the pull force does not load the push group
    # and the recomputed ±10 % shifts agree with the trend (they jump by whole cycles)
    secant = (push["more_s"] - push["less_s"]) / 4.0
    assert secant == pytest.approx(push["trend_s_per_N"], abs=2 * 10.0 / 4.0)


@pytest.mark.slow
def test_k_spread_brackets_the_typical_operator(report, operator):
    c, f = report.sections["confidence"], report.sections["fatigue"]
    assert c["high_k"]["risk_s"] < f["extended_s"] < c["low_k"]["risk_s"]
    k = c["high_k"]["k"]
    task = jf.Task(duration=c["horizon_s"])
    s = jf.periodic_summary(task, operator, jf.Ma2009(**k), jf.ChaffinStrength())
    assert float(np.min(s.risk_time)) == pytest.approx(c["high_k"]["risk_s"], rel=1e-12)
    # the spread is the published coefficient of variation, as a lognormal
    sd = np.sqrt(np.log1p((0.49 / 1.02) ** 2))
    assert k["k_shoulder"] == pytest.approx(0.17 * np.exp(sd), rel=1e-12)


@pytest.mark.slow
def test_standards_rows(report):
    rows = report.sections["standards"]["rows"]
    assert len(rows) == 4  # every group works in the paper's task
    for r in rows:
        assert r["duty_cycle"] == pytest.approx(0.5, abs=1e-9)  # 5 s of a 10-s cycle
        assert 0 < r["mean_effort"] <= r["peak_effort"]
        assert r["potvin_mae"] == pytest.approx(float(reporting.potvin_mae(0.5)))
        assert r["within"] == (r["mean_effort"] <= r["potvin_mae"])


@pytest.mark.slow
def test_html_is_self_contained_with_every_section(html):
    for section in SECTIONS:
        assert f'id="{section}"' in html
    assert html.count("<svg") == 4  # task, capacity, layout, standards (no population)
    assert "<script" not in html and "<img" not in html and "<link" not in html
    assert not re.search(r'(src|href)\s*=\s*["\']?(https?:|//)', html)
    assert "58.7 min" in html  # the sentence a plant manager reads first
    assert "nan" not in re.sub(r"<svg.*?</svg>", "", html, flags=re.S).lower()


@pytest.mark.slow
def test_rewrite_is_atomic(report, tmp_path, monkeypatch):
    path = tmp_path / "r.html"
    reporting.write_report(report, path)
    before = path.read_bytes()
    with pytest.raises(jf.io.OutputError, match="exists"):
        reporting.write_report(report, path)

    def interrupted(fig):
        raise KeyboardInterrupt

    monkeypatch.setattr(_figures, "to_svg", interrupted)
    with pytest.raises(KeyboardInterrupt):
        reporting.write_report(report, path, force=True)
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.html"]  # no temporary left


def _chromium():
    found = shutil.which("chromium") or shutil.which("chromium-browser")
    if found is None:
        if os.environ.get("CI"):
            pytest.fail("CI must install chromium (.ci/run does)")
        pytest.skip("chromium is not installed")
    return found


@pytest.mark.slow
def test_headless_chromium_renders_every_section(report, tmp_path):
    browser = _chromium()
    page = reporting.write_report(report, tmp_path / "report.html")
    flags = [
        "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync",
        f"--user-data-dir={tmp_path / 'profile'}", "--enable-logging=stderr", "--v=0",
    ]  # fmt: skip
    shot = tmp_path / "report.png"
    run = subprocess.run(
        [browser, *flags, "--window-size=1100,5200", f"--screenshot={shot}", page.as_uri()],
        capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr[-2000:]
    assert shot.stat().st_size > 50_000  # a page with figures, not a blank one
    assert not re.search(r"CONSOLE.*(error|Uncaught)", run.stderr, flags=re.I)
    dom = subprocess.run(
        [browser, *flags, "--dump-dom", page.as_uri()],
        capture_output=True, text=True, timeout=120, check=False,
    ).stdout  # fmt: skip
    for section in SECTIONS:
        assert f'id="{section}"' in dom
    assert dom.count("<svg") == 4
    with jax.enable_x64(True):
        pdf = reporting.write_pdf(page, tmp_path / "report.pdf")
    assert pdf.read_bytes()[:5] == b"%PDF-"


def test_the_workforce_is_named_as_a_manager_reads_it():
    from jaxfatigue._report._advice import _who

    assert _who(jf.Population.preset("female")) == "female operators"
    mix = jf.PopulationMix(
        [(0.3, jf.Population.preset("female")), (0.7, jf.Population.preset("male"))]
    )
    assert _who(mix) == "operators (30 % female, 70 % male)"


@pytest.mark.slow
def test_report_with_a_lunch_break():
    """A task with a lunch: the report states it, its numbers are the periodic path's of
    that Task, its layout grid holds the lunch too (the centre is the task itself), and its
    rest design works around the lunch."""
    task = jf.Task(duration=3600.0, **jf.lunch_break("15min after 20min"))
    with jax.enable_x64(True):
        rep = reporting.build_report(task, "ma2009", grid=3, box=0.02)
        lay = rep.sections["change"]["layout"]  # over the report's horizon (> the shift)
        longer = dataclasses.replace(task, duration=lay["horizon_s"])
        ref = jf.periodic_summary(longer, jf.winter_operator(), jf.Ma2009(), jf.ChaffinStrength())
    assert rep.settings["lunch"] == "900s after 120 cycles"
    earliest = float(np.min(np.asarray(ref.risk_time)))
    assert earliest > 1200.0 + 900.0  # after the lunch
    assert lay["current_s"] == pytest.approx(earliest, rel=1e-9)
    rest = rep.sections["change"]["rest"]  # designed around the lunch (MaRecovery, same k)
    assert rest["available"] and rest["verified"] is True
    page = reporting.render_html(rep)
    assert "with a lunch break of 900s after 120 cycles (from 20.0 min" in page

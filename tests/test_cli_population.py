"""`jaxfatigue population`: config, JSON, table, CSV, plots, and clear errors."""

import csv
import json

import numpy as np
import pytest

import jaxfatigue as jf
from jaxfatigue.cli import main

CONFIG = """
n = 200
seed = 3

[task]
minutes = 60
stature = 1.80

[population]
sex = "male"
k_shoulder = { dist = "lognormal", mean = 1.02, sd = 0.49 }
mass = { dist = "normal", mean = 85.0, sd = 10.0, low = 50.0 }
"""


def _write(tmp_path, text, name="pop.toml"):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


@pytest.mark.slow  # ≈ 25 s: with the slow set (default suite < 5 min)
def test_population_cli_json_matches_the_library(tmp_path, capsys):
    out = tmp_path / "ops.csv"
    code = main(
        [
            "population",
            "--config",
            _write(tmp_path, CONFIG),
            "--json",
            "--out",
            str(out),
            "--plot",
            str(tmp_path / "fig"),
        ]
    )
    assert code == 0
    got = json.loads(capsys.readouterr().out)
    pop = jf.Population(
        "male",
        k_shoulder=jf.LogNormal(1.02, 0.49),
        mass=jf.Normal(85.0, 10.0, low=50.0),
        stature=1.80,  # from [task]: not named by [population]
        k_elbow=0.24,  # the default
    )
    ref = jf.population_risk(jf.Task(duration=3600.0), pop, n=200, key=3)
    assert got["n"] == 200
    assert got["at_risk_fraction"] == pytest.approx(ref.any_at_risk_fraction)
    g = got["groups"]["shoulder_push"]
    assert g["at_risk_fraction"] == pytest.approx(ref.at_risk_fraction[0, 0])
    p50 = ref.percentiles["shoulder_push"][50]
    assert (g["risk_time_min"]["p50"] is None) == (not np.isfinite(p50))
    if np.isfinite(p50):
        assert g["risk_time_min"]["p50"] == pytest.approx(p50 / 60.0)
    assert got["percent_capable"][0] == [0.0, pytest.approx(100.0)]
    rows = list(csv.DictReader(out.open()))
    assert len(rows) == 200 and {"k_shoulder", "mass", "stature"} <= set(rows[0])
    np.testing.assert_allclose([float(r["mass"]) for r in rows], ref.samples["mass"])
    assert sorted(p.name for p in (tmp_path / "fig").iterdir()) == [
        "population_capable.png",
        "population_risk_times.png",
    ]


def test_population_cli_table_reads_like_a_report(tmp_path, capsys):
    cfg = _write(tmp_path, CONFIG.replace("minutes = 60", "minutes = 45"))
    assert main(["population", "--config", cfg, "--n", "40"]) == 0
    text = capsys.readouterr().out
    assert "40 operators" in text
    assert "of operators reach a fatigue risk before the end of the 45-min work" in text
    assert "percent capable:" in text


@pytest.mark.parametrize(
    "text, match",
    [
        ("bogus = 1\n", "unknown key"),
        ("[population]\nk_shoulder = { dist = 'gamma' }\n", "dist must be one of"),
        (
            "[population]\nk_shoulder = { dist = 'normal', mean = 1.0, sd = -1 }\n",
            "sd must be > 0",
        ),
        ("[population]\nk_wrist = 1.0\n", "'k_wrist' is not one of"),
        ("[task]\nminutes = 'long'\n", "minutes must be a number"),
        ("n = 0\n", "--n must be >= 1"),
        ("[population]\nsex = { female = 0.5, robot = 0.5 }\n", "sex"),
        (
            "[population]\nk_shoulder = { dist = 'normal', mean = 0.1, sd = 1.0 }\n",
            "sampled k_shoulder must be > 0",
        ),
    ],
)
def test_population_cli_errors_are_one_line(tmp_path, capsys, text, match):
    code = main(["population", "--config", _write(tmp_path, text)])
    assert code == 2
    err = capsys.readouterr().err
    assert "jaxfatigue: error:" in err
    assert __import__("re").search(match, err)


def test_population_cli_keeps_an_existing_out_file_without_force(tmp_path, capsys):
    out = tmp_path / "ops.csv"
    out.write_text("keep me\n")
    code = main(["population", "--config", _write(tmp_path, CONFIG), "--out", str(out)])
    assert code == 2 and out.read_text() == "keep me\n"
    assert "--force" in capsys.readouterr().err


@pytest.mark.slow
def test_sweep_cli_adds_the_workforce_columns(tmp_path, capsys):
    cfg = """
n = 50
seed = 1
quantile = 0.1

[fixed]
minutes = 60
amplitude = 0.2

[axes]
p0_x = [0.2, 0.3]

[population]
k_shoulder = { dist = "lognormal", mean = 1.02, sd = 0.49 }
"""
    out = tmp_path / "r.csv"
    code = main(["sweep", "--config", _write(tmp_path, cfg), "--out", str(out), "--json"])
    assert code == 0
    got = json.loads(capsys.readouterr().out)
    assert "risk_time_p10_min" in got["best_for_population"]
    rows = list(csv.DictReader(out.open()))
    assert {"at_risk_fraction", "unable_fraction", "risk_time_p10_min"} <= set(rows[0])


def test_sweep_cli_population_keys_need_the_table(tmp_path, capsys):
    cfg = "n = 50\n[axes]\np0_x = [0.2]\n"
    assert (
        main(["sweep", "--config", _write(tmp_path, cfg), "--out", str(tmp_path / "r.csv")]) == 2
    )
    assert "need a [population] table" in capsys.readouterr().err

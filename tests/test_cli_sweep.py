"""`jaxfatigue sweep`: config parsing, CSV, JSON, heatmap, and clear errors."""

import csv
import json

import pytest

from jaxfatigue.cli import main

CONFIG = """
[fixed]
minutes = 480
k_shoulder = 1.191
k_elbow = 0.705
amplitude = 0.2

[axes]
p0_x = { start = 0.3, stop = 0.6, num = 4 }
p0_z = [0.0, 0.1]
"""


def _write(tmp_path, text):
    path = tmp_path / "sweep.toml"
    path.write_text(text)
    return str(path)


def test_sweep_cli_writes_csv_json_and_heatmap(tmp_path, capsys):
    out = tmp_path / "r.csv"
    code = main(
        [
            "sweep",
            "--config",
            _write(tmp_path, CONFIG),
            "--out",
            str(out),
            "--json",
            "--plot",
            str(tmp_path / "fig"),
        ]
    )
    assert code == 0
    captured = capsys.readouterr()
    summary = json.loads(captured.out)
    assert summary["cases"] == 8 and summary["method"] == "periodic"
    assert 0 < summary["valid"] < 8  # p0_x = 0.6 + 0.2 is out of reach
    assert "sweep [" in captured.err and "8/8 cases" in captured.err
    rows = list(csv.DictReader(out.open()))
    assert len(rows) == 8
    assert rows[0]["p0_x"] == "0.3" and rows[0]["valid"] == "True"
    bad = [r for r in rows if r["valid"] == "False"]
    assert bad and all("out of reach" in r["reason"] for r in bad)
    assert all(r["shoulder_push_risk_time_min"] == "" for r in bad)
    assert float(rows[0]["shoulder_push_risk_time_min"]) > 0
    assert (tmp_path / "fig" / "sweep_heatmap.png").stat().st_size > 1000
    assert summary["best"]["earliest_risk_time_min"] > 0


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("[axes]\np0_y = [0.1]\n", "unknown axes parameter 'p0_y'"),
        ("[axes]\np0_x = []\n", "axis 'p0_x' is empty"),
        ("[axes]\np0_x = ['near']\n", "p0_x values must be numbers"),
        ("[axes]\np0_x = { start = 0.1, stop = 0.2, num = 'x' }\n", "num must be an int"),
        ("[fixed]\nminutes = 10\n", "an \\[axes\\] table"),
        ("colour = 'red'\n[axes]\np0_x = [0.3]\n", "unknown key"),
        ("grid = 'yes'\n[axes]\np0_x = [0.3]\n", "grid must be a bool"),
        ("[axes\n", "not valid TOML"),
    ],
)
def test_bad_configs_exit_2_with_a_clear_message(tmp_path, capsys, text, match):
    code = main(["sweep", "--config", _write(tmp_path, text), "--out", str(tmp_path / "r.csv")])
    assert code == 2
    err = capsys.readouterr().err
    assert err.startswith("jaxfatigue: error:")
    assert pytest.importorskip("re").search(match, err)

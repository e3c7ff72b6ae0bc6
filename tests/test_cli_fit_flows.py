"""`--fit FIT.json`: the rates of `jaxfatigue fit --json` flow into simulate, schedule,
report, sweep and population, with clear errors for files that cannot serve."""

import json

import pytest
from test_cli_fit import write_endurance

from jaxfatigue.cli import main

SHORT = ["--minutes", "5"]


def _fit_file(path, **extra):
    data = {
        "params": {
            "k_shoulder": {"value": 1.3, "stderr": 0.1},
            "k_elbow": {"value": 0.9, "stderr": 0.05},
        },
        "rmse": 0.01,
        "r2": 0.99,
        "converged": True,
    }
    data.update(extra)
    path.write_text(json.dumps(data))
    return path


def _simulate(capsys, *args):
    assert main(["simulate", "--json", *SHORT, *args]) == 0
    return json.loads(capsys.readouterr().out)


def test_simulate_with_a_fit_equals_the_same_k_by_hand(capsys, tmp_path):
    fit = _fit_file(tmp_path / "fit.json")
    by_fit = _simulate(capsys, "--fit", str(fit))
    by_hand = _simulate(capsys, "--k-shoulder", "1.3", "--k-elbow", "0.9")
    assert by_fit == by_hand
    assert by_fit != _simulate(capsys)  # and not the paper's k


@pytest.mark.parametrize(
    ("content", "match"),
    [
        ("not json", "is not JSON"),
        ('{"subjects": {"a": {}, "b": {}}}', "holds several subjects (a, b)"),
        ('{"population": {}, "subjects": {}}', "is a population fit"),
        ('{"rmse": 1}', "is not the output of `jaxfatigue fit --json`"),
    ],
)
def test_files_that_cannot_serve_exit_2(capsys, tmp_path, content, match):
    path = tmp_path / "fit.json"
    path.write_text(content)
    assert main(["simulate", *SHORT, "--fit", str(path)]) == 2
    assert match in capsys.readouterr().err


def test_an_unconverged_or_bad_fit_is_refused(capsys, tmp_path):
    assert main(["simulate", "--fit", str(_fit_file(tmp_path / "a.json", converged=False))]) == 2
    assert "did not converge" in capsys.readouterr().err
    bad = _fit_file(tmp_path / "b.json")
    data = json.loads(bad.read_text())
    data["params"]["k_elbow"]["value"] = -1.0
    bad.write_text(json.dumps(data))
    assert main(["simulate", "--fit", str(bad)]) == 2
    assert "k_elbow must be a number > 0, got -1.0" in capsys.readouterr().err
    assert main(["simulate", "--fit", str(tmp_path / "none.json")]) == 2
    assert "--fit: cannot read" in capsys.readouterr().err


def test_fit_and_k_by_hand_conflict(capsys, tmp_path):
    fit = _fit_file(tmp_path / "fit.json")
    assert main(["simulate", "--fit", str(fit), "--k-elbow", "0.5"]) == 2
    assert "--fit and --k-elbow both set k_elbow" in capsys.readouterr().err


@pytest.mark.slow
def test_sweep_takes_the_fit_in_its_fixed_values(capsys, tmp_path):
    fit = _fit_file(tmp_path / "fit.json")
    cfg = tmp_path / "s.toml"
    cfg.write_text("[fixed]\nminutes = 5\n[axes]\npush_force = [20, 30]\n")
    by_fit = tmp_path / "a.csv"
    assert main(["sweep", "--config", str(cfg), "--out", str(by_fit), "--fit", str(fit)]) == 0
    cfg2 = tmp_path / "s2.toml"
    cfg2.write_text(
        "[fixed]\nminutes = 5\nk_shoulder = 1.3\nk_elbow = 0.9\n[axes]\npush_force = [20, 30]\n"
    )
    by_hand = tmp_path / "b.csv"
    assert main(["sweep", "--config", str(cfg2), "--out", str(by_hand)]) == 0
    assert by_fit.read_text() == by_hand.read_text()
    capsys.readouterr()
    out = tmp_path / "c.csv"
    assert main(["sweep", "--config", str(cfg2), "--out", str(out), "--fit", str(fit)]) == 2
    assert "--fit and the config's k_elbow both set k_elbow" in capsys.readouterr().err


@pytest.mark.slow
def test_a_real_fit_flows_into_simulate(capsys, tmp_path):
    data = write_endurance(tmp_path / "d.csv", {"a": (1.2, 0.8)})
    assert main(["fit", str(data), "--json"]) == 0
    fit = tmp_path / "fit.json"
    fit.write_text(capsys.readouterr().out)
    k = json.loads(fit.read_text())["params"]
    by_fit = _simulate(capsys, "--fit", str(fit))
    by_hand = _simulate(
        capsys,
        "--k-shoulder",
        repr(k["k_shoulder"]["value"]),
        "--k-elbow",
        repr(k["k_elbow"]["value"]),
    )
    assert by_fit == by_hand

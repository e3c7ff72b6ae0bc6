import json
import math

import pytest

from jaxfatigue.cli import main


def test_models_lists_every_model_with_units_defaults_and_sources(capsys):
    assert main(["models"]) == 0
    out = capsys.readouterr().out
    for name in ("ma2009:", "ma-recovery:", "3cc:", "3cc-r:"):
        assert name in out
    assert "k_shoulder   = 0.17       1/min" in out
    assert "F_shoulder   = 0.0182     1/s" in out
    assert "doi:10.1016/j.jbiomech.2012.04.018" in out and "r_rule" in out


def test_endurance_json_integrates_the_model(capsys):
    args = ["endurance", "--model", "3cc", "--joint", "shoulder", "--load", "0.5", "--json"]
    assert main(args) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["endurance_time_s"] == pytest.approx(57.7, rel=0.01)  # Frey-Law et al. 2012
    assert main(["endurance", "--joint", "elbow", "--load", "0.5", "--json"]) == 0
    ma = json.loads(capsys.readouterr().out)["endurance_time_s"]
    assert ma == pytest.approx(-60 * __import__("math").log(0.5) / (0.24 * 0.5), rel=1e-8)


def test_endurance_held_indefinitely_is_null(capsys):
    args = ["endurance", "--model", "3cc-r", "--joint", "elbow", "--load", "0.05", "--json"]
    assert main(args) == 0
    out = json.loads(capsys.readouterr().out)
    assert out == {"endurance_time_s": None, "held_indefinitely": True}


@pytest.mark.parametrize(
    "args, match",
    [
        (["endurance", "--model", "x", "--joint", "elbow", "--load", "0.5"], "model must be"),
        (["endurance", "--joint", "knee", "--load", "0.5"], "joint must be 'shoulder' or"),
        (["endurance", "--joint", "elbow", "--load", "0"], "relative_load must be in (0, 1]"),
        (["simulate", "--model", "3ccc"], "model must be one of"),
        (["simulate", "--assign", "both"], "mode must be one of"),
        (["simulate", "--rest", "lots"], "rest must look like"),
    ],
)
def test_model_options_errors(capsys, args, match):
    assert main(args) == 2
    err = capsys.readouterr().err
    assert match in err and "Traceback" not in err


@pytest.mark.slow
def test_simulate_with_model_assign_and_rest(capsys):
    base = ["simulate", "--json", "--minutes", "1"]
    assert main([*base, "--model", "ma-recovery", "--assign", "torque_direction"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out["joints"]) == {"shoulder", "elbow"}
    assert main([*base, "--rest", "20s every 2 cycles", "--k-shoulder", "5"]) == 0
    rested = json.loads(capsys.readouterr().out)["joints"]["shoulder"]["push"]["cem_final"]
    assert main([*base, "--k-shoulder", "5"]) == 0
    worked = json.loads(capsys.readouterr().out)["joints"]["shoulder"]["push"]["cem_final"]
    assert rested > worked  # less work in the same minute: less fatigue


def test_endurance_beyond_the_horizon_is_not_held_indefinitely(capsys):
    # Ma2009 never recovers: at f = 0.001 the closed form gives 2.44e6 s, beyond 24 h.
    assert main(["endurance", "--joint", "shoulder", "--load", "0.001"]) == 0
    out = capsys.readouterr().out
    assert "not reached within the 24-h horizon" in out and "indefinitely" not in out
    assert main(["endurance", "--joint", "shoulder", "--load", "0.001", "--horizon", "1000"]) == 0
    want = -math.log(0.001) / (0.17 / 60 * 0.001)
    assert f"{want:.4g} s" in capsys.readouterr().out
    assert main(["endurance", "--joint", "shoulder", "--load", "0.5", "--horizon", "inf"]) == 2
    assert "--horizon must be a finite number of hours" in capsys.readouterr().err

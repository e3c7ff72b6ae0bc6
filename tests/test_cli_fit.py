import json

import numpy as np
import pytest

from jaxfatigue.cli import main


def met(k, f):
    return -np.log(f) / (k / 60.0 * f)


def write_endurance(path, ks):
    lines = ["subject,joint,relative_load,endurance_time_s"]
    for s, (k_s, k_e) in ks.items():
        for f in (0.2, 0.4, 0.6, 0.8):
            lines.append(f"{s},shoulder,{f},{float(met(k_s, f))!r}")
            lines.append(f"{s},elbow,{f},{float(met(k_e, f))!r}")
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.slow
def test_fit_json_one_subject(capsys, tmp_path):
    path = write_endurance(tmp_path / "d.csv", {"a": (1.2, 0.8)})
    assert main(["fit", str(path), "--json"]) == 0
    cap = capsys.readouterr()
    out = json.loads(cap.out)
    assert set(out) == {"params", "rmse", "r2", "converged"}
    assert set(out["params"]) == {"k_shoulder", "k_elbow"}
    assert out["params"]["k_shoulder"]["value"] == pytest.approx(1.2, rel=1e-4)
    assert out["params"]["k_elbow"]["value"] == pytest.approx(0.8, rel=1e-4)
    assert set(out["params"]["k_elbow"]) == {"value", "stderr"}
    assert out["converged"] is True
    assert "fitting" in cap.err  # the progress bar


@pytest.mark.slow
def test_fit_json_several_subjects_and_params(capsys, tmp_path):
    path = write_endurance(tmp_path / "d.csv", {"a": (1.2, 0.8), "b": (0.5, 2.0)})
    assert main(["fit", str(path), "--json", "--params", "k_elbow"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out["subjects"]) == {"a", "b"}
    assert set(out["subjects"]["b"]["params"]) == {"k_elbow"}


@pytest.mark.slow
def test_fit_table_and_plot(capsys, tmp_path):
    path = write_endurance(tmp_path / "d.csv", {"a": (1.2, 0.8)})
    assert main(["fit", str(path), "--plot", str(tmp_path / "figs")]) == 0
    out = capsys.readouterr().out
    assert "k_shoulder" in out and "± SE" in out
    assert sorted(p.name for p in (tmp_path / "figs").iterdir()) == [
        "fit_elbow.png",
        "fit_shoulder.png",
    ]


@pytest.mark.parametrize(
    "args, match",
    [
        (["--params", "k_knee"], "--params: unknown parameter"),
        (["--loss", "l1"], "loss must be one of"),
    ],
)
def test_fit_bad_options(capsys, tmp_path, args, match):
    path = write_endurance(tmp_path / "d.csv", {"a": (1.2, 0.8)})
    assert main(["fit", str(path), *args]) == 2
    err = capsys.readouterr().err
    assert match in err and "Traceback" not in err


def test_fit_bad_file(capsys, tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("subject,joint,relative_load,endurance_time_s\na,shoulder,0.5,nan\n")
    assert main(["fit", str(path)]) == 2
    assert "bad.csv, line 2, column 'endurance_time_s': NaN" in capsys.readouterr().err
    assert main(["fit", str(tmp_path / "none.csv")]) == 2
    assert "cannot read" in capsys.readouterr().err


@pytest.mark.slow
def test_fit_with_kept_programs_equals_a_fresh_fit(tmp_path):
    import os
    import subprocess
    import sys

    path = write_endurance(tmp_path / "d.csv", {"a": (1.2, 0.8)})
    env = {**os.environ, "JAXFATIGUE_CACHE_DIR": str(tmp_path / "cache")}
    cmd = [sys.executable, "-m", "jaxfatigue_launcher"]  # the console script
    runs = [
        subprocess.run(
            [*cmd, *extra, "fit", str(path), "--json"],
            env=env,
            capture_output=True,
            text=True,
            timeout=600,
            check=True,
        ).stdout
        for extra in ([], [], ["--no-cache"])
    ]
    assert runs[0] == runs[1] == runs[2]
    kept = sorted(p.name.split("-")[0] for p in (tmp_path / "cache" / "programs").iterdir())
    assert kept == ["fit_chunk", "fit_init", "fit_statistics"]

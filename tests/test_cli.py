import json
import os
import subprocess
import sys

import numpy as np
import pytest

from jaxfatigue.cli import main

KEYS = {"mvc_initial", "cem_final", "torque_peak", "risk_time_min", "end_margin", "least_margin"}


def run_json(capsys, *args):
    assert main(["simulate", "--json", *args]) == 0
    return json.loads(capsys.readouterr().out)


def test_json_parses_and_has_every_key(capsys):
    out = run_json(capsys, "--minutes", "0.5")
    assert set(out) == {"joints", "limiting_group", "elbow_displacement"}
    assert set(out["joints"]) == {"shoulder", "elbow"}
    margins = {}
    for name, joint in out["joints"].items():
        assert set(joint) == {"push", "pull"}
        for g, group in joint.items():
            assert set(group) == KEYS
            assert group["risk_time_min"] is None
            margin = group["cem_final"] / group["torque_peak"] - 1
            assert group["end_margin"] == pytest.approx(margin, rel=1e-12)
            assert group["least_margin"] >= margin - 1e-12  # Ma2009: the end is a lower bound
            margins[f"{name} {g}"] = group["least_margin"]
    assert out["limiting_group"] == min(margins, key=margins.get)  # none at risk
    assert len(out["elbow_displacement"]) == 2


def test_options_and_task_file_agree(capsys, tmp_path):
    f = tmp_path / "task.toml"
    f.write_text(
        'p0 = [0.3, 0.1]\npf = [0.4, 0.1]\nminutes = 0.5\nk_elbow = 300.0\nmode = "phase_signed"\n'
    )
    from_file = run_json(capsys, "--task", str(f))
    from_flags = run_json(
        capsys,
        "--p0",
        "0.3",
        "0.1",
        "--pf",
        "0.4",
        "0.1",
        "--minutes",
        "0.5",
        "--k-elbow",
        "300",
        "--mode",
        "phase_signed",
    )
    assert from_file == from_flags
    # a flag overrides the file
    override = run_json(capsys, "--task", str(f), "--k-elbow", "0.24")
    assert override != from_file
    # a high rate reaches the risk, reported in minutes
    assert from_file["joints"]["elbow"]["pull"]["risk_time_min"] is not None


@pytest.mark.slow  # compile-heavy: with the slow set (default suite < 5 min)
def test_table_and_plots(capsys, tmp_path):
    assert main(["simulate", "--minutes", "0.5", "--plot", str(tmp_path)]) == 0
    text = capsys.readouterr().out
    assert "shoulder push" in text and "elbow displacement" in text
    assert len(list(tmp_path.glob("*.png"))) == 6


@pytest.mark.parametrize(
    "args, match",
    [
        (["--p0", "1.5", "0.1"], "p0 [1.5, 0.1] m is out of reach"),
        (["--minutes", "-3"], "minutes must be > 0 min, got -3.0"),
        (["--t-push", "-1"], "t_push must be > 0 s, got -1.0"),
        (["--k-shoulder", "0"], "k_shoulder must be > 0 min⁻¹, got 0.0"),
        (["--sex", "robot"], "sex must be one of 'male', 'female', got 'robot'"),
        (["--mode", "x"], "mode must be one of 'phase', 'phase_signed'"),
        (["--mvc", "x"], "mvc must be one of 'variable', 'constant'"),
        (["--minutes", "abc"], "argument --minutes: invalid float value"),
    ],
)
def test_bad_values_exit_with_one_line(capsys, args, match):
    assert main(["simulate", *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and match in err and "Traceback" not in err


@pytest.mark.parametrize(
    "content, match",
    [
        ("p0 = [0.4, 0.1", "is not valid TOML"),
        ("speed = 3", "unknown field 'speed'"),
        ("p0 = 0.4", "p0 must be [x, z] in m"),
        ('minutes = "long"', "minutes must be a number"),
    ],
)
def test_bad_task_file(capsys, tmp_path, content, match):
    f = tmp_path / "bad.toml"
    f.write_text(content)
    assert main(["simulate", "--task", str(f)]) == 2
    assert match in capsys.readouterr().err


def test_missing_task_file(capsys, tmp_path):
    assert main(["simulate", "--task", str(tmp_path / "none.toml")]) == 2
    assert "cannot read" in capsys.readouterr().err


def test_console_script_module_entry():
    r = subprocess.run(
        [sys.executable, "-m", "jaxfatigue", "simulate", "--sex", "x"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 2
    assert r.stderr.strip() == "jaxfatigue: error: sex must be one of 'male', 'female', got 'x'"


@pytest.mark.parametrize(
    "args, match",
    [
        (["--minutes", "inf"], "minutes must be finite (work time, min), got inf"),
        (["--k-elbow", "inf"], "k_elbow must be finite"),
        (["--stature", "inf"], "stature must be finite"),
        (["--push-force", "nan"], "push_force must be finite"),
        (["--t-push", "1e-4", "--t-pull", "1e-4"], "the task needs 22,200,000 phases"),
    ],
)
def test_non_finite_and_tiny_values_name_the_parameter(capsys, args, match):
    assert main(["simulate", *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and match in err


def test_booleans_are_not_numbers_in_a_task_file(capsys, tmp_path):
    f = tmp_path / "t.toml"
    f.write_text("p0 = [0.4, false]\n")  # used to run with z = 0
    assert main(["simulate", "--task", str(f)]) == 2
    assert "p0 must be [x, z] in m, got [0.4, False]" in capsys.readouterr().err


def test_non_utf8_task_file(capsys, tmp_path):
    f = tmp_path / "t.toml"
    f.write_bytes("# Müller\nminutes = 5\n".encode("latin-1"))
    assert main(["simulate", "--task", str(f)]) == 2
    assert "is not UTF-8 text" in capsys.readouterr().err


def test_plot_directory_is_checked_before_the_computation(capsys, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["simulate", "--plot", str(blocker)]) == 2
    assert "--plot: " in capsys.readouterr().err


@pytest.mark.slow
def test_cache_is_used_by_the_console_script_and_can_be_cleared(tmp_path):
    env = {**os.environ, "JAXFATIGUE_CACHE_DIR": str(tmp_path / "cache")}
    cmd = [sys.executable, "-m", "jaxfatigue_launcher"]  # the console script
    first = subprocess.run(
        [*cmd, "simulate", "--minutes", "1", "--json"], env=env, capture_output=True, timeout=300
    )
    assert first.returncode == 0, first.stderr
    assert any((tmp_path / "cache").iterdir())
    second = subprocess.run(
        [*cmd, "simulate", "--minutes", "1", "--json"], env=env, capture_output=True, timeout=300
    )
    assert second.stdout == first.stdout  # the cached programs give the same numbers
    shown = subprocess.run([*cmd, "cache"], env=env, capture_output=True, text=True, timeout=120)
    assert str(tmp_path / "cache") in shown.stdout
    cleared = subprocess.run(
        [*cmd, "cache", "--clear"], env=env, capture_output=True, text=True, timeout=120
    )
    assert cleared.returncode == 0, cleared.stderr
    assert [p.name for p in (tmp_path / "cache").iterdir()] == [".jaxfatigue-cache"]


@pytest.mark.slow
def test_ma_summary_agrees_with_a_tight_simulation(capsys):
    # The CLI's Ma2009 summary comes from the exact periodic path: it must equal the ODE at a
    # tight tolerance (the ODE at its default 1e-10 is off by ~3e-6 at torque zeros).
    import numpy as np

    import jaxfatigue as jf

    out = run_json(capsys, "--minutes", "5", "--k-shoulder", "1.19", "--k-elbow", "0.7")
    task = jf.Task(duration=300.0)
    ref = jf.simulate(
        task, model=jf.Ma2009(1.19, 0.7), tolerances=jf.Tolerances(1e-12, 1e-12)
    ).summary
    for j, joint in enumerate(jf.JOINTS):
        for g, group in enumerate(jf.GROUPS):
            got = out["joints"][joint][group]
            assert got["cem_final"] == pytest.approx(float(ref.cem_final[j, g]), rel=1e-7)
            assert got["mvc_initial"] == pytest.approx(float(ref.mvc_initial[j, g]), rel=1e-12)
    np.testing.assert_allclose(out["elbow_displacement"], ref.elbow_displacement, rtol=1e-12)


@pytest.mark.slow
def test_console_warning_is_one_line():
    r = subprocess.run(
        [sys.executable, "-m", "jaxfatigue", "--no-cache", "simulate", "--json", "--minutes",
         "0.5", "--p0", "0.1", "-0.02", "--pf", "0.3", "-0.02"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert r.returncode == 0
    assert r.stderr.startswith("jaxfatigue: warning: the task's posture leaves the joints' range")
    assert r.stderr.count("\n") == 1
    json.loads(r.stdout)


def test_rest_with_a_model_that_does_not_recover_warns():
    import warnings

    from jaxfatigue.cli._common import defaults, finish_settings

    cfg = {**defaults(), "rest": "1min every hour"}
    with pytest.warns(UserWarning, match="model ma2009 does not recover: a rest only pauses"):
        finish_settings(dict(cfg))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        finish_settings({**cfg, "model": "ma-recovery"})
        finish_settings({**cfg, "rest": "none"})


def test_floor_frame_is_the_shoulder_frame_moved_by_the_shoulder_height(capsys):
    height = 0.818 * 1.7  # Winter (2009), Fig. 4.1: shoulder height / stature
    common = ["--minutes", "1", "--stature", "1.7"]
    floor = run_json(capsys, *common, "--frame", "floor", "--p0", "0.35", str(height + 0.05),
                     "--pf", "0.5", str(height + 0.05))  # fmt: skip
    shoulder = run_json(capsys, *common, "--p0", "0.35", "0.05", "--pf", "0.5", "0.05")
    for joint in ("shoulder", "elbow"):
        for group in ("push", "pull"):
            a, b = floor["joints"][joint][group], shoulder["joints"][joint][group]
            assert a["cem_final"] == pytest.approx(b["cem_final"], rel=1e-12)
    assert (
        main(
            ["simulate", *common, "--frame", "floor", "--p0", "0.35", "1.4", "--pf", "0.5", "1.4"]
        )
        == 0
    )
    assert "shoulder height 1.391 m" in capsys.readouterr().out
    assert main(["simulate", "--frame", "feet"]) == 2
    assert "frame must be one of shoulder, floor, bench, got 'feet'" in capsys.readouterr().err


@pytest.mark.slow
def test_ode_tolerances_reach_the_solver(capsys, tmp_path):
    # the series (--plot) come from the ODE solve; the summary alone from the exact path
    base = ["--minutes", "2", "--k-shoulder", "2", "--plot", str(tmp_path)]
    tight = run_json(capsys, *base, "--rtol", "1e-10", "--atol", "1e-10")
    loose = run_json(capsys, *base, "--rtol", "1e-2", "--atol", "1e-2")
    a = tight["joints"]["shoulder"]["push"]["cem_final"]
    b = loose["joints"]["shoulder"]["push"]["cem_final"]
    assert a != b and a == pytest.approx(b, rel=1e-2)
    assert main(["simulate", "--rtol", "-1"]) == 2
    assert "--rtol must be a number in (0, 1), got -1.0" in capsys.readouterr().err


def test_bench_frame_is_the_shoulder_frame_moved_to_the_bench(capsys):
    height = 0.818 * 1.7  # shoulder height of a 1.7-m operator
    common = ["--minutes", "1", "--stature", "1.7"]
    bench = ["--frame", "bench", "--bench-height", "0.9", "--bench-distance", "0.25"]
    # hand 10 cm beyond the bench edge and 40 cm above its top, pushing 20 cm further
    a = run_json(capsys, *common, *bench, "--p0", "0.1", "0.4", "--pf", "0.3", "0.4")
    z = 0.9 + 0.4 - height
    b = run_json(capsys, *common, "--p0", "0.35", str(z), "--pf", "0.55", str(z))
    for joint in ("shoulder", "elbow"):
        for group in ("push", "pull"):
            x, y = a["joints"][joint][group], b["joints"][joint][group]
            assert x["cem_final"] == pytest.approx(y["cem_final"], rel=1e-12)
    assert main(["simulate", "--frame", "bench", "--bench-height", "0.9"]) == 2
    assert "frame = bench needs bench_height and bench_distance" in capsys.readouterr().err
    assert main(["simulate", "--bench-height", "0.9"]) == 2
    assert "bench_height need frame = bench" in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore:model ma2009 does not recover")
def test_lunch_option_and_task_file_key(capsys, tmp_path):
    """`--lunch "30min after 2h"` (and `lunch = ...` in a task file) give the summary of the
    library's Task with that lunch; the table names it; a lunch that ends after the shift is
    one line and exit 2 (the report with a lunch: tests/test_report.py)."""
    import jaxfatigue as jf

    light = ("--p0", "0.3", "0.1", "--pf", "0.4", "0.1", "--push-force", "10")
    args = ("--minutes", "300", *light, "--pull-force", "5")
    with pytest.warns(UserWarning, match="a lunch only pauses"):
        out = run_json(capsys, *args, "--lunch", "30min after 1h")
    task = jf.Task(
        p0=(0.3, 0.1), pf=(0.4, 0.1), push_force=10.0, pull_force=5.0, duration=18000.0,
        **jf.lunch_break("30min after 1h"),
    )  # fmt: skip
    assert task.lunch_after == 360
    ref = jf.periodic_summary(task, jf.winter_operator(), jf.Ma2009(), jf.ChaffinStrength())
    got = out["joints"]["shoulder"]["push"]
    assert got["cem_final"] == pytest.approx(float(ref.cem_final[0, 0]), rel=1e-12)
    assert got["risk_time_min"] == pytest.approx(float(ref.risk_time[0, 0]) / 60, rel=1e-12)
    assert got["risk_time_min"] > 90  # after the lunch
    f = tmp_path / "t.toml"
    # The same task from a file (its program is the one compiled above).
    f.write_text('minutes = 300\nlunch = "30min after 1h"\np0 = [0.3, 0.1]\npf = [0.4, 0.1]\n'
                 'push_force = 10\npull_force = 5\n')  # fmt: skip
    with pytest.warns(UserWarning, match="a lunch only pauses"):
        assert main(["simulate", "--task", str(f)]) == 0
    assert "lunch=30min after 1h" in capsys.readouterr().out
    assert main(["simulate", "--lunch", "30min after 30min"]) == 2  # 37-min shift
    assert "must end before the shift does" in capsys.readouterr().err


def test_lunch_with_a_model_that_does_not_recover_warns():
    from jaxfatigue.cli._common import defaults, finish_settings

    cfg = {**defaults(), "lunch": "30min after 4h"}
    with pytest.warns(UserWarning, match="model ma2009 does not recover: a lunch only pauses"):
        finish_settings(dict(cfg))


@pytest.mark.parametrize(
    "cores, flags, want",
    [
        (2, "", "--xla_force_host_platform_device_count=2"),
        (16, "--xla_cpu_foo=1", "--xla_cpu_foo=1 --xla_force_host_platform_device_count=2"),
        (1, "", None),  # one core: one device
        (
            4,
            "--xla_force_host_platform_device_count=3",
            "--xla_force_host_platform_device_count=3",
        ),
    ],
)
def test_launcher_splits_the_cpu_for_a_sweep_only(monkeypatch, cores, flags, want):
    """The console script gives `sweep` one host device per usable core (at most 2), keeps
    the user's own device count and other flags, and leaves other subcommands alone."""
    import jaxfatigue_launcher as launcher

    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: set(range(cores)), raising=False)
    env = {"XLA_FLAGS": flags} if flags else {}
    launcher._host_devices(env)
    assert env.get("XLA_FLAGS") == want
    assert launcher._subcommand(["--no-cache", "sweep", "--config", "s.toml"]) == "sweep"
    assert launcher._subcommand(["simulate", "--minutes", "1"]) == "simulate"


@pytest.mark.slow
def test_console_sweep_shards_over_two_host_devices(tmp_path):
    """End to end: `jaxfatigue sweep` on this (multi-core) machine runs on 2 host devices,
    with the numbers of one device (the library's `sweep`, in this process)."""
    import jaxfatigue as jf

    if len(os.sched_getaffinity(0)) < 2:
        pytest.skip("one core: one device")
    cfg = tmp_path / "s.toml"
    cfg.write_text("[axes]\np0_x = [0.3, 0.35, 0.4]\n[fixed]\nminutes = 30\n")
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    env["JAXFATIGUE_NO_CACHE"] = "1"
    probe = (  # the devices JAX was started with, by the launcher, for the sweep
        "import sys, jaxfatigue_launcher as l\nrc = l.main(sys.argv[1:])\nimport jax\n"
        "print('DEVICES', len(jax.local_devices()))\nsys.exit(rc)"
    )
    out_csv = tmp_path / "out.csv"
    run = subprocess.run(
        [sys.executable, "-c", probe, "sweep", "--config", str(cfg), "--out", str(out_csv)],
        env=env, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    assert "DEVICES 2" in run.stdout
    import csv

    rows = list(csv.DictReader(out_csv.open()))
    r = jf.sweep({"p0_x": [0.3, 0.35, 0.4]}, fixed={"minutes": 30})
    for j, joint in enumerate(("shoulder", "elbow")):
        for g, group in enumerate(("push", "pull")):
            got = [float(row[f"{joint}_{group}_cem_final"]) for row in rows]
            np.testing.assert_allclose(got, r.cem_final[:, j, g], rtol=2e-11)  # 12 digits


_AT_IMPORT = """
import builtins, sys
real = builtins.__import__
def interrupted(name, *a, **k):  # Ctrl-C while the library and JAX are being imported
    if name == "jaxfatigue.cli":
        raise KeyboardInterrupt
    return real(name, *a, **k)
builtins.__import__ = interrupted
import jaxfatigue_launcher
sys.argv = ["jaxfatigue", "models"]
sys.exit(jaxfatigue_launcher.run())
"""

_AT_EXIT = """
import atexit, os, signal, sys
import jaxfatigue_launcher
atexit.register(lambda: os.kill(os.getpid(), signal.SIGINT))  # Ctrl-C among JAX's exit hooks
sys.argv = ["jaxfatigue", "--no-cache", "models"]
sys.exit(jaxfatigue_launcher.run())
"""


@pytest.mark.parametrize(
    "code, message",
    [
        (_AT_IMPORT, "interrupted (no output file was changed)"),
        (_AT_EXIT, "interrupted while exiting (the outputs were complete)"),
    ],
)
def test_ctrl_c_at_start_up_or_exit_is_one_line_and_exit_130(code, message):
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert run.returncode == 130, run.stderr
    assert message in run.stderr
    assert "Traceback" not in run.stderr and "Exception ignored" not in run.stderr

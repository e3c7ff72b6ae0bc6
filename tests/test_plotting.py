import subprocess
import sys

import pytest

import jaxfatigue as jf
from jaxfatigue import plotting


def test_library_import_does_not_load_matplotlib():
    code = "import sys, jaxfatigue; print('matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.stdout.strip() == "False"


@pytest.mark.slow
def test_plot_simulation_writes_every_figure(tmp_path):
    task = jf.Task(duration=30.0)
    op = jf.winter_operator()
    sim = jf.simulate(task, op, samples_per_phase=9)
    paths = plotting.plot_simulation(sim, tmp_path / "figs", task=task, operator=op, prefix="t_")
    names = sorted(p.name for p in paths)
    assert names == sorted(
        f"t_{n}.png"
        for n in (
            "joint_motion",
            "torques",
            "mvc",
            "capacity_elbow",
            "capacity_shoulder",
            "posture",
        )
    )
    for p in paths:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow
def test_capacity_figure_marks_risk_time():
    sim = jf.simulate(jf.Task(duration=60.0), model=jf.Ma2009(300.0, 300.0), samples_per_phase=9)
    fig = plotting.figure_capacity(sim, "shoulder", minutes=False)
    vlines = [ln for ln in fig.axes[0].lines if ln.get_linestyle() == "--"]
    assert len(vlines) == int(sum(map(bool, (sim.summary.risk_time[0] < 1e9))))
    assert len(vlines) >= 1

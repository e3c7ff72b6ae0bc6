"""Figures of a work/rest schedule (matplotlib, imported only when a figure is drawn)."""

from pathlib import Path

import numpy as np

from .._io import save_figure
from .._rest._design import RestDesign
from .._solve import Simulation
from .._task._groups import GROUPS, JOINTS
from .._task._trajectory import REST
from ._simulation import _figure


def _phase_envelope(sim: Simulation, j: int, g: int):
    """Per work phase in which the group works: its mid time (s) and the largest load
    Γ_joint (N·m), a clean envelope instead of every sampled point."""
    t, phase = np.asarray(sim.t), np.asarray(sim.phase)
    valid = np.asarray(sim.valid)
    spp = int(np.argmax(np.diff(phase) != 0) + 1) if np.any(np.diff(phase) != 0) else len(t)
    n = len(t) // spp
    t2 = t[: n * spp].reshape(n, spp)
    mask = (valid & np.asarray(sim.active)[:, j, g])[: n * spp].reshape(n, spp)
    load = np.asarray(sim.load)[: n * spp, j, g].reshape(n, spp)
    works = mask.any(axis=1)
    peak = np.where(mask, load, -np.inf).max(axis=1)
    return t2.mean(axis=1)[works], peak[works]


def figure_schedule(sim: Simulation, design: RestDesign | None = None):
    """Capacity Γcem against the load of each joint and group over the shift (minutes),
    with the rests shaded and, per work phase, the largest load while the group works (the
    risk is where the two meet). `design` adds the schedule to the title."""
    fig, ax = _figure(2, 2, (10.0, 6.5))
    t = np.asarray(sim.t)
    valid = np.asarray(sim.valid)
    resting = (np.asarray(sim.phase) == REST) & valid
    for j, joint in enumerate(JOINTS):
        for g, group in enumerate(GROUPS):
            a = ax[j, g]
            a.plot(t[valid] / 60, np.asarray(sim.cem)[valid, j, g], color="k", lw=1.2,
                   label="capacity Γcem")  # fmt: skip
            tm, peak = _phase_envelope(sim, j, g)
            if len(tm):
                a.plot(tm / 60, peak, color="tab:red", lw=1.0, label="peak load per phase")
            if resting.any():
                a.fill_between(
                    t / 60, 0, 1, where=resting, color="tab:green", alpha=0.25, lw=0,
                    transform=a.get_xaxis_transform(), label="rest",
                )  # fmt: skip
            a.set(title=f"{joint} {group}", xlabel="time [min]", ylabel="torque [N·m]")
            a.set_ylim(bottom=0)
            a.grid(alpha=0.3)
    ax[0, 0].legend(loc="lower left", fontsize=8)
    if design is not None:
        fig.suptitle(
            f"Rest {design.rest_s:g} s every {design.every_cycles} cycles "
            f"({design.rest_min_per_hour:.2g} min per hour); limiting: {design.limiting}"
            if design.rest_s > 0
            else "No rest needed"
        )
    return fig


def plot_schedule(sim: Simulation, out_dir: str | Path, design: RestDesign | None = None):
    """Write `schedule.png` (see [`jaxfatigue.plotting.figure_schedule`][]) into `out_dir`
    atomically; returns the paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return [save_figure(figure_schedule(sim, design), out / "schedule.png")]

"""Figures of a simulation (matplotlib, imported only when a figure is drawn)."""

from pathlib import Path

import numpy as np

from .._body._anthropometry import Operator
from .._body._kinematics import elbow_position, forward_kinematics, inverse_kinematics
from .._io import save_figure
from .._solve import Simulation
from .._task._groups import GROUPS, JOINTS
from .._task._trajectory import Task, hand_state

_COLORS = {"push": "tab:red", "pull": "tab:blue"}


def _figure(nrows=1, ncols=1, size=(7.0, 4.0)):
    from matplotlib.figure import Figure  # no pyplot: no global backend or state

    fig = Figure(figsize=size, layout="constrained")
    return fig, fig.subplots(nrows, ncols, squeeze=False)


def _window(sim: Simulation, t0: float, t1: float):
    t = np.asarray(sim.t)
    return (t >= t0) & (t <= t1) & np.asarray(sim.valid)


def figure_joint_motion(sim: Simulation, *, period: float = 10.0):
    """Joint angles (deg), velocities (deg/s) and accelerations (deg/s²) over one cycle."""
    fig, ax = _figure(3, 1, (7, 7))
    w = _window(sim, 0.0, period)
    t = np.asarray(sim.t)[w]
    for row, (arr, label) in enumerate(
        [(sim.q, "angle [deg]"), (sim.qd, "velocity [deg/s]"), (sim.qdd, "acceleration [deg/s²]")]
    ):
        for i, name in enumerate(("shoulder θs", "elbow θe")):
            ax[row, 0].plot(t, np.rad2deg(np.asarray(arr)[w, i]), label=name)
        ax[row, 0].set_ylabel(label)
        ax[row, 0].grid(alpha=0.3)
    ax[0, 0].legend()
    ax[0, 0].set_title("Joint motion over one push/pull cycle (push first)")
    ax[2, 0].set_xlabel("time [s]")
    return fig


def figure_torques(sim: Simulation, *, period: float = 10.0):
    """Joint torques Γ_s, Γ_e (N·m, flexion positive) over one cycle."""
    fig, ax = _figure()
    w = _window(sim, 0.0, period)
    for i, name in enumerate(JOINTS):
        ax[0, 0].plot(np.asarray(sim.t)[w], np.asarray(sim.torque)[w, i], label=name)
    ax[0, 0].axhline(0, color="k", lw=0.5)
    ax[0, 0].set(xlabel="time [s]", ylabel="joint torque [N·m]", title="Joint torques, one cycle")
    ax[0, 0].legend()
    return fig


def figure_mvc(sim: Simulation, *, period: float = 10.0):
    """Γ_MVC of the working group at each joint over one cycle (N·m)."""
    fig, ax = _figure()
    w = _window(sim, 0.0, period)
    phase = np.asarray(sim.phase)[w]
    for i, name in enumerate(JOINTS):
        working = np.take_along_axis(np.asarray(sim.mvc)[w, i], phase[:, None], 1)[:, 0]
        ax[0, 0].plot(np.asarray(sim.t)[w], working, label=name)
    ax[0, 0].set(xlabel="time [s]", ylabel="Γ_MVC [N·m]", title="Γ_MVC of the working group")
    ax[0, 0].legend()
    return fig


def figure_capacity(sim: Simulation, joint: str, *, t_max: float | None = None, minutes=True):
    """Γcem (top curves) and Γ_joint (bottom curves) of both groups of `joint`, each drawn
    while the group works, up to `t_max` seconds (default: all)."""
    j = JOINTS.index(joint)
    fig, ax = _figure(size=(8, 4))
    t = np.asarray(sim.t)
    w = _window(sim, 0.0, np.inf if t_max is None else t_max)
    scale = 60.0 if minutes else 1.0
    for g, group in enumerate(GROUPS):
        on = w & (np.asarray(sim.phase) == g)
        cem = np.where(on, np.asarray(sim.cem)[:, j, g], np.nan)
        load = np.where(on, np.asarray(sim.load)[:, j, g], np.nan)
        ax[0, 0].plot(t / scale, cem, color=_COLORS[group], label=f"Γcem {group}")
        ax[0, 0].plot(t / scale, load, color=_COLORS[group], ls=":", label=f"Γ_joint {group}")
        risk = float(sim.summary.risk_time[j, g])
        if np.isfinite(risk):
            ax[0, 0].axvline(risk / scale, color=_COLORS[group], lw=0.8, ls="--")
    ax[0, 0].set(
        xlabel=f"time [{'min' if minutes else 's'}]",
        ylabel="torque [N·m]",
        title=f"{joint}: capacity Γcem and load Γ_joint (dashed: risk time)",
    )
    ax[0, 0].legend(ncols=2, fontsize=8)
    return fig


def figure_posture(task: Task, operator: Operator, *, n: int = 5, ax=None):
    """Stick figures of the arm along the push path (shoulder at the origin)."""
    fig = None
    if ax is None:
        fig, axs = _figure(size=(5, 5))
        ax = axs[0, 0]
    arm = operator.arm
    for k, u in enumerate(np.linspace(0.0, 1.0, n)):
        q = inverse_kinematics(hand_state(task, 0, u).p, arm)
        e, h = np.asarray(elbow_position(q, arm)), np.asarray(forward_kinematics(q, arm))
        alpha = 0.3 + 0.7 * k / max(n - 1, 1)
        ax.plot([0, e[0], h[0]], [0, e[1], h[1]], "-", color="tab:blue", alpha=alpha)
        ax.plot([e[0]], [e[1]], "o", color="tab:red", alpha=alpha)
        ax.plot([h[0]], [h[1]], "o", color="tab:blue", mfc="none", alpha=alpha)
    ax.plot([0], [0], "o", color="tab:red", ms=10)
    ax.set(aspect="equal", xlabel="x [m]", ylabel="z [m]")
    ax.set_title(
        f"P0 = {np.round(np.asarray(task.p0), 3).tolist()} → Pf = "
        f"{np.round(np.asarray(task.pf), 3).tolist()}"
    )
    ax.grid(alpha=0.3)
    return fig if fig is not None else ax.figure


def plot_simulation(
    sim: Simulation,
    outdir: str | Path,
    *,
    task: Task | None = None,
    operator: Operator | None = None,
    prefix: str = "",
) -> list[Path]:
    """Write the figures of a simulation as PNG files into `outdir` (created if needed).

    **Returns:** the paths written.
    """
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    period = float(task.period) if task is not None else 10.0
    figs = {
        "joint_motion": figure_joint_motion(sim, period=period),
        "torques": figure_torques(sim, period=period),
        "mvc": figure_mvc(sim, period=period),
        "capacity_elbow": figure_capacity(sim, "elbow"),
        "capacity_shoulder": figure_capacity(sim, "shoulder"),
    }
    if task is not None and operator is not None:
        figs["posture"] = figure_posture(task, operator)
    paths = []
    for name, fig in figs.items():
        path = outdir / f"{prefix}{name}.png"
        save_figure(fig, path, dpi=110)
        paths.append(path)
    return paths

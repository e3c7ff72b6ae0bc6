"""Figures of a fit: data against the fitted model (matplotlib, imported only when drawn)."""

from pathlib import Path

import numpy as np

from .._fit._data import CapacityData, EnduranceData
from .._fit._fit import FitResult
from .._io import save_figure
from .._solve import endurance_time
from .._task._groups import GROUPS, JOINTS
from ._simulation import _figure

MAX_SUBJECTS = 8  # subjects drawn per figure


def figure_endurance_fit(data: EnduranceData, result: FitResult, joint: str):
    """Endurance time (s, log scale) against relative load: the data (points) and the fitted
    model's [`jaxfatigue.endurance_time`][] (lines), one colour per subject (at most 8)."""
    import jax

    j = JOINTS.index(joint)
    fig, ax = _figure()
    a = ax[0, 0]
    f_line = np.linspace(0.05, 0.95, 37)
    sidx, dj = np.asarray(data.subject_index), np.asarray(data.joint)
    for s, name in enumerate(data.subjects[:MAX_SUBJECTS]):
        m = (sidx == s) & (dj == j)
        if not m.any():
            continue
        model = result.subject_model(s)
        et = jax.vmap(lambda f, model=model: endurance_time(model, j, f))(f_line)
        (line,) = a.plot(f_line, np.asarray(et), label=f"{name} (fit)")
        a.plot(
            np.asarray(data.relative_load)[m],
            np.asarray(data.endurance_time)[m],
            "o",
            color=line.get_color(),
            label=f"{name} (data)",
        )
    a.set_yscale("log")
    a.set(xlabel="relative load f = load / MVC", ylabel="endurance time [s]")
    a.set_title(f"{joint}: endurance data and fitted model")
    a.grid(alpha=0.3, which="both")
    a.legend(fontsize="small")
    return fig


def figure_capacity_fit(data: CapacityData, result: FitResult, predicted, joint: str):
    """Measured Γcem (points) and the fitted model's Γcem at the same times (lines), N·m,
    for both groups of `joint`; `predicted[s] = (t, cem)` is subject s's fitted model on a
    time grid: `t` (s, shape `(N,)`) and [`jaxfatigue.capacity_at`][] there `(N, 2, 2)`."""
    j = JOINTS.index(joint)
    fig, ax = _figure()
    a = ax[0, 0]
    sidx, dj, dg = (np.asarray(x) for x in (data.subject_index, data.joint, data.group))
    t_all = np.asarray(data.t)
    for s, name in enumerate(data.subjects[:MAX_SUBJECTS]):
        for g, group in enumerate(GROUPS):
            m = (sidx == s) & (dj == j) & (dg == g)
            if not m.any():
                continue
            ts, pred = predicted[s]
            (line,) = a.plot(ts / 60.0, pred[:, j, g], label=f"{name} {group} (fit)")
            a.plot(t_all[m] / 60.0, np.asarray(data.capacity)[m], "o", color=line.get_color())
    a.set(xlabel="time [min]", ylabel="Γcem [N·m]", title=f"{joint}: capacity data and fit")
    a.grid(alpha=0.3)
    a.legend(fontsize="small")
    return fig


def plot_fit(data, result: FitResult, directory, *, predicted=None) -> list[Path]:
    """Write the fit figures (one per joint present in the data) as PNG into `directory`;
    for capacity data pass `predicted` (see [`jaxfatigue.plotting.figure_capacity_fit`][])."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    present = {int(j) for j in np.unique(np.asarray(data.joint))}
    for j, joint in enumerate(JOINTS):
        if j not in present:
            continue
        if isinstance(data, EnduranceData):
            fig = figure_endurance_fit(data, result, joint)
        else:
            fig = figure_capacity_fit(data, result, predicted, joint)
        path = directory / f"fit_{joint}.png"
        save_figure(fig, path, dpi=110)
        paths.append(path)
    return paths

"""What a report says, computed through the public API: the task, fatigue over the shift,
who is at risk, what to change, how sure we are, and a published limit beside the model."""

import dataclasses
import math
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING

import equinox as eqx
import numpy as np

from .._task._assignment import Assignment, assignment_options
from . import _advice
from ._summary import GROUPS, HORIZON, JOINTS, earliest, summary

if TYPE_CHECKING:
    from jaxfatigue import AbstractFatigueModel


class Report(eqx.Module):
    """The content of a report (plain numbers and text; see
    [`jaxfatigue.reporting.build_report`][]).

    - `settings`: the inputs, SI units (`p0`, `pf` in m, `duration` in s, …), the model's
      name and parameters.
    - `sections`: one dict per section (`task`, `fatigue`, `population` (or `None`),
      `change`, `confidence`, `standards`), the numbers each section prints.
    - `series`: what the figures are drawn from (arrays; the `PopulationRisk`).
    - `seconds`: the time the computation took.
    """

    settings: dict
    sections: dict
    series: dict
    seconds: float

    def to_dict(self) -> dict:
        """The numbers of the report as JSON-ready Python values (no arrays)."""
        return _plain({"settings": self.settings, "sections": self.sections})


def _plain(x):
    if isinstance(x, Mapping):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_plain(v) for v in x]
    if isinstance(x, np.ndarray):
        return _plain(x.tolist())
    if isinstance(x, np.generic):
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def _rest_spec(task) -> str:
    every = int(task.rest_every)
    return "none" if every == 0 else f"{float(task.rest_duration):.10g}s every {every} cycles"


def _lunch_spec(task) -> str:
    n = int(task.lunch_after)
    return "none" if n == 0 else f"{float(task.lunch_duration):.10g}s after {n} cycles"


def build_report(
    task,
    model: "AbstractFatigueModel | str" = "ma2009",
    *,
    params: Mapping[str, float] | None = None,
    stature: float = 1.88,
    mass: float = 90.0,
    sex: str = "male",
    assignment: Assignment | None = None,
    population=None,
    n: int = 2000,
    key: int = 0,
    box: float = 0.1,
    grid: int = 21,
    progress: Callable[[int, int], None] | None = None,
) -> Report:
    """Compute everything a report shows, for one task and a Winter-anthropometry operator.

    **Arguments:**

    - `task`: the [`jaxfatigue.Task`][] (positions relative to the shoulder, m).
    - `model`: a fatigue model (e.g. `jf.Ma2009(1.19, 0.70)`, with the options of a
      registered one) or a name from [`jaxfatigue.fatigue.MODELS`][] (its preset);
      `params`: parameters that replace the model's, in that table's units (e.g.
      `{"k_shoulder": 1.0}`, 1/min).
    - `stature` (m), `mass` (kg), `sex`: the operator ([`jaxfatigue.winter_operator`][],
      Chaffin's strength).
    - `assignment`: the [`jaxfatigue.Assignment`][] (group assignment and MVC; default
      `Assignment()`: by phase, MVC at the current posture).
    - `population`: a [`jaxfatigue.Population`][] or [`jaxfatigue.PopulationMix`][]
      (`None`: the section "who is at risk" is left out); `n` operators sampled with the
      seed `key`.
    - `box`: half-width (m) of the layout search box around the task's start position P0,
      the hand's motion (amplitude, direction) kept; `grid`: points per axis, odd (the
      current layout is the grid's centre point, against which the best is compared).
    - `progress`: called as `progress(done, total)` after each step.

    **Returns:** a [`jaxfatigue.reporting.Report`][] (render it with
    [`jaxfatigue.reporting.render_html`][] or [`jaxfatigue.reporting.write_report`][]).

    **Raises:** `ValueError` for an input the library refuses (an unreachable hand position,
    a negative duration, k ≤ 0, …), before any long computation; `ValueError` for `box ≤ 0`
    or a `grid` that is not an odd int ≥ 3.
    """
    mode, mvc = assignment_options(assignment)
    import time

    import jax

    import jaxfatigue as jf

    if not (isinstance(box, int | float) and math.isfinite(box) and box > 0):
        raise ValueError(f"box must be a half-width > 0 m, got {box!r}")
    if not isinstance(grid, int) or isinstance(grid, bool) or grid < 3 or grid % 2 == 0:
        raise ValueError(
            f"grid must be an odd int >= 3 (points per axis, so that the current layout is "
            f"the grid's centre), got {grid!r}"
        )
    model, rates = jf.fatigue.registry_entry(model, "build_report")
    params = {**rates, **dict(params or {})}
    t_start = time.perf_counter()
    steps = 7 if population is None else 8
    done = [0]

    def step():
        done[0] += 1
        if progress is not None:
            progress(done[0], steps)

    with jax.enable_x64(True):
        info = jf.fatigue.get_model(model)
        unknown = set(params) - set(info.units)
        if unknown:
            raise ValueError(
                f"params: {sorted(unknown)} are not parameters of {model!r} "
                f"(known: {sorted(info.units)})"
            )
        fatigue_model = info.preset(**params)
        operator = jf.winter_operator(stature, mass, sex=sex)
        kw = {"assignment": Assignment(mode, mvc)}
        jf.check_inputs(task, operator, fatigue_model, **kw)
        shoulder_height = float(jf.body.shoulder_height(stature))
        settings = _settings(task, model, info, fatigue_model, stature, mass, sex, mode, mvc)

        sim = jf.simulate(task, operator, fatigue_model, **kw)
        step()
        fatigue, series = _fatigue(jf, task, operator, fatigue_model, sim, kw)
        series["arm"] = _arm_points(jf, task, operator)
        step()
        standards = _advice.standards(jf, task, operator, fatigue_model, kw)
        step()
        horizon = fatigue["horizon_s"]
        layout = _advice.layout(jf, settings, task, info, fatigue_model, horizon, box, grid)
        series["layout"] = layout.pop("grid")
        step()
        base = (fatigue["extended_s"], fatigue["extended_limiting"])  # the risk over horizon
        forces = _advice.force_sensitivity(
            jf, task, operator, fatigue_model, kw, horizon, base=base
        )
        step()
        rest = _advice.rest(jf, task, operator, fatigue_model, model, kw)
        step()
        confidence = _advice.confidence(jf, task, operator, fatigue_model, info, kw, horizon)
        step()
        pop = None
        if population is not None:
            pop, series["population"] = _advice.population(
                jf, task, population, fatigue_model, kw, n, key
            )
            step()
    sections = {
        "task": {"shoulder_height_m": shoulder_height},
        "fatigue": fatigue,
        "population": pop,
        "change": {"layout": layout, "forces": forces, "rest": rest},
        "confidence": confidence,
        "standards": standards,
    }
    return Report(settings, sections, series, time.perf_counter() - t_start)


def _settings(task, name, info, model, stature, mass, sex, mode, mvc) -> dict:
    values = {k: float(np.asarray(getattr(model, k))) for k in info.units if hasattr(model, k)}
    return {
        "p0": np.asarray(task.p0).tolist(),
        "pf": np.asarray(task.pf).tolist(),
        "push_force": float(task.push_force),
        "pull_force": float(task.pull_force),
        "t_push": float(task.t_push),
        "t_pull": float(task.t_pull),
        "duration": float(task.duration),
        "tool_mass": float(task.tool_mass),
        "rest": _rest_spec(task),
        "lunch": _lunch_spec(task),
        "lunch_start": float(task.lunch_start),
        "stature": float(stature),
        "mass": float(mass),
        "sex": sex,
        "mode": mode,
        "mvc": mvc,
        "model": name,
        "model_description": info.description,
        "model_citation": info.citation,
        "model_params": values,
        "model_units": dict(info.units),
    }


def _arm_points(jf, task, operator) -> dict:
    """Elbow and hand positions (m) at P0 and Pf, and the hand's straight path."""
    out = {}
    for label, p in (("P0", task.p0), ("Pf", task.pf)):
        q = jf.body.inverse_kinematics(p, operator.arm)
        out[label] = {
            "elbow": np.asarray(jf.body.elbow_position(q, operator.arm)),
            "hand": np.asarray(jf.body.forward_kinematics(q, operator.arm)),
        }
    s = np.linspace(0.0, 1.0, 41)[:, None]
    out["path"] = np.asarray(task.p0) + s * (np.asarray(task.pf) - np.asarray(task.p0))
    return out


def _fatigue(jf, task, operator, model, sim, kw):
    """The numbers of the shift from the exact summary where the model has one (the
    simulation's series for the figure and the margins)."""
    if type(model).exact_periodic:
        s = summary(jf, task, operator, model, kw)
    else:  # the simulation's own summary (it is the engine `summary` would run again)
        s = {k: np.asarray(getattr(sim.summary, k)) for k in ("mvc_initial", "cem_final")}
        s["risk_time"] = np.asarray(sim.summary.risk_time)
    risk = s["risk_time"]
    cem0, cem1 = s["mvc_initial"], s["cem_final"]
    t, valid = np.asarray(sim.t), np.asarray(sim.valid)
    active = np.asarray(sim.active) & valid[:, None, None]
    cem, load = np.asarray(sim.cem), np.asarray(sim.load)
    # the safety margin: min over the work's samples of Γcem/Γ_joint − 1 while loaded
    margin = np.asarray(sim.summary.least_margin)
    groups = []
    for j, joint in enumerate(JOINTS):
        for g, group in enumerate(GROUPS):
            works = bool(active[:, j, g].any())
            groups.append(
                {
                    "joint": joint,
                    "group": group,
                    "works": works,
                    "mvc_initial": float(cem0[j, g]),
                    "cem_final": float(cem1[j, g]),
                    "remaining": float(cem1[j, g] / cem0[j, g]) if cem0[j, g] > 0 else None,
                    "load_peak": float(np.max(np.where(active[:, j, g], load[:, j, g], 0.0))),
                    "risk_time_s": float(risk[j, g]),
                    "margin": float(margin[j, g]) if works else None,
                }
            )
    first, limiting = earliest(risk)
    duration = float(task.duration)
    out = {"groups": groups, "earliest_s": first, "limiting": limiting}
    out["horizon_s"] = duration
    if limiting is None:  # when would it be reached if the work went on?
        longer = dataclasses.replace(task, duration=max(HORIZON, duration))
        ext = summary(jf, longer, operator, model, kw)["risk_time"]
        out["extended_s"], out["extended_limiting"] = earliest(ext)
        out["extended_risk"] = ext.tolist()
        out["horizon_s"] = float(longer.duration)
    else:
        out["extended_s"], out["extended_limiting"] = first, limiting
        out["extended_risk"] = risk.tolist()
    works = [gr for gr in groups if gr["works"]]
    least = min(works, key=lambda gr: gr["margin"]) if works else None
    out["least_margin"] = None if least is None else least["margin"]
    out["least_margin_group"] = None if least is None else f"{least['joint']} {least['group']}"
    series = {"t": t[valid], "cem": cem[valid], "load": load[valid], "active": active[valid]}
    return out, series

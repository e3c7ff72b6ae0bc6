"""`population_risk`: how much of a workforce reaches the fatigue risk over the shift."""

import math
from collections.abc import Callable

import equinox as eqx
import numpy as np

from .._batch._cases import check_memory
from .._batch._engine import BODY_KEYS, STRENGTH_KEYS, TASK_KEYS, Static, rom_limits, run_groups
from .._batch._reasons import case_reasons, default_chunk, ode_budget
from .._body._range_of_motion import RangeOfMotion
from .._body._range_of_motion import resolve as resolve_range_of_motion
from .._fatigue._ma import AbstractFatigueModel, Ma2009
from .._fatigue._models import MODELS, registered_name
from .._io import output_transaction, write_csv_units, write_text
from .._solve import Tolerances, piecewise_applies, tolerance_options
from .._task._assignment import Assignment, assignment_options
from .._task._groups import GROUPS, JOINTS
from .._task._trajectory import Task
from .._validation import (
    check_choice,
    check_int,
    refuse_traced,
    warn_if_float32,
)
from ._population import (
    OPERATOR_PARAMETERS,
    Population,
    PopulationMix,
    as_mix,
    sample_operators,
)
from ._stats import percentile, weighted_fraction

PERCENTILES = (5, 10, 25, 50, 75, 90, 95)
GROUP_NAMES = tuple(f"{j}_{g}" for j in JOINTS for g in GROUPS)  # shoulder_push, ...


class PopulationRisk(eqx.Module):
    """The outcome of [`jaxfatigue.population_risk`][] (NumPy arrays; `n` operators).

    Operators who cannot do the task at all (a hand position out of their reach, a posture
    outside the range of motion, Γ_MVC ≤ 0 on the path) count as at risk from the start:
    `unable_fraction` says how many they are and `reason` why.

    - `risk_time`: `(n, 2, 2)` s per operator, joint (shoulder, elbow) and group (push,
      pull): the first time Γcem falls to the working load; `inf` if not within the work,
      `0` for an operator unable to do the task.
    - `earliest_risk_time`: `(n,)` s, the minimum over the four groups.
    - `weight`: `(n,)` each operator's share of the workforce (sums to 1).
    - `sex`: `(n,)` strings; `samples`: `{parameter: (n,)}` (SI units; k in min⁻¹).
    - `valid`: `(n,)` whether the operator can do the task; `reason`: why not.
    - `at_risk_fraction`, `at_risk_se`: `(2, 2)` share of the workforce reaching each
      group's risk before the end of the work, and its Monte-Carlo standard error;
      `any_at_risk_fraction`, `any_at_risk_se`: for the earliest group.
    - `unable_fraction`: share unable to do the task.
    - `percentiles`: `{group or "earliest": {p: s}}` risk-time percentiles (5 … 95), `inf`
      where fewer operators than that reach the risk within the work.
    - `times`, `percent_capable`: `(m,)` s and %: the share of the workforce none of whose
      groups has reached its risk by `t` (3DSSPP's "percent capable", over the shift).
    - `duration`: the work time, s; `names`: the sampled parameters.
    """

    risk_time: np.ndarray
    earliest_risk_time: np.ndarray
    weight: np.ndarray
    sex: np.ndarray
    samples: dict
    valid: np.ndarray
    reason: tuple[str, ...] = eqx.field(static=True)
    at_risk_fraction: np.ndarray
    at_risk_se: np.ndarray
    any_at_risk_fraction: float
    any_at_risk_se: float
    unable_fraction: float
    percentiles: dict
    times: np.ndarray
    percent_capable: np.ndarray
    duration: float = eqx.field(static=True)
    names: tuple[str, ...] = eqx.field(static=True)

    @property
    def n(self) -> int:
        return len(self.weight)

    def rows(self) -> list[dict]:
        """One dict per operator: sex, sampled parameters, validity, risk times (min)."""
        out = []
        for i in range(self.n):
            row = {"operator": i, "sex": str(self.sex[i])}
            row.update({k: float(self.samples[k][i]) for k in self.names})
            row["valid"] = bool(self.valid[i])
            row["reason"] = self.reason[i]
            for j, g in enumerate(GROUP_NAMES):
                row[f"risk_time_{g}_min"] = float(self.risk_time[i].reshape(-1)[j]) / 60.0
            row["earliest_risk_time_min"] = float(self.earliest_risk_time[i]) / 60.0
            row["weight"] = float(self.weight[i])
            out.append(row)
        return out

    def column_units(self) -> dict[str, str]:
        """The unit of every CSV column (`""`: dimensionless or text)."""
        units = {"operator": "", "sex": "", "valid": "", "reason": "", "weight": "1"}
        for name in self.names:
            units[name] = _parameter_unit(name)
        for g in GROUP_NAMES:
            units[f"risk_time_{g}_min"] = "min"
        units["earliest_risk_time_min"] = "min"
        return units

    def to_csv(self, path, *, units: bool = True) -> None:
        """Write the operators (one row each; risk times in min, `inf` if not reached)
        atomically; with `units=True` (default) also `<path>.units.json`, every column's
        unit ([`column_units`][jaxfatigue.PopulationRisk.column_units]); both replaced together."""
        import csv
        import io

        rows = self.rows()
        buf = io.StringIO()
        writer = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)
        with output_transaction():  # the CSV and its units replaced together, or neither
            write_text(path, buf.getvalue())
            if units:
                write_csv_units(path, list(rows[0]), self.column_units())

    def to_xarray(self):
        """The operators as an `xarray.Dataset` (dimension `operator`; needs xarray)."""
        import xarray as xr

        data = {k: ("operator", np.asarray(v)) for k, v in self.samples.items()}
        data["sex"] = ("operator", self.sex.astype(str))
        data["valid"] = ("operator", self.valid)
        data["weight"] = ("operator", self.weight)
        data["risk_time"] = (("operator", "joint", "group"), self.risk_time, {"units": "s"})
        return xr.Dataset(data, coords={"joint": list(JOINTS), "group": list(GROUPS)})

    def summary(self) -> dict:
        """The JSON summary of the CLI (`--json`): fractions, percentiles (min) and the
        percent-capable curve (min, %)."""

        def minutes(v):
            return None if not math.isfinite(v) else v / 60.0

        groups = {}
        for j, g in enumerate(GROUP_NAMES):
            groups[g] = {
                "at_risk_fraction": float(self.at_risk_fraction.reshape(-1)[j]),
                "at_risk_se": float(self.at_risk_se.reshape(-1)[j]),
                "risk_time_min": {f"p{p}": minutes(v) for p, v in self.percentiles[g].items()},
            }
        return {
            "n": self.n,
            "minutes": self.duration / 60.0,
            "at_risk_fraction": self.any_at_risk_fraction,
            "at_risk_se": self.any_at_risk_se,
            "unable_fraction": self.unable_fraction,
            "earliest_risk_time_min": {
                f"p{p}": minutes(v) for p, v in self.percentiles["earliest"].items()
            },
            "groups": groups,
            "percent_capable": [
                [float(t) / 60.0, float(c)]
                for t, c in zip(self.times, self.percent_capable, strict=True)
            ],
        }


def population_risk(
    task: Task,
    population: Population | PopulationMix,
    model: AbstractFatigueModel | None = None,
    *,
    n: int = 10_000,
    key=0,
    assignment: Assignment | None = None,
    method: str = "auto",
    range_of_motion: RangeOfMotion | bool | None = None,
    chunk: int | None = None,
    samples_per_phase: int = 65,
    tolerances: Tolerances | None = None,
    num_times: int = 201,
    progress: Callable[[int, int], None] | None = None,
) -> PopulationRisk:
    """Sample `n` operators from a population and evaluate each over the task: who reaches
    the fatigue risk, when, and how much of the workforce stays capable over the shift.

    Each operator is one case of the sweep engine ([`jaxfatigue.sweep`][]): Ma's model
    through the exact periodic path ([`jaxfatigue.periodic_summary`][], cost independent of
    the shift length), other models through diffrax ([`jaxfatigue.simulate`][]); vmapped in
    compiled chunks, in float64. With every parameter fixed, each operator's risk times are
    those of `simulate` for that operator.

    **Arguments:**

    - `task`: the [`jaxfatigue.Task`][] (the same for everyone).
    - `population`: a [`jaxfatigue.Population`][] or [`jaxfatigue.PopulationMix`][].
    - `model`: the fatigue model (default [`jaxfatigue.Ma2009`][]`()`): its values are used
      for the fields the population does not vary.
    - `n`: operators (stratified over a mix's members); `key`: a `jax.random` key or an int
      seed (the same key gives the same operators).
    - `assignment`: the [`jaxfatigue.Assignment`][] (group assignment and MVC; default
      `Assignment()`: by phase, MVC at the current posture).
    - `method`: `"auto"` (periodic for Ma2009 and MaRecovery, piecewise for the
      three-compartment models), `"periodic"`, `"piecewise"` or `"ode"` (see
      [`jaxfatigue.sweep`][]).
    - `range_of_motion`: as in [`jaxfatigue.sweep`][] (default: the AAOS ranges; an
      operator who would have to leave them is unable to do the task).
    - `chunk`, `samples_per_phase`, `tolerances`: the sweep engine's options.
    - `num_times`: points of the percent-capable curve on `[0, duration]`.
    - `progress`: called as `progress(done, n)` after each chunk.

    **Returns:** a [`jaxfatigue.PopulationRisk`][].

    **Raises:** `ValueError` before any work for a parameter the population names that
    neither the operator nor the model has, a sampled value that is not `> 0` (e.g. a normal
    `k` without truncation), an unknown option, or `n < 1`.

    **References:** Ma et al. 2009, doi:10.1016/j.ergon.2008.04.004; D. B. Chaffin,
    G. B. J. Andersson, B. J. Martin, *Occupational Biomechanics*, 3rd ed., Wiley 1999
    (percent capable of a population, as in 3DSSPP).
    """
    mode, mvc = assignment_options(assignment)
    warn_if_float32()
    refuse_traced(
        "population_risk",
        "it samples operators in NumPy and runs them in compiled chunks",
        task, population, model, n,
    )  # fmt: skip
    tolerances = tolerance_options(tolerances)
    if not isinstance(task, Task):
        raise TypeError(f"task must be a Task, got {type(task).__name__}")
    model = Ma2009() if model is None else model
    if not isinstance(model, AbstractFatigueModel):
        raise TypeError(f"model must be a fatigue model, got {type(model).__name__}")
    check_choice("method", method, ("auto", "periodic", "piecewise", "ode"))
    name = registered_name(model, "population_risk")
    exact = MODELS[name].exact_periodic
    piecewise = piecewise_applies(model) and not task.lunch_after  # one rest length
    if method == "auto":
        method = "periodic" if exact else "piecewise" if piecewise else "ode"
    if method == "periodic" and not exact:
        raise ValueError(
            f"method='periodic' needs Ma2009 or MaRecovery, got {name!r}; use method='ode'"
        )
    if method == "piecewise" and not piecewise:
        raise ValueError(
            f"method='piecewise' needs a three-compartment model with LD == LR and "
            f"r_rule='rest' and a task without a lunch break, got {name!r}"
            + (" with a lunch" if task.lunch_after else "")
            + "; use method='ode'"
        )
    mix = as_mix(population)
    model_keys = tuple(MODELS[name].units)
    known = (*OPERATOR_PARAMETERS, *model_keys)
    for member in mix.members:
        for k, _ in member.params:
            if k not in known:
                raise ValueError(
                    f"population parameter {k!r} is not one of the operator's or the "
                    f"{name} model's: {', '.join(known)}"
                )
    mix.counts(n)  # n checked before any work
    check_memory(n, (n,), what=f"n = {n:,} operators")
    chunk = check_int("chunk", default_chunk(method, name) if chunk is None else chunk)
    samples_per_phase = check_int("samples_per_phase", samples_per_phase, minimum=2)
    rom = resolve_range_of_motion(range_of_motion)

    fill = {k: float(getattr(model, k)) for k in model_keys}
    samples, strata, sex, weight = sample_operators(mix, n, key, known, fill)
    names = tuple(dict.fromkeys(k for m in mix.members for k, _ in m.params))

    task_values = {
        "p0_x": task.p0[0],
        "p0_z": task.p0[1],
        "pf_x": task.pf[0],
        "pf_z": task.pf[1],
        "push_force": task.push_force,
        "pull_force": task.pull_force,
        "t_push": task.t_push,
        "t_pull": task.t_pull,
        "duration": task.duration,
        "tool_mass": task.tool_mass,
        "rest_duration": task.rest_duration,
        "lunch_duration": task.lunch_duration,
    }
    total = len(weight)
    columns = {k: np.full(total, float(v)) for k, v in task_values.items()}
    for k in (*BODY_KEYS, *STRENGTH_KEYS, *model_keys):
        columns[k] = samples[k]
    param_keys = (*TASK_KEYS, *BODY_KEYS, *STRENGTH_KEYS, *model_keys)
    matrix = np.stack([columns[k] for k in param_keys])
    budget = {k: columns[k] for k in ("t_push", "t_pull", "duration")}
    budget["rest_every"] = np.full(total, int(task.rest_every))
    budget["lunch_after"] = np.full(total, int(task.lunch_after))
    n_phases, max_steps = ode_budget(budget, name) if method != "periodic" else (0, 1024)

    groups = {i: np.flatnonzero(strata == i) for i in range(len(mix.members))}
    statics = {
        i: Static(
            name,
            method,
            member.sex,
            mode,
            mvc,
            int(task.rest_every),
            n_phases,
            int(samples_per_phase),
            *tolerances.resolved(),
            tolerances.max_steps or max_steps,
            rom_limits(rom),
            lunch_after=int(task.lunch_after),
        )
        for i, member in enumerate(mix.members)
    }
    res = run_groups(matrix, param_keys, groups, statics, model_keys, chunk, progress)
    risk, flags = res["risk_time"], res["flags"]
    valid = flags == 0
    reasons = case_reasons(flags, matrix, param_keys, res["r_min"], res["r_max"], model_keys, rom)
    risk = np.where(valid[:, None, None], risk, 0.0)  # unable: at risk from the start
    duration = float(task.duration)
    earliest = risk.reshape(total, -1).min(axis=1)

    at_risk, at_se = np.zeros((2, 2)), np.zeros((2, 2))
    for j in range(2):
        for g in range(2):
            at_risk[j, g], at_se[j, g] = weighted_fraction(
                np.isfinite(risk[:, j, g]), strata, mix.weights
            )
    any_frac, any_se = weighted_fraction(np.isfinite(earliest), strata, mix.weights)
    unable, _ = weighted_fraction(~valid, strata, mix.weights)
    pct = {}
    for j, g in enumerate(GROUP_NAMES):
        col = risk.reshape(total, -1)[:, j]
        pct[g] = {p: percentile(col, weight, p) for p in PERCENTILES}
    pct["earliest"] = {p: percentile(earliest, weight, p) for p in PERCENTILES}
    num_times = int(num_times)
    if num_times < 2:
        raise ValueError(f"num_times must be >= 2, got {num_times}")
    times = np.linspace(0.0, duration, num_times)
    capable = np.array([100.0 * np.sum(weight * (earliest > t)) for t in times])
    return PopulationRisk(
        risk_time=risk,
        earliest_risk_time=earliest,
        weight=weight,
        sex=sex,
        samples={k: samples[k] for k in names},
        valid=valid,
        reason=reasons,
        at_risk_fraction=at_risk,
        at_risk_se=at_se,
        any_at_risk_fraction=any_frac,
        any_at_risk_se=any_se,
        unable_fraction=unable,
        percentiles=pct,
        times=times,
        percent_capable=capable,
        duration=duration,
        names=names,
    )


def _parameter_unit(name: str) -> str:
    """A sampled parameter's unit: the operator's (`OPERATOR_PARAMETERS`) or a model's
    field (`MODELS`' unit tables)."""
    if name in OPERATOR_PARAMETERS:
        return OPERATOR_PARAMETERS[name]
    for info in MODELS.values():
        if name in info.units:
            return info.units[name]
    return ""

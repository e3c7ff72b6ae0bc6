"""Why a batch case is invalid, in words, and the batch budgets (phases and solver steps
for the ODE engine, the default chunk)."""

import math

import numpy as np

from .._body._anthropometry import winter_arm_lengths
from .._body._range_of_motion import describe_violation, postures_between, worst_posture
from .._fatigue._models import get_model
from .._solve import (
    FLAG_BODY,
    FLAG_DURATION,
    FLAG_FINITE,
    FLAG_FORCE,
    FLAG_LUNCH,
    FLAG_MODEL,
    FLAG_P0,
    FLAG_PATH,
    FLAG_PF,
    FLAG_ROM,
    MAX_PHASES,
    MAX_ROOTS,
    RESULT_FLAGS,
    RESULTS,
)
from ._engine import BODY_KEYS, STRENGTH_KEYS


def _detail(name: str) -> str:
    """What a sweep case adds to an engine item's message (`RESULTS`): the budgets it ran
    with."""
    return {
        "torque_zeros": f" (a sweep uses max_roots={MAX_ROOTS}: use method='ode')",
        "max_steps_reached": " (this case's own step budget: the sweep's rtol sets it)",
        "max_phases_short": (
            f" (a sweep case allocates at most {MAX_PHASES:,}): a shorter duration or "
            "longer phases, or method='periodic' (Ma's models)"
        ),
    }.get(name, "")


def reason(flags: int, case: dict, rmin: float, rmax: float, model_keys, rom=None) -> str:
    if flags == 0:
        return ""
    parts = []

    def point(name):
        x, z = case[f"{name}_x"], case[f"{name}_z"]
        return (
            f"{name} = [{x:.4g}, {z:.4g}] m is out of reach ({math.hypot(x, z):.4f} m from "
            f"the shoulder; the arm reaches {rmin:.4f} to {rmax:.4f} m)"
        )

    if flags & FLAG_FINITE:
        bad = [k for k, v in case.items() if not math.isfinite(v)]
        parts.append("non-finite " + ", ".join(f"{k}={case[k]!r}" for k in bad))
    if flags & FLAG_P0:
        parts.append(point("p0"))
    if flags & FLAG_PF:
        parts.append(point("pf"))
    if flags & FLAG_PATH:
        parts.append(
            f"the path from p0 to pf passes within {rmin:.4f} m of the shoulder "
            "(the arm's unreachable inner disc)"
        )
    if flags & FLAG_DURATION:
        bad = {k: case[k] for k in ("t_push", "t_pull", "duration") if not case[k] > 0}
        if not case["rest_duration"] >= 0:
            bad["rest_duration"] = case["rest_duration"]
        parts.append("durations must be > 0 s: " + ", ".join(f"{k}={v!r}" for k, v in bad.items()))
    if flags & FLAG_LUNCH:
        parts.append(
            f"the lunch (lunch_duration={case['lunch_duration']!r} s from "
            f"t = {case.get('lunch_start', float('nan')):.6g} s) must end before the shift "
            f"does (duration={case['duration']!r} s)"
        )
    if flags & FLAG_FORCE:
        bad = {k: case[k] for k in ("push_force", "pull_force", "tool_mass") if not case[k] >= 0}
        parts.append("must be >= 0: " + ", ".join(f"{k}={v!r}" for k, v in bad.items()))
    if flags & FLAG_MODEL:
        bad = {k: case[k] for k in model_keys if not case[k] > 0}
        parts.append(
            "model parameters must be > 0: " + ", ".join(f"{k}={v!r}" for k, v in bad.items())
        )
    if flags & FLAG_BODY:
        bad = {k: case[k] for k in (*BODY_KEYS, *STRENGTH_KEYS) if k in case and not case[k] > 0}
        parts.append("must be > 0: " + ", ".join(f"{k}={v!r}" for k, v in bad.items()))
    if flags & FLAG_ROM and rom is not None:
        # NumPy only (no Task or Operator to build): this runs once per flagged case.
        a, b = np.array([case["p0_x"], case["p0_z"]]), np.array([case["pf_x"], case["pf_z"]])
        q = postures_between(a, b, *winter_arm_lengths(case["stature"]))
        worst = worst_posture(q, rom)
        p = a + worst / (len(q) - 1) * (b - a)
        where = f"hand at {np.round(p, 4).tolist()} m"
        parts.append(f"range_of_motion: {describe_violation(q[worst], rom, where)}")
    said = set()
    for name, bit in RESULT_FLAGS:  # the engines' own items, in RESULT_FLAGS' order
        if flags & bit and bit not in said and name != "mvc_start":  # the path's Γ_MVC
            said.add(bit)
            parts.append(RESULTS[getattr(RESULTS, name)] + _detail(name))
    return "; ".join(parts)


def lunch_starts(p: dict) -> np.ndarray:
    """Each case's lunch start (s; 0 without a lunch), as `Task.lunch_start`."""
    n = np.asarray(p["lunch_after"])
    m = np.asarray(p["rest_every"])
    rests = np.where(m > 0, (np.maximum(n, 1) - 1) // np.maximum(m, 1), 0)
    return n * (p["t_push"] + p["t_pull"]) + rests * p["rest_duration"]


def max_phases(p: dict) -> int:
    """An upper bound on the number of phases of every case (for the ODE engine)."""
    ok = (p["t_push"] > 0) & (p["t_pull"] > 0) & (p["duration"] > 0)
    period = np.where(ok, p["t_push"] + p["t_pull"], 10.0)
    d = np.where(ok & np.isfinite(p["duration"]), p["duration"], 2220.0)
    every = np.maximum(p["rest_every"], 1)
    lunch = np.asarray(p.get("lunch_after", 0)) > 0
    n = (
        2 * np.ceil(d / period)
        + np.where(p["rest_every"] > 0, np.ceil(d / (every * period)), 0)
        + 2
        + np.where(lunch, 4, 0)  # the lunch, and the afternoon's partial cycle and block
    )
    # A case that needs more than a simulation allocates is flagged by the engine
    # (FLAG_PHASES, invalid) instead of making every case allocate its phases.
    return int(min(np.max(n), MAX_PHASES))


class Reasons(tuple):
    """The cases' reasons, a `tuple` of strings that is one pytree leaf: as a plain tuple, a
    result Module holding a million of them would walk a million leaves when it is built
    (1.2 s of a 10⁶-case sweep)."""

    __slots__ = ()


def case_reasons(flags, matrix, keys, rmin, rmax, model_keys, rom, lunch_start=None) -> Reasons:
    """The reason of every flagged case (the columns of `matrix`, one row per parameter in
    `keys`); `""` where the case is valid. `lunch_start`: each case's lunch start (s)."""
    reasons = [""] * len(flags)
    for i in np.flatnonzero(flags):
        case = {k: float(matrix[r, i]) for r, k in enumerate(keys)}
        if lunch_start is not None:
            case["lunch_start"] = float(lunch_start[i])
        reasons[i] = reason(int(flags[i]), case, rmin[i], rmax[i], model_keys, rom)
    return Reasons(reasons)


def ode_budget(p: dict, model: str) -> tuple[int, int]:
    """`(n_phases, max_steps)` for the ODE engine over every case of `p` (arrays of
    `t_push`, `t_pull`, `duration` in s, `rest_every`)."""
    n_phases = max_phases(p)
    stiff = float(get_model(model).preset().steps_per_second)
    d = np.asarray(p["duration"], dtype=float)
    d = d[np.isfinite(d) & (d > 0)]  # bad durations are flagged per case, not budgeted
    longest = float(np.max(d)) if d.size else 0.0
    return n_phases, 32 * n_phases + 1024 + math.ceil(stiff * longest)


def default_chunk(method: str, model: str) -> int:
    """The default cases per compiled batch (measured in experiments/benchmarks/)."""
    if method == "periodic":
        return 512 if model == "ma-recovery" else 2048
    return {"piecewise": 256}.get(method, 16)

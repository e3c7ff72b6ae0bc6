"""`design_rest`: the least rest that keeps a shift below the fatigue risk, and its check."""

import dataclasses
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._body._anthropometry import Operator
from .._body._kinematics import check_path_reachable
from .._body._range_of_motion import RangeOfMotion, warn_outside_range
from .._body._range_of_motion import resolve as resolve_range_of_motion
from .._body._strength import AbstractStrength, ChaffinStrength
from .._fatigue._ma import AbstractFatigueModel, Ma2009
from .._fatigue._three_compartment import ThreeCompartment
from .._solve import (
    MAX_ROOTS,
    initial_constant_mvc,
    piecewise_applies,
    raise_flags,
    recovery_cycle,
    recovery_outcome,
    recovery_outcome_with_lunch,
    simulate,
)
from .._task._assignment import Assignment, assignment_options
from .._task._groups import GROUPS, JOINTS
from .._task._trajectory import Task
from .._validation import check_int, refuse_traced, warn_if_float32
from . import _compartment as rdc
from ._search import least_total, no_rest_helps, rest_too_short

_STEPS = 40  # bracketing steps per candidate (Newton where it lands inside, else halving)


class RestDesign(eqx.Module):
    """A work/rest schedule found by [`jaxfatigue.design_rest`][] (plain Python values).

    - `rest_s`: each rest, s (rounded up to the search's `resolution`); `0` if no rest is
      needed. `rest_bound_s`: the least safe rest before rounding (the search's bound).
    - `every_cycles`: work cycles between rests; `every_s`: the same as work time, s.
    - `total_rest_s`: rest within the shift, s; `rest_fraction`: its share of the shift;
      `rest_min_per_hour`: minutes of rest per hour of shift; `rest_s_per_cycle`.
    - `margin`: the margin asked for (capacity ≥ (1 + margin) × load while working);
      `margin_min`: the least `Γcem/Γ_joint − 1` over the working samples of the shift with
      this schedule (from `simulate` when verified, else from the fast path).
    - `verified`: `simulate` (the ODE engine) confirms that no group reaches its risk (and
      the margin holds); `None` if not run.
    - `less_rest_at_risk`: whether `less_rest_s` (10 % below the recommended `rest_s`) or,
      with the rest fixed, one more cycle between rests reaches the risk in `simulate`
      (shortening what the schedule says is unsafe); `None` where that is outside the
      family or not run. (Where rounding up to `resolution` added more than 10 %, 10 % less
      than the recommendation can still be safe, and this says so.)
    - `limiting`: the group whose margin is least (`"elbow push"`, …).
    - `note`: what the numbers mean in words.
    - `task`: the task with the schedule (`rest_every`, `rest_duration`) applied.
    """

    rest_s: float
    rest_bound_s: float
    every_cycles: int
    every_s: float
    total_rest_s: float
    rest_fraction: float
    rest_min_per_hour: float
    rest_s_per_cycle: float
    margin: float
    margin_min: float
    verified: bool | None
    less_rest_at_risk: bool | None
    less_rest_s: float | None
    limiting: str
    note: str
    task: Task

    def to_dict(self) -> dict:
        """The JSON object (units in the keys); `simulate --rest "<rest_s>s every
        <every_cycles> cycles"` replays the schedule."""
        return {
            "rest_s": self.rest_s,
            "rest_bound_s": self.rest_bound_s,
            "every_cycles": self.every_cycles,
            "every_s": self.every_s,
            "rest_fraction": self.rest_fraction,
            "rest_min_per_hour": self.rest_min_per_hour,
            "rest_s_per_cycle": self.rest_s_per_cycle,
            "total_rest_s": self.total_rest_s,
            "margin": self.margin,
            "margin_min": self.margin_min,
            "verified": self.verified,
            "less_rest_at_risk": self.less_rest_at_risk,
            "less_rest_s": self.less_rest_s,
            "limiting": self.limiting,
            "rest": f"{self.rest_s:g}s every {self.every_cycles} cycles"
            if self.rest_s > 0
            else "none",
            "note": self.note,
        }


@eqx.filter_jit
def _cycle(task, operator, model, strength, *, mode, mvc):
    cyc, push, pull = recovery_cycle(task, operator, model, strength, mode=mode, mvc=mvc)
    return cyc, push.flags | pull.flags


_MAX_CANDIDATES = 4096


def _padded(fn, *arrays, size=_MAX_CANDIDATES):
    """`fn` on the arrays padded (with their last value) to `size`, so that searches of
    different sizes share one compiled program; outputs cut back."""
    n = len(arrays[0])
    padded = [np.concatenate([a, np.full(size - n, a[-1])]) for a in arrays]
    return [np.asarray(o)[:n] for o in fn(*padded)]


def _evaluate(cyc, duration, every, rest, factor, mode, refine=True, lunch=None):
    """Whether the schedule is safe (no risk within the shift at `factor` × load) and the
    least margin over groups (minus the requested one: the function Newton steps follow).
    `lunch`: `(lunch_after, lunch_duration)` of the task, or `None`."""
    kw = {"load_factor": factor, "refine": refine, "mode": mode}
    if lunch is None:
        out = recovery_outcome(cyc, duration, every, rest, **kw)
    else:
        out = recovery_outcome_with_lunch(cyc, duration, every, rest, *lunch, **kw)
    safe = jnp.all(jnp.isinf(out.risk_time))
    return safe, jnp.min(out.margin) - (factor - 1.0), out


@eqx.filter_jit
def _least_rest(cyc, duration, every, r_hi, factor, mode, lunch=None):
    """Per candidate `every` (`(C,)`): the least rest in `[0, r_hi]` that is safe (bracket
    kept on the exact criterion, Newton steps on the smooth margin), and whether `r_hi`
    itself is safe."""

    def one(c):
        # The bracket is kept on the first sample at risk (no secant refinement: cheaper to
        # compile); the rounded result is checked again exactly, and by `simulate`.
        def f(r):
            return _evaluate(cyc, duration, c, r, factor, mode, False, lunch)[1]

        safe_hi = _evaluate(cyc, duration, c, r_hi, factor, mode, False, lunch)[0]
        safe_0 = _evaluate(cyc, duration, c, 0.0, factor, mode, False, lunch)[0]

        def step(_, state):
            lo, hi, x = state
            fx, dfx = jax.jvp(f, (x,), (jnp.ones_like(x),))
            newton = x - fx / jnp.where(dfx != 0, dfx, 1.0)
            ok = (dfx > 0) & (newton > lo) & (newton < hi) & jnp.isfinite(newton)
            # Newton where it stays well inside the bracket, else halve it.
            width = hi - lo
            inside = (newton > lo + 0.01 * width) & (newton < hi - 0.01 * width)
            x_new = jnp.where(ok & inside, newton, 0.5 * (lo + hi))
            safe = _evaluate(cyc, duration, c, x_new, factor, mode, False, lunch)[0]
            return jnp.where(safe, lo, x_new), jnp.where(safe, x_new, hi), x_new

        _, hi, _ = jax.lax.fori_loop(0, _STEPS, step, (0.0, r_hi, 0.5 * r_hi))
        return jnp.where(safe_0, 0.0, hi), safe_hi

    return jax.vmap(one)(every)


@eqx.filter_jit
def _safe_many(cyc, duration, every, rest, factor, mode, lunch=None):
    def one(c, r):
        safe, margin, out = _evaluate(cyc, duration, c, r, factor, mode, lunch=lunch)
        return safe, margin + (factor - 1.0), out.rest_time, out.margin

    return jax.vmap(one)(every, rest)


def _check_options(model, margin, resolution, every_cycles, every_s, rest_s, max_every_cycles):
    if isinstance(model, Ma2009):
        raise ValueError(
            "rest cannot help Ma2009: the model has no recovery (a rest only pauses its "
            "decay, the capacity never comes back); use a model with recovery "
            "(model='ma-recovery', MaRecovery)"
        )
    if not isinstance(model, AbstractFatigueModel):
        raise TypeError(f"model must be a fatigue model, got {type(model).__name__}")
    if isinstance(model, ThreeCompartment):
        if not piecewise_applies(model):
            raise ValueError(
                "design_rest needs the three-compartment model's exact piecewise-linear "
                f"engine: LD == LR and r_rule='rest' (got LD={float(model.LD):g}, "
                f"LR={float(model.LR):g}, r_rule={model.r_rule!r})"
            )
    elif not model.exact_periodic:
        raise ValueError(
            f"design_rest needs a model with recovery and a fast path (MaRecovery, or "
            f"ThreeCompartment with LD == LR), got {type(model).__name__}"
        )
    for name, value in (("margin", margin), ("resolution", resolution)):
        if not (isinstance(value, (int, float)) and math.isfinite(value)):
            raise ValueError(f"{name} must be a finite number, got {value!r}")
    if margin < 0:
        raise ValueError(f"margin must be >= 0 (capacity >= (1 + margin) x load), got {margin!r}")
    if resolution <= 0:
        raise ValueError(f"resolution must be > 0 s, got {resolution!r}")
    if every_cycles is not None and every_s is not None:
        raise ValueError("give every_cycles or every_s, not both")
    for name, value in (("every_cycles", every_cycles), ("max_every_cycles", max_every_cycles)):
        if value is not None:
            check_int(name, value, unit="cycles")
    if max_every_cycles is not None and max_every_cycles > _MAX_CANDIDATES:
        raise ValueError(
            f"max_every_cycles must be <= {_MAX_CANDIDATES}, got {max_every_cycles!r}"
        )
    for name, value in (("every_s", every_s), ("rest_s", rest_s)):
        if value is not None and not (
            isinstance(value, (int, float)) and math.isfinite(value) and value > 0
        ):
            raise ValueError(f"{name} must be a finite number > 0 s, got {value!r}")


def design_rest(
    task: Task,
    operator: Operator,
    model: AbstractFatigueModel,
    *,
    strength: AbstractStrength | None = None,
    assignment: Assignment | None = None,
    every_cycles: int | None = None,
    every_s: float | None = None,
    rest_s: float | None = None,
    margin: float = 0.0,
    max_every_cycles: int | None = None,
    resolution: float = 1.0,
    verify: bool = True,
    range_of_motion: RangeOfMotion | bool | None = None,
) -> RestDesign:
    """The least rest that keeps every working muscle group from reaching its risk
    (`Γcem ≤ (1 + margin) Γ_joint`) before the end of the shift.

    The schedule family is a rest of `rest_s` seconds after every `every_cycles` work cycles
    (as [`jaxfatigue.Task`][]'s `rest_every`/`rest_duration`, within the shift's
    `task.duration`, which includes the rests):

    - `every_cycles` (or `every_s`, work time between rests, rounded down to whole cycles)
      given: the least `rest_s`;
    - `rest_s` given: the most cycles between rests (the fewest rests);
    - neither: the pair with the least total rest in the shift, over `every_cycles` from 1
      to `max_every_cycles` (default: the cycles in the shift, at most 4096).

    For [`jaxfatigue.MaRecovery`][] the search runs on the exact periodic path (one cycle's
    integrals, then closed forms per schedule, all candidates at once): a bracket on the
    exact criterion (no risk in the shift) with Newton steps on the smooth least margin.
    For the three-compartment models it runs on their exact piecewise-linear engine: until
    a group's risk the model is linear (regime D), so any schedule's shift is one
    associative scan of the phases' affine maps, and a schedule is safe when no working
    Gauss–Lobatto node of the shift has `(1 + margin) TL > 1 − MF`; the least rest is
    bisected (32 schedules per compiled call), and with neither part of the schedule given
    the candidates between rests are 1–30 cycles and 5–240 minutes of work (what a
    supervisor schedules; `max_every_cycles` caps them). A task with a lunch break (Ma's
    recovery model) keeps it after its `lunch_after` cycles of work (later on the clock when
    rests come before it): each schedule's shift is then the morning, the lunch's recovery
    and the afternoon, which starts the schedule afresh. The rest found is rounded up to
    `resolution` s (a rest a supervisor can time). With `verify`, `simulate` replays the
    schedule (the ODE engine for MaRecovery; the 3CC's engine, which also locates regime
    switches between the nodes): no risk must be reached; with 10 % less rest (or one more
    cycle between rests) it should be.

    **Arguments:**

    - `task`, `operator`: the task (its own rest schedule is replaced) and operator.
    - `model`: a model with recovery: [`jaxfatigue.MaRecovery`][], or a
      [`jaxfatigue.ThreeCompartment`][] with `LD == LR` and `r_rule="rest"` (`3cc`,
      `3cc-r`: every preset). Ma2009 has no recovery: rest cannot help it.
    - `strength`: default [`jaxfatigue.ChaffinStrength`][] of the operator's sex.
    - `assignment`: the [`jaxfatigue.Assignment`][] (group assignment and MVC; default
      `Assignment()`: by phase, MVC at the current posture).
    - `every_cycles`, `every_s`, `rest_s`: the fixed part of the schedule (see above).
    - `margin`: safety margin ≥ 0: capacity ≥ (1 + margin) × load (default 0).
    - `max_every_cycles`: the largest number of cycles between rests considered.
    - `resolution`: the rest's rounding step, s (default 1).
    - `verify`: replay with `simulate` (default `True`; slower for long shifts).
    - `range_of_motion`: as in [`jaxfatigue.simulate`][] (default: warn outside the AAOS
      ranges).

    **Returns:** a [`jaxfatigue.RestDesign`][].

    **Raises:** `ValueError` for Ma2009 (no recovery), a 3CC with `LD ≠ LR` or the
    `"recovering"` rule (no exact engine: use `simulate` with `method="ode"`) or with a
    lunch break (its engine has one rest length), bad
    options, an unreachable or otherwise invalid task, or an infeasible request: a load that
    a rested operator cannot hold through the cycles between rests (lower the force or
    change the layout, or rest more often), or a fixed rest too short for even one cycle
    between rests. `TypeError` for traced inputs (under `jit`, `vmap` or `grad`): the
    search needs concrete numbers and returns a schedule of Python numbers.

    **References:** L. Ma et al., Virtual and Physical Prototyping 5(3):123-137, 2010,
    doi:10.1080/17452759.2010.504056 (the recovery model); T. Xia, L. A. Frey-Law,
    J. Biomech. 41(14):3046-3052, 2008, doi:10.1016/j.jbiomech.2008.07.013 (3CC)
    """
    mode, mvc = assignment_options(assignment)
    warn_if_float32()
    refuse_traced(
        "design_rest",
        "it searches schedules with concrete numbers and returns a RestDesign of Python "
        "numbers (to batch designs, loop over them)",
        task, operator, model, strength,
    )  # fmt: skip
    _check_options(model, margin, resolution, every_cycles, every_s, rest_s, max_every_cycles)
    if not isinstance(task, Task):
        raise TypeError(f"task must be a Task, got {type(task).__name__}")
    lunch = (task.lunch_after, task.lunch_duration) if task.lunch_after else None
    strength = ChaffinStrength(operator.sex) if strength is None else strength
    base = dataclasses.replace(task, rest_every=0, rest_duration=0.0)
    # The fast path's input checks, eagerly, before the search.
    check_path_reachable(base.p0, base.pf, operator.arm)
    warn_outside_range(base, operator, resolve_range_of_motion(range_of_motion))
    period, duration = float(task.period), float(task.duration)
    cycles_in_shift = max(1, math.floor(duration / period))
    if every_s is not None:
        every_cycles = math.floor(every_s / period + 1e-9)
        if every_cycles < 1:
            raise ValueError(f"every_s={every_s!r} s is shorter than one cycle ({period:g} s)")
    if isinstance(model, ThreeCompartment):
        if lunch is not None:
            raise ValueError(
                f"design_rest with a three-compartment model takes no lunch break yet "
                f"(lunch_after={task.lunch_after}): its engine has one rest length; design "
                "with ma-recovery, or the rests of a lunch-free shift"
            )
        return _design_compartment(
            base, operator, model, strength, mode=mode, mvc=mvc, every_cycles=every_cycles,
            rest_s=rest_s, margin=margin, max_every_cycles=max_every_cycles,
            resolution=resolution, verify=verify,
        )  # fmt: skip
    cyc, flags = _cycle(base, operator, model, strength, mode=mode, mvc=mvc)
    raise_flags(int(flags), MAX_ROOTS)
    # Traced, not static: another margin reuses the compiled search.
    factor = jnp.asarray(1.0 + margin)
    dur = jnp.asarray(duration)
    if bool(
        _padded(
            lambda e, r: _safe_many(cyc, dur, e, r, factor, mode, lunch), np.zeros(1), np.zeros(1)
        )[0][0]
    ):
        fast = _fast_outcome(cyc, duration, 0, 0.0, margin, mode, lunch)
        return _result(
            base, operator, model, strength, fast, 0, 0.0, 0.0, margin, "none", True, verify,
            mode=mode, mvc=mvc,
        )  # fmt: skip

    if rest_s is not None and every_cycles is None:
        c_max = max_every_cycles or min(cycles_in_shift, _MAX_CANDIDATES)
        cands = np.arange(1, c_max + 1, dtype=float)
        safe = _padded(
            lambda e, r: _safe_many(cyc, dur, e, r, factor, mode, lunch),
            cands,
            np.full(c_max, float(rest_s)),
        )[0]
        if not safe[0]:
            raise rest_too_short(rest_s, margin)
        c = int(np.argmin(safe)) if not safe.all() else c_max  # first unsafe → c − 1 safe
        every, rest, family = c, float(rest_s), "rest"
        bound = rest
        edge = bool(safe.all())
    else:
        if every_cycles is not None:
            cands = np.array([float(every_cycles)])
        else:
            c_max = max_every_cycles or min(cycles_in_shift, _MAX_CANDIDATES)
            cands = np.arange(1, c_max + 1, dtype=float)
        r_least, safe_hi = _padded(
            lambda e: _least_rest(cyc, dur, e, jnp.asarray(duration), factor, mode, lunch),
            cands,
            size=1 if len(cands) == 1 else _MAX_CANDIDATES,
        )
        if not safe_hi.any():
            raise no_rest_helps(cands, margin)
        rounded = np.where(safe_hi, np.ceil(r_least / resolution - 1e-9) * resolution, np.inf)
        fin = np.isfinite(rounded)
        cands, rounded, r_least = cands[fin], rounded[fin], r_least[fin]

        def check(r):
            return _padded(
                lambda e, rr: _safe_many(cyc, dur, e, rr, factor, mode, lunch), cands, r
            )

        ok, _, total, _ = check(rounded)
        if not ok.all():  # the exact crossing (secant-refined) is a little earlier: one step up
            rounded = np.where(ok, rounded, rounded + resolution)
            ok, _, total, _ = check(rounded)
        total = np.where(ok, total, np.inf)
        best = least_total(total)
        every, rest, family = int(cands[best]), float(rounded[best]) + 0.0, "every"
        bound = float(r_least[best])
        edge = rest == 0.0

    fast = _fast_outcome(cyc, duration, every, rest, margin, mode, lunch)
    return _result(
        base, operator, model, strength, fast, every, rest, bound, margin, family, edge,
        verify, mode=mode, mvc=mvc,
    )  # fmt: skip


def _design_compartment(
    base, operator, model, strength, *, mode, mvc, every_cycles, rest_s, margin,
    max_every_cycles, resolution, verify,
):  # fmt: skip
    """`design_rest` for a three-compartment model (see `_rest._compartment`)."""
    every, rest, bound, family, edge, fast = rdc.search(
        base, operator, model, strength, mode=mode, mvc_c=initial_constant_mvc(base, operator,
        strength, mvc), every_cycles=every_cycles, rest_s=rest_s, margin=margin,
        max_every_cycles=max_every_cycles, resolution=resolution,
    )  # fmt: skip
    return _result(
        base, operator, model, strength, fast, every, rest, bound, margin, family, edge,
        verify, mode=mode, mvc=mvc,
    )  # fmt: skip


def _min_margin(sim) -> tuple[float, np.ndarray]:
    """Least `Γcem/Γ_joint − 1` over the valid working samples with a positive load."""
    mask = np.asarray(sim.valid)[:, None, None] & np.asarray(sim.active)
    load = np.asarray(sim.load)
    mask = mask & (load > 0)
    ratio = np.where(mask, np.asarray(sim.cem) / np.where(mask, load, 1.0) - 1.0, np.inf)
    per_group = ratio.min(axis=0)
    return float(per_group.min()), per_group


def _with_rest(task, every, rest):
    if rest <= 0:
        return task
    return dataclasses.replace(task, rest_every=int(every), rest_duration=float(rest))


def _fast_outcome(cyc, duration, every, rest, margin, mode, lunch=None):
    """The fast path's least margin, per group `(2, 2)`, and the rest in the shift (s)."""
    _, margin_fast, total, per_group = _padded(
        lambda e, r: _safe_many(
            cyc, jnp.asarray(duration), e, r, jnp.asarray(1.0 + margin), mode, lunch
        ),
        np.array([float(every)]),
        np.array([rest]),
    )
    return float(margin_fast[0]), np.asarray(per_group[0]), float(total[0])


def _result(
    base, operator, model, strength, fast, every, rest, bound, margin, family, edge, verify,
    *, mode, mvc,
):  # fmt: skip
    """The [`RestDesign`][] of a schedule found, `fast` the fast path's `(least margin,
    margin per group (2, 2), rest in the shift)`; with `verify`, replayed by `simulate`."""
    duration = float(base.duration)
    margin_min, per_group, total_rest = fast
    task = _with_rest(base, every, rest)
    verified = less = less_rest = None
    if verify:
        sim = simulate(
            task, operator, model, strength=strength, assignment=Assignment(mode, mvc),
            range_of_motion=False,
        )  # fmt: skip
        margin_min, per_group = _min_margin(sim)
        verified = bool(
            np.all(np.isinf(np.asarray(sim.summary.risk_time))) and margin_min >= margin - 1e-6
        )
        if not edge:
            if family == "rest":
                worse = _with_rest(base, every + 1, rest)
            else:  # 10 % below the rest recommended (what a supervisor would shorten)
                less_rest = 0.9 * rest
                worse = _with_rest(base, every, less_rest)
            sim2 = simulate(
                worse, operator, model, strength=strength, assignment=Assignment(mode, mvc),
                range_of_motion=False,
            )  # fmt: skip
            m2, _ = _min_margin(sim2)
            less = bool(np.any(np.isfinite(np.asarray(sim2.summary.risk_time))) or m2 < margin)
    j, g = np.unravel_index(int(np.argmin(per_group)), (2, 2))
    limiting = f"{JOINTS[j]} {GROUPS[g]}"
    period = float(base.period)
    if rest == 0:
        note = "no rest needed: no group reaches its risk within the shift"
    elif edge and family == "rest":
        note = (
            f"a rest of {rest:g} s is enough even after {every} cycles, the most considered "
            "(max_every_cycles or the shift's length): the family's edge"
        )
    else:
        note = (
            f"rest {rest:g} s after every {every} cycles ({every * period / 60:.4g} min of "
            f"work), {60 * total_rest / duration:.3g} min of rest per hour of shift"
        )
    return RestDesign(
        rest_s=rest,
        rest_bound_s=float(bound),
        every_cycles=int(every) if rest > 0 else 0,
        every_s=float(every * period) if rest > 0 else 0.0,
        total_rest_s=total_rest,
        rest_fraction=total_rest / duration,
        rest_min_per_hour=60.0 * total_rest / duration,
        rest_s_per_cycle=rest / every if rest > 0 else 0.0,
        margin=float(margin),
        margin_min=margin_min,
        verified=verified,
        less_rest_at_risk=less,
        less_rest_s=less_rest,
        limiting=limiting,
        note=note,
        task=task,
    )

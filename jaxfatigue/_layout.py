"""`optimize_layout`: the hand start position and push amplitude that delay fatigue most."""

import math
from collections.abc import Mapping

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax

from ._batch._engine import STRENGTH_KEYS
from ._body._anthropometry import Operator, winter_operator
from ._body._kinematics import inverse_kinematics, path_reachable, reach_bounds
from ._body._range_of_motion import RangeOfMotion
from ._body._range_of_motion import resolve as resolve_range_of_motion
from ._body._strength import ChaffinStrength, ScaledStrength
from ._fatigue._ma import AbstractFatigueModel, Ma2009
from ._population._quantile import smooth_quantile
from ._solve import RESULTS, periodic_summary_unchecked
from ._task._assignment import Assignment, assignment_options
from ._task._trajectory import Task
from ._validation import check_int

LAYOUT_PARAMS = ("p0_x", "p0_z", "amplitude")
DEFAULT_BOUNDS = {"p0_x": (0.1, 0.6), "p0_z": (-0.4, 0.4), "amplitude": (0.1, 0.3)}


class LayoutResult(eqx.Module):
    """The outcome of [`jaxfatigue.optimize_layout`][]. With a `population`, the risk times
    and cycles are the `quantile` over its sampled operators (risk times: the plain sample
    quantile of each operator's earliest risk time, 0 for one who cannot do the task;
    cycles: the smooth quantile that was maximised).

    - `task`: the optimised [`jaxfatigue.Task`][]; `params`: the optimised values (m).
    - `risk_time`, `initial_risk_time`: earliest risk time (s) of the optimised and the
      starting layout within the shift (`inf`: not reached).
    - `risk_cycles`, `initial_risk_cycles`: the objective, the (real) number of cycles until
      the first group reaches risk, ignoring the shift's end.
    - `history`: the objective at every step; `num_steps`.
    """

    task: Task
    params: dict
    risk_time: float
    initial_risk_time: float
    risk_cycles: float
    initial_risk_cycles: float
    history: np.ndarray
    num_steps: int


def _path_inside(task: Task, operator: Operator, rom: RangeOfMotion, samples: int = 33):
    """Whether every posture on the straight hand path lies inside `rom`."""
    lam = jnp.linspace(0.0, 1.0, samples)
    q = jax.vmap(
        lambda u: inverse_kinematics(task.p0 + u * (task.pf - task.p0), operator.arm, check=False)
    )(lam)
    return jnp.all(rom.contains(q))


def _layout_task(task: Task, x: dict, direction):
    p0 = jnp.stack([x["p0_x"], x["p0_z"]])
    return eqx.tree_at(lambda t: (t.p0, t.pf), task, (p0, p0 + x["amplitude"] * direction))


def optimize_layout(
    task: Task | None = None,
    operator: Operator | None = None,
    model: Ma2009 | None = None,
    *,
    params: tuple[str, ...] = LAYOUT_PARAMS,
    bounds: Mapping[str, tuple[float, float]] | None = None,
    assignment: Assignment | None = None,
    steps: int = 300,
    learning_rate: float = 0.02,
    reach_margin: float = 0.01,
    range_of_motion: RangeOfMotion | bool | None = None,
    population=None,
    quantile: float = 0.1,
    n: int = 256,
    key=0,
) -> LayoutResult:
    """Find the hand start position `p0 = [x, z]` and push amplitude `|pf − p0|` (along the
    task's push direction) that maximise the time until the first muscle group reaches risk,
    within box bounds and the arm's reach, by projected Adam (optax) on gradients through
    the exact periodic fast path ([`jaxfatigue.periodic_summary`][]).

    The objective is the number of cycles until the first group's Γcem meets its load,
    `min over groups of (log Γcem(0) − max φ)/(k ∫ g)` (smooth in the layout, unlike the
    risk time itself, which moves in whole cycles), maximised as its logarithm.

    **Arguments:**

    - `task`, `operator`, `model`: the starting layout, operator and Ma2009 model
      (defaults: the paper's task, operator and rates).
    - `params`: which of `"p0_x"`, `"p0_z"`, `"amplitude"` to optimise (the others stay).
    - `bounds`: `{name: (low, high)}` in m (defaults `p0_x` 0.1–0.6, `p0_z` −0.4–0.4,
      `amplitude` 0.1–0.3).
    - `assignment`: the [`jaxfatigue.Assignment`][] (group assignment and MVC; default
      `Assignment()`: by phase, MVC at the current posture).
    - `steps`, `learning_rate`: Adam steps and initial rate (in units of each bound's
      width), with a cosine decay to 1 % of it.
    - `reach_margin`: keep `p0`, `pf` and the path this far (m) inside the reach.
    - `range_of_motion`: keep every posture of the path inside the joints'
      [`jaxfatigue.RangeOfMotion`][] (default `None`: the AAOS ranges; `False`: reach only),
      so that the layout found is one a person can adopt.
    - `population`: design for a workforce instead of one operator: a
      [`jaxfatigue.Population`][] or [`jaxfatigue.PopulationMix`][] (stature, mass,
      `k_shoulder`, `k_elbow`, strength multipliers). `n` operators are sampled once with
      `key` (common random numbers: the same people at every step), and the objective is
      the smooth (Harrell–Davis) `quantile` of their log risk cycles, e.g. `quantile=0.1`
      designs for 90 % of the workforce. An operator who cannot reach the layout or would
      leave the range of motion ranks below everyone who can (half the lowest cycles); a
      step that leaves more than half of `quantile` of them unable is refused, and the best
      layout visited is returned. Gradients by forward mode (`jax.jacfwd`,
      a few layout parameters). A parameter the population does not vary keeps
      `simulate`'s default (1.88 m, 90 kg, strength 1) or `model`'s k; `operator` is
      unused.

    **Returns:** a [`jaxfatigue.LayoutResult`][].

    **Raises:** `ValueError` for an unknown parameter, empty bounds, or a start layout that
    is out of the bounds or the reach; `TypeError` for a model without the exact periodic
    path (the three-compartment models).

    **References:** D. P. Kingma, J. Ba, *Adam: a method for stochastic optimization*, ICLR
    2015, arXiv:1412.6980; F. E. Harrell, C. E. Davis, Biometrika 69(3):635-640, 1982,
    doi:10.1093/biomet/69.3.635 (the smooth quantile).
    """
    mode, mvc = assignment_options(assignment)
    task = Task() if task is None else task
    operator = winter_operator() if operator is None else operator
    model = Ma2009() if model is None else model
    if not (isinstance(model, AbstractFatigueModel) and type(model).exact_periodic):
        raise TypeError(
            "optimize_layout differentiates the exact periodic path, which needs Ma2009 or "
            f"MaRecovery, got {type(model).__name__}; for another model, compare layouts "
            "with jaxfatigue.sweep(model=...)"
        )
    strength = ChaffinStrength(operator.sex)
    for p in params:
        if p not in LAYOUT_PARAMS:
            raise ValueError(f"params: unknown {p!r}; choose from {', '.join(LAYOUT_PARAMS)}")
    if not params or isinstance(params, str):
        raise ValueError(f"params must be a non-empty tuple of names, got {params!r}")
    for name, value, low_ok, need in (
        ("learning_rate", learning_rate, False, "> 0"),
        ("reach_margin", reach_margin, True, ">= 0 m"),
    ):
        number = isinstance(value, int | float) and not isinstance(value, bool)
        if not (number and math.isfinite(value) and (value > 0 or (low_ok and value == 0))):
            raise ValueError(f"{name} must be a finite number {need}, got {value!r}")
    steps = check_int("steps", steps)
    rom = resolve_range_of_motion(range_of_motion)
    box = {**DEFAULT_BOUNDS, **(bounds or {})}
    for name in box:
        if name not in LAYOUT_PARAMS:
            raise ValueError(f"bounds: unknown {name!r}; choose from {', '.join(LAYOUT_PARAMS)}")
    for name, (lo, hi) in box.items():
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise ValueError(f"bounds[{name!r}] must be finite, got ({lo}, {hi})")
        if not lo < hi:
            raise ValueError(f"bounds[{name!r}] must have low < high, got ({lo}, {hi})")
    delta = task.pf - task.p0
    amp0 = jnp.linalg.norm(delta)
    direction = delta / amp0
    x0 = {"p0_x": task.p0[0], "p0_z": task.p0[1], "amplitude": amp0}
    lo = {k: jnp.asarray(box[k][0], float) for k in params}
    width = {k: jnp.asarray(box[k][1] - box[k][0], float) for k in params}
    for k in params:
        # a start on a bound may round outside it (|pf − p0| = 0.099999994 in float32)
        lo_k, hi_k = box[k]
        tol = 64 * float(jnp.finfo(jnp.result_type(x0[k])).eps) * max(abs(lo_k), abs(hi_k), 1)
        if not lo_k - tol <= float(x0[k]) <= hi_k + tol:
            raise ValueError(
                f"the start layout's {k} = {float(x0[k])!r} m is outside bounds {box[k]}"
            )
        x0[k] = jnp.clip(x0[k], lo_k, hi_k)
    rmax = reach_bounds(operator.arm)[1]

    def full(z):
        return {**x0, **{k: lo[k] + width[k] * z[k] for k in params}}

    def feasible(z):
        t = _layout_task(task, full(z), direction)
        ok0, okf, ok_path = path_reachable(t.p0, t.pf, operator.arm)
        inner = Task(p0=t.p0 * (1 - reach_margin / rmax), pf=t.pf * (1 - reach_margin / rmax))
        in_box = jnp.all(jnp.stack([(z[k] >= 0) & (z[k] <= 1) for k in params]))
        ok_margin = jnp.all(jnp.stack(path_reachable(inner.p0, inner.pf, operator.arm)))
        ok_rom = True if rom is None else _path_inside(t, operator, rom)
        return ok0 & okf & ok_path & ok_margin & in_box & ok_rom

    def objective(z):
        s = periodic_summary_unchecked(
            _layout_task(task, full(z), direction), operator, model, strength, mode=mode, mvc=mvc
        )
        return -jnp.log(jnp.min(s.risk_cycles)), s

    if population is not None:
        crowd = _Crowd.sample(population, model, n, key, quantile, mode, mvc, rom)

        def objective(z):  # the workforce's objective replaces the operator's
            return crowd.objective(_layout_task(task, full(z), direction))

        def feasible(z):
            in_box = jnp.all(jnp.stack([(z[k] >= 0) & (z[k] <= 1) for k in params]))
            return in_box & crowd.feasible(_layout_task(task, full(z), direction))

    opt = optax.adam(optax.cosine_decay_schedule(learning_rate, max(int(steps), 1), alpha=0.01))
    raw_objective, objective = objective, jax.jit(objective)
    feasible = jax.jit(feasible)
    z = {k: (x0[k] - lo[k]) / width[k] for k in params}
    if not bool(feasible(z)):
        raise ValueError(
            "the start layout is not inside the arm's reach (with reach_margin) or needs a "
            "posture outside the joints' range of motion"
        )

    if population is None:
        value_and_grad = jax.value_and_grad(raw_objective, has_aux=True)
    else:  # forward mode: a few layout parameters, many operators

        def value_and_grad(z):
            def both(z):
                loss, aux = raw_objective(z)
                return loss, (loss, aux)

            g, (loss, aux) = jax.jacfwd(both, has_aux=True)(z)
            return (loss, aux), g

    @jax.jit
    def step(z, state, scale):
        (loss, _), g = value_and_grad(z)
        updates, new_state = opt.update(g, state)
        z_new = {k: jnp.clip(z[k] + scale * updates[k], 0.0, 1.0) for k in params}
        ok = feasible(z_new)
        z_out = jax.tree_util.tree_map(lambda a, b: jnp.where(ok, a, b), z_new, z)
        return z_out, new_state, jnp.where(ok, scale, scale / 2), loss

    state = opt.init(z)
    scale = jnp.asarray(1.0)
    history = []
    best_z, best_value = z, -np.inf
    for _ in range(int(steps)):
        z_in = z
        z, state, scale, loss = step(z, state, scale)
        history.append(float(-loss))
        if history[-1] > best_value:  # `loss` is the objective at the step's start
            best_z, best_value = z_in, history[-1]
    if population is not None:
        # A sampled workforce's objective moves in jumps as operators cross the reach or
        # range-of-motion limits: keep the best layout visited, not the last.
        _, last = objective(z)
        if float(jnp.log(last["cycles"])) < best_value:
            z = best_z
    best = _layout_task(task, full(z), direction)
    _, s_best = objective(z)
    _, s0 = objective({k: (x0[k] - lo[k]) / width[k] for k in params})
    values = {k: float(v) for k, v in full(z).items()}
    if population is not None:
        return LayoutResult(
            task=best,
            params=values,
            risk_time=crowd.risk_time_quantile(s_best),
            initial_risk_time=crowd.risk_time_quantile(s0),
            risk_cycles=float(s_best["cycles"]),
            initial_risk_cycles=float(s0["cycles"]),
            history=np.exp(np.asarray(history)),
            num_steps=int(steps),
        )
    return LayoutResult(
        task=best,
        params=values,
        risk_time=float(jnp.min(s_best.risk_time)),
        initial_risk_time=float(jnp.min(s0.risk_time)),
        risk_cycles=float(jnp.min(s_best.risk_cycles)),
        initial_risk_cycles=float(jnp.min(s0.risk_cycles)),
        history=np.exp(np.asarray(history)),
        num_steps=int(steps),
    )


class _Crowd(eqx.Module):
    """A fixed sample of operators (common random numbers) and the workforce objective."""

    cols: dict  # parameter -> (n,) array
    sexes: tuple[str, ...] = eqx.field(static=True)
    slices: tuple[tuple[int, int], ...] = eqx.field(static=True)
    quantile: float = eqx.field(static=True)
    mode: str = eqx.field(static=True)
    mvc: str = eqx.field(static=True)
    rom: RangeOfMotion | None = eqx.field(static=True)

    @classmethod
    def sample(cls, population, model, n, key, quantile, mode, mvc, rom):
        from ._population._population import as_mix, sample_operators

        if not isinstance(model, Ma2009):
            raise TypeError("optimize_layout(population=...) needs a Ma2009 model")
        number = isinstance(quantile, int | float) and not isinstance(quantile, bool)
        if not (number and 0 < quantile < 1):
            raise ValueError(f"quantile must be in (0, 1), got {quantile!r}")
        n = check_int("n", n, minimum=2)
        mix = as_mix(population)
        allowed = ("stature", "mass", "k_shoulder", "k_elbow", *STRENGTH_KEYS)
        fill = {"k_shoulder": float(model.k_shoulder), "k_elbow": float(model.k_elbow)}
        samples, strata, _, _ = sample_operators(mix, n, key, allowed, fill)
        slices, start = [], 0
        for i in range(len(mix.members)):
            m = int(np.sum(strata == i))
            slices.append((start, start + m))
            start += m
        cols = {k: jnp.asarray(v, dtype=float) for k, v in samples.items()}
        return cls(
            cols, tuple(p.sex for p in mix.members), tuple(slices), float(quantile), mode, mvc, rom
        )

    def _each(self, task):
        """Per operator: log risk cycles (−40: at risk at once, for one who cannot do the
        task), whether the operator can, and the summary's risk times `(n, 2, 2)`."""
        outs = []
        for sex, (a, b) in zip(self.sexes, self.slices, strict=True):
            cols = {k: v[a:b] for k, v in self.cols.items()}

            def one(c, sex=sex):
                op = winter_operator(c["stature"], c["mass"], sex=sex)
                st = ScaledStrength(
                    ChaffinStrength(sex), jnp.stack([c["strength_shoulder"], c["strength_elbow"]])
                )
                s = periodic_summary_unchecked(
                    task,
                    op,
                    Ma2009(c["k_shoulder"], c["k_elbow"]),
                    st,
                    mode=self.mode,
                    mvc=self.mvc,
                )
                ok = jnp.all(jnp.stack(path_reachable(task.p0, task.pf, op.arm)))
                ok = ok & (s.result == RESULTS.successful)
                if self.rom is not None:
                    ok = ok & _path_inside(task, op, self.rom)
                cycles = jnp.min(s.risk_cycles)
                value = jnp.log(jnp.where(ok, cycles, 1.0))
                return value, ok, jnp.where(ok, s.risk_time, 0.0)

            outs.append(jax.vmap(one)(cols))
        value, ok, risk = (jnp.concatenate(parts) for parts in zip(*outs, strict=True))
        # One who cannot do the task ranks below everyone who can: half the lowest feasible
        # cycles (a far outlier would dominate the Harrell–Davis weights around the rank).
        lowest = jax.lax.stop_gradient(jnp.min(jnp.where(ok, value, jnp.inf)))
        return jnp.where(ok, value, lowest - jnp.log(2.0)), ok, risk

    def objective(self, task):
        value, ok, risk = self._each(task)
        q = smooth_quantile(value, self.quantile)
        return -q, {"cycles": jnp.exp(q), "ok": ok, "risk_time": risk}

    def feasible(self, task):
        # At most half the quantile unable: the quantile's rank stays among those who can.
        _, ok, _ = self._each(task)
        return jnp.mean(ok) >= 1.0 - 0.5 * self.quantile

    def risk_time_quantile(self, aux) -> float:
        earliest = np.asarray(aux["risk_time"]).reshape(len(aux["ok"]), -1).min(axis=1)
        return float(np.quantile(earliest, self.quantile, method="linear"))

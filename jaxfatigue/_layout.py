"""`optimize_layout`: the hand start position and push amplitude that delay fatigue most."""

import math
from collections.abc import Mapping

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax

from ._anthropometry import Operator, winter_operator
from ._fatigue import Ma2009
from ._kinematics import inverse_kinematics, reach_bounds
from ._periodic import _periodic_summary, path_reachable
from ._range_of_motion import RangeOfMotion
from ._range_of_motion import resolve as resolve_range_of_motion
from ._simulate import MODES, MVC_MODES
from ._strength import ChaffinStrength
from ._trajectory import Task
from ._validation import check_choice

LAYOUT_PARAMS = ("p0_x", "p0_z", "amplitude")
DEFAULT_BOUNDS = {"p0_x": (0.1, 0.6), "p0_z": (-0.4, 0.4), "amplitude": (0.1, 0.3)}


class LayoutResult(eqx.Module):
    """The outcome of [`jaxfatigue.optimize_layout`][].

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
    mode: str = "phase",
    mvc: str = "variable",
    steps: int = 300,
    learning_rate: float = 0.02,
    reach_margin: float = 0.01,
    range_of_motion: RangeOfMotion | bool | None = None,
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
    - `mode`, `mvc`: as in [`jaxfatigue.simulate`][].
    - `steps`, `learning_rate`: Adam steps and initial rate (in units of each bound's
      width), with a cosine decay to 1 % of it.
    - `reach_margin`: keep `p0`, `pf` and the path this far (m) inside the reach.
    - `range_of_motion`: keep every posture of the path inside the joints'
      [`jaxfatigue.RangeOfMotion`][] (default `None`: the AAOS ranges; `False`: reach only),
      so that the layout found is one a person can adopt.

    **Returns:** a [`jaxfatigue.LayoutResult`][].

    **Raises:** `ValueError` for an unknown parameter, empty bounds, or a start layout that
    is out of the bounds or the reach.

    **References:** D. P. Kingma, J. Ba, *Adam: a method for stochastic optimization*, ICLR
    2015, arXiv:1412.6980.
    """
    task = Task() if task is None else task
    operator = winter_operator() if operator is None else operator
    model = Ma2009() if model is None else model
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
    if isinstance(steps, bool) or not isinstance(steps, int) or steps < 1:
        raise ValueError(f"steps must be an int >= 1, got {steps!r}")
    check_choice("mode", mode, MODES)
    check_choice("mvc", mvc, MVC_MODES)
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
        if not box[k][0] <= float(x0[k]) <= box[k][1]:
            raise ValueError(
                f"the start layout's {k} = {float(x0[k])!r} m is outside bounds {box[k]}"
            )
    rmax = reach_bounds(operator.arm)[1]

    def full(z):
        return {**x0, **{k: lo[k] + width[k] * z[k] for k in params}}

    def feasible(z):
        t = _layout_task(task, full(z), direction)
        ok0, okf, ok_path = path_reachable(task=t, operator=operator)
        inner = Task(p0=t.p0 * (1 - reach_margin / rmax), pf=t.pf * (1 - reach_margin / rmax))
        in_box = jnp.all(jnp.stack([(z[k] >= 0) & (z[k] <= 1) for k in params]))
        ok_margin = jnp.all(jnp.stack(path_reachable(inner, operator)))
        ok_rom = True if rom is None else _path_inside(t, operator, rom)
        return ok0 & okf & ok_path & ok_margin & in_box & ok_rom

    def objective(z):
        s = _periodic_summary(
            _layout_task(task, full(z), direction), operator, model, strength, mode=mode, mvc=mvc
        )
        return -jnp.log(jnp.min(s.risk_cycles)), s

    opt = optax.adam(optax.cosine_decay_schedule(learning_rate, max(int(steps), 1), alpha=0.01))
    raw_objective, objective = objective, jax.jit(objective)
    feasible = jax.jit(feasible)
    z = {k: (x0[k] - lo[k]) / width[k] for k in params}
    if not bool(feasible(z)):
        raise ValueError(
            "the start layout is not inside the arm's reach (with reach_margin) or needs a "
            "posture outside the joints' range of motion"
        )

    @jax.jit
    def step(z, state, scale):
        (loss, _), g = jax.value_and_grad(raw_objective, has_aux=True)(z)
        updates, new_state = opt.update(g, state)
        z_new = {k: jnp.clip(z[k] + scale * updates[k], 0.0, 1.0) for k in params}
        ok = feasible(z_new)
        z_out = jax.tree_util.tree_map(lambda a, b: jnp.where(ok, a, b), z_new, z)
        return z_out, new_state, jnp.where(ok, scale, scale / 2), loss

    state = opt.init(z)
    scale = jnp.asarray(1.0)
    history = []
    for _ in range(int(steps)):
        z, state, scale, loss = step(z, state, scale)
        history.append(float(-loss))
    best = _layout_task(task, full(z), direction)
    _, s_best = objective(z)
    _, s0 = objective({k: (x0[k] - lo[k]) / width[k] for k in params})
    values = {k: float(v) for k, v in full(z).items()}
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

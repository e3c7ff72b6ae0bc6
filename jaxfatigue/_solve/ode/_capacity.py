"""`capacity_at`: the muscle groups' capacity Γcem at given times of a task."""

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from ..._body._anthropometry import Operator
from ..._body._strength import AbstractStrength
from ..._fatigue._ma import AbstractFatigueModel
from ..._task._assignment import Assignment, assignment_options
from ..._task._trajectory import Task
from ..._validation import check, finite, is_traced, non_negative, warn_if_float32
from .._summary import RESULTS, either, first_result, raise_result
from ._simulate import (
    _problem,
    check_range_of_motion,
    simulation_options,
)
from ._tolerances import Tolerances


@eqx.filter_jit
def capacity_at_compiled(
    task, operator, model, strength, t, *, mode, mvc, n, rtol, atol, steps, adjoint, throw=True
):
    pb = _problem(task, operator, model, strength, mode, mvc, n, throw)
    if throw:
        t = check("t", t, non_negative, ">= 0 s")
        t = eqx.error_if(t, jnp.any(t > pb.task.duration), "t must be <= the task's duration")
        t = eqx.error_if(t, jnp.any(jnp.diff(t) < 0), "t must be sorted (non-decreasing)")
    s = pb.phase_time(t)
    ys, solved = pb.solve(s, rtol, atol, steps, adjoint, throw=throw)
    j = jnp.clip(jnp.floor(s).astype(int), 0, pb.n - 1)
    mvc = jax.vmap(lambda j, u: pb.state_at(j, u).mvc)(j, jnp.clip(s - j, 0.0, 1.0))
    result = first_result(
        (RESULTS.mvc_path, ~jnp.all(mvc > 0)), (RESULTS.max_steps_reached, ~solved)
    )
    return jax.vmap(pb.model.capacity)(ys, mvc), either(pb.result, result)


def capacity_at(
    task: Task | None,
    operator: Operator | None,
    model: AbstractFatigueModel | None,
    t: Float[ArrayLike, " N"],
    *,
    strength: AbstractStrength | None = None,
    assignment: Assignment | None = None,
    max_phases: int | None = None,
    tolerances: Tolerances | None = None,
    adjoint: diffrax.AbstractAdjoint | None = None,
    range_of_motion=None,
) -> Float[Array, "N 2 2"]:
    """Each muscle group's capacity Γcem (N·m) at the wall times `t` of a task: the same
    diffrax solve as [`jaxfatigue.simulate`][], saved exactly at `t` (no interpolation of a
    grid). This is what capacity time series are fitted against.

    **Arguments:**

    - `task`, `operator`, `model`: as for `simulate` (`None` for its defaults).
    - `t`: times, s, shape `(N,)`, sorted, in `[0, task.duration]`.
    - `strength`, `assignment`, `max_phases`, `tolerances`: as for `simulate`.
    - `range_of_motion`: as for `simulate` (default: warn outside the AAOS ranges).
    - `adjoint`: diffrax adjoint (default `diffrax.RecursiveCheckpointAdjoint()`, for
      reverse mode); pass `diffrax.ForwardMode()` for `jax.jvp`/`jax.jacfwd` and for second
      order, as `jax.jacfwd(jax.jacfwd(...))` (what [`jaxfatigue.fit`][]'s Laplace Hessian
      uses). Reverse over reverse is not supported through the solver (it raises).

    **Returns:** Γcem, shape `(N, 2, 2)`: joint (shoulder, elbow) × group (push, pull).

    **Raises:** `ValueError` for a time that is negative, NaN, after the end of the work or out
    of order, and for every bad input `simulate` rejects.
    """
    mode, mvc = assignment_options(assignment)
    warn_if_float32()
    o = simulation_options(task, operator, model, strength, mode, mvc, max_phases, tolerances)
    check_range_of_motion(o, range_of_motion)
    t = jnp.asarray(t, dtype=float)
    if t.ndim != 1:
        raise ValueError(f"t must be a 1-D array of times in s, got shape {t.shape}")
    if not is_traced((t, o.task.duration)):
        check("t", t, finite, "finite")
        check("t", t, non_negative, ">= 0 s")
        duration = float(o.task.duration)
        check("t", t, lambda v: v <= duration, f"<= the task's duration ({duration:g} s)")
        if np.any(np.diff(np.asarray(t)) < 0):
            raise ValueError(f"t must be sorted (non-decreasing), got {np.asarray(t)}")
    traced = o.traced or is_traced(t)
    cem, problem = capacity_at_compiled(
        o.task,
        o.operator,
        o.model,
        o.strength,
        t,
        mode=mode,
        mvc=mvc,
        n=o.n,
        rtol=o.rtol,
        atol=o.atol,
        steps=o.max_steps,
        adjoint=adjoint,
        throw=traced,
    )
    return raise_result(cem, problem)

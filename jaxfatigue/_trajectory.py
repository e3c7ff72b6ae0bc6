"""The push/pull task: hand path, rest-to-rest cubic time law, phases and hand forces."""

import math
from typing import Literal

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float, Int

from ._validation import check, finite, is_traced, non_negative, positive

PUSH, PULL = 0, 1


def _as_float_array(x):
    return jnp.asarray(x, dtype=float)


class Task(eqx.Module):
    """A repetitive push/pull task (MODEL.md § Task). Defaults are the paper's 20 cm task.

    A cycle is a push phase (hand `p0 → pf` in `t_push`) then a pull phase (`pf → p0` in
    `t_pull`); work starts with a push and lasts `duration`. The hand force is the force the
    hand applies on the environment: `+push_force` along x while pushing, `−pull_force` along x
    while pulling. The tool is a point mass at the hand point.

    **Arguments:**

    - `p0`: start hand position `[x, z]`, m (default `[0.4, 0.1]`).
    - `pf`: end hand position `[x, z]`, m (default `[0.6, 0.1]`).
    - `push_force`: magnitude of the push force, N (default 20).
    - `pull_force`: magnitude of the pull force, N (default 10).
    - `t_push`, `t_pull`: phase durations, s (default 5 each).
    - `duration`: total work time, s (default 37 min = 2220 s).
    - `tool_mass`: tool mass at the hand point, kg (default 2).

    **Raises:** `ValueError` for non-finite positions, negative forces or tool mass, or
    non-positive durations.
    """

    p0: Float[Array, "2"] = eqx.field(converter=_as_float_array, default=(0.4, 0.1))
    pf: Float[Array, "2"] = eqx.field(converter=_as_float_array, default=(0.6, 0.1))
    push_force: Float[Array, ""] = eqx.field(converter=_as_float_array, default=20.0)
    pull_force: Float[Array, ""] = eqx.field(converter=_as_float_array, default=10.0)
    t_push: Float[Array, ""] = eqx.field(converter=_as_float_array, default=5.0)
    t_pull: Float[Array, ""] = eqx.field(converter=_as_float_array, default=5.0)
    duration: Float[Array, ""] = eqx.field(converter=_as_float_array, default=37 * 60.0)
    tool_mass: Float[Array, ""] = eqx.field(converter=_as_float_array, default=2.0)

    def __check_init__(self):
        if self.p0.shape != (2,) or self.pf.shape != (2,):
            raise ValueError(
                f"p0 and pf must be [x, z] positions of shape (2,), got {self.p0.shape} and "
                f"{self.pf.shape}"
            )
        self._checked_fields()

    def _checked_fields(self) -> list:
        return [
            check("p0", self.p0, finite, "finite"),
            check("pf", self.pf, finite, "finite"),
            check("push_force", self.push_force, non_negative, ">= 0 N"),
            check("pull_force", self.pull_force, non_negative, ">= 0 N"),
            check("t_push", self.t_push, positive, "> 0 s"),
            check("t_pull", self.t_pull, positive, "> 0 s"),
            check("duration", self.duration, positive, "> 0 s"),
            check("tool_mass", self.tool_mass, non_negative, ">= 0 kg"),
        ]

    def validated(self) -> "Task":
        """The task with its checks compiled in (`eqx.error_if`) when its values are traced;
        concrete values were already checked at construction."""
        if not is_traced(self):
            return self
        return eqx.tree_at(_task_fields, self, self._checked_fields())

    @property
    def period(self) -> Float[Array, ""]:
        """Cycle period `T = t_push + t_pull`, s."""
        return self.t_push + self.t_pull


def _task_fields(t: Task) -> list:
    return [t.p0, t.pf, t.push_force, t.pull_force, t.t_push, t.t_pull, t.duration, t.tool_mass]


def paper_task(which: Literal["20cm", "10cm"] = "20cm") -> Task:
    """The paper's tasks: `"20cm"` (P0 = [0.4, 0.1] → Pf = [0.6, 0.1] m, 37 min) or `"10cm"`
    (P0 = [0.3, 0.1] → Pf = [0.4, 0.1] m, 60 min); 20 N push, 10 N pull, 5 s + 5 s, 2 kg tool.

    **References:** Sakka, Chablat, Ma & Bennis, *Predictive model of the human muscle fatigue:
    application to repetitive push-pull tasks with light external load*, Int. J. Human Factors
    Modelling and Simulation 5(1), 2015. doi:10.1504/IJHFMS.2015.068117
    """
    if which == "20cm":
        return Task()
    if which == "10cm":
        return Task(p0=(0.3, 0.1), pf=(0.4, 0.1), duration=60 * 60.0)
    raise ValueError(f"which must be '20cm' or '10cm', got {which!r}")


def cubic_time_law(u: Float[ArrayLike, "*shape"]) -> tuple[Array, Array, Array]:
    """Rest-to-rest cubic `p(u) = 3u² − 2u³` and its first two derivatives in `u` (u in [0, 1])."""
    u = jnp.asarray(u)
    return 3 * u**2 - 2 * u**3, 6 * u - 6 * u**2, 6 - 12 * u


def num_phases(task: Task) -> int:
    """Number of phases (push or pull) that start before the end of the work (a Python int).

    Needs concrete durations; under a transformation pass `max_phases` to the simulation.
    """
    if is_traced((task.t_push, task.t_pull, task.duration)):
        raise ValueError(
            "the number of phases must be static: the task's durations are traced, so pass "
            "max_phases= (an upper bound on the number of push and pull phases)"
        )
    tp, tl, d = float(task.t_push), float(task.t_pull), float(task.duration)
    n_cycles = math.floor(d / (tp + tl))
    rest = d - n_cycles * (tp + tl)
    return 2 * n_cycles + int(rest > 0) + int(rest > tp)


def phase_starts(task: Task, n: int) -> Float[Array, " n+1"]:
    """Start times (s) of phases `0 … n` (phase `j` is a push for even `j`, a pull for odd)."""
    j = np.arange(n + 1)
    return (j // 2) * task.period + (j % 2) * task.t_push


class HandState(eqx.Module):
    """Hand-point position (m), velocity (m/s), acceleration (m/s²) and the force it applies
    on the environment (N), each `[x, z]`."""

    p: Float[Array, "2"]
    v: Float[Array, "2"]
    a: Float[Array, "2"]
    force: Float[Array, "2"]


def hand_state(task: Task, phase: Int[ArrayLike, ""], u: Float[ArrayLike, ""]) -> HandState:
    """Hand state at normalised time `u` in [0, 1] of a phase (`0` push, `1` pull).

    **Arguments:**

    - `task`: the [`jaxfatigue.Task`][].
    - `phase`: `0` (push, `p0 → pf`) or `1` (pull, `pf → p0`).
    - `u`: time since the phase started divided by its duration.

    **Returns:** a [`jaxfatigue.HandState`][].
    """
    is_push = jnp.asarray(phase) == PUSH
    start = jnp.where(is_push, task.p0, task.pf)
    delta = jnp.where(is_push, task.pf - task.p0, task.p0 - task.pf)
    duration = jnp.where(is_push, task.t_push, task.t_pull)
    s, ds, dds = cubic_time_law(u)
    fx = jnp.where(is_push, task.push_force, -task.pull_force)
    return HandState(
        p=start + s * delta,
        v=ds * delta / duration,
        a=dds * delta / duration**2,
        force=jnp.stack([fx, jnp.zeros_like(fx)]),
    )

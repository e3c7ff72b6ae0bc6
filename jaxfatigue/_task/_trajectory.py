"""The push/pull task: hand path, rest-to-rest cubic time law, phases and hand forces."""

import math
from typing import Literal

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float, Int

from .._repr import values_repr
from .._validation import as_float_array as _as_float_array
from .._validation import check, finite, is_traced, non_negative, positive

PUSH, PULL, REST = 0, 1, 2


TASK_UNITS = {
    "p0": "m",
    "pf": "m",
    "push_force": "N",
    "pull_force": "N",
    "t_push": "s",
    "t_pull": "s",
    "duration": "s",
    "tool_mass": "kg",
    "rest_duration": "s",
    "rest_every": "cycles",
}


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
    - `rest_duration`, `rest_every`: a work/rest schedule: a rest of `rest_duration` s after
      every `rest_every` cycles (static int; default 0: no rest). During a rest the hand is
      at `p0`, no force acts and every muscle group rests. [`jaxfatigue.rest_schedule`][]
      builds these from "10 min every 50 min" or "30 s every 6 cycles".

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
    rest_duration: Float[Array, ""] = eqx.field(converter=_as_float_array, default=0.0)
    rest_every: int = eqx.field(static=True, default=0)

    def __repr__(self) -> str:
        return values_repr(self, TASK_UNITS)

    def __check_init__(self):
        if self.p0.shape != (2,) or self.pf.shape != (2,):
            raise ValueError(
                f"p0 and pf must be [x, z] positions of shape (2,), got {self.p0.shape} and "
                f"{self.pf.shape}"
            )
        self._checked_fields()
        if not isinstance(self.rest_every, int) or self.rest_every < 0:
            raise ValueError(f"rest_every must be an int >= 0 (cycles), got {self.rest_every!r}")
        if not is_traced(self.rest_duration):
            rest = float(self.rest_duration)
            if (self.rest_every > 0) != (rest > 0):
                raise ValueError(
                    "rest_duration and rest_every go together: a rest of rest_duration > 0 s "
                    f"after every rest_every >= 1 cycles, got rest_duration={rest!r}, "
                    f"rest_every={self.rest_every!r}"
                )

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
            check("rest_duration", self.rest_duration, non_negative, ">= 0 s"),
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
    return [
        t.p0,
        t.pf,
        t.push_force,
        t.pull_force,
        t.t_push,
        t.t_pull,
        t.duration,
        t.tool_mass,
        t.rest_duration,
    ]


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
    """Number of phases (push, pull or rest) that start before the end of the work (a Python
    int).

    Needs concrete durations; under a transformation pass `max_phases` to the simulation.
    """
    if is_traced((task.t_push, task.t_pull, task.duration, task.rest_duration)):
        raise ValueError(
            "the number of phases must be static: the task's durations are traced, so pass "
            "max_phases= (an upper bound on the number of push, pull and rest phases)"
        )
    tp, tl, d = float(task.t_push), float(task.t_pull), float(task.duration)
    m = task.rest_every
    if m == 0:
        n_cycles = math.floor(d / (tp + tl))
        rest = d - n_cycles * (tp + tl)
        return 2 * n_cycles + int(rest > 0) + int(rest > tp)
    block = m * (tp + tl) + float(task.rest_duration)
    n_blocks = math.floor(d / block)
    rem = d - n_blocks * block
    starts = np.asarray(phase_starts(task, 2 * m + 1))[: 2 * m + 1]
    return n_blocks * (2 * m + 1) + int(np.sum(starts < rem))


def phase_kind(task: Task, j: Int[ArrayLike, "*shape"]) -> Int[Array, "*shape"]:
    """Kind of phase `j`: `PUSH` (0), `PULL` (1) or `REST` (2)."""
    j = jnp.asarray(j)
    m = task.rest_every
    if m == 0:
        return j % 2
    i = j % (2 * m + 1)
    return jnp.where(i == 2 * m, REST, i % 2)


def phase_durations(task: Task, n: int) -> Float[Array, " n"]:
    """Durations (s) of phases `0 … n−1`."""
    kind = phase_kind(task, jnp.arange(n))
    return jnp.where(
        kind == PUSH, task.t_push, jnp.where(kind == PULL, task.t_pull, task.rest_duration)
    )


def phase_starts(task: Task, n: int) -> Float[Array, " n+1"]:
    """Start times (s) of phases `0 … n` (without rests: phase `j` is a push for even `j`, a
    pull for odd; with rests, every `2 rest_every + 1`-th phase is a rest)."""
    j = np.arange(n + 1)
    m = task.rest_every
    if m == 0:
        return (j // 2) * task.period + (j % 2) * task.t_push
    b, i = j // (2 * m + 1), j % (2 * m + 1)
    block = m * task.period + task.rest_duration
    return b * block + (i // 2) * task.period + (i % 2) * task.t_push


def rest_schedule(spec: str, task: Task | None = None) -> dict:
    """Parse a work/rest schedule into `Task` keywords `{"rest_duration", "rest_every"}`.

    **Arguments:**

    - `spec`: `"<rest> every <work>"` with `<rest>` a time (`30s`, `10min`, `10 minutes`,
      `1h`) and `<work>` a time or a number of cycles (`50min`, `hour`, `2 hours`,
      `6 cycles`), e.g. `"10min every 50min"` or `"10min every hour"` (the hour is work
      time: the rest comes after it); `"none"` for none.
    - `task`: the task whose cycle period converts a work time into cycles (a whole number of
      cycles, rounded down; default: the paper's 10 s cycle).

    **Returns:** the keywords, e.g. `{"rest_duration": 600.0, "rest_every": 300}`.

    **Raises:** `ValueError` for a malformed spec or a work time shorter than one cycle.
    """
    import re

    units = {"s": 1.0, "sec": 1.0, "second": 1.0, "min": 60.0, "minute": 60.0, "m": 60.0}
    units.update(h=3600.0, hr=3600.0, hour=3600.0)
    text = spec.strip().lower()
    if text in ("", "none", "0"):
        return {"rest_duration": 0.0, "rest_every": 0}
    unit = r"(s|secs?|seconds?|mins?|minutes?|m|h|hrs?|hours?)"
    match = re.fullmatch(
        r"(\d+(?:\.\d+)?)\s*" + unit + r"\s+every\s+(\d+(?:\.\d+)?)?\s*"
        r"(s|secs?|seconds?|mins?|minutes?|m|h|hrs?|hours?|cycles?)",
        text,
    )
    if not match:
        raise ValueError(
            "rest must look like '10min every 50min', '10min every hour' or '30s every 6 "
            f"cycles', got {spec!r}"
        )

    def seconds(number, word):
        word = word.rstrip("s") if len(word) > 1 and word not in ("s",) else word
        return float(number) * units[word]

    rest = seconds(match.group(1), match.group(2))
    count = match.group(3) or "1"  # "every hour": one hour
    if match.group(4).startswith("cycle"):
        every = float(count)
        if every != int(every):
            raise ValueError(f"rest: a whole number of cycles is needed, got {spec!r}")
        every = int(every)
    else:
        period = float((task or Task()).period)
        every = math.floor(seconds(count, match.group(4)) / period + 1e-9)
    if rest <= 0 or every < 1:
        raise ValueError(f"rest: needs a rest > 0 s after at least one whole cycle, got {spec!r}")
    return {"rest_duration": rest, "rest_every": every}


class HandState(eqx.Module):
    """Hand-point position (m), velocity (m/s), acceleration (m/s²) and the force it applies
    on the environment (N), each `[x, z]`."""

    p: Float[Array, "2"]
    v: Float[Array, "2"]
    a: Float[Array, "2"]
    force: Float[Array, "2"]


def hand_state(task: Task, phase: Int[ArrayLike, ""], u: Float[ArrayLike, ""]) -> HandState:
    """Hand state at normalised time `u` in [0, 1] of a phase (`0` push, `1` pull, `2` rest:
    the hand still at `p0`, no force).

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
    moving = jnp.asarray(phase) != REST
    return HandState(
        p=jnp.where(moving, start + s * delta, task.p0),
        v=jnp.where(moving, ds * delta / duration, 0.0),
        a=jnp.where(moving, dds * delta / duration**2, 0.0),
        force=jnp.where(moving, jnp.stack([fx, jnp.zeros_like(fx)]), 0.0),
    )

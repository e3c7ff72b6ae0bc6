"""The push/pull task: hand path, rest-to-rest cubic time law, phases and hand forces."""

import dataclasses
import math
from typing import Literal

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float, Int

from .._repr import values_repr
from .._validation import as_float_array as _as_float_array
from .._validation import check, finite, is_traced, non_negative, positive
from ._clock import PULL as PULL
from ._clock import PUSH as PUSH
from ._clock import REST as REST
from ._clock import lunch_start_time as lunch_start_time
from ._clock import schedule_phase_kind, schedule_phase_start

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
    "lunch_duration": "s",
    "lunch_after": "cycles",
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
    - `lunch_duration`, `lunch_after`: one long break (a lunch) of `lunch_duration` s after
      `lunch_after` cycles of work (static int; default 0: none); it starts at
      [`jaxfatigue.Task.lunch_start`][] and must end before the shift does. A regular rest
      due at the same moment is taken as part of the lunch. After the lunch the work starts
      again with a push and the rest schedule counts its cycles afresh (as a supervisor plans
      the afternoon). `duration` is the shift's clock time, the lunch and the rests
      included. [`jaxfatigue.lunch_break`][] builds these from "30min after 4h".

    **Raises:** `ValueError` for non-finite positions, negative forces or tool mass,
    non-positive durations, or a lunch that does not end before the shift does.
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
    lunch_duration: Float[Array, ""] = eqx.field(converter=_as_float_array, default=0.0)
    lunch_after: int = eqx.field(static=True, default=0)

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
        self._check_lunch()

    def _check_lunch(self):
        if (
            not isinstance(self.lunch_after, int)
            or isinstance(self.lunch_after, bool)
            or self.lunch_after < 0
        ):
            raise ValueError(f"lunch_after must be an int >= 0 (cycles), got {self.lunch_after!r}")
        if is_traced((self.lunch_duration, self.duration, self.t_push, self.t_pull)) or is_traced(
            self.rest_duration
        ):
            return
        lunch = float(self.lunch_duration)
        if (self.lunch_after > 0) != (lunch > 0):
            raise ValueError(
                "lunch_duration and lunch_after go together: a lunch of lunch_duration > 0 s "
                f"after lunch_after >= 1 cycles, got lunch_duration={lunch!r}, "
                f"lunch_after={self.lunch_after!r}"
            )
        if not self.lunch_after:
            return
        # In Python numbers: under an outer `jit` even arithmetic on concrete arrays is traced.
        period = float(self.t_push) + float(self.t_pull)
        start = lunch_start_time(
            self.lunch_after, period, self.rest_every, float(self.rest_duration)
        )
        if not start + lunch < float(self.duration):
            raise ValueError(
                f"the lunch (lunch_duration={lunch:g} s after lunch_after={self.lunch_after} "
                f"cycles, from t = {start:g} s) must end before the shift "
                f"does (duration={float(self.duration):g} s)"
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
            check("lunch_duration", self.lunch_duration, non_negative, ">= 0 s"),
        ]

    def validated(self, *, lunch_start: Float[ArrayLike, ""] | None = None) -> "Task":
        """The task with its checks compiled in (`eqx.error_if`) when its values are traced;
        concrete values were already checked at construction. `lunch_start`: the lunch's
        clock time where `lunch_after` is only a marker and the count is traced (default:
        `self.lunch_start`)."""
        if not is_traced(self):
            return self
        fields = self._checked_fields()
        if self.lunch_after:
            start = self.lunch_start if lunch_start is None else lunch_start
            late = start + self.lunch_duration >= self.duration
            fields[6] = eqx.error_if(
                fields[6], late, "the lunch must end before the shift does (duration)"
            )
        return eqx.tree_at(_task_fields, self, fields)

    @property
    def period(self) -> Float[Array, ""]:
        """Cycle period `T = t_push + t_pull`, s."""
        return self.t_push + self.t_pull

    @property
    def lunch_phase(self) -> int:
        """Index of the lunch among the phases (a Python int; 0 without a lunch): the
        `2 lunch_after` work phases before it and the rests among them."""
        n = self.lunch_after
        if n == 0:
            return 0
        m = self.rest_every
        return 2 * n + ((n - 1) // m if m else 0)

    @property
    def lunch_start(self) -> Float[Array, ""]:
        """Clock time (s) at which the lunch starts: the end of cycle `lunch_after`, the
        rests before it included (0 without a lunch)."""
        if self.lunch_after == 0:
            return jnp.zeros_like(self.duration)
        return lunch_start_time(self.lunch_after, self.period, self.rest_every, self.rest_duration)

    def without_lunch(self, duration: Float[ArrayLike, ""]) -> "Task":
        """The same work and rest schedule for `duration` s, without the lunch: the morning
        (`duration = lunch_start`) or the afternoon, which starts afresh."""
        return dataclasses.replace(self, duration=duration, lunch_after=0, lunch_duration=0.0)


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
        t.lunch_duration,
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
    """Number of phases (push, pull, rest or the lunch) that start before the end of the
    work (a Python int).

    Needs concrete durations; under a transformation pass `max_phases` to the simulation.
    """
    if is_traced((task.t_push, task.t_pull, task.duration, task.rest_duration)) or is_traced(
        task.lunch_duration
    ):
        raise ValueError(
            "the number of phases must be static: the task's durations are traced, so pass "
            "max_phases= (an upper bound on the number of push, pull and rest phases)"
        )
    # Python floats only: a JAX operation here, even on concrete fields, would be staged
    # into (and traced by) a caller's `jit`.
    if task.lunch_after:
        start = lunch_start_time(
            task.lunch_after,
            float(task.t_push) + float(task.t_pull),
            task.rest_every,
            float(task.rest_duration),
        )
        afternoon = float(task.duration) - start - float(task.lunch_duration)
        return task.lunch_phase + 1 + _fresh_count(task, afternoon)
    return _fresh_count(task, float(task.duration))


def _fresh_count(task: Task, d: float) -> int:
    """Phases starting before `d` s of the task's work/rest schedule (no lunch)."""
    tp, tl = float(task.t_push), float(task.t_pull)
    m = task.rest_every
    if m == 0:
        n_cycles = math.floor(d / (tp + tl))
        rest = d - n_cycles * (tp + tl)
        return 2 * n_cycles + int(rest > 0) + int(rest > tp)
    block = m * (tp + tl) + float(task.rest_duration)
    n_blocks = math.floor(d / block)
    rem = d - n_blocks * block
    starts = schedule_phase_start(np.arange(2 * m + 1), tp, tp + tl, m, float(task.rest_duration))
    return n_blocks * (2 * m + 1) + int(np.sum(starts < rem))


def _fresh_kind(task: Task, j):
    return schedule_phase_kind(j, task.rest_every)


def _fresh_starts(task: Task, j):
    return schedule_phase_start(j, task.t_push, task.period, task.rest_every, task.rest_duration)


def phase_kind(task: Task, j: Int[ArrayLike, "*shape"]) -> Int[Array, "*shape"]:
    """Kind of phase `j`: `PUSH` (0), `PULL` (1) or `REST` (2, a rest or the lunch)."""
    j = jnp.asarray(j)
    if not task.lunch_after:
        return _fresh_kind(task, j)
    n1 = task.lunch_phase
    return jnp.where(
        j < n1, _fresh_kind(task, j), jnp.where(j == n1, REST, _fresh_kind(task, j - n1 - 1))
    )


def phase_durations(task: Task, n: int) -> Float[Array, " n"]:
    """Durations (s) of phases `0 … n−1`."""
    j = jnp.arange(n)
    kind = phase_kind(task, j)
    rest = task.rest_duration
    if task.lunch_after:
        rest = jnp.where(j == task.lunch_phase, task.lunch_duration, rest)
    return jnp.where(kind == PUSH, task.t_push, jnp.where(kind == PULL, task.t_pull, rest))


def phase_starts(task: Task, n: int) -> Float[Array, " n+1"]:
    """Start times (s) of phases `0 … n` (without rests: phase `j` is a push for even `j`, a
    pull for odd; with rests, every `2 rest_every + 1`-th phase is a rest; the lunch is
    phase [`jaxfatigue.Task.lunch_phase`][], after which the schedule starts afresh)."""
    j = np.arange(n + 1)
    if not task.lunch_after:
        return _fresh_starts(task, j)
    n1 = task.lunch_phase
    after = j > n1
    fresh = _fresh_starts(task, np.where(after, j - n1 - 1, j))
    return fresh + jnp.where(after, task.lunch_start + task.lunch_duration, 0.0)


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

    text = _spec_text("rest_schedule", spec, "'10min every 50min'")
    if text is None:
        return {"rest_duration": 0.0, "rest_every": 0}
    match = re.fullmatch(
        r"(\d+(?:\.\d+)?)\s*" + _UNIT + r"\s+every\s+(\d+(?:\.\d+)?)?\s*"
        r"(s|secs?|seconds?|mins?|minutes?|m|h|hrs?|hours?|cycles?)",
        text,
    )
    if not match:
        raise ValueError(
            "rest must look like '10min every 50min', '10min every hour' or '30s every 6 "
            f"cycles', got {spec!r}"
        )
    rest = _seconds(match.group(1), match.group(2))
    count = match.group(3) or "1"  # "every hour": one hour
    if match.group(4).startswith("cycle"):
        every = float(count)
        if every != int(every):
            raise ValueError(f"rest: a whole number of cycles is needed, got {spec!r}")
        every = int(every)
    else:
        period = float((task or Task()).period)
        every = math.floor(_seconds(count, match.group(4)) / period + 1e-9)
    if rest <= 0 or every < 1:
        raise ValueError(f"rest: needs a rest > 0 s after at least one whole cycle, got {spec!r}")
    return {"rest_duration": rest, "rest_every": every}


_UNIT = r"(s|secs?|seconds?|mins?|minutes?|m|h|hrs?|hours?)"
_SECONDS = {"s": 1.0, "sec": 1.0, "second": 1.0, "min": 60.0, "minute": 60.0, "m": 60.0}
_SECONDS.update(h=3600.0, hr=3600.0, hour=3600.0)


def _spec_text(function: str, spec, example: str) -> str | None:
    """A schedule spec, stripped and lower case; `None` for none (`""`, `"none"`, `"0"`).
    **Raises:** `TypeError` naming `function` for a spec that is not a string."""
    if not isinstance(spec, str):
        raise TypeError(
            f"{function}: spec must be a string such as {example} or 'none', got {spec!r}"
        )
    text = spec.strip().lower()
    return None if text in ("", "none", "0") else text


def _seconds(number, word) -> float:
    word = word.rstrip("s") if len(word) > 1 and word not in ("s",) else word
    return float(number) * _SECONDS[word]


def lunch_break(spec: str, task: Task | None = None) -> dict:
    """Parse a lunch break into `Task` keywords `{"lunch_duration", "lunch_after"}`.

    **Arguments:**

    - `spec`: `"<length> after <time>"` (or `at`), with `<time>` the clock time from the
      start of the shift (`4h`, `240 min`, `4 hours`) or a number of cycles (`1440
      cycles`), e.g. `"30min after 4h"`; `"none"` for none.
    - `task`: the task whose cycle and rest schedule convert a clock time into cycles
      (default: the paper's 10 s cycle, no rests). The lunch starts when the last cycle
      finished by `<time>` ends (never later than stated; a rest due then is part of the
      lunch).

    **Returns:** the keywords, e.g. `{"lunch_duration": 1800.0, "lunch_after": 1440}`.

    **Raises:** `ValueError` for a malformed spec or a time before the first cycle ends.
    """
    import re

    text = _spec_text("lunch_break", spec, "'30min after 4h'")
    if text is None:
        return {"lunch_duration": 0.0, "lunch_after": 0}
    match = re.fullmatch(
        r"(\d+(?:\.\d+)?)\s*" + _UNIT + r"\s+(?:after|at)\s+(\d+(?:\.\d+)?)\s*"
        r"(s|secs?|seconds?|mins?|minutes?|m|h|hrs?|hours?|cycles?)",
        text,
    )
    if not match:
        raise ValueError(
            f"lunch must look like '30min after 4h' or '30min after 1440 cycles', got {spec!r}"
        )
    length = _seconds(match.group(1), match.group(2))
    if match.group(4).startswith("cycle"):
        after = float(match.group(3))
        if after != int(after):
            raise ValueError(f"lunch: a whole number of cycles is needed, got {spec!r}")
        after = int(after)
    else:
        task = task or Task()
        at = _seconds(match.group(3), match.group(4))
        period, m = float(task.period), task.rest_every
        if m == 0:
            after = math.floor(at / period + 1e-9)
        else:
            block = m * period + float(task.rest_duration)
            n_blocks = math.floor(at / block + 1e-9)
            after = n_blocks * m + min(m, math.floor((at - n_blocks * block) / period + 1e-9))
    if length <= 0 or after < 1:
        raise ValueError(
            f"lunch: needs a break > 0 s after at least one whole cycle of work, got {spec!r}"
        )
    return {"lunch_duration": length, "lunch_after": after}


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

    **Returns:** a [`jaxfatigue.task.HandState`][].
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

"""The phase clock: one rule, for every engine, for where a phase or a time falls in a
work/rest schedule, when a cycle starts, and when a lunch begins.

A schedule is cycles of a push (`t_push` s) then a pull (`t_pull` s), `period = t_push +
t_pull`, with a rest of `rest` s after every `every` cycles (`every = 0`: none). Its phases
are numbered `j = 0, 1, …`: without rests, push for even `j`, pull for odd; with rests, a
block of `2 every + 1` phases ends in the rest. The lunch (after a number of cycles) starts
the schedule afresh; [`jaxfatigue.Task`][] numbers its phases around it
(`_trajectory.phase_starts`).

Every function takes numbers or arrays, traced or not, so that the phase count (NumPy, on
Python numbers), the ODE engine's phase table and the exact engines' closed forms (JAX)
follow the same arithmetic. `every` is a static Python int (`0`: no rests; only that
branch is built) or, where a batched engine traces it, an array with `has_rest` saying
whether rests happen (then both branches and a `where`)."""

import jax
import jax.numpy as jnp

PUSH, PULL, REST = 0, 1, 2


def by_schedule(has_rest, with_rest, without):
    """`with_rest()` where `has_rest`, else `without()`: only the one needed when
    `has_rest` is a Python bool (a static schedule), both and a `where` when it is
    traced."""
    if has_rest is True:
        return with_rest()
    if has_rest is False:
        return without()
    return jax.tree.map(lambda a, b: jnp.where(has_rest, a, b), with_rest(), without())


def schedule_phase_kind(j, every):
    """Kind (`PUSH`, `PULL`, `REST`) of phase `j` of a schedule without lunch. `every`:
    a static int, or traced (`every` ≥ the phases asked for: no rest among them)."""
    if isinstance(every, int) and every == 0:
        return j % 2
    i = j % (2 * every + 1)
    return jnp.where(i == 2 * every, REST, i % 2)


def schedule_phase_start(j, t_push, period, every, rest):
    """Start (s) of phase `j` of a schedule without lunch (`every` as in
    [`schedule_phase_kind`][]): NumPy for numbers, JAX for arrays."""
    if isinstance(every, int) and every == 0:
        return (j // 2) * period + (j % 2) * t_push
    b, i = j // (2 * every + 1), j % (2 * every + 1)
    block = every * period + rest
    return b * block + (i // 2) * period + (i % 2) * t_push


def locate(t, t_push, t_pull, every, rest, *, has_rest):
    """Where time `t` (s, any shape) falls in a schedule without lunch.

    **Arguments:** the schedule; `has_rest` a Python bool (static) or a traced flag, with
    `every` the cycles between rests where it holds (any positive value where it does not).

    **Returns:** `(c, kind, u, nb, cb, elapsed)`: the cycles completed before `t` (rests
    counted as the cycles before them), the phase kind at `t`, its normalised time in
    `[0, 1]` (0 in a rest), the blocks completed, the cycles completed in the current block,
    and the time spent in the current rest (0 outside one)."""
    period = t_push + t_pull

    def with_rest():
        block = every * period + rest
        nb = jnp.floor(t / block)
        r_b = t - nb * block
        in_rest = r_b >= every * period
        cb = jnp.where(in_rest, every, jnp.floor(r_b / period))
        r = jnp.where(in_rest, 0.0, r_b - cb * period)
        return nb * every + cb, r, nb, cb, in_rest, jnp.where(in_rest, r_b - every * period, 0.0)

    def no_rest():
        c = jnp.floor(t / period)
        zero = jnp.zeros_like(t)
        return c, t - c * period, zero, c, jnp.asarray(False), zero

    c, r, nb, cb, in_rest, elapsed = by_schedule(has_rest, with_rest, no_rest)
    push = r < t_push
    kind = jnp.where(in_rest, REST, jnp.where(push, PUSH, PULL))
    u = jnp.where(push, r / t_push, (r - t_push) / t_pull)
    u = jnp.clip(jnp.where(in_rest, 0.0, u), 0.0, 1.0)
    return c, kind, u, nb, cb, elapsed


def cycle_start_time(c, period, every, rest, *, has_rest):
    """Clock time (s) at which cycle `c` starts (`c` cycles completed, the rests after each
    `every` of them included)."""
    rests = by_schedule(has_rest, lambda: jnp.floor(c / every) * rest, lambda: jnp.zeros_like(c))
    return c * period + rests


def lunch_start_time(n, period, every, rest):
    """Clock time (s) at which a lunch after `n` >= 1 cycles starts: the end of cycle `n`,
    the rests before it included (a rest due then is part of the lunch). `n`, `period`,
    `rest`: numbers or arrays, traced or not; `every`: a static int (0: no rests), or traced
    (> 0: a schedule with rests)."""
    rests = (n - 1) // every if not isinstance(every, int) or every else 0
    return n * period + rests * rest

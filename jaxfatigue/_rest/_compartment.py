"""[`jaxfatigue.design_rest`][] for the three-compartment models: the rest schedules are
searched on the exact piecewise-linear engine (`_compartment_path`).

Until a working group first reaches its risk the 3CC is in regime D (the load is met), where
the shift is affine phase by phase: one associative scan gives every phase's start and the
state at every Gauss–Lobatto node. A schedule is safe when no working node of the shift is
past the risk, `(1 + margin) TL ≤ 1 − MF`: the engine's own test for its first switch. The
schedule (`every` cycles, `rest` s) enters only the phase sequence and the rest's pieces, so
one compiled program evaluates any schedule, and a batch of them per call. The least rest
is bracketed by bisection (safe is monotone in the rest); the schedule found is replayed by
`simulate`, which also locates switches between nodes.
"""

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._solve import (
    MAX_ROOTS,
    NODES,
    PIECES,
    compartment_regime_d,
    compartment_rest_table,
    compartment_tables,
    lobatto_tables,
    raise_flags,
)
from .._task._clock import schedule_phase_kind, schedule_phase_start
from .._task._trajectory import PULL, PUSH, REST
from ._search import least_total, no_rest_helps, rest_too_short

#: Candidates between rests when neither part of the schedule is given: micro-pauses every
#: few cycles, and rests every few minutes to hours of work (whole minutes: what a
#: supervisor schedules).
CANDIDATE_CYCLES = (1, 2, 3, 4, 5, 6, 8, 10, 12, 15, 20, 30)
CANDIDATE_MINUTES = (5, 10, 15, 20, 30, 45, 60, 90, 120, 180, 240)
LANES = 32  # schedules per compiled call (padded)
_BISECTIONS = 48  # at most; stops at the resolution


def phase_sequence(t_push, t_pull, every, rest, n: int):
    """Kinds (`n`), start times (`n + 1`, s) and durations (`n`, s) of the phases of a
    schedule with a rest of `rest` s after every `every` cycles (`every` may be traced;
    `every ≥ n / 2`: no rest within the phases)."""
    j = jnp.arange(n + 1)
    starts = schedule_phase_start(j, t_push, t_push + t_pull, every, rest)
    kinds = schedule_phase_kind(j, every)[:n]
    durations = jnp.where(kinds == PUSH, t_push, jnp.where(kinds == PULL, t_pull, rest))
    return kinds, starts, durations


class Evaluation(eqx.Module):
    """Per schedule: whether it is safe, the least `Γcem/Γ_joint − 1` per group over the
    working nodes of the shift (`(2, 2)`; valid where safe) and the rest within the shift
    (s); and the task's problem bits (`_solve._summary`: Γ_MVC ≤ 0, too many torque zeros)."""

    safe: jax.Array
    margin: jax.Array
    rest_time: jax.Array
    flags: jax.Array


@eqx.filter_jit
def evaluate(
    task, operator, model, strength, everys, rests, factor, *, mode, mvc_c, n, pieces, nodes,
    max_roots,
) -> Evaluation:  # fmt: skip
    """[`Evaluation`][] of the schedules `(everys[i], rests[i])` (one after the other)."""
    b, pcs, groups, push, pull = compartment_tables(
        task, operator, model, strength, mode=mode, mvc_c=mvc_c, pieces=pieces, nodes=nodes,
        max_roots=max_roots,
    )  # fmt: skip
    xi = jnp.asarray(lobatto_tables(nodes)[0])

    def one(args):
        every, rest = args
        rest_pcs = compartment_rest_table(b[2], groups, rest, nodes)
        pcs_r = jax.tree_util.tree_map(lambda a, r: a.at[2].set(r), pcs, rest_pcs)
        kinds, starts, durations = phase_sequence(task.t_push, task.t_pull, every, rest, n)
        _, _, sig, tl = compartment_regime_d(pcs_r, groups, kinds, nodes)  # (n, 4, P, N)
        bk = b[kinds]  # (n, P + 1)
        u = bk[:, :-1, None] + (xi + 1.0) / 2 * (bk[:, 1:] - bk[:, :-1])[..., None]
        t = starts[:n, None, None] + durations[:, None, None] * u  # (n, P, N)
        working = (tl > 0) & (t <= task.duration)[:, None]  # TL = 0 where it does not work
        ratio = jnp.where(working, -sig / jnp.where(working, tl, 1.0), jnp.inf)
        margin = jnp.min(ratio, axis=(0, 2, 3)).reshape(2, 2)
        in_shift = jnp.clip(task.duration - starts[:n], 0.0, durations)
        rest_time = jnp.sum(jnp.where(kinds == REST, in_shift, 0.0))
        return margin, rest_time

    margin, rest_time = jax.lax.map(one, (everys, rests))
    safe = jnp.all(margin >= factor - 1.0, axis=(1, 2))
    return Evaluation(safe, margin, rest_time, push.flags | pull.flags)


def max_phases(task) -> int:
    """An upper bound on the phases in the shift for any schedule (a rest after every
    cycle)."""
    return 3 * (math.floor(float(task.duration) / float(task.period)) + 1) + 1


class Searcher:
    """The schedules of one task, operator and model, evaluated `LANES` at a time."""

    def __init__(self, task, operator, model, strength, factor, *, mode, mvc_c, pieces, nodes,
                 max_roots):  # fmt: skip
        self.n = max_phases(task)
        self.no_rest = self.n  # `every` so large that no rest falls within the shift
        self._args = (task, operator, model, strength)
        self._factor = jnp.asarray(float(factor))  # traced: another margin, same program
        self._options = dict(
            mode=mode, mvc_c=mvc_c, n=self.n, pieces=pieces, nodes=nodes, max_roots=max_roots
        )

    def __call__(self, everys, rests, *, flags=False):
        """`(safe, margin (k, 2, 2), rest_time)` of the `k ≤ LANES` schedules, and the
        task's flags (an int) with `flags=True`."""
        everys = np.asarray(everys, dtype=np.int64)
        rests = np.asarray(rests, dtype=float)
        k = len(everys)
        pad = LANES - k
        ev = evaluate(
            *self._args,
            jnp.asarray(np.concatenate([everys, np.full(pad, everys[-1])])),
            jnp.asarray(np.concatenate([rests, np.full(pad, rests[-1])])),
            self._factor,
            **self._options,
        )
        out = tuple(np.asarray(x)[:k] for x in (ev.safe, ev.margin, ev.rest_time))
        return (*out, int(ev.flags)) if flags else out

    def least_rest(self, everys, r_hi: float, resolution: float):
        """Per candidate `every`: the least safe rest (s, rounded up to `resolution`; `inf`
        where even `r_hi` is not safe), by bisection on all candidates at once."""
        everys = np.asarray(everys, dtype=np.int64)
        lo = np.zeros(len(everys))
        hi = np.full(len(everys), float(r_hi))
        safe_hi = self(everys, hi)[0]
        for _ in range(_BISECTIONS):
            if np.all(hi - lo <= resolution / 4):
                break
            mid = (lo + hi) / 2
            safe = self(everys, mid)[0]
            hi, lo = np.where(safe, mid, hi), np.where(safe, lo, mid)
        rounded = np.ceil(hi / resolution - 1e-9) * resolution
        # Check the rounded rests (safe is monotone in the rest, but a rounded-up rest also
        # moves the later phases: keep it only where it is safe, else one step up).
        ok = self(everys, rounded)[0]
        rounded = np.where(ok, rounded, rounded + resolution)
        return np.where(safe_hi, rounded, np.inf), np.where(safe_hi, hi, np.inf)

    def most_cycles(self, rest: float, c_max: int) -> tuple[int, bool]:
        """The most cycles between rests of `rest` s that keep the shift safe (0 if not even
        one), by a `LANES`-ary search, and whether `c_max` itself is safe (the edge)."""
        lo, hi = 0, c_max + 1  # safe(lo) (0: nothing to check), unsafe(hi)
        while hi - lo > 1:
            cand = np.unique(np.linspace(lo, hi, LANES + 2)[1:-1].astype(np.int64))
            cand = cand[(cand > lo) & (cand < hi)]
            if len(cand) == 0:
                break
            safe = self(cand, np.full(len(cand), rest))[0]
            unsafe = cand[~safe]
            hi = int(unsafe.min()) if len(unsafe) else hi
            safe_below = cand[safe & (cand < hi)]
            lo = int(safe_below.max()) if len(safe_below) else lo
        return lo, lo == c_max


def candidates(period: float, cycles_in_shift: int, max_every: int | None) -> np.ndarray:
    """The default candidates for the cycles between rests (at most `LANES`)."""
    by_time = [math.floor(60.0 * m / period + 1e-9) for m in CANDIDATE_MINUTES]
    top = cycles_in_shift if max_every is None else min(max_every, cycles_in_shift)
    out = sorted({c for c in (*CANDIDATE_CYCLES, *by_time) if 1 <= c <= top})
    return np.asarray(out[:LANES] or [1], dtype=np.int64)


def search(
    task, operator, model, strength, *, mode, mvc_c, every_cycles, rest_s, margin,
    max_every_cycles, resolution,
):  # fmt: skip
    """The least-rest schedule for a three-compartment model (see `design_rest`):
    `(every, rest, bound, family, edge, fast)` with `fast` the engine's `(least margin,
    margin per group (2, 2), rest in the shift)` for it. Raises the engine's problem (an
    invalid task) as a `ValueError`."""
    s = Searcher(
        task, operator, model, strength, 1.0 + margin, mode=mode, mvc_c=mvc_c, pieces=PIECES,
        nodes=NODES, max_roots=MAX_ROOTS,
    )  # fmt: skip
    period, duration = float(task.period), float(task.duration)
    cycles_in_shift = max(1, math.floor(duration / period))
    safe0, _, _, flags = s([s.no_rest], [0.0], flags=True)
    raise_flags(flags, MAX_ROOTS)

    def fast(every, rest):
        _, m, total = s([every], [rest])
        return float(m[0].min()), m[0], float(total[0])

    if safe0[0]:
        return 0, 0.0, 0.0, "none", True, fast(s.no_rest, 0.0)
    if rest_s is not None and every_cycles is None:
        c_max = min(max_every_cycles or cycles_in_shift, cycles_in_shift)
        every, edge = s.most_cycles(float(rest_s), c_max)
        if every == 0:
            raise rest_too_short(rest_s, margin)
        return every, float(rest_s), float(rest_s), "rest", edge, fast(every, float(rest_s))
    if every_cycles is not None:
        cands = np.asarray([every_cycles], dtype=np.int64)
    else:
        cands = candidates(period, cycles_in_shift, max_every_cycles)
    rounded, bound = s.least_rest(cands, duration, resolution)
    fin = np.isfinite(rounded)
    if not fin.any():
        raise no_rest_helps(cands, margin)
    cands, rounded, bound = cands[fin], rounded[fin], bound[fin]
    safe, _, total = s(cands, rounded)
    total = np.where(safe, total, np.inf)
    best = least_total(total)
    every, rest = int(cands[best]), float(rounded[best]) + 0.0
    return every, rest, float(bound[best]), "every", rest == 0.0, fast(every, rest)

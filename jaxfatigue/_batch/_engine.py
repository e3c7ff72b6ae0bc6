"""One sweep case, checked and evaluated inside `jit`: invalid inputs are flagged and replaced
by a safe case, so that they can never abort the batch or put NaN into the other cases."""

import dataclasses
import functools
import math
from collections.abc import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from .._body._anthropometry import winter_operator
from .._body._kinematics import (
    cos_elbow,
    path_reachable,
    reach_bounds,
    shoulder_angle,
    shoulder_trig,
)
from .._body._strength import ChaffinStrength, ScaledStrength
from .._fatigue._models import get_model
from .._solve import (
    FLAG_BODY,
    FLAG_DURATION,
    FLAG_FINITE,
    FLAG_FORCE,
    FLAG_LUNCH,
    FLAG_MODEL,
    FLAG_MVC,
    FLAG_P0,
    FLAG_PATH,
    FLAG_PF,
    FLAG_ROM,
    FLAG_ROOTS,
    MAX_ROOTS,
    RESULT_FLAGS,
    RESULTS,
    constant_mvc,
    periodic_summary_unchecked,
    simulate_compiled,
)
from .._task._trajectory import Task, lunch_start_time
from .._validation import traced_checks_off

ROM_SAMPLES = 33  # postures checked along the straight hand path
#: Torque zeros per phase (both joints together) that the fast engines' first pass refines.
#: A case with more (≈ 3 % of random reachable layouts) is flagged
#: `FLAG_ROOTS` by that pass and run again with the engines' default, `MAX_ROOTS`: a padded
#: zero slot costs its quadrature piece in every case of a vectorised batch (see
#: experiments/SWEEP_STAGES_BENCHMARK.md).
FIRST_PASS_ROOTS = 1
TASK_KEYS = (
    "p0_x",
    "p0_z",
    "pf_x",
    "pf_z",
    "push_force",
    "pull_force",
    "t_push",
    "t_pull",
    "duration",
    "tool_mass",
    "rest_duration",
    "lunch_duration",
)
BODY_KEYS = ("stature", "mass")
#: Multipliers on Chaffin's Γ_MVC per joint (one person's strength relative to the equation).
STRENGTH_KEYS = ("strength_shoulder", "strength_elbow")
_SAFE = {
    "p0_x": 0.4,
    "p0_z": 0.1,
    "pf_x": 0.6,
    "pf_z": 0.1,
    "push_force": 20.0,
    "pull_force": 10.0,
    "t_push": 5.0,
    "t_pull": 5.0,
    "duration": 2220.0,
    "tool_mass": 2.0,
    "rest_duration": 0.0,
    "lunch_duration": 0.0,
    "stature": 1.88,
    "mass": 90.0,
    "strength_shoulder": 1.0,
    "strength_elbow": 1.0,
}
OUTPUTS = ("mvc_initial", "cem_final", "risk_time", "peak_load", "torque_peak", "least_margin")


class Static(eqx.Module):
    """The compile-time options of one group of cases."""

    model: str = eqx.field(static=True)
    method: str = eqx.field(static=True)
    sex: str = eqx.field(static=True)
    mode: str = eqx.field(static=True)
    mvc: str = eqx.field(static=True)
    #: Cycles between rests (0: none). With a `rest_cycles` parameter (the periodic engine)
    #: only whether there are rests (1): the count is each case's own (traced).
    rest_every: int = eqx.field(static=True)
    n_phases: int = eqx.field(static=True)
    samples_per_phase: int = eqx.field(static=True)
    rtol: float = eqx.field(static=True)
    atol: float = eqx.field(static=True)
    max_steps: int = eqx.field(static=True)
    #: `(shoulder_min, shoulder_max, elbow_min, elbow_max)` in degrees, or `None`: no check.
    rom: tuple[float, float, float, float] | None = eqx.field(static=True, default=None)
    #: Cycles before the lunch (0: none); its length is the case's `lunch_duration`. With a
    #: `lunch_cycles` parameter (the periodic engine) only whether there is a lunch: the
    #: count is then each case's own (traced), and one program serves every lunch.
    lunch_after: int = eqx.field(static=True, default=0)
    #: Torque zeros per phase refined by the fast engines (see `FIRST_PASS_ROOTS`).
    max_roots: int = eqx.field(static=True, default=MAX_ROOTS)


def _rom_flag(task, operator, rom):
    """`FLAG_ROM` if a posture on the straight hand path (`ROM_SAMPLES` of them, as
    `postures_between` samples it for the case's reason) leaves the range of motion.

    The angles as [`inverse_kinematics`][] gives them, at a third less cost (this check is
    about a tenth of a sweep case's operations): the elbow's through its cosine, since
    `θe = arccos(cos θe)` falls as the cosine rises, so `lo ≤ θe ≤ hi` is
    `cos hi ≤ cos θe ≤ cos lo` (limits clipped to [0°, 180°]), with no `atan2`."""
    if rom is None:
        return 0
    lam = jnp.linspace(0.0, 1.0, ROM_SAMPLES)
    px = task.p0[0] + lam * (task.pf[0] - task.p0[0])
    pz = task.p0[1] + lam * (task.pf[1] - task.p0[1])
    lu, lf = operator.arm.upper_length, operator.arm.fore_length
    c = jnp.clip(cos_elbow(jnp.stack([px, pz]), operator.arm), -1.0 + 1e-15, 1.0 - 1e-15)
    s1, c1 = shoulder_trig(px, pz, lu, lf, jnp.sqrt(1.0 - c * c), c)
    theta_s = jnp.rad2deg(shoulder_angle(px, pz, s1, c1))
    cos_lo, cos_hi = (math.cos(math.radians(min(max(v, 0.0), 180.0))) for v in rom[2:])
    inside = (theta_s >= rom[0]) & (theta_s <= rom[1]) & (c <= cos_lo) & (c >= cos_hi)
    return jnp.where(jnp.all(inside), 0, FLAG_ROM)


def _build(p, st: Static, model_keys):
    task = Task(
        p0=jnp.stack([p["p0_x"], p["p0_z"]]),
        pf=jnp.stack([p["pf_x"], p["pf_z"]]),
        push_force=p["push_force"],
        pull_force=p["pull_force"],
        t_push=p["t_push"],
        t_pull=p["t_pull"],
        duration=p["duration"],
        tool_mass=p["tool_mass"],
        rest_duration=jnp.where(st.rest_every > 0, p["rest_duration"], 0.0),
        rest_every=st.rest_every,
        lunch_duration=p["lunch_duration"] if st.lunch_after else 0.0,
        lunch_after=st.lunch_after,
    )
    operator = winter_operator(p["stature"], p["mass"], sex=st.sex)
    preset = get_model(st.model).preset()
    model = eqx.tree_at(
        lambda m: [getattr(m, k) for k in model_keys], preset, [p[k] for k in model_keys]
    )
    return task, operator, model


def _input_flags(p, st: Static, model_keys):
    """Bit mask of bad inputs, and the reach bounds (m) of the case's arm."""
    flags = jnp.asarray(0)
    finite = jnp.all(jnp.stack([jnp.isfinite(v) for v in p.values()]))
    flags |= jnp.where(finite, 0, FLAG_FINITE)
    durations = jnp.stack([p["t_push"], p["t_pull"], p["duration"]])
    flags |= jnp.where(jnp.all(durations > 0) & (p["rest_duration"] >= 0), 0, FLAG_DURATION)
    if st.lunch_after:
        ends = lunch_start(p, st) + p["lunch_duration"]
        fits = (p["lunch_duration"] > 0) & (ends < p["duration"])
        flags |= jnp.where(fits, 0, FLAG_LUNCH)
    forces = jnp.stack([p["push_force"], p["pull_force"], p["tool_mass"]])
    flags |= jnp.where(jnp.all(forces >= 0), 0, FLAG_FORCE)
    if model_keys:
        flags |= jnp.where(jnp.all(jnp.stack([p[k] > 0 for k in model_keys])), 0, FLAG_MODEL)
    body_ok = (p["stature"] > 0) & (p["mass"] > 0)
    for k in STRENGTH_KEYS:
        if k in p:
            body_ok = body_ok & (p[k] > 0)
    flags |= jnp.where(body_ok, 0, FLAG_BODY)
    # Reach, with a safe body where the body itself is bad (flagged above).
    safe = {k: jnp.where(body_ok, p[k], _SAFE[k]) for k in BODY_KEYS}
    pos = {
        k: jnp.where(jnp.isfinite(p[k]), p[k], _SAFE[k]) for k in ("p0_x", "p0_z", "pf_x", "pf_z")
    }
    operator = winter_operator(safe["stature"], safe["mass"], sex=st.sex)
    task = Task(p0=jnp.stack([pos["p0_x"], pos["p0_z"]]), pf=jnp.stack([pos["pf_x"], pos["pf_z"]]))
    ok0, okf, ok_path = path_reachable(task.p0, task.pf, operator.arm)
    flags |= jnp.where(ok0, 0, FLAG_P0) | jnp.where(okf, 0, FLAG_PF)
    flags |= jnp.where(ok0 & okf & ~ok_path, FLAG_PATH, 0)
    flags |= jnp.where(ok0 & okf & ok_path, _rom_flag(task, operator, st.rom), 0)
    rmin, rmax = reach_bounds(operator.arm)
    return flags, rmin, rmax


def lunch_start(p, st: Static):
    """Clock time (s) at which a case's lunch starts (`Task.lunch_start` from the case's
    parameters, its `lunch_cycles` where it has one; NumPy or JAX arrays)."""
    n = p.get("lunch_cycles", st.lunch_after)
    every = _rest_cycles(p, st)
    every = st.rest_every if every is None else every
    return lunch_start_time(n, p["t_push"] + p["t_pull"], every, p["rest_duration"])


def _rest_cycles(p, st: Static):
    """A case's cycles between rests where the group takes them per case (a `rest_cycles`
    parameter, traced), else `None` (the static `st.rest_every`)."""
    return p["rest_cycles"] if st.rest_every and "rest_cycles" in p else None


def _mvc_flag(task, operator):
    """Whether Chaffin's capacity stays > 0 along the path (checked on 1025 points, as the
    constant-Γ_MVC variant samples it)."""
    low = constant_mvc(task, operator, ChaffinStrength(operator.sex), check=False)
    return jnp.where(jnp.all(low > 0), 0, FLAG_MVC)


def result_flag(result: RESULTS):
    """A case's engine `result` as the sweep's flag bit (0 when successful)."""
    flag = jnp.asarray(0)
    for name, bit in RESULT_FLAGS:
        flag = jnp.where(result == getattr(RESULTS, name), bit, flag)
    return flag


def evaluate_case(p: dict, st: Static, model_keys: tuple[str, ...]) -> dict:
    """Outputs of one case (joint × group `(2, 2)` each, NaN where invalid), its flags and
    the arm's reach bounds."""
    flags, rmin, rmax = _input_flags(p, st, model_keys)
    ok = flags == 0
    safe_p = {k: jnp.where(ok, v, _safe_value(k, st)) for k, v in p.items()}
    task, operator, model = _build(safe_p, st, model_keys)
    strength = ChaffinStrength(st.sex)
    if all(k in p for k in STRENGTH_KEYS):
        strength = ScaledStrength(strength, jnp.stack([safe_p[k] for k in STRENGTH_KEYS]))
    if st.method in ("periodic", "piecewise"):
        extra = {"max_phases": st.n_phases, "loop": "while"} if st.method == "piecewise" else {}
        # Traced counts, one program for every lunch and every rest schedule.
        if st.lunch_after and "lunch_cycles" in safe_p:
            extra["lunch_cycles"] = safe_p["lunch_cycles"]
        if _rest_cycles(safe_p, st) is not None:
            extra["rest_cycles"] = _rest_cycles(safe_p, st)
        s = periodic_summary_unchecked(
            task, operator, model, strength, mode=st.mode, mvc=st.mvc, max_roots=st.max_roots,
            **extra,
        )  # fmt: skip
        flags |= jnp.where(ok, result_flag(s.result), 0)
    else:
        flags |= jnp.where(ok, _mvc_flag(task, operator), 0)
        good = flags == 0
        # A case with Γ_MVC ≤ 0 somewhere would trip the solver's checks: solve a safe one.
        task, operator, model = _build(
            {k: jnp.where(good, v, _safe_value(k, st)) for k, v in safe_p.items()},
            st,
            model_keys,
        )
        s = simulate_compiled(
            task,
            operator,
            model,
            strength,
            mode=st.mode,
            mvc_mode=st.mvc,
            spp=st.samples_per_phase,
            n=st.n_phases,
            rtol=st.rtol,
            atol=st.atol,
            max_steps=st.max_steps,
            throw=False,  # no case may abort the others: a failed solve is flagged instead
        ).summary
        flags |= jnp.where(good, result_flag(s.result), 0)
    valid = flags == 0
    out = {k: jnp.where(valid, getattr(s, k), jnp.nan) for k in OUTPUTS}
    return {**out, "flags": flags, "r_min": rmin, "r_max": rmax}


def _safe_value(key: str, st: Static):
    """The stand-in for an invalid case: the paper's task and operator, the model's preset
    (a shift long enough for the group's lunch after its cycles of 10 s)."""
    if key == "duration" and st.lunch_after:
        return _SAFE["duration"] + 10.0 * st.lunch_after
    if key == "lunch_cycles":
        return float(st.lunch_after)
    if key == "rest_cycles":
        return float(st.rest_every)
    if key in _SAFE:
        return _SAFE[key]
    return getattr(get_model(st.model).preset(), key)


@functools.lru_cache(maxsize=16)
def batch_program(keys: tuple[str, ...], st: Static, model_keys: tuple[str, ...]):
    """The compiled `evaluate_case` over the cases, for one set of static options: a
    function of `params` `(len(keys), cases)`, one row per parameter named in `keys`.
    Vectorised (`vmap`), except for the piecewise engine: its cost is in the phases past a
    case's first crossing, which a batch would pay for every case, so the cases run one
    after the other (`lax.map`). A plain `jax.jit` of the array alone, cached here, so that
    a chunk's dispatch costs no pytree filtering (it is paid once per chunk)."""

    def one(col):
        return evaluate_case(dict(zip(keys, col, strict=True)), st, model_keys)

    def batch(params):
        # Bad inputs are flagged and replaced by a safe case before any Module is built, so
        # the Modules' own compiled checks could never fire: none are traced in.
        with traced_checks_off():
            if st.method == "piecewise":
                return jax.lax.map(one, params.T)
            return jax.vmap(one, in_axes=1)(params)

    return jax.jit(batch)


def run_cases(
    matrix: np.ndarray,
    keys: tuple[str, ...],
    st: Static,
    model_keys: tuple[str, ...],
    chunk: int,
    on_chunk: Callable[[int], None] | None = None,
) -> dict[str, np.ndarray]:
    """Every case (the columns of `matrix`, `(len(keys), n)`) with one set of static
    options: compiled batches of `chunk` cases sharded over the local devices, the next
    chunk dispatched before the previous one is fetched. `on_chunk(m)` after each chunk of
    `m` cases. Returns NumPy arrays with a leading axis `n` (outputs `(n, 2, 2)`, `flags`,
    `r_min`, `r_max`).

    The fast engines run in two passes: all cases refining `FIRST_PASS_ROOTS` torque zeros
    per phase, then the few that have more (flagged `FLAG_ROOTS` alone) with
    `st.max_roots`. A case's outputs do not depend on the pass (a zero slot left empty is a
    piece of zero width, which adds nothing to a sum and repeats a sample)."""
    if st.method == "ode" or st.max_roots <= FIRST_PASS_ROOTS:
        return _run_chunks(matrix, keys, st, model_keys, chunk, on_chunk)
    first = dataclasses.replace(st, max_roots=FIRST_PASS_ROOTS)
    out = _run_chunks(matrix, keys, first, model_keys, chunk, on_chunk)
    again = np.flatnonzero(out["flags"] == FLAG_ROOTS)
    if len(again):
        res = _run_chunks(matrix[:, again], keys, st, model_keys, chunk)
        for k in out:
            out[k][again] = res[k]
    return out


def _run_chunks(
    matrix: np.ndarray,
    keys: tuple[str, ...],
    st: Static,
    model_keys: tuple[str, ...],
    chunk: int,
    on_chunk: Callable[[int], None] | None = None,
) -> dict[str, np.ndarray]:
    """[`run_cases`][] for one pass."""
    devices = jax.local_devices()
    chunk = -(-int(chunk) // len(devices)) * len(devices)
    mesh = Mesh(np.array(devices), ("cases",))
    sharding = NamedSharding(mesh, PartitionSpec(None, "cases"))  # (parameter, case)
    n = matrix.shape[1]
    out = {k: np.full((n, 2, 2), np.nan) for k in OUTPUTS}
    out["flags"] = np.zeros(n, dtype=np.int64)
    out["r_min"], out["r_max"] = np.zeros(n), np.zeros(n)
    pending = None
    program = batch_program(keys, st, model_keys)
    with jax.enable_x64(True):
        for start in range(0, n + chunk, chunk):
            sel = np.arange(start, min(start + chunk, n))
            running = None
            if len(sel):
                pad = np.concatenate([sel, np.full(chunk - len(sel), sel[0])])
                batch = jax.device_put(np.asarray(matrix[:, pad], dtype=float), sharding)
                running = (sel, program(batch))
            if pending is not None:
                done, res = pending[0], jax.device_get(pending[1])
                for k in out:
                    out[k][done] = res[k][: len(done)]
                if on_chunk is not None:
                    on_chunk(len(done))
            pending = running
    return out


def rom_limits(rom) -> tuple[float, float, float, float] | None:
    """A [`RangeOfMotion`][] as [`Static`][]'s `rom`: `(shoulder_min, shoulder_max,
    elbow_min, elbow_max)` in degrees (`None`: no check)."""
    if rom is None:
        return None
    return tuple(
        float(getattr(rom, f"{j}_{e}")) for j in ("shoulder", "elbow") for e in ("min", "max")
    )


def run_groups(
    matrix: np.ndarray,
    keys: tuple[str, ...],
    groups: dict,
    statics: dict,
    model_keys: tuple[str, ...],
    chunk: int,
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, np.ndarray]:
    """[`run_cases`][] for every group of cases (`groups[g]`: column indices of `matrix`
    sharing the static options `statics[g]`), gathered back in case order;
    `progress(done, total)` after each chunk."""
    n = matrix.shape[1]
    done = 0

    def on_chunk(m):
        nonlocal done
        done += m
        if progress is not None:
            progress(done, n)

    if len(groups) == 1:
        ((g, idx),) = groups.items()
        if len(idx) == n and np.array_equal(idx, np.arange(n)):  # all cases, in order
            return run_cases(matrix, keys, statics[g], model_keys, chunk, on_chunk)
    out = {k: np.full((n, 2, 2), np.nan) for k in OUTPUTS}
    out["flags"] = np.zeros(n, dtype=np.int64)
    out["r_min"], out["r_max"] = np.zeros(n), np.zeros(n)
    for g, idx in groups.items():
        res = run_cases(matrix[:, idx], keys, statics[g], model_keys, chunk, on_chunk)
        for k in out:
            out[k][idx] = res[k]
    return out

"""The one result type of both engines: `Summary` (per joint × group outcomes of a task) and
`RESULTS`, the enumeration of what can go wrong inside a compiled engine, with its messages
(as diffrax's `RESULTS`). The engines' internal problem bits map onto it here."""

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Float, Int

from .._repr import values_repr
from .._validation import is_traced


class RESULTS(eqx.Enumeration):
    """What happened inside an engine: `RESULTS.successful`, or the first problem it found
    (in this order of precedence). `RESULTS[result]` is the message; compare with `==`
    (`summary.result == jaxfatigue.RESULTS.successful`), also under `jit` and `vmap`."""

    successful = ""
    mvc_start = "Γ_MVC (Chaffin capacity at the start postures) must be > 0 N·m"
    mvc_path = "Γ_MVC (Chaffin capacity along the path) must be > 0 N·m"
    max_phases_short = "max_phases is smaller than the number of phases the work needs"
    torque_zeros = (
        "a joint torque changes sign in a phase more often than max_roots allows (the zeros "
        "of both joints together; the periodic quadrature's cuts): raise max_roots or use "
        "simulate"
    )
    max_steps_reached = (
        "the ODE solve failed (maximum number of solver steps reached): pass max_steps= or a "
        "larger rtol"
    )
    piecewise_model = (
        "method='piecewise' needs a three-compartment model with LD == LR and real regime "
        "eigenvalues: use method='ode' (simulate or sweep)"
    )
    piecewise_switches = (
        "method='piecewise' found more load/capacity crossings in a piece than it locates (a "
        "load that dips across the capacity within ~0.2 s): use method='ode' (simulate or "
        "sweep)"
    )


RESULTS.__module__ = "jaxfatigue"  # its repr: `jaxfatigue.RESULTS<message>`

#: The names of `RESULTS`' items, in order (for `repr` and the sweep's reason table).
RESULT_NAMES = (
    "successful",
    "mvc_start",
    "mvc_path",
    "max_phases_short",
    "torque_zeros",
    "max_steps_reached",
    "piecewise_model",
    "piecewise_switches",
)

# The problem bits, one vocabulary: those of an engine (a phase's samples and the piecewise
# shift combine them with `|`; `result_from_flags` turns them into a `RESULTS` item) and those
# a batch case adds for its inputs (`_batch`); `RESULT_FLAGS` pairs each engine `RESULTS` item
# with its bit, and a batch case's reason for an engine bit is that item's message.
FLAG_P0, FLAG_PF, FLAG_PATH = 1, 2, 4  # a batch case's p0, pf, path out of reach
FLAG_DURATION, FLAG_FORCE, FLAG_MODEL, FLAG_BODY = 8, 16, 32, 64  # its inputs out of range
FLAG_MVC = 128  # Γ_MVC ≤ 0 at a sample of the path
FLAG_ROOTS = 256  # more torque sign changes in a phase than the quadrature cuts at
FLAG_FINITE = 512  # a batch case's input is not finite
FLAG_SOLVE = 1024  # the ODE solve failed (step budget): this case only
FLAG_ROM = 2048  # a posture on the path leaves the joints' range of motion
FLAG_SWITCHES = 4096  # more regime switches in a piece than the piecewise engine locates
FLAG_ENGINE = 8192  # LD != LR, or regime M's eigenvalues not real
FLAG_LUNCH = 16384  # the lunch does not end before the shift does
FLAG_PHASES = 32768  # the ODE engine's phase budget is short of the case's phases
#: The engines' `RESULTS` items and their bits (two items share `FLAG_MVC`).
RESULT_FLAGS = (
    ("mvc_start", FLAG_MVC),
    ("mvc_path", FLAG_MVC),
    ("torque_zeros", FLAG_ROOTS),
    ("piecewise_model", FLAG_ENGINE),
    ("piecewise_switches", FLAG_SWITCHES),
    ("max_steps_reached", FLAG_SOLVE),
    ("max_phases_short", FLAG_PHASES),
)


def first_result(*conditions) -> RESULTS:
    """The first `RESULTS` item of `(item, condition)` pairs whose condition holds (in the
    order given), `RESULTS.successful` if none."""
    result = RESULTS.successful
    for item, cond in reversed(conditions):
        result = RESULTS.where(cond, item, result)
    return result


def either(first: RESULTS, then: RESULTS) -> RESULTS:
    """`first` unless it is successful, else `then`."""
    return RESULTS.where(first == RESULTS.successful, then, first)


def result_from_flags(flags: Int[Array, "*batch"]) -> RESULTS:
    """The `RESULTS` item of a periodic engine's problem bits (the first in precedence)."""
    return first_result(
        (RESULTS.mvc_path, (flags & FLAG_MVC) > 0),
        (RESULTS.torque_zeros, (flags & FLAG_ROOTS) > 0),
        (RESULTS.piecewise_model, (flags & FLAG_ENGINE) > 0),
        (RESULTS.piecewise_switches, (flags & FLAG_SWITCHES) > 0),
    )


def raise_result(out, result: RESULTS, detail: dict | None = None):
    """Raise `result`'s message as a `ValueError` when it is concrete and not successful, or
    attach it to `out` as an Equinox runtime error when it is traced (a caller's `jit`).
    `detail[name]`: text appended to item `name`'s message in the eager error."""
    if is_traced(result):
        return result.error_if(out, result != RESULTS.successful)
    if not bool(jnp.all(result == RESULTS.successful)):
        name = result_name(result)
        raise ValueError(RESULTS[result] + (detail or {}).get(name, ""))
    return out


def roots_detail(max_roots: int) -> dict:
    """The eager errors' detail for the periodic engines (see `raise_result`)."""
    return {"torque_zeros": f" (max_roots={max_roots})"}


def raise_flags(flags: int, max_roots: int) -> None:
    """Raise a periodic engine's concrete problem bits as the `ValueError` of their
    `RESULTS` item (nothing if there are none)."""
    raise_result(None, result_from_flags(jnp.asarray(flags)), roots_detail(max_roots))


def result_name(result: RESULTS) -> str:
    """The name of a concrete scalar `RESULTS` item (`"successful"`, `"mvc_path"`, …)."""
    for name in RESULT_NAMES:
        if bool(jnp.all(result == getattr(RESULTS, name))):
            return name
    raise ValueError(f"not a scalar RESULTS item: {result!r}")


class Summary(eqx.Module):
    """The outcome of a task per joint and muscle group (arrays `(2, 2)`: rows
    shoulder/elbow, columns push/pull), from [`jaxfatigue.simulate`][] (its `summary`) and
    [`jaxfatigue.periodic_summary`][] alike. A field an engine cannot give is NaN there
    (said below).

    - `mvc_initial`: Γcem(0), N·m.
    - `cem_final`: Γcem at the end of the work, N·m.
    - `torque_peak`: the largest load Γ_joint while the group works, N·m (signed in
      `phase_signed` mode; 0 for a group that never works).
    - `risk_time`: first time (s) the working group's Γcem falls to its Γ_joint; `inf` when
      not reached within the work time (its derivative is then 0). A sawtooth in the task's
      parameters: a change can move the first crossing to the cycle before (a jump of up to
      one cycle), and between jumps it moves within its cycle, so its derivative is that
      within-cycle slope, not the trend over cycles (paper's task, d/d push force: 1 s/N
      against 32 s/N); for the trend differentiate `risk_cycles`.
    - `elbow_displacement`: elbow motion `[dx, dz]` (m) when the hand goes from P0 to Pf
      (shape `(2,)`).
    - `least_margin`: the least safety margin `Γcem/Γ_joint − 1` over the work's samples
      where the group carries load, dimensionless: ≤ 0 once the risk is reached; `inf` for
      a group that never carries load. `simulate` takes it at its `samples_per_phase`
      samples per phase (denser samples can only lower it); the periodic path at its
      Gauss–Lobatto nodes (≈ 45 per phase, phases cut at the torque zeros). The
      three-compartment periodic engine gives NaN for a group that reaches its risk within
      the shift (the margin is then ≤ 0; `simulate` gives its value).
    - `peak_load`: the largest relative load Γ_joint/Γ_MVC while the group works,
      dimensionless (0 if never): at `simulate`'s samples, or the periodic path's nodes.
    - `cycle_integral`: `∫ Γ_joint/Γ_MVC dt` over one cycle (s) while the group works (the
      per-cycle decay of `log Γcem` is `k` times it for Ma's model). Periodic path only:
      NaN from `simulate`.
    - `risk_cycles`: the real-valued number of cycles at which the risk is first reached,
      ignoring the shift's end (`inf` if never); smooth in the task, for optimisation (× the
      cycle's time, rests included, for a trend in seconds). The three-compartment periodic
      engine counts within the shift only (`inf` beyond it). Periodic path only: NaN from
      `simulate`.
    - `result`: a [`jaxfatigue.RESULTS`][] item, `RESULTS.successful` unless the engine
      found a problem (Γ_MVC ≤ 0, a failed solve, …). With the default `throw=True` a
      problem is raised instead; with `throw=False` the summary is returned and `result`
      says what went wrong (its numbers are then not to be used).
    """

    mvc_initial: Float[Array, "2 2"]
    cem_final: Float[Array, "2 2"]
    torque_peak: Float[Array, "2 2"]
    risk_time: Float[Array, "2 2"]
    elbow_displacement: Float[Array, "2"]
    least_margin: Float[Array, "2 2"]
    peak_load: Float[Array, "2 2"]
    cycle_integral: Float[Array, "2 2"]
    risk_cycles: Float[Array, "2 2"]
    result: RESULTS

    def __repr__(self) -> str:
        units = {"mvc_initial": "N·m", "cem_final": "N·m", "torque_peak": "N·m"}
        units.update(risk_time="s", elbow_displacement="m", cycle_integral="s")
        (code,) = jax.tree_util.tree_leaves(self.result)
        if is_traced(code) or jnp.ndim(code):
            shown = repr(self.result)
        else:
            shown = f"RESULTS.{result_name(self.result)}"
        return values_repr(self, units, {"result": shown})

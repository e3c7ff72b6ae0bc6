"""`endurance_time`: how long a sustained isometric hold can last, integrated with diffrax."""

import math
from typing import Literal

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import optimistix as optx
from jaxtyping import Array, ArrayLike, Float, Int

from ..._fatigue._ma import AbstractFatigueModel
from ..._validation import check, check_choice, is_traced, warn_if_float32
from ._tolerances import Tolerances, tolerance_options

JOINT_INDEX = {"shoulder": 0, "elbow": 1}

#: Default horizon of an endurance solve: 24 h, in s.
DEFAULT_HORIZON = 24 * 3600.0
#: A hold whose state changes slower than this (per s, every component) with capacity to spare
#: is at a stable equilibrium: it lasts indefinitely.
STEADY_RATE = 1e-7
#: Default step budget of an endurance solve.
DEFAULT_MAX_STEPS = 100_000


def joint_index(joint: "str | int | Int[ArrayLike, '']") -> "int | Int[Array, '']":
    """`0` for `"shoulder"`, `1` for `"elbow"`; integers (or integer arrays) pass through."""
    if isinstance(joint, str):
        if joint not in JOINT_INDEX:
            raise ValueError(f"joint must be 'shoulder' or 'elbow', got {joint!r}")
        return JOINT_INDEX[joint]
    return joint


@eqx.filter_jit
def endurance_time_compiled(model, joint, f, horizon, rtol, atol, max_steps, adjoint, throw=True):
    model = model.validated()
    f = check("relative_load", f, lambda v: (v > 0) & (v <= 1), "in (0, 1]")
    # One group per joint (the models broadcast over the group axis), capacities relative to
    # the MVC: shape (2, 1).
    mvc = jnp.ones((2, 1))
    load = jnp.full((2, 1), f)
    active = jnp.ones((2, 1), dtype=bool)
    y0 = model.initial_state(mvc)

    def margin(y):  # the hold fails when the capacity falls to the load
        return model.capacity(y, mvc)[joint, 0] - f

    def vector_field(t, y, args):
        return model.vector_field(y, load, mvc, active)

    def at_equilibrium(t, y, args, **kw):  # a stable hold: the state no longer moves
        rates = jax.tree_util.tree_leaves(vector_field(t, y, args))
        still = jnp.max(jnp.stack([jnp.max(jnp.abs(r[joint])) for r in rates])) <= STEADY_RATE
        return still & (margin(y) > 0)

    equilibrium = model.sustained_capacity(load)
    if equilibrium is None:  # unknown: watch for a numerical equilibrium
        held = jnp.asarray(False)
        events = (lambda t, y, args, **kw: margin(y), at_equilibrium) if model.recovers else None
    else:  # known exactly: a load below the equilibrium capacity is held indefinitely
        held = equilibrium[joint, 0] > f
        events = None
    if events is None:
        events = (lambda t, y, args, **kw: margin(y),)
    # A held load needs no solve: integrate over a token interval instead.
    t1 = jnp.where(held, horizon * 1e-9, horizon)
    # Ma2009's log-capacity changes linearly under a static load: a first step of 1 % of
    # the horizon or of the hold's own time scale (its closed-form time, where the model has
    # one), whichever is shorter, is accepted at once and is much cheaper than diffrax's
    # initial-step heuristic. A step past the hold's end (a long horizon, a short hold)
    # would leave the event's root find a dense interpolant too coarse to locate it.
    # Models that recover move on their own time scales: the heuristic.
    dt0 = None
    if not model.recovers:
        times = [model.hold_endurance_time(j, f) for j in (0, 1)]
        dt0 = horizon / 100.0
        if times[0] is not None:
            scale = jnp.stack(times)[joint]  # the joint may be traced
            scale = jnp.where(jnp.isfinite(scale) & (scale > 0), scale, horizon)
            dt0 = jax.lax.stop_gradient(jnp.minimum(dt0, scale / 10.0))  # a step, not a value
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(vector_field),
        diffrax.Tsit5(),
        t0=0.0,
        t1=t1,
        dt0=dt0,
        y0=y0,
        saveat=diffrax.SaveAt(t1=True),
        stepsize_controller=diffrax.PIDController(rtol=rtol, atol=atol),
        event=diffrax.Event(events, root_finder=optx.Newton(rtol=rtol, atol=atol * horizon)),
        max_steps=max_steps,
        adjoint=adjoint,
        throw=False,
    )
    failed = sol.event_mask[0] & ~held
    # The event's time must be a root of the margin (to the root find's tolerance, on the
    # capacity's scale of 1): otherwise it is a broken solve, never a number.
    missed = failed & (jnp.abs(margin(jax.tree_util.tree_map(lambda y: y[-1], sol.ys))) > 1e-6)
    steady = (sol.event_mask[1] if len(events) > 1 else False) | held
    broken = ((sol.result != diffrax.RESULTS.successful) & ~failed & ~steady) | missed
    if throw:
        sol = eqx.error_if(
            sol,
            broken,
            "endurance_time: the solve failed (maximum number of solver steps reached, or "
            "the hold's end could not be located; pass tolerances=Tolerances(max_steps=...) or "
            "a shorter horizon)",
        )
    failed_at_start = margin(y0) <= 0  # load at or above the fresh capacity: no hold at all
    reached = failed | failed_at_start
    et = jnp.where(failed_at_start, 0.0, sol.ts[-1])
    # Without `throw` (inside a fit) a failed solve is an infinite time, which a line search
    # rejects, rather than an error that would end the whole optimisation.
    return jnp.where(reached & ~broken, et, jnp.inf)


def endurance_time(
    model: AbstractFatigueModel,
    joint: "str | int | Int[ArrayLike, '']",
    relative_load: Float[ArrayLike, ""],
    *,
    horizon: float = DEFAULT_HORIZON,
    tolerances: Tolerances | None = None,
    adjoint: diffrax.AbstractAdjoint | None = None,
    method: Literal["ode", "exact"] = "ode",
) -> Float[Array, ""]:
    """Endurance time of a sustained isometric hold at a fraction `relative_load` of the MVC:
    the first time the joint's capacity Γcem falls to the load. Integrated with diffrax (Tsit5,
    adaptive steps) and located by a diffrax event with a Newton root find on the dense
    solution, so it is differentiable (implicit-function theorem through optimistix, and
    through the solve) in `relative_load` and every model parameter. For Ma's model it equals
    the closed form `MET = −ln f / (k f)` (Ma et al. 2009).

    **Arguments:**

    - `model`: a fatigue model (e.g. [`jaxfatigue.Ma2009`][]); the joint's parameters apply.
    - `joint`: `"shoulder"`, `"elbow"`, or its index 0 / 1 (may be traced).
    - `relative_load`: f = Γ_joint / Γ_MVC in (0, 1] (dimensionless).
    - `horizon`: longest hold considered, s (default 24 h).
    - `tolerances`: the solver's [`jaxfatigue.Tolerances`][] on the relative capacity
      (default 1e-10 in float64, 1e-6 in float32; the event time is located to the same
      relative tolerance) and its step budget (default 100,000).
    - `adjoint`: diffrax adjoint (default `RecursiveCheckpointAdjoint` for `jax.grad`); pass
      `diffrax.ForwardMode()` for `jax.jvp`, `jax.jacfwd` and second order (see
      **Derivatives**).
    - `method`: `"ode"` (default) integrates as above; `"exact"` uses the model's closed
      form ([`jaxfatigue.AbstractFatigueModel.hold_endurance_time`][]: Ma2009, MaRecovery,
      ThreeCompartment), much cheaper (no solve; what `fit_population` samples with) and
      equal to the ODE's time to the solver's tolerance; `horizon` then does not apply.

    **Returns:** the endurance time, s (scalar); `0` for `f = 1` where the model fails at once;
    `inf` when the load is held indefinitely (it lies below the capacity of the model's
    stable equilibrium, [`jaxfatigue.AbstractFatigueModel.sustained_capacity`][]: for the
    3CC the ODE's threshold `TL = R / (R + F LD / (LD + F))`, slightly above the closed
    form's `R / (F + R)`; for `MaRecovery(recover_while_working=True)` `f < R / (k f + R)`)
    or when it outlasts `horizon` (Ma2009 at small loads: `MET = −ln f / (k f)` can exceed
    24 h). Models without a known equilibrium are watched for a numerical one (every state
    rate below 1e-7 s⁻¹).

    **Derivatives.** With `method="ode"`: first order by `jax.grad`/`jax.jacrev` (default
    adjoint) or `jax.jvp`/`jax.jacfwd` (`adjoint=diffrax.ForwardMode()`); second order only as
    `jax.jacfwd(jax.jacfwd(...))` with `ForwardMode`. `jax.hessian` and
    `jax.jacrev(jax.jacrev(...))` raise (the event's located time is a `while_loop` with a
    dynamic trip count, which JAX cannot reverse twice); use `method="exact"` for them, whose
    closed form supports every mode. A load held indefinitely (`inf`) has derivative 0.

    **Raises:** `ValueError` if `relative_load` is not in (0, 1] or `joint` is unknown, for
    the model's own invalid parameters, and for `method="exact"` with a model that has no
    closed form.

    **References:** L. Ma, D. Chablat, F. Bennis, W. Zhang, Int. J. Ind. Ergon.
    39(1):211-220, 2009, doi:10.1016/j.ergon.2008.04.004.
    """
    warn_if_float32()
    j = joint_index(joint)
    if not is_traced(j) and int(j) not in (0, 1):
        raise ValueError(f"joint must be 'shoulder' (0) or 'elbow' (1), got {joint!r}")
    f = jnp.asarray(relative_load, dtype=float)
    if not is_traced(f):
        check("relative_load", f, lambda v: (v > 0) & (v <= 1), "in (0, 1]")
    if not (isinstance(horizon, int | float) and horizon > 0):
        raise ValueError(f"horizon must be > 0 s, got {horizon!r}")
    if not math.isfinite(horizon):
        raise ValueError(f"horizon must be finite (> 0 s), got {horizon!r}")
    tolerances = tolerance_options(tolerances)
    check_choice("method", method, ("ode", "exact"))
    if method == "exact":
        if is_traced(j):
            raise ValueError("endurance_time(method='exact') needs a concrete joint (0 or 1)")
        f = check("relative_load", f, lambda v: (v > 0) & (v <= 1), "in (0, 1]")
        et = model.validated().hold_endurance_time(int(j), f)
        if et is None:
            raise ValueError(
                f"endurance_time(method='exact'): {type(model).__name__} has no closed-form "
                "hold endurance time; use method='ode'"
            )
        return et
    rtol, atol = tolerances.resolved()
    max_steps = DEFAULT_MAX_STEPS if tolerances.max_steps is None else tolerances.max_steps
    adjoint = diffrax.RecursiveCheckpointAdjoint() if adjoint is None else adjoint
    return endurance_time_compiled(
        model, jnp.asarray(j), f, float(horizon), rtol, atol, max_steps, adjoint
    )

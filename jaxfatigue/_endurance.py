"""`endurance_time`: how long a sustained isometric hold can last, integrated with diffrax."""

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import optimistix as optx
from jaxtyping import Array, ArrayLike, Float, Int

from ._fatigue import AbstractFatigueModel
from ._validation import check, is_traced

JOINT_INDEX = {"shoulder": 0, "elbow": 1}

#: Default horizon of an endurance solve: 24 h, in s.
DEFAULT_HORIZON = 24 * 3600.0
#: A hold whose state changes slower than this (per s, every component) with capacity to spare
#: is at a stable equilibrium: it lasts indefinitely.
STEADY_RATE = 1e-7


def joint_index(joint: "str | int | Int[ArrayLike, '']") -> "int | Int[Array, '']":
    """`0` for `"shoulder"`, `1` for `"elbow"`; integers (or integer arrays) pass through."""
    if isinstance(joint, str):
        if joint not in JOINT_INDEX:
            raise ValueError(f"joint must be 'shoulder' or 'elbow', got {joint!r}")
        return JOINT_INDEX[joint]
    return joint


@eqx.filter_jit
def _endurance_time(model, joint, f, horizon, rtol, atol, max_steps, adjoint, throw=True):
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

    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(vector_field),
        diffrax.Tsit5(),
        t0=0.0,
        t1=horizon,
        # A first step of 1 % of the horizon: accepted at once where the state moves slowly
        # (Ma's log-capacity changes linearly under a static load), otherwise cut back by
        # the controller; much cheaper here than diffrax's initial-step heuristic.
        dt0=horizon / 100.0,
        y0=y0,
        saveat=diffrax.SaveAt(t1=True),
        stepsize_controller=diffrax.PIDController(rtol=rtol, atol=atol),
        event=diffrax.Event(
            (lambda t, y, args, **kw: margin(y), at_equilibrium)
            if model.recovers
            else (lambda t, y, args, **kw: margin(y),),
            root_finder=optx.Newton(rtol=rtol, atol=atol * horizon),
        ),
        max_steps=max_steps,
        adjoint=adjoint,
        throw=False,
    )
    failed = sol.event_mask[0]
    steady = sol.event_mask[1] if model.recovers else False
    broken = (sol.result != diffrax.RESULTS.successful) & ~failed & ~steady
    if throw:
        sol = eqx.error_if(sol, broken, "endurance_time: the solve failed (raise max_steps?)")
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
    rtol: float | None = None,
    atol: float | None = None,
    max_steps: int = 100_000,
    adjoint: diffrax.AbstractAdjoint | None = None,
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
    - `rtol`, `atol`: solver tolerances on the relative capacity (default 1e-10 in float64,
      1e-6 in float32); the event time is located to the same relative tolerance.
    - `max_steps`: solver step budget.
    - `adjoint`: diffrax adjoint (default `RecursiveCheckpointAdjoint` for `jax.grad`); pass
      `diffrax.ForwardMode()` for `jax.jvp`, `jax.jacfwd` and Hessians.

    **Returns:** the endurance time, s (scalar); `0` for `f = 1` where the model fails at once,
    `inf` when the hold outlasts `horizon` or reaches a stable equilibrium with capacity to
    spare (every state rate below 1e-7 s⁻¹: a load held indefinitely, e.g. 3CC below
    `TL = R / (F + R)`).

    **Raises:** `ValueError` if `relative_load` is not in (0, 1] or `joint` is unknown, and for
    the model's own invalid parameters.

    **References:** L. Ma, D. Chablat, F. Bennis, W. Zhang, Int. J. Ind. Ergon.
    39(1):211-220, 2009, doi:10.1016/j.ergon.2008.04.004.
    """
    j = joint_index(joint)
    if not is_traced(j) and int(j) not in (0, 1):
        raise ValueError(f"joint must be 'shoulder' (0) or 'elbow' (1), got {joint!r}")
    f = jnp.asarray(relative_load, dtype=float)
    if not is_traced(f):
        check("relative_load", f, lambda v: (v > 0) & (v <= 1), "in (0, 1]")
    if not horizon > 0:
        raise ValueError(f"horizon must be > 0 s, got {horizon!r}")
    default_tol = 1e-10 if jax.config.jax_enable_x64 else 1e-6
    rtol = default_tol if rtol is None else float(rtol)
    atol = default_tol if atol is None else float(atol)
    adjoint = diffrax.RecursiveCheckpointAdjoint() if adjoint is None else adjoint
    return _endurance_time(
        model, jnp.asarray(j), f, float(horizon), rtol, atol, int(max_steps), adjoint
    )

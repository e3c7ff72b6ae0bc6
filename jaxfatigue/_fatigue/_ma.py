"""Muscle fatigue models: the interface and Ma's model (Ma et al. 2009)."""

import abc
from typing import ClassVar

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Bool, Float, PyTree

from .._validation import as_float_array, check, positive


class AbstractFatigueModel(eqx.Module):
    """A fatigue model for the shoulder and elbow muscle groups.

    Every array is joint × group, shape `(2, 2)`: rows `[shoulder, elbow]`, columns
    `[push, pull]`. A model has a state, initialised from the groups' initial capacity, a
    vector field (per second) and a map from state to capacity Γcem (N·m).
    """

    @abc.abstractmethod
    def initial_state(self, mvc0: Float[Array, "2 2"]) -> PyTree:
        """State at t = 0 given each group's initial capacity Γcem(0) (N·m)."""

    @abc.abstractmethod
    def vector_field(
        self,
        state: PyTree,
        load: Float[Array, "2 2"],
        mvc: Float[Array, "2 2"],
        active: Bool[Array, "2 2"],
    ) -> PyTree:
        """Time derivative of the state (per second) for the groups' loads Γ_joint (N·m),
        their current Γ_MVC (N·m) and which groups are working."""

    @abc.abstractmethod
    def capacity(self, state: PyTree, mvc: Float[Array, "2 2"]) -> Float[Array, "2 2"]:
        """Current capacity Γcem (N·m) of each group, given its current Γ_MVC (N·m); models
        whose state is a fraction of the motor-unit pool scale by it."""

    def validated(self) -> "AbstractFatigueModel":
        """The model with its parameter checks compiled in when traced (default: itself)."""
        return self

    def sustained_capacity(self, relative_load: Float[Array, "2 1"]) -> Float[Array, "2 1"] | None:
        """Relative capacity Γcem/Γ_MVC (per joint, shape `(2, 1)`) at the stable equilibrium
        that a sustained isometric load `relative_load` (fraction of MVC) settles to, or
        `-inf` where the load always fails (no equilibrium with capacity to spare). The
        capacity must fall monotonically towards it, so that a load held below it is held
        indefinitely and [`jaxfatigue.endurance_time`][] can say so exactly.

        Default `None`: unknown, and `endurance_time` then watches the state's rates for a
        numerical equilibrium instead (every rate below 1e-7 s⁻¹), which can misjudge loads
        just above the threshold."""
        return None

    def hold_endurance_time(
        self, joint: int, relative_load: Float[ArrayLike, ""]
    ) -> Float[Array, ""] | None:
        """The exact endurance time (s) of a sustained isometric hold at `relative_load`
        (fraction of the MVC, in (0, 1]) for joint `joint` (0 shoulder, 1 elbow, a Python
        int), written in closed form or as a root of one, or `None` when the model has
        none (then [`jaxfatigue.endurance_time`][] integrates the ODE). `0` at
        `relative_load = 1` where the model fails at once, `inf` where the load is held
        indefinitely. Differentiable in the load and the parameters (first order).

        Default `None`."""
        return None

    #: Solver steps per simulated second to budget for (a stiff model needs small explicit
    #: steps); `simulate` adds `steps_per_second × duration` to its default `max_steps`.
    steps_per_second: ClassVar[float] = 0.0

    #: Whether the model recovers, so that a sustained load can reach a stable equilibrium
    #: (held indefinitely); `endurance_time` watches for one only then.
    recovers: ClassVar[bool] = True

    #: Whether [`jaxfatigue.periodic_summary`][] has an exact fast path for the model (an
    #: ODE linear in Γcem: Ma2009 and MaRecovery), which `sweep` and the CLI then use.
    exact_periodic: ClassVar[bool] = False


_as_float_array = as_float_array


def _met(k_per_minute, relative_load):
    """Ma's maximum endurance time `ln(1/f) / (k f)`, s (k in min⁻¹)."""
    k = k_per_minute / 60.0
    f = jnp.asarray(relative_load, dtype=jnp.result_type(k))
    return jnp.log(1.0 / f) / (k * f)


def _checked_rates(model) -> list:
    """Each of `model._rates` (its rates, min⁻¹, declared once per class) must be > 0 and
    finite: eagerly a `ValueError` naming it, under a transformation an `eqx.error_if`
    (which acts through the returned values)."""
    return [check(n, getattr(model, n), positive, "> 0 min⁻¹") for n in model._rates]


def _validated_rates(model):
    """`model` with its checked rates (`validated()`)."""
    rates = lambda m: [getattr(m, n) for n in m._rates]  # noqa: E731
    return eqx.tree_at(rates, model, _checked_rates(model))


class Ma2009(AbstractFatigueModel):
    """Ma's fatigue model without recovery, per joint and muscle group:

    `dΓcem/dt = −k (Γ_joint / Γ_MVC(θ(t))) Γcem` while the group works, `0` otherwise.

    **Arguments:**

    - `k_shoulder`: shoulder fatigue rate, **min⁻¹** (default 0.17, the paper's value).
    - `k_elbow`: elbow fatigue rate, **min⁻¹** (default 0.24, the paper's value).

    The paper's rates are an order of magnitude below measured ones (≈ 1 min⁻¹; see
    LITERATURE.md); they are kept as the paper's preset.

    **Raises:** `ValueError` if a rate is not > 0.

    **References:** L. Ma, D. Chablat, F. Bennis, W. Zhang, *A new simple dynamic muscle fatigue
    model and its validation*, Int. J. Ind. Ergon. 39(1):211-220, 2009.
    doi:10.1016/j.ergon.2008.04.004
    """

    k_shoulder: Float[Array, ""] = eqx.field(converter=_as_float_array, default=0.17)
    k_elbow: Float[Array, ""] = eqx.field(converter=_as_float_array, default=0.24)
    recovers: ClassVar[bool] = False  # any load f > 0 is eventually failed
    exact_periodic: ClassVar[bool] = True

    _rates: ClassVar[tuple[str, ...]] = ("k_shoulder", "k_elbow")

    def __check_init__(self):
        _checked_rates(self)

    def validated(self) -> "Ma2009":
        return _validated_rates(self)

    @property
    def k_per_second(self) -> Float[Array, "2 1"]:
        """Rates in s⁻¹, shape `(2, 1)` (shoulder, elbow) to broadcast over groups."""
        return jnp.stack([self.k_shoulder, self.k_elbow])[:, None] / 60.0

    # The state is log Γcem: the ODE is linear in Γcem, so its logarithm has the right-hand
    # side −k Γ_joint/Γ_MVC, free of the state. The solver then resolves the decay exactly
    # (a constant load is integrated in a handful of steps) and Γcem stays positive.

    def initial_state(self, mvc0: Float[Array, "2 2"]) -> Float[Array, "2 2"]:
        return jnp.log(jnp.asarray(mvc0))

    def vector_field(self, state, load, mvc, active):
        rate = jnp.where(active, -self.k_per_second * load / mvc, 0.0)
        return jnp.broadcast_to(rate, jnp.shape(state))

    def capacity(self, state: Float[Array, "2 2"], mvc=None) -> Float[Array, "2 2"]:
        return jnp.exp(state)

    def sustained_capacity(self, relative_load):
        # No recovery: log Γcem falls linearly under any load > 0, which always fails.
        return jnp.full(jnp.shape(relative_load), -jnp.inf)

    def hold_endurance_time(self, joint, relative_load):
        """Ma's maximum endurance time `MET = −ln f / (k f)` (s, with k in s⁻¹)."""
        return _met((self.k_shoulder, self.k_elbow)[joint], relative_load)


class MaRecovery(AbstractFatigueModel):
    """Ma's model with recovery, per joint and muscle group:

    `dΓcem/dt = −k (Γ_joint/Γ_MVC) Γcem` while the group works and
    `dΓcem/dt = R (Γ_MVC − Γcem)` while it rests (with `recover_while_working=True`, the
    recovery term is added while working too).

    **Arguments:**

    - `k_shoulder`, `k_elbow`: fatigue rates, **min⁻¹** (default 1.0, the order of the
      measured rates in LITERATURE.md).
    - `R_shoulder`, `R_elbow`: recovery rates, **min⁻¹** (default 0.3).
    - `recover_while_working`: static; whether recovery also acts during work.

    The form follows the fatigue-and-recovery extension of Ma et al. (2010); the primary text
    was not available to us, so the exact form (recovery toward the current Γ_MVC, linear in
    the deficit) is the one the issue specifies and is tested as such, not against the paper.
    The default R is a placeholder of the right order, not a published value; fit it to data.

    **Raises:** `ValueError` if a rate is not > 0.

    **References:** L. Ma, D. Chablat, F. Bennis, W. Zhang, F. Guillaume, *A new muscle fatigue
    and recovery model and its ergonomics application in human simulation*, Virtual and
    Physical Prototyping 5(3):123-137, 2010. doi:10.1080/17452759.2010.504056
    """

    k_shoulder: Float[Array, ""] = eqx.field(converter=_as_float_array, default=1.0)
    k_elbow: Float[Array, ""] = eqx.field(converter=_as_float_array, default=1.0)
    R_shoulder: Float[Array, ""] = eqx.field(converter=_as_float_array, default=0.3)
    R_elbow: Float[Array, ""] = eqx.field(converter=_as_float_array, default=0.3)
    recover_while_working: bool = eqx.field(static=True, default=False)
    exact_periodic: ClassVar[bool] = True

    _rates: ClassVar[tuple[str, ...]] = ("k_shoulder", "k_elbow", "R_shoulder", "R_elbow")

    def __check_init__(self):
        _checked_rates(self)

    def validated(self) -> "MaRecovery":
        return _validated_rates(self)

    # State: log Γcem, as in Ma2009.
    def initial_state(self, mvc0):
        return jnp.log(jnp.asarray(mvc0))

    def vector_field(self, state, load, mvc, active):
        k = jnp.stack([self.k_shoulder, self.k_elbow])[:, None] / 60.0
        r = jnp.stack([self.R_shoulder, self.R_elbow])[:, None] / 60.0
        recovery = r * (mvc * jnp.exp(-state) - 1.0)  # d log Γcem/dt of R (Γ_MVC − Γcem)
        recovering = (~active) | self.recover_while_working
        return jnp.where(active, -k * load / mvc, 0.0) + jnp.where(recovering, recovery, 0.0)

    def capacity(self, state, mvc=None):
        return jnp.exp(state)

    def sustained_capacity(self, relative_load):
        """With `recover_while_working`, `dC/dt = −k f C + R (1 − C)` (C = Γcem/Γ_MVC) settles
        monotonically to `C* = R / (k f + R)`; without it a working group never recovers and
        every load fails."""
        if not self.recover_while_working:
            return jnp.full(jnp.shape(relative_load), -jnp.inf)
        k = jnp.stack([self.k_shoulder, self.k_elbow])[:, None]
        r = jnp.stack([self.R_shoulder, self.R_elbow])[:, None]
        return r / (k * relative_load + r)

    def hold_endurance_time(self, joint, relative_load):
        """Without recovery while working, Ma's `−ln f / (k f)`. With it, the relative
        capacity `C(t) = C* + (1 − C*) e^{−(k f + R) t}`, `C* = R / (k f + R)`, reaches `f`
        at `t = ln((1 − C*) / (f − C*)) / (k f + R)` (s, rates in s⁻¹), `inf` if `C* ≥ f`."""
        if not self.recover_while_working:
            return _met((self.k_shoulder, self.k_elbow)[joint], relative_load)
        k = (self.k_shoulder, self.k_elbow)[joint] / 60.0
        f = jnp.asarray(relative_load, dtype=jnp.result_type(k))
        r = (self.R_shoulder, self.R_elbow)[joint] / 60.0
        rate = k * f + r
        c_star = r / rate
        held = c_star >= f
        gap = jnp.where(held, 1.0, f - c_star)
        return jnp.where(held, jnp.inf, jnp.log((1.0 - c_star) / gap) / rate)


def ma_remaining_fraction(
    k: Float[ArrayLike, "*shape"], f: Float[ArrayLike, "*shape"], t: Float[ArrayLike, "*shape"]
) -> Float[Array, "*shape"]:
    """Closed form of Ma's model at a constant relative load: `Γcem/Γ_MVC = exp(−k f t)`.

    **Arguments:** `k` in min⁻¹, `f = Γ_joint/Γ_MVC` (dimensionless), `t` in s.
    """
    return jnp.exp(-jnp.asarray(k) / 60.0 * jnp.asarray(f) * jnp.asarray(t))

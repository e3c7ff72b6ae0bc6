"""The diffrax engine's tolerances and step budget: one option object, accepted by every
function that integrates the fatigue ODE."""

import equinox as eqx
import jax

from ..._validation import check_int


class Tolerances(eqx.Module):
    """How tightly the diffrax engine integrates the fatigue ODE. Static (each setting is
    its own compiled program), checked at construction.

    **Arguments:**

    - `rtol`, `atol`: the adaptive step-size controller's relative and absolute tolerances,
      numbers in (0, 1). Default `None`: 1e-10 with float64 enabled, 1e-6 in float32 (where
      1e-10 is below the arithmetic's resolution).
    - `max_steps`: the solver's step budget, an int ≥ 1. Default `None`: the function's own
      budget, sized to the work (for `simulate`, `32 × phases + 1024` plus
      `model.steps_per_second × duration` for stiff models such as the 3CC; for
      `endurance_time`, 100,000).

    Pass it as `tolerances=` to [`jaxfatigue.simulate`][], [`jaxfatigue.check_inputs`][],
    [`jaxfatigue.capacity_at`][], [`jaxfatigue.endurance_time`][], [`jaxfatigue.fit`][],
    [`jaxfatigue.fit_population`][], [`jaxfatigue.sweep`][] and
    [`jaxfatigue.population_risk`][]. The exact engines (the periodic path, the 3CC's
    piecewise engine) do not use it. On the command line the same settings are `--rtol`
    and `--atol`.

    **Raises:** `ValueError` naming the setting for a tolerance outside (0, 1) or a step
    budget that is not an int ≥ 1.
    """

    rtol: float | None = eqx.field(static=True, default=None)
    atol: float | None = eqx.field(static=True, default=None)
    max_steps: int | None = eqx.field(static=True, default=None)

    def __check_init__(self):
        for name in ("rtol", "atol"):
            tol = getattr(self, name)
            number = isinstance(tol, int | float) and not isinstance(tol, bool)
            if tol is not None and not (number and 0 < tol < 1):
                raise ValueError(f"{name} must be a number in (0, 1), got {tol!r}")
        if self.max_steps is not None:
            check_int("max_steps", self.max_steps)

    def resolved(self) -> tuple[float, float]:
        """`(rtol, atol)` as Python floats, each defaulted as above."""
        default = 1e-10 if jax.config.jax_enable_x64 else 1e-6
        return (
            default if self.rtol is None else float(self.rtol),
            default if self.atol is None else float(self.atol),
        )


def tolerance_options(tolerances: Tolerances | None) -> Tolerances:
    """`tolerances` (default `Tolerances()`); a `TypeError` for anything that is not a
    [`Tolerances`][]."""
    if tolerances is None:
        return Tolerances()
    if not isinstance(tolerances, Tolerances):
        raise TypeError(
            "tolerances must be a jaxfatigue.Tolerances (e.g. Tolerances(rtol=1e-8, "
            f"atol=1e-8)), got {tolerances!r}"
        )
    return tolerances

"""The group assignment and the MVC it is measured against: one option object, accepted by
every function that evaluates a task."""

import equinox as eqx

from .._validation import check_choice
from ._groups import MODES, MVC_MODES, Mode, MvcMode


class Assignment(eqx.Module):
    """Which muscle group of each joint carries the load, and what its capacity is measured
    against. Static (each choice is its own compiled program), checked at construction.

    **Arguments:**

    - `mode`: how the groups are assigned: `"phase"` (default; the phase's own group works,
      with the load `|Γ|`), `"phase_signed"` (the paper read literally: the phase's group
      works with the signed torque in its own direction, negative where the torque opposes
      it) or `"torque_direction"` (at each instant the group that produces the joint's
      torque works with `|Γ|`, whatever the phase). Every group rests during the task's
      rests and lunch.
    - `mvc`: `"variable"` (default; Chaffin's Γ_MVC at the current posture) or
      `"constant"` (per joint, the minimum over the cycle, both groups).

    Pass it as `assignment=` to [`jaxfatigue.simulate`][], [`jaxfatigue.check_inputs`][],
    [`jaxfatigue.capacity_at`][], [`jaxfatigue.periodic_summary`][],
    [`jaxfatigue.design_rest`][], [`jaxfatigue.optimize_layout`][],
    [`jaxfatigue.population_risk`][], [`jaxfatigue.fit`][], [`jaxfatigue.fit_population`][]
    and `jaxfatigue.reporting.build_report`. On the command line and in TOML files the same
    choices are the `mode` and `mvc` options; in a sweep they are columns.

    **Raises:** `ValueError` naming the option for a value that is not one of the above.

    **References:** Sakka, Chablat, Ma & Bennis 2015, doi:10.1504/IJHFMS.2015.068117 (the
    groups by phase); D. B. Chaffin et al., *Occupational Biomechanics*, Wiley 2006 (Γ_MVC).
    """

    mode: Mode = eqx.field(static=True, default="phase")
    mvc: MvcMode = eqx.field(static=True, default="variable")

    def __check_init__(self):
        check_choice("mode", self.mode, MODES)
        check_choice("mvc", self.mvc, MVC_MODES)


def assignment_options(assignment: Assignment | None) -> tuple[str, str]:
    """`(mode, mvc)` of `assignment` (default `Assignment()`); a `TypeError` for anything
    that is not an [`Assignment`][]."""
    if assignment is None:
        return "phase", "variable"
    if not isinstance(assignment, Assignment):
        raise TypeError(
            f"assignment must be a jaxfatigue.Assignment (e.g. Assignment(mode="
            f"'torque_direction', mvc='constant')), got {assignment!r}"
        )
    return assignment.mode, assignment.mvc

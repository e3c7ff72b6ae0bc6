"""`Assignment`: the group assignment and MVC mode as one option object, checked once and
accepted by every function that evaluates a task."""

import jax
import pytest

import jaxfatigue as jf
from jaxfatigue import reporting

# Every public function that takes an assignment, with the positional arguments it needs
# (the assignment is checked first, before any of them is looked at).
TAKERS = {
    "simulate": (jf.simulate, ()),
    "check_inputs": (jf.check_inputs, ()),
    "capacity_at": (jf.capacity_at, (None, None, None, [0.0])),
    "periodic_summary": (jf.periodic_summary, ()),
    "design_rest": (jf.design_rest, (jf.Task(), jf.winter_operator(), jf.MaRecovery())),
    "optimize_layout": (jf.optimize_layout, ()),
    "population_risk": (jf.population_risk, (jf.Task(), None)),
    "fit": (jf.fit, (jf.Ma2009(), None)),
    "fit_population": (jf.fit_population, (jf.Ma2009(), None)),
    "build_report": (reporting.build_report, (jf.Task(),)),
}


@pytest.mark.parametrize(
    "kw, match",
    [
        (
            dict(mode="torque"),
            "mode must be one of 'phase', 'phase_signed', 'torque_direction', got",
        ),
        (dict(mvc="fixed"), "mvc must be one of 'variable', 'constant', got 'fixed'"),
    ],
)
def test_bad_choices_are_refused_at_construction(kw, match):
    with pytest.raises(ValueError, match=match):
        jf.Assignment(**kw)


def test_defaults_and_a_static_pytree():
    a = jf.Assignment()
    assert (a.mode, a.mvc) == ("phase", "variable")
    # Static: no leaves to trace, and equal options are one compiled program's key.
    assert jax.tree_util.tree_leaves(jf.Assignment("torque_direction", "constant")) == []
    assert jf.Assignment("phase_signed") == jf.Assignment(mode="phase_signed")
    assert hash(jf.Assignment("phase_signed")) == hash(jf.Assignment("phase_signed"))


@pytest.mark.parametrize("name", sorted(TAKERS))
def test_every_function_refuses_what_is_not_an_assignment(name):
    f, args = TAKERS[name]
    with pytest.raises(TypeError, match=r"assignment must be a jaxfatigue\.Assignment.*'phase'"):
        f(*args, assignment="phase")

"""`Tolerances`: the diffrax engine's tolerances and step budget as one option object,
checked once and accepted by every function that integrates the fatigue ODE."""

import jax
import pytest

import jaxfatigue as jf

# Every public function that takes tolerances, with the positional arguments it needs (the
# tolerances are checked before any of them is used).
TAKERS = {
    "simulate": (jf.simulate, ()),
    "check_inputs": (jf.check_inputs, ()),
    "capacity_at": (jf.capacity_at, (None, None, None, [0.0])),
    "endurance_time": (jf.endurance_time, (jf.Ma2009(), "shoulder", 0.5)),
    "fit": (jf.fit, (jf.Ma2009(), None)),
    "fit_population": (jf.fit_population, (jf.Ma2009(), None)),
    "sweep": (jf.sweep, ()),
    "population_risk": (jf.population_risk, (jf.Task(), None)),
}


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(rtol=0.0), r"rtol must be a number in \(0, 1\), got 0.0"),
        (dict(rtol=float("nan")), r"rtol must be a number in \(0, 1\), got nan"),
        (dict(atol=-1e-9), r"atol must be a number in \(0, 1\), got -1e-09"),
        (dict(atol=True), r"atol must be a number in \(0, 1\), got True"),
        (dict(max_steps=0), "max_steps must be an int >= 1, got 0"),
        (dict(max_steps=2.5), "max_steps must be an int >= 1, got 2.5"),
    ],
)
def test_bad_settings_are_refused_at_construction(kw, match):
    with pytest.raises(ValueError, match=match):
        jf.Tolerances(**kw)


def test_defaults_follow_the_precision_and_the_object_is_static():
    with jax.enable_x64(True):
        assert jf.Tolerances().resolved() == (1e-10, 1e-10)
    with jax.enable_x64(False):
        assert jf.Tolerances().resolved() == (1e-6, 1e-6)
    assert jf.Tolerances(1e-8).resolved() == (1e-8, 1e-10)
    # Static: no leaves to trace, and equal settings are one compiled program's key.
    assert jax.tree_util.tree_leaves(jf.Tolerances(1e-8, 1e-9, 500)) == []
    assert hash(jf.Tolerances(1e-8)) == hash(jf.Tolerances(rtol=1e-8))


def test_check_inputs_returns_the_filled_in_tolerances():
    options = jf.check_inputs(jf.Task(duration=20.0), tolerances=jf.Tolerances(atol=1e-9))
    assert options["tolerances"] == jf.Tolerances(1e-10, 1e-9, 32 * options["max_phases"] + 1024)


@pytest.mark.parametrize("name", sorted(TAKERS))
def test_every_function_refuses_what_is_not_tolerances(name):
    f, args = TAKERS[name]
    with pytest.raises(TypeError, match=r"tolerances must be a jaxfatigue\.Tolerances.*1e-08"):
        f(*args, tolerances=1e-8)

"""The hardening battery's cases (issue 38) that fail before any compiled work: each bad
input is a clear error naming the parameter and its value, never a raw Python error, an
XLA abort or a silent NaN."""

import jax
import pytest

import jaxfatigue as jf


@pytest.mark.parametrize(
    "call, kind, match",
    [
        (lambda: jf.simulate("20cm"), TypeError, "task must be a Task .*got '20cm'"),
        (lambda: jf.simulate(jf.Task(), "me"), TypeError, "operator must be a Operator"),
        (lambda: jf.simulate(model="ma2009"), TypeError, "model must be a AbstractFatigueModel"),
        (lambda: jf.rest_schedule(None), TypeError, "^rest_schedule: spec must be a .*got None"),
        (lambda: jf.lunch_break(4), TypeError, r"^lunch_break: .*'30min after 4h' .*got 4"),
        (
            lambda: jf.optimize_layout(jf.Task(), model=jf.fatigue.get_model("3cc").preset()),
            TypeError,
            "needs Ma2009 or MaRecovery, got ThreeCompartment",
        ),
        (
            lambda: jf.sweep({"p0_x": [0.3]}, method="ode", samples_per_phase=1),
            ValueError,
            "samples_per_phase must be an int >= 2, got 1",
        ),
        (
            lambda: jf.sweep({"p0_x": [0.3]}, chunk=2.5),
            ValueError,
            "chunk must be an int >= 1, got 2.5",
        ),
        (
            lambda: jf.sweep({"p0_x": {"start": 0.2, "stop": 0.4, "num": 3_000_000_000}}),
            ValueError,
            "axis 'p0_x' .num = 3,000,000,000. has 3,000,000,000 cases, which need about",
        ),
        (
            lambda: jf.population_risk(jf.Task(), jf.Population.preset("male"), n=10**12),
            ValueError,
            "n = 1,000,000,000,000 operators has 1,000,000,000,000 cases",
        ),
    ],
)
def test_bad_input_is_a_clear_error(call, kind, match):
    with pytest.raises(kind, match=match):
        call()


@pytest.mark.parametrize("transform", ["grad", "jit", "vmap"])
def test_population_risk_and_sweep_say_they_are_not_transformable(transform):
    pop = jf.Population.preset("male")

    def risk(force):
        task = jf.Task(push_force=force)
        return jf.population_risk(task, pop, n=10).any_at_risk_fraction

    def swept(force):
        return jf.sweep({"p0_x": [0.3]}, fixed={"push_force": force}).earliest_risk_time[0]

    wrap = {"grad": jax.grad, "jit": jax.jit, "vmap": jax.vmap}[transform]
    x = jax.numpy.asarray([20.0, 30.0]) if transform == "vmap" else 20.0
    with pytest.raises(TypeError, match=r"population_risk cannot run under jax\.jit, vmap or"):
        wrap(risk)(x)
    with pytest.raises(TypeError, match=r"sweep cannot run under jax\.jit, vmap or grad"):
        wrap(swept)(x)


def test_capacity_data_past_the_task_s_end_is_named():
    data = jf.CapacityData([0, 0, 0], [0, 0, 0], [10.0, 20.0, 4000.0], [50.0, 45.0, 40.0])
    with pytest.raises(ValueError, match=r"t = 4000.0 s .* past the task's end .duration 60"):
        # (the message once blamed "endurance time is 0 at relative_load = 1")
        jf.fit(jf.Ma2009(), data, task=jf.Task(duration=60.0))

"""Every public computing function works under `jax.jit`, `jax.vmap` and `jax.grad`, with its
inputs concrete (called eagerly), closed over by the caller's function, or traced."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxfatigue as jf

OP = None
TASK = None


def _setup():
    global OP, TASK
    if OP is None:
        OP = jf.winter_operator()
        TASK = jf.Task(duration=20.0)
    return OP, TASK


# Each case: a scalar function of one scalar input x, and a valid x.
def _simulate(x):
    op, task = _setup()
    return jf.simulate(task, op, jf.Ma2009(x, 0.24), samples_per_phase=5).summary.cem_final[0, 0]


def capacity_at_compiled(x):
    op, task = _setup()
    model = jf.Ma2009(x, 0.24)
    cem = jf.capacity_at(task, op, model, jnp.array([0.0, 7.0, 20.0]))
    return cem[-1, 0, 1]


def endurance_time_compiled(x):
    return jf.endurance_time(jf.Ma2009(), "shoulder", x)


def periodic_summary_unchecked(x):
    op, _ = _setup()
    task = jf.Task(duration=3600.0)
    return jf.periodic_summary(task, op, jf.Ma2009(x, 0.24), jf.ChaffinStrength()).cem_final[0, 0]


def _inverse_kinematics(x):
    op, _ = _setup()
    return jf.body.inverse_kinematics(jnp.stack([x, 0.1]), op.arm)[1]


def _joint_motion(x):
    op, _ = _setup()
    js = jf.body.joint_motion(jnp.stack([x, 0.1]), jnp.array([0.1, 0.0]), jnp.zeros(2), op.arm)
    return js.qd[0]


def _inverse_dynamics(x):
    op, _ = _setup()
    q = jnp.array([0.8, 1.2])
    return jf.body.inverse_dynamics(q, jnp.zeros(2), jnp.zeros(2), op.arm, tool_mass=x)[0]


def _closed_form_dynamics(x):
    op, _ = _setup()
    q = jnp.stack([x, 1.2])
    return jf.body.closed_form_dynamics(q, jnp.zeros(2), jnp.zeros(2), op.arm, tool_mass=2.0)[1]


def _winter_operator(x):
    return jf.winter_operator(x, 90.0).arm.fore_inertia


def _strength(x):
    return jf.ChaffinStrength()(jnp.stack([x, 1.0]))[0, 0]


def _hand_state(x):
    return (
        jf.task.hand_state(jf.Task(push_force=x), 0, 0.3).force[0]
        + jf.task.hand_state(jf.Task(), 0, x / 40.0).p[0]
    )


def _ma_remaining_fraction(x):
    return jf.fatigue.ma_remaining_fraction(x, 0.3, 60.0)


def _three_compartment_endurance_time(x):
    return jf.fatigue.three_compartment_endurance_time(0.0182, 0.00168, x)


CASES = {
    "simulate": (_simulate, 0.3),
    "capacity_at": (capacity_at_compiled, 0.3),
    "endurance_time": (endurance_time_compiled, 0.5),
    "periodic_summary": (periodic_summary_unchecked, 0.3),
    "inverse_kinematics": (_inverse_kinematics, 0.4),
    "joint_motion": (_joint_motion, 0.4),
    "inverse_dynamics": (_inverse_dynamics, 2.0),
    "closed_form_dynamics": (_closed_form_dynamics, 0.8),
    "winter_operator": (_winter_operator, 1.8),
    "ChaffinStrength": (_strength, 0.8),
    "hand_state": (_hand_state, 20.0),
    "ma_remaining_fraction": (_ma_remaining_fraction, 1.0),
    "three_compartment_endurance_time": (_three_compartment_endurance_time, 0.3),
}


#: The diffrax solves compile for ~35 s each over the three tests: slow set (the default suite
#: keeps its 300-s budget; simulate and capacity_at are checked the same ways elsewhere too).
SLOW = {"simulate", "capacity_at"}


@pytest.fixture(
    scope="module",
    params=[pytest.param(n, marks=pytest.mark.slow) if n in SLOW else n for n in CASES],
)
def case(request):
    f, x = CASES[request.param]
    return request.param, f, x, float(f(x))  # eager, concrete inputs


def test_jit_traced_and_closed_over(case):
    name, f, x, want = case
    np.testing.assert_allclose(jax.jit(f)(x), want, rtol=1e-12, err_msg=name)
    np.testing.assert_allclose(jax.jit(lambda: f(x))(), want, rtol=1e-12, err_msg=name)


def test_vmap_equals_loop(case):
    name, f, x, _ = case
    xs = jnp.array([0.9 * x, x, 1.1 * x])
    loop = np.array([float(f(float(v))) for v in xs])
    np.testing.assert_allclose(jax.vmap(f)(xs), loop, rtol=1e-10, err_msg=name)


def test_grad_matches_central_differences(case):
    name, f, x, _ = case
    h = 1e-5 * max(abs(x), 1.0)
    fd = (float(f(x + h)) - float(f(x - h))) / (2 * h)
    g = jax.jit(jax.grad(f))(x)  # the way a caller's optimiser takes it
    np.testing.assert_allclose(g, fd, rtol=1e-5, atol=1e-9, err_msg=name)


# Every public Module with numeric fields converts them to arrays: built from Python floats,
# a new value is a new input of the same compiled function, not a new static argument.
MODULES = {
    "Task": lambda v: jf.Task(p0=(0.4, v), push_force=20 + v, duration=600 + v),
    "Ma2009": lambda v: jf.Ma2009(0.17 + v, 0.24),
    "MaRecovery": lambda v: jf.MaRecovery(1.0 + v, 1.0, 0.3, 0.3),
    "ThreeCompartment": lambda v: jf.ThreeCompartment(F_shoulder=0.018 + v / 100),
    "Segment": lambda v: jf.body.Segment(0.3 + v, 2.0, 0.43, 0.32),
    "Arm": lambda v: jf.Arm(0.33 + v, 2.1, 0.14, 0.02, 0.45, 1.9, 0.2, 0.03),
    "Operator": lambda v: jf.winter_operator(1.80 + v, 80.0),
    "ScaledStrength": lambda v: jf.ScaledStrength(jf.ChaffinStrength(), [0.9 + v, 1.0]),
}


@pytest.mark.parametrize("name", list(MODULES))
def test_new_float_values_do_not_recompile(name):
    @eqx.filter_jit
    def total(module):
        return sum(jnp.sum(x) for x in jax.tree_util.tree_leaves(module))

    first, second = MODULES[name](0.01), MODULES[name](0.02)
    assert all(eqx.is_array(x) for x in jax.tree_util.tree_leaves(first)), name
    a = total(first)
    size = total._cached._cache_size()
    b = total(second)
    assert total._cached._cache_size() == size
    assert float(b) != float(a)

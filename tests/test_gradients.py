"""Gradients of `simulate`'s summary across torque zeros (issue 19): `jax.grad` through
`simulate` against the exact periodic path's gradient and central differences of the
periodic path, on seeded random layouts (torque zeros inside phases, every assignment mode,
rests, Ma2009 and MaRecovery); risk-time gradients; second order."""

import math

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxfatigue as jf
from jaxfatigue._solve.samples._quadrature import torque_zeros

NAMES = ("p0_x", "p0_z", "pf_x", "pf_z", "push_force", "pull_force", "t_push", "t_pull",
         "k_shoulder", "k_elbow", "stature", "mass", "tool_mass")  # fmt: skip
DURATION = 60.0
MAX_PHASES = 2 * math.ceil(DURATION / 7.0) + 2  # t_push + t_pull >= 7 s below
STRENGTH = jf.ChaffinStrength()
WEIGHTS = np.array([[1.0, 0.7], [1.3, 0.9]])  # a fixed mix of the four groups' Γcem(end)


def layouts(n, seed=0):
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        x, z = rng.uniform(0.25, 0.42), rng.uniform(-0.15, 0.2)
        amp, ang = rng.uniform(0.12, 0.2), rng.uniform(-0.3, 0.3)
        p = {
            "p0_x": x, "p0_z": z, "pf_x": x + amp * np.cos(ang), "pf_z": z + amp * np.sin(ang),
            "push_force": rng.uniform(10, 30), "pull_force": rng.uniform(5, 20),
            "t_push": rng.uniform(3.5, 6), "t_pull": rng.uniform(3.5, 6),
            "k_shoulder": rng.uniform(0.5, 1.5), "k_elbow": rng.uniform(0.5, 1.5),
            "stature": rng.uniform(1.7, 1.9), "mass": rng.uniform(70, 95),
            "tool_mass": rng.uniform(0.5, 2.0),
        }  # fmt: skip
        reach = 0.6 * p["stature"] / 1.88  # well inside the arm's reach
        if math.hypot(p["pf_x"], p["pf_z"]) < reach and math.hypot(x, z) > 0.2:
            out.append(np.array([p[k] for k in NAMES]))
    return np.stack(out)


def build(v, rest=False, model="ma2009"):
    p = dict(zip(NAMES, v, strict=True))
    task = jf.Task(
        p0=jnp.stack([p["p0_x"], p["p0_z"]]),
        pf=jnp.stack([p["pf_x"], p["pf_z"]]),
        push_force=p["push_force"],
        pull_force=p["pull_force"],
        t_push=p["t_push"],
        t_pull=p["t_pull"],
        duration=DURATION,
        tool_mass=p["tool_mass"],
        rest_duration=8.0 if rest else 0.0,
        rest_every=2 if rest else 0,
    )
    op = jf.winter_operator(p["stature"], p["mass"])
    if model == "ma-recovery":
        return task, op, jf.MaRecovery(10 * p["k_shoulder"], 10 * p["k_elbow"], 0.5, 0.7)
    return task, op, jf.Ma2009(p["k_shoulder"], p["k_elbow"])


def objective(engine, mode="phase", rest=False, model="ma2009"):
    a = jf.Assignment(mode)

    def f(v):
        task, op, model_ = build(v, rest, model)
        if engine == "ode":
            phases = MAX_PHASES + (MAX_PHASES // 4 if rest else 0)
            s = jf.simulate(task, op, model_, assignment=a, max_phases=phases).summary
        else:
            s = jf.periodic_summary(task, op, model_, jf.ChaffinStrength(), assignment=a)
        return jnp.sum(WEIGHTS * s.cem_final)

    return f


def _close(a, b, tol, scale, what):
    """`|a − b| <= tol (|b| + scale)`, elementwise; `scale` per parameter (a gradient
    component that is ~0 on one layout is compared on the parameter's own scale)."""
    bad = np.abs(a - b) > tol * (np.abs(b) + scale)
    where = [(int(i), NAMES[j], float(a[i, j]), float(b[i, j])) for i, j in np.argwhere(bad)]
    assert not where, f"{what}: (layout, parameter, got, want) {where[:5]}"


def check_battery(n, mode="phase", rest=False, seed=0, model="ma2009"):
    xs = jnp.asarray(layouts(n, seed))
    g_ode = np.asarray(jax.jit(jax.vmap(jax.grad(objective("ode", mode, rest, model))))(xs))
    per = objective("periodic", mode, rest, model)
    g_per = np.asarray(jax.jit(jax.vmap(jax.grad(per)))(xs))
    scale = np.max(np.abs(g_per), axis=0)  # per parameter, over the layouts
    _close(g_ode, g_per, 1e-6, scale, "simulate vs periodic")
    # Central differences of the periodic path (relative steps), all at once.
    f = jax.jit(jax.vmap(per))
    h = 1e-6 * np.maximum(np.abs(np.asarray(xs)), 1e-3)
    fd = np.zeros_like(g_per)
    for i in range(len(NAMES)):
        e = np.zeros(len(NAMES))
        e[i] = 1.0
        step = h[:, i : i + 1] * e
        fd[:, i] = (np.asarray(f(xs + step)) - np.asarray(f(xs - step))) / (2 * h[:, i])
    _close(g_per, fd, 1e-5, scale, "periodic vs central differences")
    return xs


def _zeros_inside(xs, rest=False):
    """Phases (of the layouts `xs`) with a joint torque zero strictly inside them."""
    inside = 0
    for v in np.asarray(xs):
        task, op, _ = build(v, rest)
        for kind in (0, 1):
            inside += int(np.any(np.asarray(torque_zeros(task, op, kind, 4)[0]) < 1.0))
    return inside


@pytest.mark.slow  # compile-heavy (≈ 70–80 s): with the slow set (default suite < 5 min)
def test_simulate_gradients_across_torque_zeros_match_the_periodic_path():
    xs = check_battery(12)
    # The battery includes layouts where a joint torque changes sign inside a phase.
    assert _zeros_inside(xs) >= 5


@pytest.mark.slow
@pytest.mark.parametrize(
    "mode, rest, model",
    [("phase_signed", True, "ma2009"), ("torque_direction", True, "ma-recovery")],
)
def test_battery_in_every_mode_with_rests_and_recovery(mode, rest, model):
    xs = check_battery(6, mode=mode, rest=rest, seed=1, model=model)  # 3 with interior zeros
    assert _zeros_inside(xs, rest) >= 2


@pytest.mark.slow
def test_finite_risk_times_have_their_exact_gradient():
    op = jf.winter_operator()
    model = jf.Ma2009(12.0, 12.0)

    def risk(x, engine):
        task = jf.Task(p0=jnp.stack([x[0], 0.1]), push_force=x[1], duration=150.0)
        if engine == "ode":
            s = jf.simulate(task, op, model, max_phases=30).summary
        else:
            s = jf.periodic_summary(task, op, model, jf.ChaffinStrength())
        return s.risk_time

    x = jnp.array([0.42, 40.0])
    r = np.asarray(risk(x, "per"))
    finite = np.isfinite(r)
    assert finite.any() and not finite.all()
    j, g = np.argwhere(finite)[0]
    jn, gn = np.argwhere(~finite)[0]
    # One compiled gradient for both groups (the group's indices traced, not two programs).
    grad_ode = jax.jit(jax.grad(lambda y, a, b: risk(y, "ode")[a, b]))
    both = [grad_ode(x, a, b) for a, b in ((j, g), (jn, gn))]
    grad_per = jax.jit(jax.grad(lambda y: risk(y, "per")[j, g]))(x)
    np.testing.assert_allclose(both[0], grad_per, rtol=1e-8)
    h = np.array([1e-6, 1e-4])
    fd = [(risk(x.at[i].add(h[i]), "per")[j, g] - risk(x.at[i].add(-h[i]), "per")[j, g])
          / (2 * h[i]) for i in range(2)]  # fmt: skip
    np.testing.assert_allclose(grad_per, np.asarray(fd), rtol=1e-5)
    assert np.all(np.abs(np.asarray(both[0])) > 0)  # a finite risk time: never a silent zero
    assert np.all(np.asarray(both[1]) == 0)  # not reached: 0 by definition


@pytest.mark.slow  # each second-order program compiles for about a minute
def test_second_order_of_the_summary():
    op = jf.winter_operator()

    def f(x, adjoint=None, engine="ode"):
        task = jf.Task(p0=jnp.stack([x[0], 0.1]), push_force=x[1], duration=120.0)
        if engine == "ode":
            s = jf.simulate(task, op, jf.Ma2009(2.0, 3.0), max_phases=24, adjoint=adjoint)
            return jnp.sum(s.summary.cem_final)
        return jnp.sum(jf.periodic_summary(task, op, jf.Ma2009(2.0, 3.0), STRENGTH).cem_final)

    x = jnp.array([0.4, 60.0])
    # The reference: central differences of the periodic path's exact gradient. (Its own
    # Hessian compiled for a minute here; the two ODE modes below agree with each other to
    # 1e-8, and the first-order battery checks the engines against each other tightly.)
    grad = jax.jit(jax.grad(lambda y: f(y, engine="periodic")))
    h = np.array([1e-6, 1e-4])
    fd = np.stack([(grad(x.at[i].add(h[i])) - grad(x.at[i].add(-h[i]))) / (2 * h[i])
                   for i in range(2)])  # fmt: skip
    rev = np.asarray(jax.jit(jax.jacrev(jax.jacrev(f)))(x))  # reverse over reverse (default)
    np.testing.assert_allclose(rev, fd, rtol=1e-5, atol=1e-8)
    fwd = diffrax.ForwardMode()
    got = jax.jit(jax.hessian(lambda y: f(y, fwd)))(x)  # forward over reverse: ForwardMode
    np.testing.assert_allclose(got, rev, rtol=1e-8)
    with pytest.raises(TypeError, match="forward-mode autodiff"):
        jax.jit(jax.hessian(f))(x)  # the default adjoint cannot be forward-differentiated


@pytest.mark.slow
def test_the_issues_case_p0_x_gradient():
    # Paper's task, 607 s, k 1.19 / 0.70, male 1.88 m / 90 kg, 2 kg tool: d Γcem(end)
    # (elbow, push) / d p0_x was -3.8 % off through simulate before the zeros became jump
    # times. Now it agrees with the periodic path (and its central differences).
    op = jf.winter_operator(1.88, 90.0)

    def cem(x, engine):
        task = jf.Task(p0=jnp.stack([x, 0.1]), pf=jnp.stack([x + 0.2, 0.1]), duration=607.0)
        m = jf.Ma2009(1.19, 0.70)
        if engine == "ode":
            return jf.simulate(task, op, m, max_phases=122).summary.cem_final[1, 0]
        return jf.periodic_summary(task, op, m, jf.ChaffinStrength()).cem_final[1, 0]

    g_ode = float(jax.jit(jax.grad(lambda x: cem(x, "ode")))(0.4))
    g_per = float(jax.jit(jax.grad(lambda x: cem(x, "per")))(0.4))
    h = 1e-6
    fd = (float(cem(0.4 + h, "per")) - float(cem(0.4 - h, "per"))) / (2 * h)
    assert g_ode == pytest.approx(g_per, rel=1e-6)
    assert g_per == pytest.approx(fd, rel=1e-6)


@pytest.mark.slow
def test_three_compartment_ode_gradient_matches_the_exact_engine():
    """The 3CC through diffrax (jump times at the torque zeros) against the exact piecewise
    engine's gradient, on layouts with a torque zero inside a phase; the docstring's 1e-4
    to 2e-4."""
    model = jf.fatigue.get_model("3cc").preset()

    def f(v, method):
        task, op, _ = build(v)
        steps = 64 * int(DURATION) + 32 * MAX_PHASES + 1024  # duration traced under jit
        s = jf.simulate(
            task,
            op,
            model,
            max_phases=MAX_PHASES,
            method=method,
            tolerances=jf.Tolerances(max_steps=steps),
        )
        return jnp.sum(WEIGHTS * s.summary.cem_final)

    xs = layouts(2, seed=0)
    assert _zeros_inside(xs) >= 1
    grad = jax.jit(jax.grad(f), static_argnums=1)
    for v in jnp.asarray(xs):
        exact = np.asarray(grad(v, "piecewise"))
        ode = np.asarray(grad(v, "ode"))
        # 2e-4: the adaptive steps, and this error with them, move with last-bit changes of
        # the inputs. On the first layout: 4.4e-5 with XLA's atan2 for the joint angles,
        # 5.8e-5 with it one ulp up, 1.3e-4 with `_body/_atan2.py`'s (within 4 eps).
        np.testing.assert_allclose(ode, exact, rtol=0, atol=2e-4 * np.max(np.abs(exact)))


@pytest.mark.slow
def test_a_traced_duration_warns_that_a_stiff_models_budget_needs_max_steps():
    """Inside a user's jit the Task's duration is traced; the 3CC's default budget then
    lacks its steps per second, and simulate says so instead of failing with only
    diffrax's 'maximum number of solver steps'."""
    model = jf.fatigue.get_model("3cc").preset()

    def f(d):
        task = jf.Task(duration=d)
        return jf.simulate(task, model=model, max_phases=4, method="ode").summary.cem_final

    with pytest.warns(UserWarning, match=r"pass tolerances=Tolerances\(max_steps=\.\.\.\)"):
        jax.eval_shape(f, 10.0)

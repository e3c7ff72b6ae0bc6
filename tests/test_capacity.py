import numpy as np
import pytest

import jaxfatigue as jf

TASK = jf.Task(duration=25.0)
MODEL = jf.Ma2009(1.5, 2.5)


@pytest.mark.slow
def test_equals_the_simulation_at_its_samples():
    sim = jf.simulate(TASK, model=MODEL, samples_per_phase=9)
    valid = np.asarray(sim.valid)
    t = np.asarray(sim.t)[valid][::5]
    cem = jf.capacity_at(TASK, None, MODEL, t)
    assert cem.shape == (len(t), 2, 2)
    np.testing.assert_allclose(cem, np.asarray(sim.cem)[valid][::5], rtol=1e-9)


@pytest.mark.slow
def test_between_samples_it_matches_the_static_closed_form():
    """Fixed posture: Γcem = Γ_MVC exp(−k f t_active) at any time, not only on a grid."""
    task = jf.Task(p0=(0.4, 0.1), pf=(0.4, 0.1), duration=23.0)
    t = np.array([0.0, 1.7, 6.2, 13.3, 23.0])
    cem = np.asarray(jf.capacity_at(task, None, MODEL, t))
    sim = jf.simulate(task, model=MODEL, samples_per_phase=3)
    # f per group from the simulation's own (constant) load and capacity in its own phase:
    # sample 0 is in the first push phase, sample 3 in the first pull phase.
    ratio = np.asarray(sim.load / sim.mvc)
    f = np.stack([ratio[0, :, 0], ratio[3, :, 1]], axis=1)
    cyc, rem = np.floor(t / 10.0), np.mod(t, 10.0)
    active = np.stack([cyc * 5 + np.minimum(rem, 5), cyc * 5 + np.maximum(rem - 5, 0)], 1)
    k = np.array([1.5, 2.5])[:, None] / 60.0
    want = np.asarray(sim.cem[0])[None] * np.exp(-k[None] * f[None] * active[:, None, :])
    np.testing.assert_allclose(cem, want, rtol=1e-8)


@pytest.mark.parametrize(
    "t, match",
    [
        ([1.0, -1.0], r"t must be >= 0 s"),
        ([1.0, float("nan")], "t must be finite"),
        ([1.0, 30.0], r"t must be <= the task's duration \(25 s\)"),
        ([5.0, 2.0], r"t must be sorted"),
        ([[1.0]], "t must be a 1-D array"),
    ],
)
def test_bad_times(t, match):
    with pytest.raises(ValueError, match=match):
        jf.capacity_at(TASK, None, MODEL, t)


@pytest.mark.slow
def test_second_order_in_k_matches_the_static_closed_form():
    """Fixed posture: Γcem = Γ_MVC exp(−k f t_active), so d²Γcem/dk² = (f t_active/60)² Γcem;
    forward over forward with `adjoint=diffrax.ForwardMode()` (what `fit`'s Laplace Hessian
    uses); reverse over reverse raises."""
    import diffrax
    import jax
    import jax.numpy as jnp

    task = jf.Task(p0=(0.4, 0.1), pf=(0.4, 0.1), duration=23.0)
    t = jnp.array([13.3])

    def cem(k, adjoint=None):
        model = jf.Ma2009(k, 2.5)
        return jf.capacity_at(task, None, model, t, adjoint=adjoint)[0, 0, 0]  # shoulder push

    k = jnp.asarray(1.5)
    value = float(cem(k))
    sim = jf.simulate(task, model=MODEL, samples_per_phase=3)
    f = float(np.asarray(sim.load / sim.mvc)[0, 0, 0])
    active = 5.0 + 3.3  # push time up to 13.3 s: one whole push, then 3.3 s of the next
    want = (f * active / 60.0) ** 2 * value
    fwd = jax.jit(jax.jacfwd(jax.jacfwd(lambda k: cem(k, diffrax.ForwardMode()))))(k)
    np.testing.assert_allclose(fwd, want, rtol=1e-7)
    # Reverse over reverse is not supported through the solver (documented).
    with pytest.raises(ValueError, match="Reverse-mode differentiation does not work"):
        jax.jit(jax.grad(jax.grad(cem)))(k)

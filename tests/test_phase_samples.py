"""`_phase_samples`: the helpers of one phase kind's samples."""

import itertools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxfatigue._solve.samples._phase_samples import piece_nodes


@pytest.mark.parametrize("n_p, nodes", [(1, 2), (5, 6), (3, 4)])
def test_piece_nodes_are_each_piece_s_samples_and_the_next_breakpoint(n_p, nodes):
    """Against the indexing it replaces: piece p's nodes are samples p (N − 1) … p (N − 1)
    + N − 1, its last shared with piece p + 1 (and the last breakpoint for the last)."""
    rng = np.random.default_rng(n_p)
    samples = rng.standard_normal((n_p * (nodes - 1) + 1, 2, 2))
    index = np.arange(n_p)[:, None] * (nodes - 1) + np.arange(nodes)[None, :]
    np.testing.assert_array_equal(np.asarray(piece_nodes(samples, n_p, nodes)), samples[index])
    batched = jax.vmap(lambda s: piece_nodes(s, n_p, nodes))(np.stack([samples, -samples]))
    np.testing.assert_array_equal(np.asarray(batched[1]), -samples[index])


def test_end_piece_integrates_the_last_phase_to_the_shift_s_end():
    """`end_piece`'s ∫₀^u g du at each of its nodes, and the loads there, against a
    composite Gauss–Legendre rule (32 pieces of 8 points between the torque zeros, which
    it is told) of the pointwise integrand, and the pointwise loads themselves: shifts that
    end before and after a torque zero, at a phase's start and at its end."""
    import jaxfatigue as jf
    from jaxfatigue._body._pointwise import phase_torque
    from jaxfatigue._solve.samples._phase_samples import NODES, at_sample, shift_samples

    # A layout whose shoulder torque changes sign in the push, at u = 0.4488 (the zero cuts
    # a piece; u_end = 0.47 ends in the piece from it). 16 pieces per phase, so that the
    # phases' own quadrature error (≈ 3e-11 at the default 4) is below the tolerance.
    task = jf.Task(p0=(0.35, 0.2), pf=(0.55, 0.2), push_force=5.0, pull_force=5.0, tool_mass=0.5)
    operator, strength = jf.winter_operator(), jf.ChaffinStrength()
    xg, wg = np.polynomial.legendre.leggauss(8)

    @jax.jit
    def phases_and_end(kind, u_end):
        phases, end = shift_samples(
            task, operator, strength, "phase", None, 16, NODES, 4, end=(kind, u_end)
        )  # fmt: skip
        return jnp.where(kind == 0, phases[0].b, phases[1].b), end

    @jax.jit
    def at(kind, u):
        def sample(ui):
            tau, q = phase_torque(task, operator, kind, ui, angles=True)
            return at_sample(tau, q, strength, kind, "phase", None)

        return jax.vmap(sample)(u)

    with jax.enable_x64(True):
        for kind, u_end in [(0, 0.37), (0, 0.47), (1, 0.9137), (1, 0.0), (0, 1.0)]:
            b, end = phases_and_end(np.int64(kind), np.float64(u_end))
            b = np.asarray(b)
            zeros = b[np.abs(b * 16 - np.round(b * 16)) > 1e-9]  # not the uniform breakpoints
            if kind == 0:
                assert np.sum((b > 0.4488) & (b < 0.4489)) == 1
            x = np.asarray(end.u)
            assert x[0] <= x[-1] == u_end and np.all(np.diff(x) >= 0)
            load, mvc, active = (np.asarray(a) for a in at(np.int64(kind), x))
            np.testing.assert_allclose(np.asarray(end.load), load, rtol=1e-13, atol=1e-12)
            np.testing.assert_allclose(np.asarray(end.mvc), mvc, rtol=1e-13)
            np.testing.assert_array_equal(np.asarray(end.active), active)
            # The reference's points for every node at once: (node, cut piece, point).
            pts, wts = [], []
            for xi in x:
                cuts = np.unique(np.concatenate([[0.0, xi], zeros[zeros < xi]]))
                edges = np.concatenate(
                    [np.linspace(lo, hi, 33) for lo, hi in itertools.pairwise(cuts)] or [[0.0]]
                )
                lo, hi = edges[:-1], edges[1:]  # pieces of zero width where cuts meet
                p = lo[:, None] + (hi - lo)[:, None] * (xg + 1) / 2
                pad = 33 * 4 - len(lo)  # as many pieces for every node: one compiled call
                pts.append(np.pad(p, ((0, pad), (0, 0))).reshape(-1))
                wts.append(np.pad((hi - lo)[:, None] * wg / 2, ((0, pad), (0, 0))).reshape(-1))
            load, mvc, active = (np.asarray(a) for a in at(np.int64(kind), np.concatenate(pts)))
            g = np.where(active, load / mvc, 0.0).reshape(len(x), -1, 2, 2)
            ref = np.einsum("np,npjg->njg", np.stack(wts), g)
            np.testing.assert_allclose(np.asarray(end.cum), ref, rtol=1e-11, atol=1e-14)

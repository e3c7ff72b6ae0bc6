"""`_phase_samples`: the helpers of one phase kind's samples."""

import jax
import numpy as np
import pytest

from jaxfatigue._solve._phase_samples import piece_nodes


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

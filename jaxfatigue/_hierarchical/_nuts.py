"""The compiled NUTS run behind [`jaxfatigue.fit_population`][]: NumPyro's NUTS kernel (its
functional interface, `numpyro.infer.hmc.hmc`), the chains vectorised, warm-up and sampling
in one `lax.scan`, the whole run one program compiled once per sampler settings and data
shapes, the data, priors and model passed to it as arguments.

NumPyro's `MCMC` driver compiles its sampling loop again at every `run` when the chains are
vectorised (its loop cache is skipped under `vmap`): on a 2-core machine some 10 s of each
fit of a small cohort, however often the same shapes come back (a calibration over cohorts,
a bootstrap, the CLI). Here a second fit of data of the same shapes only runs.
"""

import functools

import equinox as eqx
import jax

from .._validation import as_float_array
from ._likelihood import Predictor, numpyro_model


class Chains(eqx.Module):
    """The kept draws, `(chains, samples, …)` per site (constrained: the sites' own
    support), and which transitions diverged, `(chains, samples)`."""

    samples: dict
    diverging: jax.Array


@functools.lru_cache(maxsize=8)
def nuts_program(
    predictor: Predictor,
    num_warmup: int,
    num_samples: int,
    num_chains: int,
    target_accept: float,
    max_tree_depth: int,
    dense_mass: bool,
):
    """`run(key, base, d, priors, context) -> Chains`, compiled (`eqx.filter_jit`) for these
    settings: `num_chains` NUTS chains (step size and mass matrix adapted over `num_warmup`
    transitions by NumPyro's windowed adaptation), each started at the median of 15 prior
    draws. `key`: a `jax.random` key (raw `uint32[2]` data)."""
    from numpyro.infer.hmc import hmc
    from numpyro.infer.initialization import init_to_median
    from numpyro.infer.util import initialize_model

    def chain(key, base, d, priors, context):
        key_model, key_kernel = jax.random.split(key)

        def model():
            numpyro_model(predictor, base, d, priors, context)

        info = initialize_model(key_model, model, init_strategy=init_to_median(num_samples=15))
        init_kernel, sample_kernel = hmc(info.potential_fn, algo="NUTS")
        state = init_kernel(
            info.param_info,
            num_warmup,
            dense_mass=dense_mass,
            target_accept_prob=target_accept,
            max_tree_depth=max_tree_depth,
            rng_key=key_kernel,
        )

        def step(s, _):
            s = sample_kernel(s)
            return s, (s.z, s.diverging)

        # One loop over warm-up and sampling (one copy of the kernel in the program); the
        # kernel adapts while its transition count is below `num_warmup`.
        _, (z, diverging) = jax.lax.scan(step, state, None, num_warmup + num_samples)
        kept = jax.tree_util.tree_map(lambda x: x[num_warmup:], z)
        return Chains(jax.vmap(info.postprocess_fn)(kept), diverging[num_warmup:])

    @eqx.filter_jit
    def run(key, base, d, priors, context):
        keys = jax.random.split(key, num_chains)
        return jax.vmap(chain, in_axes=(0, None, None, None, None))(keys, base, d, priors, context)

    return run


def as_arrays(tree):
    """`tree` with its Python floats as arrays (traced, not compiled in; converted in NumPy,
    no eager JAX operation)."""
    return jax.tree_util.tree_map(lambda x: as_float_array(x) if isinstance(x, float) else x, tree)

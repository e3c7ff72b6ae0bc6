"""The hierarchical model's pieces: the per-subject prediction on the likelihood's scale, its
gradient, and the NumPyro model (non-centred)."""

import equinox as eqx
import jax
import jax.numpy as jnp

from .._fit._fit import Residuals


def with_params(base, names, theta):
    """`base` with the fields `names` set to `theta[0], theta[1], …`."""
    return eqx.tree_at(
        lambda m: tuple(getattr(m, n) for n in names),
        base,
        tuple(theta[i] for i in range(len(names))),
    )


def has_exact_hold(model) -> bool:
    """Whether the model writes its hold endurance time in closed form."""
    return model.hold_endurance_time(0, jnp.asarray(0.5)) is not None


def _forward_mode_vjp(fn):
    """`fn(theta, d)` with its reverse-mode derivative in `theta` computed by forward mode
    (`jax.jacfwd`, a few parameters): diffrax solves differentiate cheaply forwards, and
    NumPyro's NUTS asks for `jax.grad`. `d` gets no cotangent."""

    @jax.custom_vjp
    def wrapped(theta, d):
        return fn(theta, d)

    def fwd(theta, d):
        def both(t):
            v = fn(t, d)
            return v, v

        jac, value = jax.jacfwd(both, has_aux=True)(theta)
        return value, jac

    def bwd(jac, ct):
        return jnp.tensordot(ct, jac, axes=ct.ndim), None

    wrapped.defvjp(fwd, bwd)
    return wrapped


class Predictor(eqx.Module):
    """One subject's predictions on the likelihood's scale, `(m,)`, from its parameters
    `theta (p,)` and its stacked data `d` (see `jaxfatigue._fit._fit.stack_data`): `log ET` (s) for
    endurance data, Γcem (N·m) for capacity series."""

    names: tuple[str, ...] = eqx.field(static=True)
    kind: str = eqx.field(static=True)  # "exact" | "ode" | "capacity"
    static: tuple = eqx.field(static=True)
    # The sampler's predictor does not throw: a trajectory into rates whose solve fails (a
    # stiff recovery rate) predicts NaN, log-density -inf, a divergence NUTS rejects, instead
    # of an error that ends the run. The check at the starting values throws.
    throw: bool = eqx.field(static=True, default=True)

    def _exact(self, model, d):
        def one(j, f):
            return jnp.where(
                j == 0, model.hold_endurance_time(0, f), model.hold_endurance_time(1, f)
            )

        return jnp.log(jax.vmap(one)(d["joint"], d["f"]))

    def __call__(self, base, theta, d, context=None):
        if self.kind == "exact":
            return self._exact(with_params(base, self.names, theta), d)

        # The diffrax predictions of `fit` (`Residuals.predict`), the same static settings.
        kind = "endurance" if self.kind == "ode" else "capacity"
        opts = dict(zip(("task", "operator", "strength"), context or (), strict=False))
        residuals = Residuals(kind, opts, self.static, self.throw)

        def fn(theta, d):
            return residuals.predict(with_params(base, self.names, theta), d)[0]

        return _forward_mode_vjp(fn)(theta, d)

    def observed(self, d):
        """The observations on the likelihood's scale."""
        return d["obs"] if self.kind == "capacity" else jnp.log(d["obs"])


def numpyro_model(predictor: Predictor, base, d, priors, context):
    """`log θ_ik = μ_k + σ_k z_ik`, `z_ik ~ N(0, 1)` (non-centred), observations
    `y ~ N(prediction(θ_i), τ)`; `priors` holds the hyperpriors by site name."""
    import numpyro
    import numpyro.distributions as dist

    names = predictor.names
    mu = jnp.stack([numpyro.sample(f"mu_{n}", priors[f"mu_{n}"]) for n in names])
    sigma = jnp.stack([numpyro.sample(f"sigma_{n}", priors[f"sigma_{n}"]) for n in names])
    tau = numpyro.sample("tau", priors["tau"])
    num_subjects = d["w"].shape[0]
    with numpyro.plate("subject", num_subjects):
        z = numpyro.sample("z", dist.Normal(0.0, 1.0).expand([len(names)]).to_event(1))
    theta = jnp.exp(mu + sigma * z)
    pred = jax.vmap(lambda t, di: predictor(base, t, di, context))(theta, d)
    y = predictor.observed(d)
    # Normal(pred, τ) log-density, written out: a prediction of inf (a hold the model says
    # lasts forever, against a measured failure) has likelihood 0, i.e. log-density -inf.
    finite = jnp.isfinite(pred)
    r = (y - jnp.where(finite, pred, 0.0)) / tau
    ll = jnp.where(finite, -0.5 * r**2 - jnp.log(tau) - 0.5 * jnp.log(2 * jnp.pi), -jnp.inf)
    numpyro.factor("obs", jnp.sum(jnp.where(d["w"] > 0, ll, 0.0)))

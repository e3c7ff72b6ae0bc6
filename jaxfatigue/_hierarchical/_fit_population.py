"""`fit_population`: hierarchical Bayesian identification of fatigue parameters (NumPyro NUTS),
every subject's rate drawn from a lognormal population distribution."""

import dataclasses
import math
from collections.abc import Mapping, Sequence

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._body._anthropometry import Operator
from .._body._strength import AbstractStrength
from .._fatigue._ma import AbstractFatigueModel
from .._fatigue._three_compartment import ThreeCompartment
from .._fit._data import CapacityData, EnduranceData
from .._fit._fit import check_fit_inputs, stack_data
from .._solve import (
    DEFAULT_HORIZON,
    DEFAULT_MAX_STEPS,
    Tolerances,
    simulation_options,
    tolerance_options,
)
from .._task._assignment import Assignment, assignment_options
from .._task._trajectory import Task
from .._validation import check_int, warn_if_float32
from ._diagnostics import ess_bulk, split_rhat
from ._likelihood import Predictor, has_exact_hold
from ._nuts import as_arrays, nuts_program
from ._result import QUANTILES, EnduranceCurves, PopulationFit

_CURVE_DRAWS = 1000
_CURVE_LOADS = np.linspace(0.05, 0.95, 37)


def _units(model, names) -> tuple[str, ...]:
    if isinstance(model, ThreeCompartment):
        return tuple("1" if n.startswith("r_") else "1/s" for n in names)
    return tuple("1/min" for _ in names)


def default_priors(model, names, kind, observed) -> dict:
    """The weakly-informative hyperpriors (NumPyro distributions) by site name."""
    import numpyro.distributions as dist

    out = {}
    for n in names:
        out[f"mu_{n}"] = dist.Normal(float(np.log(float(getattr(model, n)))), 2.0)
        out[f"sigma_{n}"] = dist.HalfNormal(1.0)
    scale = 1.0 if kind != "capacity" else 0.2 * float(np.mean(np.abs(observed)))
    out["tau"] = dist.HalfNormal(scale)
    return out


def _describe(d) -> str:
    params = ", ".join(
        f"{k}={float(v):.4g}" for k, v in vars(d).items() if k in ("loc", "scale", "rate")
    )
    return f"{type(d).__name__}({params})"


def _positive_int(name, value, minimum) -> int:
    return check_int(name, value, minimum=minimum)
    return int(value)


def _key(key):
    if isinstance(key, int | np.integer) and not isinstance(key, bool):
        return jax.random.PRNGKey(int(key))
    key = jnp.asarray(key) if not isinstance(key, jax.Array) else key
    if jnp.issubdtype(key.dtype, jax.dtypes.prng_key):
        return jax.random.key_data(key)
    return key


@eqx.filter_jit
def _predict_all(predictor, base, theta, stacked, context):
    """Every subject's predictions at the same parameters `theta`, `(S, m)` (compiled once
    per predictor and shapes)."""
    return jax.vmap(lambda d: predictor(base, theta, d, context))(stacked)


@eqx.filter_jit
def _curves(predictor, base, mu, sigma, tau, eps, joints, loads):
    """ET quantile curves over draws: `(J, 3, F)` for the median subject and a new one."""

    def et(theta, j):
        d = {"joint": jnp.full(loads.shape, j), "f": loads}
        return jnp.exp(predictor(base, theta, d))

    def per_draw(mu, sigma, tau, e):
        med = jnp.stack([et(jnp.exp(mu), j) for j in joints])
        new = jnp.stack([et(jnp.exp(mu + sigma * e[:-1]), j) for j in joints])
        return med, new * jnp.exp(tau * e[-1])

    med, new = jax.vmap(per_draw)(mu, sigma, tau, eps)
    q = jnp.asarray(QUANTILES)
    return (
        jnp.moveaxis(jnp.quantile(med, q, axis=0), 0, 1),
        jnp.moveaxis(jnp.quantile(new, q, axis=0), 0, 1),
    )


def fit_population(
    model: AbstractFatigueModel,
    data: EnduranceData | CapacityData,
    *,
    params: Sequence[str] | None = None,
    num_warmup: int = 1000,
    num_samples: int = 1000,
    num_chains: int = 4,
    key=0,
    priors: Mapping | None = None,
    target_accept_prob: float = 0.9,
    max_tree_depth: int = 8,
    dense_mass: bool = True,
    task: Task | None = None,
    operator: Operator | None = None,
    strength: AbstractStrength | None = None,
    assignment: Assignment | None = None,
    tolerances: Tolerances | None = None,
    horizon: float = DEFAULT_HORIZON,
) -> PopulationFit:
    """Fit a fatigue model's parameters to every subject at once, hierarchically: each
    subject's parameters drawn from a lognormal population distribution, sampled with
    NumPyro's NUTS, so that thin subjects borrow strength from the others.

    The model (non-centred, for every free parameter θ and subject i):

    - `log θ_i = μ_θ + σ_θ z_i`, `z_i ~ Normal(0, 1)`;
    - endurance data: `log ET_obs ~ Normal(log ET_model(θ_i, joint, f), τ)`;
      capacity series: `Γcem_obs ~ Normal(Γcem_model(θ_i, t), τ)` (N·m, the task's
      simulation, [`jaxfatigue.capacity_at`][]);
    - hyperpriors (weakly informative; override any by site name with `priors`):
      `μ_θ ~ Normal(log θ₀, 2)` with θ₀ the value in `model` (a factor e² ≈ 7 either way
      at one SD), `σ_θ ~ HalfNormal(1)` (log scale: a geometric SD up to ≈ e²),
      `τ ~ HalfNormal(1)` in log endurance time, or `HalfNormal(0.2 × mean Γcem_obs)` N·m.

    Endurance times come from the model's closed form where it has one
    ([`jaxfatigue.AbstractFatigueModel.hold_endurance_time`][]: Ma2009, MaRecovery, the
    3CC), else from the diffrax solve with forward-mode derivatives, as do capacity series.
    The chains run vectorised on one device, NumPyro's NUTS kernel in one compiled program
    (a second fit of data of the same shapes, with the same sampler settings, does not
    compile again); each chain starts at the median of 15 prior draws (so chains start
    apart).

    **Arguments:**

    - `model`: the fatigue model (e.g. [`jaxfatigue.Ma2009`][]`()`): the prior centre of the
      fitted parameters and the fixed values of the others.
    - `data`: [`jaxfatigue.EnduranceData`][] or [`jaxfatigue.CapacityData`][], ≥ 2 subjects.
    - `params`: the model's scalar fields to fit (default: `k_shoulder`/`k_elbow` of the
      joints present; for the 3CC name them, e.g. `["F_elbow", "R_elbow"]`).
    - `num_warmup`, `num_samples`: NUTS warm-up and kept draws per chain; `num_chains`.
    - `key`: an int seed or a `jax.random` key (the same key gives the same draws).
    - `priors`: `{site: numpyro distribution}` for `mu_<name>`, `sigma_<name>`, `tau`.
    - `target_accept_prob`, `max_tree_depth`: NUTS settings; `dense_mass`: adapt a dense
      mass matrix (default; the population means and the subjects' z are correlated a
      posteriori: a diagonal one gave a 5× smaller least bulk ESS, 348 against 1,705, in
      the 40-subject benchmark, FIT_POPULATION_BENCHMARK.md). Its
      adaptation runs one Cholesky factorisation and a triangular solve per window, in
      sequence (never two LAPACK calls at once: MODEL.md's XLA deadlock needs concurrent
      ones; the `jaxfatigue` command also sets the XLA flag that rules it out).
    - `task`, `operator`, `strength`, `assignment`, `tolerances`, `horizon`: as in
      [`jaxfatigue.fit`][] (the task of capacity data; the solves without a closed form).

    **Returns:** a [`jaxfatigue.PopulationFit`][]: draws, the population median `exp(μ)` and
    geometric SD `exp(σ)` with 95 % credible intervals (`.population()`), per-subject
    posterior means and SDs, diagnostics (split R-hat, bulk ESS, divergences; `.warnings()`)
    and posterior-predictive endurance curves.

    **Raises:** `ValueError` for fewer than two subjects, `num_samples < 4`, `num_warmup < 1`,
    `num_chains < 1`, an unknown or unidentifiable parameter, an unknown prior site, or data
    the model cannot predict at its starting values; `TypeError` for a model given by name.

    **References:** M. D. Hoffman, A. Gelman, JMLR 15:1593-1623, 2014 (NUTS); D. Phan,
    N. Pradhan, M. Jankowiak, arXiv:1912.11554, 2019 (NumPyro); A. Vehtari et al.,
    Bayesian Anal. 16(2):667-718, 2021, doi:10.1214/20-BA1221 (R-hat, ESS); L. Ma et al.,
    Int. J. Ind. Ergon. 39(1):211-220, 2009, doi:10.1016/j.ergon.2008.04.004.
    """
    mode, mvc = assignment_options(assignment)
    tolerances = tolerance_options(tolerances)
    import numpyro.distributions as dist

    warn_if_float32()
    names = check_fit_inputs(model, data, params)
    if len(data.subjects) < 2:
        raise ValueError(
            f"fit_population needs at least 2 subjects to estimate a population, got "
            f"{len(data.subjects)} ({', '.join(data.subjects)}); for one subject use jf.fit"
        )
    num_warmup = _positive_int("num_warmup", num_warmup, 1)
    num_samples = _positive_int("num_samples", num_samples, 4)
    num_chains = _positive_int("num_chains", num_chains, 1)
    max_tree_depth = _positive_int("max_tree_depth", max_tree_depth, 1)
    if not 0 < target_accept_prob < 1:
        raise ValueError(f"target_accept_prob must be in (0, 1), got {target_accept_prob!r}")
    for n in names:
        v = float(getattr(model, n))
        if not (v > 0 and math.isfinite(v)):
            raise ValueError(f"params: {n} must start > 0 (the prior's centre), got {v!r}")
    if not (isinstance(horizon, int | float) and 0 < horizon < math.inf):
        raise ValueError(f"horizon must be a finite number > 0 s, got {horizon!r}")

    stacked, _ = stack_data(data)
    kind = "endurance" if isinstance(data, EnduranceData) else "capacity"
    rtol, atol = tolerances.resolved()
    hold_steps = tolerances.max_steps or DEFAULT_MAX_STEPS
    context = None
    if kind == "capacity":
        o = simulation_options(task, operator, model, strength, mode, mvc, None, tolerances)
        predictor = Predictor(names, "capacity", (mode, mvc, o.n, rtol, atol, o.max_steps))
        context = (o.task, o.operator, o.strength)
    elif has_exact_hold(model):
        predictor = Predictor(names, "exact", ())
    else:
        predictor = Predictor(names, "ode", (float(horizon), rtol, atol, hold_steps))

    all_priors = default_priors(model, names, kind, np.asarray(stacked["obs"]))
    for site, d in dict(priors or {}).items():
        if site not in all_priors:
            raise ValueError(f"priors: unknown site {site!r} (sites: {', '.join(all_priors)})")
        if not isinstance(d, dist.Distribution):
            raise TypeError(f"priors[{site!r}] must be a numpyro distribution, got {d!r}")
        all_priors[site] = d

    # The model must predict every observation at its starting values.
    theta0 = jnp.asarray([float(getattr(model, n)) for n in names])
    pred0 = np.asarray(_predict_all(predictor, model, theta0, stacked, context))
    w = np.asarray(stacked["w"]) > 0
    bad = w & ~np.isfinite(pred0)
    if bad.any():
        s = data.subjects[int(np.argwhere(bad)[0][0])]
        raise ValueError(
            f"the model cannot predict subject {s!r}'s data at its starting values "
            f"{dict(zip(names, map(float, theta0), strict=True))} (e.g. Ma2009's endurance "
            "time is 0 at relative_load = 1)"
        )

    sampled = dataclasses.replace(predictor, throw=False)  # see `Predictor.throw`
    run = nuts_program(
        sampled, num_warmup, num_samples, num_chains, float(target_accept_prob),
        max_tree_depth, bool(dense_mass),
    )  # fmt: skip
    chains = run(_key(key), *as_arrays((model, stacked, all_priors, context)))
    draws = {k: np.asarray(v) for k, v in chains.samples.items()}
    diverging = np.asarray(chains.diverging)

    mu = np.stack([draws[f"mu_{n}"] for n in names], axis=-1)
    sigma = np.stack([draws[f"sigma_{n}"] for n in names], axis=-1)
    tau = draws["tau"]
    theta = np.exp(mu[:, :, None, :] + sigma[:, :, None, :] * draws["z"])
    sites = {"tau": tau}
    for k, n in enumerate(names):
        sites[f"mu_{n}"] = mu[..., k]
        sites[f"sigma_{n}"] = sigma[..., k]
        sites[f"theta_{n}"] = theta[..., k]
    r_hat = {k: split_rhat(v) for k, v in sites.items()}
    ess = {k: ess_bulk(v) for k, v in sites.items()}

    curves = None
    if kind == "endurance":
        joints = tuple(int(j) for j in np.unique(np.asarray(data.joint)))
        flat = mu.shape[0] * mu.shape[1]
        most = _CURVE_DRAWS if predictor.kind == "exact" else _CURVE_DRAWS // 5
        pick = np.linspace(0, flat - 1, min(flat, most)).astype(int)
        eps = np.asarray(
            jax.random.normal(jax.random.fold_in(_key(key), 1), (len(pick), len(names) + 1))
        )
        med, new = _curves(
            predictor, model, mu.reshape(flat, -1)[pick], sigma.reshape(flat, -1)[pick],
            tau.ravel()[pick], eps, joints, jnp.asarray(_CURVE_LOADS),
        )  # fmt: skip
        curves = EnduranceCurves(
            tuple(("shoulder", "elbow")[j] for j in joints),
            _CURVE_LOADS.copy(),
            np.asarray(med),
            np.asarray(new),
        )
    return PopulationFit(
        names=names,
        units=_units(model, names),
        subjects=data.subjects,
        kind=kind,
        model=model,
        mu=mu,
        sigma=sigma,
        tau=tau,
        theta=theta,
        divergences=int(diverging.sum()),
        r_hat=r_hat,
        ess_bulk=ess,
        curves=curves,
        priors=tuple((k, _describe(v)) for k, v in all_priors.items()),
    )

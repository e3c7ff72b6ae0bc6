"""`PopulationFit`: posterior draws of a hierarchical fit, their summaries, diagnostics and
posterior-predictive endurance curves; NetCDF export and import."""

import math
from pathlib import Path

import equinox as eqx
import numpy as np

from .._io import atomic_write
from ._diagnostics import diagnostic_warnings

#: Warning levels of the diagnostics (Vehtari et al. 2021).
QUANTILES = (0.025, 0.5, 0.975)


class EnduranceCurves(eqx.Module):
    """Posterior-predictive endurance curves, per joint with data (`joints`, static); a
    part of [`jaxfatigue.PopulationFit`][] (`curves`), documented there:

    - `relative_load`: the grid of f, `(F,)`;
    - `median`: the endurance time (s) of the population-median subject, `exp(μ)`, its
      2.5 %, 50 % and 97.5 % posterior quantiles, `(J, 3, F)`;
    - `predictive`: a new measurement of a new subject (`θ = exp(μ + σ ε)`, times
      `exp(τ ε')`), the same quantiles, `(J, 3, F)`.
    """

    joints: tuple[str, ...] = eqx.field(static=True)
    relative_load: np.ndarray
    median: np.ndarray
    predictive: np.ndarray


class PopulationFit(eqx.Module):
    """The outcome of [`jaxfatigue.fit_population`][].

    - `names` (static): the fitted parameters; `units`: their units (min⁻¹ for Ma's rates).
    - `subjects` (static): subject ids in the data's order.
    - `model`: the base model (fixed values of the parameters not fitted).
    - `kind` (static): `"endurance"` or `"capacity"`.
    - `mu`, `sigma`: draws of each parameter's population log-mean and log-SD,
      `(chains, draws, p)`; `tau`: the observation noise (log s, or N·m), `(chains, draws)`;
      `theta`: each subject's parameters, `(chains, draws, S, p)`, in the model's units.
    - `divergences`: divergent transitions after warm-up, all chains.
    - `r_hat`, `ess_bulk`: `{site: array}` for `mu_*`, `sigma_*`, `tau` (scalars) and
      `theta_*` (per subject), rank-normalised split R-hat and bulk ESS.
    - `curves` (endurance data, else `None`): the posterior-predictive endurance curves
      per joint with data, an `EnduranceCurves` with `joints` (static), `relative_load`
      (the grid of f, `(F,)`), `median` (the endurance time, s, of the population-median
      subject `exp(μ)`: its 2.5 %, 50 % and 97.5 % posterior quantiles, `(J, 3, F)`) and
      `predictive` (a new measurement of a new subject, `θ = exp(μ + σ ε)` times
      `exp(τ ε')`: the same quantiles, `(J, 3, F)`).
    - `priors` (static): each hyperprior as text.
    """

    names: tuple[str, ...] = eqx.field(static=True)
    units: tuple[str, ...] = eqx.field(static=True)
    subjects: tuple[str, ...] = eqx.field(static=True)
    kind: str = eqx.field(static=True)
    model: object
    mu: np.ndarray
    sigma: np.ndarray
    tau: np.ndarray
    theta: np.ndarray
    divergences: int
    r_hat: dict
    ess_bulk: dict
    curves: EnduranceCurves | None
    priors: tuple[tuple[str, str], ...] = eqx.field(static=True)

    @property
    def num_chains(self) -> int:
        return int(self.mu.shape[0])

    @property
    def num_samples(self) -> int:
        return int(self.mu.shape[1])

    @property
    def r_hat_max(self) -> float:
        """The largest R-hat (NaN where one cannot be computed)."""
        flat = np.concatenate([np.ravel(v) for v in self.r_hat.values()])
        return float(np.nan if np.isnan(flat).any() else flat.max())

    @property
    def ess_bulk_min(self) -> float:
        return float(min(np.min(v) for v in self.ess_bulk.values()))

    def population(self) -> dict:
        """`{name: {"median", "median_ci95", "gsd", "gsd_ci95"}}`: the population median
        `exp(μ)` and geometric SD `exp(σ)`, posterior medians and central 95 % intervals."""
        out = {}
        for k, n in enumerate(self.names):
            med = np.exp(self.mu[..., k]).ravel()
            gsd = np.exp(self.sigma[..., k]).ravel()
            lo, mid, hi = np.quantile(med, QUANTILES)
            glo, gmid, ghi = np.quantile(gsd, QUANTILES)
            out[n] = {
                "median": float(mid),
                "median_ci95": [float(lo), float(hi)],
                "gsd": float(gmid),
                "gsd_ci95": [float(glo), float(ghi)],
            }
        return out

    def subject_mean(self) -> np.ndarray:
        """Posterior means of each subject's parameters, `(S, p)`."""
        return self.theta.mean(axis=(0, 1))

    def subject_sd(self) -> np.ndarray:
        """Posterior standard deviations of each subject's parameters, `(S, p)`."""
        return self.theta.std(axis=(0, 1), ddof=1)

    def warnings(self) -> list[str]:
        """Diagnostic warnings (empty when R-hat ≤ 1.01 everywhere, the bulk ESS is at least
        100 per chain and there are no divergences; see `_diagnostics.diagnostic_warnings`)."""
        return diagnostic_warnings(self.r_hat, self.ess_bulk, self.divergences, self.num_chains)

    def to_dict(self) -> dict:
        """The JSON summary: population, per-subject posterior mean/SD, diagnostics."""

        def num(x):
            x = float(x)
            return x if math.isfinite(x) else None

        mean, sd = self.subject_mean(), self.subject_sd()

        def subject(i):
            return {
                n: {"mean": num(mean[i, k]), "sd": num(sd[i, k])} for k, n in enumerate(self.names)
            }

        return {
            "population": self.population(),
            "subjects": {s: subject(i) for i, s in enumerate(self.subjects)},
            "diagnostics": {
                "r_hat_max": num(self.r_hat_max),
                "ess_bulk_min": num(self.ess_bulk_min),
                "divergences": int(self.divergences),
                "chains": self.num_chains,
                "draws_per_chain": self.num_samples,
            },
            "units": dict(zip(self.names, self.units, strict=True)),
        }

    def to_xarray(self):
        """The draws as an `xarray.Dataset` (dims `chain`, `draw`, `subject`), with the
        names, units, priors and diagnostics as attributes."""
        import xarray as xr

        data = {"tau": (("chain", "draw"), self.tau)}
        for k, n in enumerate(self.names):
            data[f"mu_{n}"] = (("chain", "draw"), self.mu[..., k])
            data[f"sigma_{n}"] = (("chain", "draw"), self.sigma[..., k])
            data[n] = (("chain", "draw", "subject"), self.theta[..., k])
        ds = xr.Dataset(data, coords={"subject": np.asarray(self.subjects, dtype=str)})
        ds.attrs.update(
            {
                "format": "jaxfatigue.PopulationFit 1",
                "model": type(self.model).__name__,
                "kind": self.kind,
                "names": ",".join(self.names),
                "units": ",".join(self.units),
                "divergences": int(self.divergences),
                "r_hat_max": self.r_hat_max,
                "ess_bulk_min": self.ess_bulk_min,
                "priors": "; ".join(f"{k}: {v}" for k, v in self.priors),
            }
        )
        return ds

    def to_netcdf(self, path) -> Path:
        """Write the draws to a NetCDF file (atomically; scipy's NetCDF3 writer), readable
        by [`jaxfatigue.io.load_posterior`][] and `xarray.open_dataset`."""
        ds = self.to_xarray()
        return atomic_write(path, lambda tmp: ds.to_netcdf(tmp, engine="scipy"))


class Posterior(eqx.Module):
    """Population-level draws read back from a posterior file: `mu`, `sigma` `(draws,)`
    per parameter name (log scale), and where they came from."""

    names: tuple[str, ...] = eqx.field(static=True)
    units: tuple[str, ...] = eqx.field(static=True)
    mu: dict
    sigma: dict
    source: str = eqx.field(static=True)


def posterior_draws(result) -> Posterior:
    """The population-level draws of a [`jaxfatigue.PopulationFit`][] or a
    [`jaxfatigue.Posterior`][] (returned unchanged)."""
    if isinstance(result, Posterior):
        return result
    if not isinstance(result, PopulationFit):
        raise TypeError(f"expected a PopulationFit or Posterior, got {type(result).__name__}")
    return Posterior(
        result.names,
        result.units,
        {n: result.mu[..., k].ravel() for k, n in enumerate(result.names)},
        {n: result.sigma[..., k].ravel() for k, n in enumerate(result.names)},
        f"hierarchical fit of {len(result.subjects)} subjects ({type(result.model).__name__})",
    )


def load_posterior(path) -> Posterior:
    """Read the population-level draws of a file written by
    [`jaxfatigue.PopulationFit.to_netcdf`][] (or `jaxfatigue fit --population --out`).

    **Raises:** `FileNotFoundError`; `ValueError` if the file is not such a posterior or its
    draws are not finite."""
    import xarray as xr

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"posterior file {str(path)!r} does not exist")
    try:
        with xr.open_dataset(path, engine="scipy") as ds:
            ds = ds.load()
    except Exception as e:  # not a NetCDF file
        raise ValueError(f"{path}: not a posterior NetCDF file ({e})") from None
    if ds.attrs.get("format") != "jaxfatigue.PopulationFit 1":
        raise ValueError(f"{path}: not a jaxfatigue posterior (no 'format' attribute)")
    names = tuple(str(ds.attrs["names"]).split(","))
    units = tuple(str(ds.attrs["units"]).split(","))
    mu, sigma = {}, {}
    for n in names:
        for store, site in ((mu, f"mu_{n}"), (sigma, f"sigma_{n}")):
            if site not in ds:
                raise ValueError(f"{path}: missing variable {site!r}")
            v = np.asarray(ds[site].values, dtype=float).ravel()
            if not np.all(np.isfinite(v)):
                raise ValueError(f"{path}: {site} has non-finite draws")
            store[n] = v
        if not np.all(sigma[n] > 0):
            raise ValueError(f"{path}: sigma_{n} must be > 0")
    return Posterior(names, units, mu, sigma, f"{path} ({ds.attrs.get('model', '?')})")

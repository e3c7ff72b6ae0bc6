"""Distributions of one operator parameter: normal, lognormal, uniform, each truncatable.

Each samples by its quantile function (inverse CDF) from a uniform variate `u`, so that a
Gaussian copula (`u = Φ(z)`, `z` correlated standard normals) gives correlated parameters
with exactly these marginals. Sampling is NumPy (scipy's `ndtr`/`ndtri`): it happens once,
before the compiled evaluation.
"""

import math

import equinox as eqx
import numpy as np
from scipy.special import ndtr, ndtri


def _number(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise TypeError(f"{name} must be a number, got {value!r}")
    value = float(value)
    if math.isnan(value):
        raise ValueError(f"{name} must not be NaN")
    return value


class AbstractDistribution(eqx.Module):
    """A distribution of one scalar parameter, with optional truncation to `[low, high]`.

    Subclasses implement the untruncated `_cdf(x)` and `_ppf(u)` (NumPy) and `describe()`.
    """

    low: eqx.AbstractVar[float]
    high: eqx.AbstractVar[float]

    def _cdf(self, x: float) -> float:
        raise NotImplementedError

    def _ppf(self, u: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def describe(self) -> str:
        raise NotImplementedError

    def _mass(self) -> tuple[float, float]:
        lo = 0.0 if self.low == -math.inf else float(self._cdf(self.low))
        hi = 1.0 if self.high == math.inf else float(self._cdf(self.high))
        return lo, hi

    def _check_bounds(self, what: str) -> None:
        if not self.low < self.high:
            raise ValueError(
                f"{what}: low must be < high, got low={self.low!r}, high={self.high!r}"
            )
        lo, hi = self._mass()
        if not hi - lo > 1e-9:
            raise ValueError(
                f"{what}: the truncation [{self.low!r}, {self.high!r}] holds (almost) none of "
                "the distribution"
            )

    def ppf(self, u) -> np.ndarray:
        """The (truncated) quantile function at `u` in (0, 1)."""
        lo, hi = self._mass()
        x = self._ppf(lo + (hi - lo) * np.asarray(u, dtype=float))
        return np.clip(x, self.low, self.high)  # rounding at the truncation's ends

    def _bounds_text(self) -> str:
        if self.low == -math.inf and self.high == math.inf:
            return ""
        return f", truncated to [{self.low:g}, {self.high:g}]"


def _bounds(low, high) -> tuple[float, float]:
    return _number("low", low), _number("high", high)


class Normal(AbstractDistribution):
    """The normal distribution `N(mean, sd²)`, optionally truncated to `[low, high]`.

    **Arguments:** `mean`, `sd` (`> 0`), in the parameter's units; keyword-only `low`,
    `high` (default: not truncated).

    **Raises:** `ValueError` for `sd <= 0`, a non-finite `mean`/`sd`, `low >= high`, or a
    truncation that holds (almost) none of the distribution.
    """

    mean: float = eqx.field(static=True)
    sd: float = eqx.field(static=True)
    low: float = eqx.field(static=True)
    high: float = eqx.field(static=True)

    def __init__(self, mean, sd, *, low=-math.inf, high=math.inf):
        self.mean, self.sd = _number("normal mean", mean), _number("normal sd", sd)
        self.low, self.high = _bounds(low, high)
        if not (math.isfinite(self.mean) and math.isfinite(self.sd)):
            raise ValueError(f"normal: mean and sd must be finite, got mean={mean!r}, sd={sd!r}")
        if not self.sd > 0:
            raise ValueError(f"normal: sd must be > 0 (a fixed value is a number), got {sd!r}")
        self._check_bounds("normal")

    def _cdf(self, x):
        return ndtr((x - self.mean) / self.sd)

    def _ppf(self, u):
        return self.mean + self.sd * ndtri(u)

    def describe(self):
        return f"normal(mean {self.mean:g}, sd {self.sd:g}{self._bounds_text()})"


class LogNormal(AbstractDistribution):
    """The lognormal distribution with the given `mean` and `sd` **of the variable itself**
    (as papers report a positive quantity such as a fatigue rate), optionally truncated.

    With `σ² = ln(1 + sd²/mean²)` and `μ = ln(mean) − σ²/2`, `ln X ~ N(μ, σ²)`, so that
    `E[X] = mean` and `SD[X] = sd` (untruncated).

    **Arguments:** `mean` (`> 0`), `sd` (`> 0`); keyword-only `low` (default 0), `high`.

    **Raises:** `ValueError` for `mean <= 0`, `sd <= 0`, non-finite values, `low >= high`, or
    an empty truncation.
    """

    mean: float = eqx.field(static=True)
    sd: float = eqx.field(static=True)
    low: float = eqx.field(static=True)
    high: float = eqx.field(static=True)

    def __init__(self, mean, sd, *, low=0.0, high=math.inf):
        self.mean, self.sd = _number("lognormal mean", mean), _number("lognormal sd", sd)
        self.low, self.high = _bounds(max(float(low), 0.0) if low is not None else 0.0, high)
        if not (math.isfinite(self.mean) and math.isfinite(self.sd)):
            raise ValueError(f"lognormal: mean and sd must be finite, got {mean!r}, {sd!r}")
        if not self.mean > 0:
            raise ValueError(f"lognormal: mean must be > 0, got {mean!r}")
        if not self.sd > 0:
            raise ValueError(f"lognormal: sd must be > 0 (a fixed value is a number), got {sd!r}")
        self._check_bounds("lognormal")

    @property
    def log_params(self) -> tuple[float, float]:
        """`(μ, σ)` of `ln X`."""
        s2 = math.log1p((self.sd / self.mean) ** 2)
        return math.log(self.mean) - 0.5 * s2, math.sqrt(s2)

    def _cdf(self, x):
        if x <= 0:
            return 0.0
        mu, s = self.log_params
        return ndtr((math.log(x) - mu) / s)

    def _ppf(self, u):
        mu, s = self.log_params
        return np.exp(mu + s * ndtri(u))

    def describe(self):
        return f"lognormal(mean {self.mean:g}, sd {self.sd:g}{self._bounds_text()})"


class Uniform(AbstractDistribution):
    """The uniform distribution on `[low, high]`.

    **Raises:** `ValueError` unless `low < high`, both finite.
    """

    low: float = eqx.field(static=True)
    high: float = eqx.field(static=True)

    def __init__(self, low, high):
        self.low, self.high = _bounds(low, high)
        if not (math.isfinite(self.low) and math.isfinite(self.high)):
            raise ValueError(f"uniform: low and high must be finite, got {low!r}, {high!r}")
        if not self.low < self.high:
            raise ValueError(f"uniform: low must be < high, got low={low!r}, high={high!r}")

    def _cdf(self, x):
        return min(max((x - self.low) / (self.high - self.low), 0.0), 1.0)

    def _ppf(self, u):
        return self.low + (self.high - self.low) * u

    def describe(self):
        return f"uniform({self.low:g}, {self.high:g})"


class PosteriorPredictive(AbstractDistribution):
    """The posterior-predictive distribution of a new subject's positive parameter from a
    hierarchical fit: draw the population's `(μ, σ)` from the posterior, then
    `ln X ~ N(μ, σ²)`, a mixture of lognormals over the posterior draws, so the uncertainty of
    the population's median and spread widens the distribution.

    Built by [`jaxfatigue.Population.from_posterior`][]. The CDF (the mean of the draws'
    lognormal CDFs) is tabulated on 4,097 points of `ln x` spanning every draw's ±9σ, and the
    quantile function interpolates it linearly (relative error in x below 1e-3).

    **Arguments:** `mu`, `sigma`: the posterior draws of the log-mean and log-SD (equal
    length, σ > 0); keyword-only `name` for messages.
    """

    grid: tuple[float, ...] = eqx.field(static=True)
    cdf: tuple[float, ...] = eqx.field(static=True)
    median: float = eqx.field(static=True)
    gsd: float = eqx.field(static=True)
    num_draws: int = eqx.field(static=True)
    low: float = eqx.field(static=True)
    high: float = eqx.field(static=True)

    def __init__(self, mu, sigma, *, name: str = "parameter"):
        mu = np.asarray(mu, dtype=float).ravel()
        sigma = np.asarray(sigma, dtype=float).ravel()
        if mu.shape != sigma.shape or mu.size == 0:
            raise ValueError(f"{name}: mu and sigma need the same number (>= 1) of draws")
        if not (np.all(np.isfinite(mu)) and np.all(np.isfinite(sigma)) and np.all(sigma > 0)):
            raise ValueError(f"{name}: posterior draws must be finite, with sigma > 0")
        lo = float(np.min(mu - 9 * sigma))
        hi = float(np.max(mu + 9 * sigma))
        grid = np.linspace(lo, hi, 4097)
        cdf = np.zeros_like(grid)
        for start in range(0, mu.size, 256):  # memory: 4097 × 256 at a time
            m, s = mu[start : start + 256], sigma[start : start + 256]
            cdf += ndtr((grid[:, None] - m) / s).sum(axis=1)
        cdf /= mu.size
        cdf[0], cdf[-1] = 0.0, 1.0
        self.grid = tuple(map(float, grid))
        self.cdf = tuple(map(float, np.maximum.accumulate(cdf)))
        self.median = float(np.exp(np.median(mu)))
        self.gsd = float(np.exp(np.median(sigma)))
        self.num_draws = int(mu.size)
        self.low, self.high = 0.0, math.inf

    def _cdf(self, x):
        if x <= 0:
            return 0.0
        return float(np.interp(math.log(x), self.grid, self.cdf))

    def _ppf(self, u):
        return np.exp(np.interp(np.asarray(u, dtype=float), self.cdf, self.grid))

    def describe(self):
        return (
            f"posterior predictive (median {self.median:.4g}, gsd {self.gsd:.4g}, "
            f"{self.num_draws} draws)"
        )


DISTRIBUTIONS = {"normal": Normal, "lognormal": LogNormal, "uniform": Uniform}


def distribution_from_table(name: str, spec) -> "AbstractDistribution | float":
    """A number, or a table such as `{dist = "lognormal", mean = 1.02, sd = 0.49}` (TOML),
    as a fixed value or a distribution; `name` is the parameter, for messages."""
    if isinstance(spec, AbstractDistribution):
        return spec
    if not isinstance(spec, dict):
        return _number(name, spec)
    spec = dict(spec)
    kind = spec.pop("dist", None)
    if kind not in DISTRIBUTIONS:
        raise ValueError(
            f"{name}: dist must be one of {', '.join(map(repr, DISTRIBUTIONS))}, got {kind!r}"
        )
    allowed = {"normal": {"mean", "sd", "low", "high"}, "lognormal": {"mean", "sd", "low", "high"},
               "uniform": {"low", "high"}}[kind]  # fmt: skip
    extra = set(spec) - allowed
    if extra:
        raise ValueError(f"{name}: unknown key(s) for {kind}: {', '.join(sorted(extra))}")
    try:
        return DISTRIBUTIONS[kind](**spec)
    except TypeError as e:
        raise ValueError(f"{name}: {e}") from None
    except ValueError as e:
        raise ValueError(f"{name}: {e}") from None

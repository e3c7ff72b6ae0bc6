"""`fit`: identify fatigue-model parameters from measured data, through the diffrax solve."""

import dataclasses
import math
import warnings
from collections.abc import Callable, Sequence
from typing import Literal

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax
from jaxtyping import Array, Bool, Float, Int

from .. import _programs
from .._body._anthropometry import Operator
from .._body._strength import AbstractStrength
from .._fatigue._ma import AbstractFatigueModel
from .._solve import (
    DEFAULT_HORIZON,
    DEFAULT_MAX_STEPS,
    RESULTS,
    Tolerances,
    capacity_at_compiled,
    endurance_time_compiled,
    simulation_options,
    tolerance_options,
)
from .._task._assignment import Assignment, assignment_options
from .._task._trajectory import Task
from .._validation import (
    as_array,
    as_float_array,
    check_choice,
    warn_if_float32,
)
from ._data import CapacityData, EnduranceData

Loss = Literal["least_squares", "huber"]
Optimizer = Literal["lbfgs", "adam"]
JOINT_SUFFIX = ("_shoulder", "_elbow")
_U_MAX = 40.0  # |log θ| bound of the optimiser's trial points


class FitResult(eqx.Module):
    """The outcome of [`jaxfatigue.fit`][] for every subject (leading axis `S`).

    - `names` (static): the free parameters, in order (e.g. `("k_shoulder", "k_elbow")`).
    - `subjects` (static): subject ids, in the data's order.
    - `value`: fitted parameters `(S, p)`, in the model's units (min⁻¹ for Ma's `k`).
    - `stderr`: Laplace standard errors `(S, p)`: square roots of the diagonal of the inverse
      Hessian of the negative log-likelihood at the optimum (`inf` where it is singular).
    - `covariance`: that inverse Hessian `(S, p, p)`.
    - `model`: the fitted model, its fitted fields batched with shape `(S,)`.
    - `loss_history`: the loss before each step and after the last, `(S, max_steps + 1)`
      (repeating the final value once converged).
    - `num_steps`, `converged`: optimiser steps taken and whether the gradient tolerance was
      met, `(S,)`.
    - `rmse`, `r2`: fit quality on the residual scale (log endurance time, or Γcem in N·m),
      `(S,)`; `num_points`: data points per subject.
    """

    names: tuple[str, ...] = eqx.field(static=True)
    subjects: tuple[str, ...] = eqx.field(static=True)
    value: Float[Array, "S p"]
    stderr: Float[Array, "S p"]
    covariance: Float[Array, "S p p"]
    model: AbstractFatigueModel
    loss_history: Float[Array, "S steps"]
    num_steps: Int[Array, " S"]
    converged: Bool[Array, " S"]
    rmse: Float[Array, " S"]
    r2: Float[Array, " S"]
    num_points: Int[Array, " S"]

    def params(self, subject: int | str = 0) -> dict[str, tuple[float, float]]:
        """`{name: (value, stderr)}` of one subject (by index or id)."""
        i = self.subjects.index(subject) if isinstance(subject, str) else int(subject)
        return {
            n: (float(self.value[i, k]), float(self.stderr[i, k]))
            for k, n in enumerate(self.names)
        }

    def subject_model(self, subject: int | str = 0) -> AbstractFatigueModel:
        """The fitted model of one subject (by index or id)."""
        i = self.subjects.index(subject) if isinstance(subject, str) else int(subject)
        return jax.tree_util.tree_map(lambda x: x[i] if jnp.ndim(x) else x, self.model)


# --- data, stacked per subject (padded, with weights) -------------------------------------


def _distinct_points(data) -> np.ndarray:
    """Distinct data rows per subject `(S,)` (identical repeats count once)."""
    if isinstance(data, EnduranceData):
        cols = (data.joint, data.relative_load, data.endurance_time)
    else:
        cols = (data.joint, data.group, data.t, data.capacity)
    rows = np.stack([np.asarray(data.subject_index, dtype=float)] + [
        np.asarray(c, dtype=float) for c in cols
    ], axis=1)  # fmt: skip
    unique = np.unique(rows, axis=0)
    return np.bincount(unique[:, 0].astype(int), minlength=len(data.subjects))


def stack_data(data) -> tuple[dict, np.ndarray]:
    """Per-subject arrays `(S, m)` padded to the largest subject, with weights 0/1."""
    sidx = np.asarray(data.subject_index)
    counts = np.bincount(sidx, minlength=len(data.subjects))
    m = int(counts.max())
    if isinstance(data, EnduranceData):
        cols = {
            "joint": (np.asarray(data.joint), 0),
            "f": (np.asarray(data.relative_load), 0.5),
            "obs": (np.asarray(data.endurance_time), 1.0),
        }
        order = np.arange(len(sidx))
    else:
        cols = {
            "joint": (np.asarray(data.joint), 0),
            "group": (np.asarray(data.group), 0),
            "t": (np.asarray(data.t), None),  # padded with the subject's last time
            "obs": (np.asarray(data.capacity), 1.0),
        }
        order = np.lexsort((np.asarray(data.t), sidx))  # times sorted within each subject
    out = {k: [] for k in [*cols, "w"]}
    for s in range(len(data.subjects)):
        rows = order[sidx[order] == s]
        pad = m - len(rows)
        for k, (v, fill) in cols.items():
            fill = v[rows][-1] if fill is None else fill
            out[k].append(np.concatenate([v[rows], np.full(pad, fill, dtype=v.dtype)]))
        out["w"].append(np.concatenate([np.ones(len(rows)), np.zeros(pad)]))
    stacked = {k: np.stack(v) for k, v in out.items()}
    return {k: as_array(v, v.dtype) for k, v in stacked.items()}, counts


# --- residuals ------------------------------------------------------------------------------


class Residuals(eqx.Module):
    """Residuals of one subject's data for a model; `y` is the observation on the residual's
    scale (for R²)."""

    kind: str = eqx.field(static=True)
    opts: dict
    static: tuple = eqx.field(static=True)
    # Without `throw` a failed solve predicts NaN (a loss a line search rejects) instead of
    # raising: a trial point far from the optimum (a stiff recovery rate) must not end a fit.
    throw: bool = eqx.field(static=True, default=True)

    def predict(self, model, d):
        """The model's prediction and the observation, both on the residual's scale (log
        endurance time, or Γcem in N·m), `(m,)` each."""
        if self.kind == "endurance":
            horizon, rtol, atol, steps = self.static
            pred = jax.vmap(
                lambda j, f: endurance_time_compiled(
                    model, j, f, horizon, rtol, atol, steps, diffrax.ForwardMode(), False
                )
            )(d["joint"], d["f"])
            return jnp.log(pred), jnp.log(d["obs"])
        mode, mvc, n, rtol, atol, steps = self.static
        o = self.opts
        cem, problem = capacity_at_compiled(
            o["task"],
            o["operator"],
            model,
            o["strength"],
            d["t"],
            mode=mode,
            mvc=mvc,
            n=n,
            rtol=rtol,
            atol=atol,
            steps=steps,
            adjoint=diffrax.ForwardMode(),
            throw=self.throw,
        )
        pred = cem[jnp.arange(cem.shape[0]), d["joint"], d["group"]]
        if not self.throw:
            pred = jnp.where(problem == RESULTS.successful, pred, jnp.nan)
        return pred, d["obs"]

    def __call__(self, model, d):
        pred, y = self.predict(model, d)
        return pred - y, y


def _rho(r, loss, delta):
    if loss == "huber":
        return optax.losses.huber_loss(r, delta=delta)
    return 0.5 * r**2


# --- the optimisation -----------------------------------------------------------------------


class _Problem(eqx.Module):
    base: AbstractFatigueModel
    residuals: Residuals
    names: tuple[str, ...] = eqx.field(static=True)
    loss: str = eqx.field(static=True)
    delta: float = eqx.field(static=True)

    def with_params(self, theta):
        getters = lambda m: tuple(getattr(m, n) for n in self.names)  # noqa: E731
        return eqx.tree_at(getters, self.base, tuple(theta[i] for i in range(len(self.names))))

    def loss_with_residuals(self, theta, d):
        """The loss, and `(loss, residuals, observations)` as its aux (for the statistics)."""
        r, y = self.residuals(self.with_params(theta), d)
        value = jnp.sum(d["w"] * _rho(r, self.loss, self.delta))
        return value, (value, r, y)

    def loss_theta(self, theta, d):
        return self.loss_with_residuals(theta, d)[0]

    def loss_u(self, u, d):  # positive parameters, optimised as u = log θ
        # Clipped so that a line search's trial steps stay positive and finite.
        return self.loss_theta(jnp.exp(jnp.clip(u, -_U_MAX, _U_MAX)), d)

    def value_and_grad(self, u, d):  # forward mode: a few parameters, through diffrax
        def both(u):
            v = self.loss_u(u, d)
            return v, v

        g, v = jax.jacfwd(both, has_aux=True)(u)
        return v, g


def _make_optimizer(name, learning_rate):
    if name == "adam":
        return optax.adam(learning_rate)
    # The line search is ours (`_chunk`): each trial point gets value and gradient in one
    # forward-mode solve. optax's `scale_by_backtracking_linesearch` (value-only trial points,
    # then one more solve for the gradient: its `store_grad` needs reverse mode) reaches the
    # same optimum (to 3e-9) with 1.3-1.4x the solves: 1.04-1.64x our time on MaRecovery
    # capacity fits, 0.88-0.92x on Huber endurance fits, in three runs of
    # experiments/benchmarks/fit_linesearch.py (FIT_LINESEARCH_BENCHMARK.md); `fit` with it
    # in place of ours took 11.5 s against 4.1-6.0 s on the least-squares capacity fit.
    return optax.lbfgs(linesearch=None)


class _Carry(eqx.Module):
    u: Array
    opt_state: optax.OptState
    value: Array
    grad: Array
    converged: Array  # the gradient tolerance is met
    done: Array  # converged, or no further progress possible (kept at the best point)
    steps: Array
    fails: Array  # consecutive steps without progress


@eqx.filter_jit
def _init(pb, opt_name, lr, gtol, u0, data):
    """The optimisation's first state: loss, gradient and optimiser state at `u0` (one
    compiled program, so that a kept-program run does no eager JAX work around it)."""
    opt = _make_optimizer(opt_name, lr)
    v0, g0 = jax.vmap(pb.value_and_grad)(u0, data)
    conv0 = jax.vmap(lambda v, g: _converged(v, g, gtol))(v0, g0)
    zeros = jnp.zeros(u0.shape[0], dtype=int)
    return _Carry(u0, jax.vmap(opt.init)(u0), v0, g0, conv0, conv0, zeros, zeros)


@eqx.filter_jit
def _chunk(pb, opt_name, lr, gtol, xtol, carry, data, length):
    opt = _make_optimizer(opt_name, lr)

    def one(c: _Carry, d):
        upd, s = opt.update(c.grad, c.opt_state, c.u)
        if opt_name == "lbfgs":
            # Backtracking: the full step, then halve it until the loss decreases (Armijo,
            # c1 = 1e-4). One loop evaluates every trial point (the model traced once).
            slope = jnp.vdot(upd, c.grad)

            def bad(x):
                first, t, _, v, _ = x
                armijo = v <= c.value + 1e-4 * t * slope
                return first | (~c.done & (t > 2.0**-20) & ~(jnp.isfinite(v) & armijo))

            def trial(x):
                first, t = x[0], x[1]
                t = jnp.where(first, 1.0, 0.5 * t)
                return (jnp.asarray(False), t, c.u + t * upd, *pb.value_and_grad(c.u + t * upd, d))

            start = (jnp.asarray(True), jnp.asarray(1.0), c.u, c.value, c.grad)
            _, _, u, v, g = jax.lax.while_loop(bad, trial, start)
        else:
            u, v, g = c.u + upd, *pb.value_and_grad(c.u + upd, d)
        ok = jnp.isfinite(v) & jnp.all(jnp.isfinite(u)) & jnp.all(jnp.isfinite(g))
        if opt_name == "lbfgs":  # the line search found no decrease: at precision's end
            ok = ok & (v < c.value)
        conv = _converged(v, g, gtol)
        if opt_name == "lbfgs":
            # The quasi-Newton step estimates the distance to the optimum: once it is below
            # xtol the parameters are known to that precision, even where solver noise in
            # the gradient keeps it above gtol.
            tiny = jnp.max(jnp.abs(upd)) <= xtol
            conv = conv | (ok & (jnp.max(jnp.abs(u - c.u)) <= xtol))
        else:
            tiny = jnp.asarray(False)
        new = _Carry(u, s, v, g, conv, conv, c.steps + 1, jnp.zeros_like(c.fails))
        # No progress: forget the curvature pairs (e.g. Huber's flat Hessian) and retry
        # from the best point; a second failure in a row ends the search there.
        retry = _Carry(
            c.u,
            opt.init(c.u),
            c.value,
            c.grad,
            c.converged | tiny,
            (c.fails >= 1) | tiny,
            c.steps + 1,
            c.fails + 1,
        )
        new = jax.tree_util.tree_map(lambda a, b: jnp.where(ok, a, b), new, retry)
        return jax.tree_util.tree_map(lambda a, b: jnp.where(c.done, a, b), c, new)

    def step(c, _):
        # Once every subject is done the step is skipped (a real branch: outside the vmap).
        c = jax.lax.cond(jnp.all(c.done), lambda c: c, lambda c: jax.vmap(one)(c, data), c)
        return c, c.value

    carry, values = jax.lax.scan(step, carry, None, length=length)
    return carry, values.T


def _converged(value, grad, gtol):
    return jnp.max(jnp.abs(grad)) <= gtol * (1.0 + jnp.abs(value))


def _spd_inverse(a):
    """Inverse of a small symmetric matrix by an unrolled Cholesky factorisation, and whether
    it is positive definite. Written out (no LAPACK): batched LAPACK calls in one program can
    deadlock XLA on CPU (see MODEL.md, numerical notes)."""
    p = a.shape[0]
    chol = [[jnp.zeros(()) for _ in range(p)] for _ in range(p)]
    pd = jnp.asarray(True)
    for i in range(p):
        for j in range(i + 1):
            acc = a[i, j] - sum((chol[i][k] * chol[j][k] for k in range(j)), jnp.zeros(()))
            if i == j:
                pd = pd & (acc > 0)
                chol[i][i] = jnp.sqrt(jnp.where(acc > 0, acc, 1.0))
            else:
                chol[i][j] = acc / chol[j][j]
    # inv(L) by forward substitution, then inv(A) = inv(L)ᵀ inv(L).
    linv = [[jnp.zeros(()) for _ in range(p)] for _ in range(p)]
    for i in range(p):
        linv[i][i] = 1.0 / chol[i][i]
        for j in range(i):
            acc = sum((chol[i][k] * linv[k][j] for k in range(j, i)), jnp.zeros(()))
            linv[i][j] = -acc / chol[i][i]
    li = jnp.array([[linv[i][j] for j in range(p)] for i in range(p)])
    return li.T @ li, pd


@eqx.filter_jit
def _statistics(pb, u, data):
    def one(u, d):
        theta = jnp.exp(u)
        # One trace of the model: the Hessian, with the value and residuals as its aux.
        grad = jax.jacfwd(pb.loss_with_residuals, has_aux=True)
        hess, (value, r, y) = jax.jacfwd(lambda t: grad(t, d), has_aux=True)(theta)
        n = jnp.sum(d["w"])
        dof = n - theta.shape[0]
        sigma2 = 2.0 * value / dof  # the likelihood's scale, profiled out
        inv, pd = _spd_inverse(hess)
        cov = sigma2 * inv
        ok = jnp.all(jnp.isfinite(cov)) & pd
        var = jnp.where(ok, jnp.diagonal(cov), jnp.inf)
        cov = jnp.where(ok, cov, jnp.inf)
        w = d["w"]
        ss_res = jnp.sum(w * r**2)
        ybar = jnp.sum(w * y) / n
        ss_tot = jnp.sum(w * (y - ybar) ** 2)
        return cov, jnp.sqrt(var), jnp.sqrt(ss_res / n), 1.0 - ss_res / ss_tot

    return jax.vmap(one)(u, data)


def _default_params(model, data) -> tuple[str, ...]:
    present = {int(j) for j in np.unique(np.asarray(data.joint))}
    names = [n for n in ("k_shoulder", "k_elbow") if hasattr(model, n)]
    return tuple(n for n in names if JOINT_SUFFIX.index("_" + n.split("_")[-1]) in present)


def _check_params(model, names, data):
    if len(names) == 0:
        raise ValueError("params must name at least one parameter to fit")
    if len(set(names)) != len(names):
        raise ValueError(f"params must not repeat a name, got {list(names)}")
    present = {int(j) for j in np.unique(np.asarray(data.joint))}
    for n in names:
        value = getattr(model, n, None)
        if not isinstance(value, jax.Array | np.ndarray | float) or jnp.ndim(value) != 0:
            raise ValueError(
                f"params: {type(model).__name__} has no scalar parameter {n!r} "
                f"(fields: {', '.join(f for f in model.__dataclass_fields__)})"
            )
        for j, suffix in enumerate(JOINT_SUFFIX):
            if n.endswith(suffix) and j not in present:
                raise ValueError(
                    f"params: {n} cannot be identified: the data have no {suffix[1:]} rows"
                )


def check_fit_inputs(model, data, params) -> tuple[str, ...]:
    """The checks every fit makes of its model, data and `params` (eagerly): the names of
    the parameters to fit (default: `k` of the joints present).

    **Raises:** `TypeError` for a model given by name or a wrong type; `ValueError` for a
    string `params` or a parameter that is unknown or has no data."""
    if isinstance(model, str):
        raise TypeError(
            f"model must be a fatigue model object, got the string {model!r}: pass e.g. "
            f"jf.Ma2009() or jf.fatigue.get_model({model!r}).preset()"
        )
    if not isinstance(model, AbstractFatigueModel):
        raise TypeError(f"model must be a fatigue model, got {type(model).__name__}")
    if isinstance(params, str):
        raise ValueError(f"params must be a list of the model's field names, got {params!r}")
    if not isinstance(data, EnduranceData | CapacityData):
        raise TypeError(f"data must be EnduranceData or CapacityData, got {type(data).__name__}")
    names = tuple(params) if params is not None else _default_params(model, data)
    _check_params(model, names, data)
    return names


def fit(
    model: AbstractFatigueModel,
    data: EnduranceData | CapacityData,
    *,
    params: Sequence[str] | None = None,
    loss: Loss = "least_squares",
    huber_delta: float = 0.1,
    optimizer: Optimizer = "lbfgs",
    learning_rate: float = 0.05,
    max_steps: int = 200,
    gtol: float = 1e-8,
    xtol: float = 1e-9,
    task: Task | None = None,
    operator: Operator | None = None,
    strength: AbstractStrength | None = None,
    assignment: Assignment | None = None,
    tolerances: Tolerances | None = None,
    horizon: float = DEFAULT_HORIZON,
    chunk: int = 10,
    progress: Callable[[int, int], None] | None = None,
) -> FitResult:
    """Fit a fatigue model's parameters to measured data, every subject at once.

    The model is evaluated by diffrax — endurance times by
    [`jaxfatigue.endurance_time`][] (an event located on the dense solution), capacity
    series by [`jaxfatigue.capacity_at`][] (the full task simulation) — and differentiated
    through the solve in forward mode (`diffrax.ForwardMode`, cheapest for a few parameters).
    The parameters, all positive rates, are optimised as `u = log θ` with optax. All subjects
    are fitted by one `jax.vmap`-ed, jit-compiled optimisation; each stops (its state freezes)
    once `max|∂L/∂u| ≤ gtol (1 + L)` or its step is below `xtol`.

    Residuals: `log ET_model − log ET_measured` for endurance data (a multiplicative error
    model, as endurance times are log-normal); `Γcem_model − Γcem_measured` (N·m) for
    capacity series. Loss `L = Σ ρ(r)` with `ρ(r) = r²/2` (`least_squares`) or Huber's
    `ρ` with threshold `huber_delta` in the residual's units (`huber`, robust to outliers).

    Standard errors: Laplace approximation. With the negative log-likelihood `L/σ²`, the
    scale profiled out as `σ² = 2 L(θ̂) / (n − p)` (the residual variance for least squares),
    the covariance is `σ² H⁻¹`, `H` the Hessian of `L` in `θ` at the optimum (exact, forward
    over forward mode through diffrax).

    **Arguments:**

    - `model`: the fatigue model; its values are the starting point and the fixed values of
      parameters not fitted (e.g. [`jaxfatigue.Ma2009`][]`()`).
    - `data`: [`jaxfatigue.EnduranceData`][] or [`jaxfatigue.CapacityData`][].
    - `params`: names of the model's fields to fit (default: `k_shoulder`/`k_elbow` for the
      joints present in the data).
    - `loss`: `"least_squares"` (default) or `"huber"`; `huber_delta` its threshold.
    - `optimizer`: `"lbfgs"` (default; with a backtracking line search) or `"adam"`
      (`learning_rate` in log-parameter units per step).
    - `max_steps`: optimiser steps at most; `gtol`: gradient tolerance (see above);
      `xtol`: L-BFGS also stops, converged, once its quasi-Newton step in `u = log θ` is
      below `xtol` (the parameters are then known to that relative precision, even where
      solver noise keeps the gradient above `gtol`).
    - `task`, `operator`, `strength`, `assignment`: the task during which capacity data were
      measured (defaults as in [`jaxfatigue.simulate`][]); unused for endurance data.
    - `tolerances`: the solver's [`jaxfatigue.Tolerances`][] (default 1e-10 in float64,
      1e-6 in float32; the step budgets of `endurance_time` and `simulate`).
    - `horizon`: longest endurance time considered, s.
    - `chunk`: optimiser steps per compiled call; `progress(step, max_steps)` is called after
      each chunk (e.g. to draw a progress bar).

    **Returns:** a [`jaxfatigue.FitResult`][].

    **Raises:** `ValueError` for an unknown parameter or option, a parameter whose joint has
    no data, a subject with no more points than free parameters, or a model that cannot
    predict the data at the starting point (e.g. Ma's endurance time 0 at f = 1).

    **References:** L. Ma et al., Int. J. Ind. Ergon. 39(1):211-220, 2009,
    doi:10.1016/j.ergon.2008.04.004 (the model and its MET); L. A. Frey-Law, K. G. Avin,
    Ergonomics 53(1):109-129, 2010, doi:10.1080/00140130903389068 (log-normal endurance).
    """
    mode, mvc = assignment_options(assignment)
    tolerances = tolerance_options(tolerances)
    warn_if_float32()
    check_choice("loss", loss, ("least_squares", "huber"))
    check_choice("optimizer", optimizer, ("lbfgs", "adam"))
    names = check_fit_inputs(model, data, params)
    for name, v in (
        ("huber_delta", huber_delta),
        ("learning_rate", learning_rate),
        ("gtol", gtol),
        ("xtol", xtol),
        ("horizon", horizon),
    ):
        if not v > 0:
            raise ValueError(f"{name} must be > 0, got {v!r}")
        if not math.isfinite(v):
            raise ValueError(f"{name} must be finite (> 0), got {v!r}")
    learning_rate, gtol, xtol = float(learning_rate), float(gtol), float(xtol)
    if int(max_steps) < 1 or int(chunk) < 1:
        raise ValueError(f"max_steps and chunk must be >= 1, got {max_steps}, {chunk}")
    stacked, counts = stack_data(data)
    for s, c in zip(data.subjects, counts, strict=True):
        if c <= len(names):
            raise ValueError(
                f"subject {s!r} has {c} data points for {len(names)} free parameters "
                f"({', '.join(names)}); standard errors need more points than parameters"
            )
    rtol, atol = tolerances.resolved()
    hold_steps = tolerances.max_steps or DEFAULT_MAX_STEPS
    if isinstance(data, EnduranceData):
        residuals = Residuals("endurance", {}, (float(horizon), rtol, atol, hold_steps))
    else:
        o = simulation_options(task, operator, model, strength, mode, mvc, None, tolerances)
        late = np.asarray(data.t, dtype=float) > float(o.task.duration)
        if late.any():
            i = int(np.argmax(late))
            raise ValueError(
                f"capacity data: t = {float(data.t[i])!r} s (row {i} of subject "
                f"{data.subjects[int(data.subject_index[i])]!r}) is past the task's end "
                f"(duration {float(o.task.duration)!r} s): give the task that was measured "
                "(its duration covers every measurement)"
            )
        opts = {"task": o.task, "operator": o.operator, "strength": o.strength}
        residuals = Residuals("capacity", opts, (mode, mvc, o.n, rtol, atol, o.max_steps))
    pb = _Problem(model, residuals, names, loss, float(huber_delta))
    # The start and the statistics raise on a failed solve (its message names the cause);
    # the search's trial points do not (a failed one is rejected, see `Residuals.throw`).
    search = dataclasses.replace(pb, residuals=dataclasses.replace(residuals, throw=False))

    # Everything around the three compiled programs is NumPy: with kept programs (the CLI)
    # each eager JAX operation would cost a compilation-cache lookup.
    S = len(data.subjects)
    theta0 = np.array([float(getattr(model, n)) for n in names])
    u0 = np.broadcast_to(np.log(theta0), (S, len(names))).copy()
    opt_state = jax.eval_shape(jax.vmap(_make_optimizer(optimizer, learning_rate).init), u0)
    carry_structure = jax.tree_util.tree_structure(_Carry(0, opt_state, *(0,) * 6))
    four = jax.tree_util.tree_structure((0,) * 4)
    carry = _programs.call(
        "fit_init", _init, (pb, optimizer, learning_rate, gtol, u0, stacked), carry_structure
    )
    v0, g0 = np.asarray(carry.value), np.asarray(carry.grad)
    bad = ~(np.isfinite(v0) & np.all(np.isfinite(g0), axis=-1))
    if bad.any():
        s = data.subjects[int(np.argmax(bad))]
        raise ValueError(
            f"the model cannot predict subject {s!r}'s data at the starting point "
            f"{dict(zip(names, map(float, theta0), strict=True))} (loss {float(v0[0])!r}); "
            "e.g. Ma2009's endurance time is 0 at relative_load = 1"
        )
    history = [v0[:, None]]
    done_steps = 0
    while done_steps < int(max_steps) and not np.all(np.asarray(carry.done)):
        length = min(int(chunk), int(max_steps) - done_steps)
        args = (search, optimizer, learning_rate, gtol, xtol, carry, stacked, length)
        out = jax.tree_util.tree_structure((carry, 0))
        carry, values = _programs.call("fit_chunk", _chunk, args, out)
        history.append(np.asarray(values))
        done_steps += length
        if progress is not None:
            progress(done_steps, int(max_steps))
    hist = np.concatenate(history, axis=1)
    hist = np.concatenate(
        [hist, np.repeat(hist[:, -1:], int(max_steps) + 1 - hist.shape[1], axis=1)], axis=1
    )
    cov, se, rmse, r2 = _programs.call("fit_statistics", _statistics, (pb, carry.u, stacked), four)
    blind = _distinct_points(data) <= len(names)
    if blind.any():  # repeated rows carry no information on the residual variance
        names_ = ", ".join(repr(data.subjects[i]) for i in np.flatnonzero(blind))
        warnings.warn(
            f"fit: subject(s) {names_} have no more distinct data points than free "
            f"parameters ({len(names)}): their standard errors cannot be estimated (NaN)",
            stacklevel=2,
        )
        nan = np.where(blind[:, None], np.nan, 1.0)
        se = as_float_array(np.asarray(se) * nan)
        cov = as_float_array(np.asarray(cov) * nan[:, :, None])
    theta = np.exp(np.asarray(carry.u))
    fitted = eqx.tree_at(
        lambda m: tuple(getattr(m, n) for n in names),
        model,
        tuple(as_float_array(theta[:, i]) for i in range(len(names))),
    )
    return FitResult(
        names=names,
        subjects=data.subjects,
        value=as_float_array(theta),
        stderr=se,
        covariance=cov,
        model=fitted,
        loss_history=as_float_array(hist),
        num_steps=carry.steps,
        converged=carry.converged,
        rmse=rmse,
        r2=r2,
        num_points=as_array(counts, int),
    )

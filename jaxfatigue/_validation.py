"""Input checks that work both eagerly (clear `ValueError`) and inside `jit` (`eqx.error_if`)."""

from collections.abc import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np


def is_traced(x) -> bool:
    """Whether `x` (or any leaf of it) is a JAX tracer, i.e. we are inside a transformation."""
    return any(isinstance(leaf, jax.core.Tracer) for leaf in jax.tree_util.tree_leaves(x))


def _fmt(value) -> str:
    arr = np.asarray(value)
    if arr.ndim == 0:
        return f"{arr.item()!r}"
    return np.array2string(arr, precision=6, separator=", ")


def check(name: str, value, predicate: Callable, requirement: str):
    """Check `predicate(value)` for every element of `value`.

    Eagerly (concrete values) a failure raises `ValueError` naming `name`, the requirement and
    the offending value. Under a JAX transformation the check is compiled in with
    `eqx.error_if`, so the returned value must be used for the check to take effect.

    **Arguments:**

    - `name`: the parameter's name as the user knows it (for example `"k_elbow"`).
    - `value`: a scalar or array.
    - `predicate`: elementwise test written with operators only, so that it works on NumPy
      arrays (eagerly, even inside a trace) and on tracers.
    - `requirement`: human-readable requirement, e.g. `"> 0"`.

    **Returns:** `value` (wrapped in `eqx.error_if` when traced).

    **Raises:** `ValueError` when concrete and the predicate fails (NaN always fails, because
    comparisons with NaN are false).
    """
    if is_traced(value):
        return eqx.error_if(value, ~jnp.all(predicate(value)), f"{name} must be {requirement}")
    ok = bool(np.all(predicate(np.asarray(value, dtype=float))))
    if not ok:
        raise ValueError(f"{name} must be {requirement}, got {_fmt(value)}")
    return value


def positive(v):
    return v > 0


def non_negative(v):
    return v >= 0


def finite(v):
    return (v == v) & (abs(v) < float("inf"))  # works on NumPy arrays and tracers alike


def check_choice(name: str, value: str, choices: tuple[str, ...]) -> str:
    """Check a static string option against its allowed values."""
    if value not in choices:
        raise ValueError(f"{name} must be one of {', '.join(map(repr, choices))}, got {value!r}")
    return value

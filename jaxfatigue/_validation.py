"""Input checks that work both eagerly (clear `ValueError`) and inside `jit` (`eqx.error_if`)."""

import contextlib
import threading
from collections.abc import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np


def is_traced(x) -> bool:
    """Whether `x` (or any leaf of it) is a JAX tracer, i.e. we are inside a transformation."""
    return any(isinstance(leaf, jax.core.Tracer) for leaf in jax.tree_util.tree_leaves(x))


def refuse_traced(function: str, what: str, *inputs) -> None:
    """For the host-level drivers (sweep, population_risk, design_rest: NumPy sampling,
    chunked compiled batches, searches): a clear `TypeError` when called under `jax.jit`,
    `vmap` or `grad` (any leaf of `inputs` a tracer) instead of JAX's
    ConcretizationTypeError from deep inside. `what` says what the driver does with its
    concrete numbers."""
    if is_traced(inputs):
        raise TypeError(
            f"{function} cannot run under jax.jit, vmap or grad: {what}; call it outside the "
            "transformation (to differentiate, transform jaxfatigue.periodic_summary or "
            "simulate, which it evaluates)"
        )


def as_array(x, dtype=float) -> jax.Array:
    """`x` as a JAX array of `dtype` (`float`: JAX's default float, float64 under x64).

    A concrete value is converted in NumPy and transferred (`jax.device_put`): no compiled
    conversion, which matters where a program starts often and each eager JAX operation
    costs a compilation or a cache lookup. Tracers go through `jnp.asarray`.
    """
    dtype = jax.dtypes.canonicalize_dtype(dtype)
    if isinstance(x, jax.core.Tracer):
        return jnp.asarray(x, dtype=dtype)
    if isinstance(x, jax.Array):
        return x if x.dtype == dtype else jnp.asarray(x, dtype=dtype)
    return jax.device_put(np.asarray(x, dtype=dtype))


def as_float_array(x) -> jax.Array:
    """Field converter: [`as_array`][] with JAX's default float dtype."""
    return as_array(x, float)


def _fmt(value) -> str:
    arr = np.asarray(value)
    if arr.ndim == 0:
        return f"{arr.item()!r}"
    return np.array2string(arr, precision=6, separator=", ")


_TRACED_CHECKS = threading.local()


@contextlib.contextmanager
def traced_checks_off():
    """Within this context (a trace-time choice, per thread), [`check`][] compiles no check
    into a traced computation: for callers that mask invalid inputs themselves before
    building Modules from them (the sweep, whose compiled checks could never fire, and would
    keep its programs out of JAX's persistent cache, which refuses host callbacks).
    Concrete values are still checked."""
    before = getattr(_TRACED_CHECKS, "off", False)
    _TRACED_CHECKS.off = True
    try:
        yield
    finally:
        _TRACED_CHECKS.off = before


def check(name: str, value, predicate: Callable, requirement: str, *, allow_inf: bool = False):
    """Check `predicate(value)` for every element of `value` (and, unless `allow_inf`, that
    it is finite: an infinite duration, force or rate is a typo, never a model input).

    Eagerly (concrete values) a failure raises `ValueError` naming `name`, the requirement and
    the offending value. Under a JAX transformation the check is compiled in with
    `eqx.error_if`, so the returned value must be used for the check to take effect.

    **Arguments:**

    - `name`: the parameter's name as the user knows it (for example `"k_elbow"`).
    - `value`: a scalar or array.
    - `predicate`: elementwise test written with operators only, so that it works on NumPy
      arrays (eagerly, even inside a trace) and on tracers.
    - `requirement`: human-readable requirement, e.g. `"> 0"`.
    - `allow_inf`: keyword-only; whether ±inf passes (NaN never does).

    **Returns:** `value` (wrapped in `eqx.error_if` when traced, unless inside
    [`traced_checks_off`][]).

    **Raises:** `ValueError` when concrete and the predicate fails (NaN always fails, because
    comparisons with NaN are false).
    """
    if is_traced(value):
        if getattr(_TRACED_CHECKS, "off", False):
            return value
        value = eqx.error_if(value, ~jnp.all(predicate(value)), f"{name} must be {requirement}")
        if not allow_inf:
            value = eqx.error_if(value, ~jnp.all(finite(value)), f"{name} must be finite")
        return value
    arr = np.asarray(value, dtype=float)
    if not bool(np.all(predicate(arr))):
        raise ValueError(f"{name} must be {requirement}, got {_fmt(value)}")
    if not allow_inf and not bool(np.all(finite(arr))):
        raise ValueError(f"{name} must be finite ({requirement}), got {_fmt(value)}")
    return value


def positive(v):
    return v > 0


def non_negative(v):
    return v >= 0


def finite(v):
    return (v == v) & (abs(v) < float("inf"))  # works on NumPy arrays and tracers alike


def check_int(name: str, value, *, minimum: int = 1, unit: str = "") -> int:
    """Check a static integer option (a Python or NumPy int, not a bool and not a float:
    a count is given as one) against its least value; returns it as an `int`. The one check
    of every count option (steps, draws, phases, cycles, quadrature sizes, chunks); `unit`
    (e.g. `"cycles"`) is said in the message.

    **Raises:** `ValueError` naming `name` and the value."""
    ok = not isinstance(value, bool) and isinstance(value, int | np.integer)
    if not ok or int(value) < minimum:
        said = f" ({unit})" if unit else ""
        raise ValueError(f"{name} must be an int >= {minimum}{said}, got {value!r}")
    return int(value)


def check_choice(name: str, value: str, choices: tuple[str, ...]) -> str:
    """Check a static string option against its allowed values."""
    if value not in choices:
        raise ValueError(f"{name} must be one of {', '.join(map(repr, choices))}, got {value!r}")
    return value


_warned_float32 = False


def warn_if_float32() -> None:
    """Warn once per process when JAX computes in float32: the library's solver tolerances
    (1e-10) need float64, and in float32 an 8-h simulation is off by up to a few percent in
    capacity and minutes in a risk time. The global config is the user's to set, so this only
    warns (enable JAX's `jax_enable_x64` option, or set `JAX_ENABLE_X64=1`, before using
    jaxfatigue)."""
    global _warned_float32
    if _warned_float32 or jax.config.jax_enable_x64:
        return
    _warned_float32 = True
    import warnings

    warnings.warn(
        "jaxfatigue: JAX is computing in float32 (jax_enable_x64 is off); results can be off "
        "by a few percent over a long shift. Enable JAX's jax_enable_x64 option (or set "
        "JAX_ENABLE_X64=1) at start-up; the jaxfatigue CLI computes in float64 by itself.",
        Float32Warning,
        stacklevel=3,
    )


class Float32Warning(UserWarning):
    """JAX computes in float32, too coarse for jaxfatigue's default tolerances."""

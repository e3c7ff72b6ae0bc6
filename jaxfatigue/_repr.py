"""Readable `repr`s of the library's Modules: values with their units, not array shapes."""

import dataclasses

import jax
import numpy as np


def _array(a: np.ndarray) -> str:
    """`[[1, 2.5], [inf, 3]]`: each number to 6 significant digits, on one line."""
    if a.ndim == 0:
        return f"{a.item():.6g}"
    return "[" + ", ".join(_array(v) for v in a) + "]"


def _value(x, unit: str) -> str:
    if isinstance(x, jax.core.Tracer):
        return f"<traced {x.dtype}{list(x.shape)}>"
    if isinstance(x, jax.Array | np.ndarray | np.generic | float | int):
        text = _array(np.asarray(x))
    else:
        text = repr(x)
    return f"{text} {unit}" if unit else text


def values_repr(module, units: dict[str, str], shown: dict[str, str] | None = None) -> str:
    """`Name(field=value unit, …)` over the module's dataclass fields (`units[field]`, or no
    unit; `shown[field]`: the text to show instead); traced values show as
    `<traced dtype[shape]>`."""
    shown = shown or {}
    parts = [
        f"{f.name}=" + shown.get(f.name, _value(getattr(module, f.name), units.get(f.name, "")))
        for f in dataclasses.fields(module)
    ]
    return f"{type(module).__name__}({', '.join(parts)})"

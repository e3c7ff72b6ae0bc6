"""`repr` of Task and Summary: values with units (shapes only for traced values)."""

import jax
import numpy as np

import jaxfatigue as jf


def test_task_repr_shows_values_and_units():
    text = repr(jf.Task(rest_duration=30.0, rest_every=6))
    assert text.startswith("Task(p0=[0.4, 0.1] m, pf=[0.6, 0.1] m, push_force=20 N,")
    assert "duration=2220 s" in text and "rest_every=6 cycles" in text


def test_traced_task_repr_shows_shapes():
    seen = []
    jax.jit(lambda t: seen.append(repr(t)) or t.duration)(jf.Task())
    assert "p0=<traced float64[2]>" in seen[0]


def test_summary_repr_is_one_line_of_values():
    a = np.array([[77.68151, 104.5823], [65.62885, 70.57906]])
    nan = np.full((2, 2), np.nan)
    s = jf.Summary(
        a, 0.5 * a, 0.1 * a, np.full((2, 2), np.inf), np.array([0.07, 0.1]), 4 + a,
        a / 200, nan, nan, jf.RESULTS.successful,
    )  # fmt: skip
    text = repr(s)
    assert "\n" not in text and "risk_time=[[inf, inf], [inf, inf]] s" in text
    first = ", ".join(f"[{x:.6g}, {y:.6g}]" for x, y in a)
    assert text.startswith(f"Summary(mvc_initial=[{first}] N·m, cem_final=")
    assert "elbow_displacement=[0.07, 0.1] m, least_margin=[[81.6815," in text
    assert "]], peak_load=[[0.388408," in text  # dimensionless: no unit
    assert "cycle_integral=[[nan, nan], [nan, nan]] s" in text
    assert text.endswith(", result=RESULTS.successful)")

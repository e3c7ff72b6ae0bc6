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


def test_summary_repr_is_one_line_of_values(operator):
    s = jf.simulate(jf.Task(duration=60.0), operator, jf.Ma2009()).summary
    text = repr(s)
    assert "\n" not in text and "risk_time=[[inf, inf], [inf, inf]] s" in text
    assert f"{float(np.asarray(s.mvc_initial)[0, 0]):.6g}" in text

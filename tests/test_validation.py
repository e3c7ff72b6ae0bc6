"""`_validation`: eager and compiled-in input checks, and switching the compiled ones off."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxfatigue as jf
from jaxfatigue._batch import _engine
from jaxfatigue._validation import (
    check,
    check_int,
    positive,
    traced_checks_off,
)


def test_check_raises_eagerly_and_under_jit():
    with pytest.raises(ValueError, match=r"k must be > 0, got -1"):
        check("k", -1.0, positive, "> 0")
    with pytest.raises(ValueError, match="k must be finite"):
        check("k", np.inf, positive, "> 0")
    f = jax.jit(lambda v: check("k", v, positive, "> 0"))
    assert float(f(2.0)) == 2.0
    with pytest.raises(Exception, match="k must be > 0"):
        jax.block_until_ready(f(-1.0))


@pytest.mark.parametrize("bad", [True, 2.0, 2.5, "3", None, 0])
def test_one_integer_option_check(bad):
    # Every count option (steps, draws, phases, cycles, quadrature sizes) goes through it.
    assert check_int("steps", np.int64(3)) == 3 and type(check_int("steps", 3)) is int
    with pytest.raises(ValueError, match=rf"every must be an int >= 1 \(cycles\), got {bad!r}"):
        check_int("every", bad, unit="cycles")


def test_traced_checks_off_compiles_no_check_but_still_checks_concrete_values():
    def f(v):
        with traced_checks_off():
            return check("k", v, positive, "> 0") * 2.0

    assert float(jax.jit(f)(-1.0)) == -2.0  # no compiled check: the caller masks inputs
    assert "callback" not in jax.jit(f).lower(1.0).as_text()
    assert "callback" in jax.jit(lambda v: check("k", v, positive, "> 0")).lower(1.0).as_text()
    with pytest.raises(ValueError, match=r"k must be > 0, got -1"):
        f(-1.0)  # concrete: checked as ever
    # The switch is scoped: after the context, traced checks are compiled in again.
    with pytest.raises(Exception, match="k must be > 0"):
        jax.block_until_ready(jax.jit(lambda v: check("k", v, positive, "> 0"))(-3.0))


def test_sweep_programs_hold_no_host_callback(monkeypatch):
    """The sweep masks bad inputs itself, so its compiled programs carry none of the Modules'
    checks: no host callback, which also lets JAX's persistent cache keep them."""
    seen = []
    inner = _engine._run_chunks

    def spy(matrix, keys, st, model_keys, chunk, on_chunk=None):
        seen.append((matrix, keys, st, model_keys))
        return inner(matrix, keys, st, model_keys, chunk, on_chunk)

    monkeypatch.setattr(_engine, "_run_chunks", spy)
    r = jf.sweep({"p0_x": [0.4, 0.9], "k_shoulder": [1.0, -1.0]}, grid=False)
    assert r.valid.tolist() == [True, False]  # the bad cases are flagged, not raised
    matrix, keys, st, model_keys = seen[0]
    program = _engine.batch_program(keys, st, model_keys)
    with jax.enable_x64(True):
        text = program.lower(jnp.asarray(matrix, dtype=float)).as_text()
    assert "callback" not in text

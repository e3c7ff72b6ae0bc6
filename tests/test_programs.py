"""Programs kept between processes (`jaxfatigue._programs`): same results, one file per
distinct option and shape, and off unless an application turns it on."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxfatigue import _programs


@pytest.fixture
def program_dir(tmp_path):
    _programs.set_program_dir(tmp_path)
    _programs._LOADED.clear()
    yield tmp_path
    _programs.set_program_dir(None)
    _programs._LOADED.clear()


def _f(x, scale):
    return (jnp.sin(x) * scale, jnp.sum(x))


OUT = jax.tree_util.tree_structure((0, 0))


def test_off_by_default():
    assert _programs._DIR is None


def test_kept_program_gives_the_same_result_and_is_reused(program_dir):
    x = jnp.linspace(0.0, 1.0, 5)
    want = _f(x, 2.0)
    got = _programs.call("f", _f, (x, 2.0), OUT)
    np.testing.assert_allclose(got[0], want[0], rtol=1e-15)
    files = list(program_dir.iterdir())
    assert len(files) == 1 and files[0].name.startswith("f-")
    _programs._LOADED.clear()  # as a new process would: read back from the file
    again = _programs.call("f", _f, (x, 2.0), OUT)
    np.testing.assert_allclose(again[1], want[1], rtol=1e-15)
    assert len(list(program_dir.iterdir())) == 1
    # A new static value or shape is a new program.
    _programs.call("f", _f, (x, 3.0), OUT)
    _programs.call("f", _f, (jnp.ones(3), 2.0), OUT)
    assert len(list(program_dir.iterdir())) == 3


def test_damaged_file_is_traced_again(program_dir):
    x = jnp.ones(4)
    _programs.call("f", _f, (x, 1.0), OUT)
    (path,) = program_dir.iterdir()
    path.write_bytes(b"not a program")
    _programs._LOADED.clear()
    got = _programs.call("f", _f, (x, 1.0), OUT)
    np.testing.assert_allclose(got[0], np.sin(1.0) * np.ones(4), rtol=1e-15)


def test_wrong_output_structure_is_an_error(program_dir):
    with pytest.raises(TypeError, match="output structure"):
        _programs.call("g", _f, (jnp.ones(2), 1.0), jax.tree_util.tree_structure((0,)))

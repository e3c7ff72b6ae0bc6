"""The CSV writer (`_csv`): the vectorised float fields against Python's `%g`, character for
character, and whole files against the `csv` module's writer."""

import csv
import io

import numpy as np
import pytest

from jaxfatigue._csv import check_digits, csv_rows, float_fields, text_fields, write_csv


def _texts(fields: np.ndarray) -> list[str]:
    return [bytes(r[r != 0]).decode("ascii") for r in fields]


def _percent_g(values, p):
    return ["" if not np.isfinite(v) else f"%.{p}g" % v for v in np.asarray(values).tolist()]


def _sample(p: int) -> np.ndarray:
    """Floats where formatting goes wrong: every decade of float64, exact decimal ties,
    values just below a power of ten (they round up to it at `p` digits, or not), zeros,
    subnormals, the extremes and the non-finite."""
    rng = np.random.default_rng(p)
    special = [
        0.0, -0.0, 0.5, 1.5, 2.5, -2.5, 0.125, 0.375, 1e15, 1e16, 1e22, 1e23, 1e-5, 1e-4,
        9.9999999999995, 99999.95, 0.00099999999999995, 123456789012345.0, 2.0**53, 0.1,
        0.3, 1 / 3, -2 / 3, 5e-324, 2.2250738585072014e-308, 1e-300, 1e300,
        1.7976931348623157e308, np.inf, -np.inf, np.nan,
    ]  # fmt: skip
    decades = rng.standard_normal(3000) * 10.0 ** rng.uniform(-320, 307, 3000)
    usual = rng.standard_normal(2000) * 10.0 ** rng.uniform(-6, 6, 2000)
    short = np.round(rng.uniform(-1000, 1000, 500), 3)  # few digits: trailing zeros stripped
    below = 10.0 ** rng.integers(-30, 30, 500) * (1 - 10.0 ** -rng.integers(p, 17, 500))
    ties = (rng.integers(0, 10**p, 300) + 0.5) * 10.0 ** rng.integers(-3, 3, 300)
    return np.concatenate([special, decades, usual, short, below, ties])


@pytest.mark.parametrize("digits", range(1, 16))
def test_float_fields_are_percent_g(digits):
    x = _sample(digits)
    assert _texts(float_fields(x, digits)) == _percent_g(x, digits)


def test_float_fields_of_float32_and_empty_columns():
    x = np.float32([0.1, 3.0e-20, -7.25, np.nan])
    assert _texts(float_fields(x, 9)) == _percent_g(x.astype(np.float64), 9)
    assert float_fields(np.zeros(0), 12).shape == (0, 35)


@pytest.mark.parametrize("digits", [0, 16, -3, 2.5, True, "12"])
def test_bad_digits(digits):
    with pytest.raises(ValueError, match=r"digits must be None or an int in 1\.\.15, got"):
        check_digits(digits)


def test_text_fields_quote_and_keep_types_apart():
    values = ["plain", "a, b", 'say "hi"', "two\nlines", None, "π ≥ 3", 1, 1.0, True, -0.0, 0.0]
    want = ["plain", '"a, b"', '"say ""hi"""', '"two\nlines"', "", "π ≥ 3"]
    want += ["1", "1.0", "True", "-0.0", "0.0"]
    got = [bytes(r[r != 0]).decode("utf-8") for r in text_fields(values)]
    assert got == want
    assert [bytes(r[r != 0]).decode() for r in text_fields([0.25, 1 / 3], digits=3)] == [
        "0.25", "0.333",
    ]  # fmt: skip
    same = text_fields(["b", "a", "b", "b"])  # one type: the fast path
    assert [bytes(r[r != 0]).decode() for r in same] == ["b", "a", "b", "b"]


@pytest.mark.parametrize("digits", [None, 6])
def test_write_csv_is_what_the_csv_module_writes(digits):
    """A table of float arrays, a float array with gaps, bools, text and ints, over several
    blocks of rows, against `csv.writer` (excel dialect) fed the same fields."""
    rng = np.random.default_rng(0)
    n = 23
    a = rng.standard_normal(n) * 10.0 ** rng.uniform(-8, 8, n)
    b = np.where(rng.random(n) < 0.3, np.inf, rng.uniform(0, 500, n))
    flags = (rng.random(n) < 0.5).tolist()
    text = [["", "out of reach, x = 0.9", 'a "quoted" word'][i % 3] for i in range(n)]
    ints = list(range(n))
    header = ["a", "b", "valid", "reason, why", "i"]

    fmt = repr if digits is None else (lambda v: f"%.{digits}g" % v)
    buf = io.StringIO(newline="")
    ref = csv.writer(buf)
    ref.writerow(header)
    for i in range(n):
        row = [fmt(float(a[i])), fmt(float(b[i])) if np.isfinite(b[i]) else ""]
        ref.writerow([*row, flags[i], text[i], ints[i]])

    out = io.BytesIO()
    write_csv(out, header, [a, b, flags, text, ints], digits=digits, block=7)
    assert out.getvalue() == buf.getvalue().encode("utf-8")


def test_csv_rows_joins_fields_and_ends_lines():
    one = text_fields(["x", "", "zz"])
    two = float_fields(np.array([1.5, np.nan, -2.0]), 12)
    assert csv_rows([one, two]) == b"x,1.5\r\n,\r\nzz,-2\r\n"

"""CSV text for a million rows at NumPy speed.

A sweep's CSV is mostly floats. Python formats one in ≈ 0.3–0.6 µs (`repr` or `%g`), which
for a million rows of 28 float columns took twice as long as the sweep itself. Here a whole
column is formatted at once, as `"%.{digits}g" % x` would format each value, into a byte
matrix with one row per case and one fixed-width slot per character; the bytes of a row's
fields, separators and line end are laid side by side and the unused slots (zero bytes)
are dropped in one pass. Values whose digits NumPy's arithmetic cannot decide exactly
(a decimal tie within the rounding error of the scaling: about 1 in 2,000 at 12 digits,
1 in 4 at 15) fall back to Python's own formatting, so the text is `%g`'s, character for character.

Text, boolean, integer and object columns are formatted once per distinct value, with the
quoting of the `csv` module's excel dialect.
"""

import numpy as np

# 10**i, exact in float64 for 0 <= i <= 22 (10**22 < 2**53 * 2**22 and its odd part fits).
_POW10 = np.array([float(10**i) for i in range(23)])
_PAD = 0  # an unused slot; no CSV text holds a NUL byte
_TILE = 256  # cases per tile of the byte matrix's transpose
_MAX_DIGITS = 15  # beyond, float64 cannot hold the scaled mantissa with room to round


def check_digits(digits) -> int | None:
    """`digits` if it is `None` (Python's `repr`: the shortest text that reads back to the
    same float) or an int in 1..15 (significant digits), else a `ValueError` naming it."""
    if digits is None:
        return None
    is_int = isinstance(digits, (int, np.integer)) and not isinstance(digits, bool)
    if not is_int or not 1 <= digits <= _MAX_DIGITS:
        raise ValueError(f"digits must be None or an int in 1..{_MAX_DIGITS}, got {digits!r}")
    return int(digits)


def float_fields(values, digits: int) -> np.ndarray:
    """The CSV fields of a float column as `"%.{digits}g" % x` writes them, empty where
    not finite.

    **Arguments:**

    - `values`: shape `(n,)`, any real dtype.
    - `digits`: significant digits, 1..15.

    **Returns:** `uint8` array of shape `(n, 2 * digits + 11)`: each row holds its field's
    bytes in order, with zero bytes in the unused slots.
    """
    p = check_digits(digits)
    if p is None:
        raise ValueError("float_fields needs digits (None means repr; use text_fields)")
    x = np.asarray(values, dtype=np.float64).reshape(-1)
    n = x.shape[0]
    finite = np.isfinite(x)
    ax = np.where(finite, np.abs(x), 0.0)
    nonzero = ax > 0
    with np.errstate(divide="ignore"):
        e = np.floor(np.log10(np.where(nonzero, ax, 1.0))).astype(np.int64)
    q = _scaled(ax, e - (p - 1))
    _rescale(q, ax, e, nonzero & (q < 10.0 ** (p - 1)), -1, p)  # log10 rounded up at 10**e
    tie = _undecided(q, e - (p - 1))
    _rescale(q, ax, e, nonzero & (q >= 10.0**p - 0.5), +1, p)  # rounds up to 10**(e + 1)
    fallback = nonzero & (tie | _undecided(q, e - (p - 1)))  # Python decides these few
    q[fallback] = 0.0
    m = np.rint(q).astype(np.int64)
    scientific = (e < -4) | (e >= p)
    fixed_small = ~scientific & (e < 0)  # 0.000ddd
    # '.' after this digit; small ints from here on (one byte per case: less memory traffic)
    point_at = np.where(scientific, 0, np.where(fixed_small, -1, e)).astype(np.int8)
    zero = np.uint8(ord("0"))
    digit = np.empty((p, n), dtype=np.uint8)  # m's digits, most significant first
    significant = np.full(n, -1, dtype=np.int8)  # the last nonzero digit (-1: m = 0)
    r = m.astype(np.uint64)
    ten = np.uint64(10)
    for i in range(p - 1, -1, -1):  # a scalar divisor: NumPy divides by multiplying
        r, d = np.divmod(r, ten)
        digit[i] = d
        np.copyto(significant, np.int8(i), where=(significant < 0) & (digit[i] != 0))

    out = np.zeros((2 * p + 11, n), dtype=np.uint8)  # one row per slot: contiguous writes
    np.copyto(out[0], np.uint8(ord("-")), where=np.signbit(x))
    last = np.maximum(significant, point_at)
    for i in range(p):
        np.copyto(out[6 + 2 * i], zero + digit[i], where=last >= i)
        np.copyto(out[7 + 2 * i], np.uint8(ord(".")), where=(point_at == i) & (significant > i))
    small = np.flatnonzero(fixed_small)  # "0." and the zeros after it: -e - 1 (at most 3)
    out[1, small] = zero
    out[2, small] = ord(".")
    for j in range(3):
        out[3 + j, small[-e[small] - 1 > j]] = zero
    big = np.flatnonzero(scientific)  # e±XX, e±XXX
    a = np.abs(e[big])
    tail = 6 + 2 * p
    out[tail, big] = ord("e")
    out[tail + 1, big] = np.where(e[big] < 0, ord("-"), ord("+"))
    out[tail + 2, big] = np.where(a >= 100, zero + (a // 100) % 10, _PAD)
    out[tail + 3, big] = zero + (a // 10) % 10
    out[tail + 4, big] = zero + a % 10
    out = out.T
    out[~finite] = _PAD
    for r in np.flatnonzero(fallback).tolist():
        text = (f"%.{p}g" % x[r]).encode("ascii")
        out[r] = _PAD
        out[r, : len(text)] = np.frombuffer(text, dtype=np.uint8)
    return out


def _undecided(q: np.ndarray, k: np.ndarray) -> np.ndarray:
    """Whether `q`'s rounding to an integer is not decided: `q` is the value scaled by
    `10**-k` in `ceil(|k| / 22)` exact-factor steps, each rounding once (relative error at
    most `2**-53` each), so a fraction within that error of ½ may round either way."""
    steps = np.maximum(1, -(-np.abs(k) // 22))
    return np.abs(q - np.floor(q) - 0.5) <= steps * (2.0**-52) * q


def _rescale(q, ax, e, where, step: int, p: int) -> None:
    """Move the cases `where` to the decimal exponent `e + step`, in place (few cases)."""
    i = np.flatnonzero(where)
    if i.size:
        e[i] += step
        q[i] = _scaled(ax[i], e[i] - (p - 1))


def _scaled(ax: np.ndarray, k: np.ndarray) -> np.ndarray:
    """`ax / 10**k` by factors `10**j` (`j <= 22`, exact in float64), each product or
    quotient rounded once: one step where `|k| <= 22`, at most 15 for any float."""
    q = np.array(ax, dtype=np.float64)
    left = k.copy()
    while True:
        j = np.clip(left, -22, 22)
        if not j.any():
            return q
        down = j > 0
        f = _POW10[np.abs(j)]
        np.divide(q, f, out=q, where=down)
        np.multiply(q, f, out=q, where=~down)
        left = left - j


def text_field(v) -> str:
    """One CSV field as the `csv` module writes it (excel dialect): `None` empty, floats
    by `repr`, text quoted where it holds a comma, quote or line break."""
    if v is None:
        return ""
    if isinstance(v, str):
        if any(ch in v for ch in ',"\r\n'):
            return '"' + v.replace('"', '""') + '"'
        return v
    return repr(v) if isinstance(v, float) else str(v)


def text_fields(values, *, digits: int | None = None) -> np.ndarray:
    """The CSV fields of any column ([`text_field`][] of each value; a Python float as
    `"%.{digits}g"` where `digits` is given), formatted once per distinct value.

    **Returns:** `uint8` array of shape `(n, width)`, zero bytes in the unused slots.
    """
    values = list(values)
    types = set(map(type, values))
    if len(types) <= 1 and float not in types:  # the values alone tell the fields apart
        index = {v: i for i, v in enumerate(dict.fromkeys(values))}
        codes = np.fromiter(map(index.__getitem__, values), dtype=np.int64, count=len(values))
        distinct = list(index)
    else:  # 1, 1.0 and True are equal keys, as are 0.0 and -0.0, but different fields
        index, distinct = {}, []
        codes = np.empty(len(values), dtype=np.int64)
        for r, v in enumerate(values):
            key = (float, v.hex()) if isinstance(v, float) else (type(v), v)
            code = index.setdefault(key, len(index))
            if code == len(distinct):
                distinct.append(v)
            codes[r] = code
    texts = []
    for v in distinct:
        if digits is not None and isinstance(v, float):
            texts.append(f"%.{digits}g" % v)  # an input's nan and inf stay visible
        else:
            texts.append(text_field(v))
    encoded = [t.encode("utf-8") for t in texts] or [b""]
    width = max(1, max(len(t) for t in encoded))
    table = np.frombuffer(b"".join(t.ljust(width, b"\0") for t in encoded), dtype=np.uint8)
    return table.reshape(-1, width).T[:, codes].T  # gathered along contiguous rows


def repr_fields(values) -> np.ndarray:
    """The CSV fields of a float column by `repr` (exact round trip), empty where not
    finite: Python's formatting of each value."""
    a = np.asarray(values, dtype=np.float64).reshape(-1)
    bad = ~np.isfinite(a)
    texts = list(map(float.__repr__, np.where(bad, 0.0, a).tolist()))
    for r in np.flatnonzero(bad).tolist():
        texts[r] = ""
    width = max([1, *map(len, texts)])
    return np.array(texts, dtype=f"S{width}").view(np.uint8).reshape(len(texts), width)


def csv_rows(fields: list[np.ndarray]) -> bytes:
    """Rows of CSV text from the columns' field matrices (each `(n, width_c)`, zero bytes
    unused): the fields joined by `,`, each row ended by `\r\n` (the excel dialect)."""
    n = fields[0].shape[0]
    slots = []  # one row per character slot, cases along the rows: concatenation is copying
    for c, f in enumerate(fields):
        slots.append(f.T)
        sep = b"\r\n" if c == len(fields) - 1 else b","
        slots.append(np.repeat(np.frombuffer(sep, dtype=np.uint8)[:, None], n, axis=1))
    width = sum(s.shape[0] for s in slots)
    text = np.empty((n, width), dtype=np.uint8)
    for s in range(0, n, _TILE):  # transposed in tiles that stay in cache
        text[s : s + _TILE] = np.concatenate([f[:, s : s + _TILE] for f in slots]).T
    return text.tobytes().translate(None, b"\0")


def write_csv(file, header: list[str], columns: list, *, digits: int | None, block=32768):
    """Write a header and the columns' rows to an open binary `file`, `block` rows at a
    time (bounded memory). A float NumPy column is written with `digits` significant digits
    (`None`: by `repr`); any other column (a list or an object array) value by value as
    [`text_fields`][] writes it."""
    file.write(",".join(text_field(h) for h in header).encode("utf-8") + b"\r\n")
    n = len(columns[0]) if columns else 0
    for start in range(0, n, block):
        part = []
        for col in columns:
            chunk = col[start : start + block]
            if isinstance(chunk, np.ndarray) and chunk.dtype.kind == "f":
                part.append(repr_fields(chunk) if digits is None else float_fields(chunk, digits))
            else:
                part.append(text_fields(chunk, digits=digits))
        file.write(csv_rows(part))

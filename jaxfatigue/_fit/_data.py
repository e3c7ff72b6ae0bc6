"""Measured data for fitting: endurance times and capacity time series, and their CSV loaders."""

import csv
import math
from pathlib import Path

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float, Int

from .._solve import JOINT_INDEX
from .._validation import as_array, as_float_array, check, is_traced

GROUP_INDEX = {"push": 0, "pull": 1}
ENDURANCE_COLUMNS = ("subject", "joint", "relative_load", "endurance_time_s")
CAPACITY_COLUMNS = ("subject", "joint", "group", "t_s", "capacity_Nm")


def _index(names: dict, values, what: str):
    """Names (or their indices 0 … len(names) − 1) as an int array; anything else is a
    `ValueError` naming `what` and the value."""
    allowed = ", ".join(f"{n!r} ({i})" for n, i in names.items())
    if isinstance(values, np.ndarray | jnp.ndarray) and values.dtype.kind in "iu":
        arr = np.asarray(values)
        bad = (arr < 0) | (arr >= len(names))
        if np.any(bad):
            raise ValueError(f"{what} must be one of {allowed}, got {arr[bad][0]!r}")
        return as_array(values, values.dtype)
    out = []
    for v in values:
        if isinstance(v, str):
            if v not in names:
                raise ValueError(f"{what} must be one of {', '.join(names)}, got {v!r}")
            out.append(names[v])
        elif (
            isinstance(v, bool | np.bool_)
            or not isinstance(v, int | float | np.integer | np.floating)
            or v != int(v)
            or not 0 <= int(v) < len(names)
        ):
            raise ValueError(f"{what} must be one of {allowed}, got {v!r}")
        else:
            out.append(int(v))
    return as_array(out, int)


class EnduranceData(eqx.Module):
    """Endurance times of sustained isometric holds, for one or more subjects.

    **Arguments** (one entry per hold, shape `(n,)`):

    - `joint`: `"shoulder"`/`"elbow"` or 0/1.
    - `relative_load`: f = load / MVC, in (0, 1].
    - `endurance_time`: time to task failure, s, > 0.
    - `subject`: the subject of each hold (strings or numbers; default: one subject `"1"`).

    `subjects` (static) lists the subject ids in order of first appearance and
    `subject_index` maps each hold to it.

    **Raises:** `ValueError` naming the field and the bad value.
    """

    joint: Int[Array, " n"]
    relative_load: Float[Array, " n"]
    endurance_time: Float[Array, " n"]
    subject_index: Int[Array, " n"]
    subjects: tuple[str, ...] = eqx.field(static=True)

    def __init__(self, joint, relative_load, endurance_time, subject=None):
        self.joint = _index(JOINT_INDEX, joint, "joint")
        self.relative_load = as_float_array(relative_load)
        self.endurance_time = as_float_array(endurance_time)
        n = self.joint.shape[0]
        self.subjects, self.subject_index = _subjects(subject, n)

    def __check_init__(self):
        _same_length(self, ("joint", "relative_load", "endurance_time", "subject_index"))
        if not is_traced((self.relative_load, self.endurance_time)):
            check("relative_load", self.relative_load, lambda v: (v > 0) & (v <= 1), "in (0, 1]")
            check("endurance_time", self.endurance_time, lambda v: v > 0, "> 0 s")
            check("endurance_time", self.endurance_time, lambda v: v < math.inf, "finite")

    def __len__(self) -> int:
        return int(self.joint.shape[0])


class CapacityData(eqx.Module):
    """Capacity Γcem of muscle groups measured during a task, for one or more subjects.

    **Arguments** (one entry per measurement, shape `(n,)`):

    - `joint`: `"shoulder"`/`"elbow"` or 0/1.
    - `group`: `"push"`/`"pull"` or 0/1.
    - `t`: time since the start of work, s, ≥ 0.
    - `capacity`: measured Γcem, N·m, > 0.
    - `subject`: the subject of each measurement (default: one subject `"1"`).

    **Raises:** `ValueError` naming the field and the bad value.
    """

    joint: Int[Array, " n"]
    group: Int[Array, " n"]
    t: Float[Array, " n"]
    capacity: Float[Array, " n"]
    subject_index: Int[Array, " n"]
    subjects: tuple[str, ...] = eqx.field(static=True)

    def __init__(self, joint, group, t, capacity, subject=None):
        self.joint = _index(JOINT_INDEX, joint, "joint")
        self.group = _index(GROUP_INDEX, group, "group")
        self.t = as_float_array(t)
        self.capacity = as_float_array(capacity)
        self.subjects, self.subject_index = _subjects(subject, self.joint.shape[0])

    def __check_init__(self):
        _same_length(self, ("joint", "group", "t", "capacity", "subject_index"))
        if not is_traced((self.t, self.capacity)):
            check("t", self.t, lambda v: (v >= 0) & (v < math.inf), ">= 0 s and finite")
            check("capacity", self.capacity, lambda v: (v > 0) & (v < math.inf), "> 0 N·m")

    def __len__(self) -> int:
        return int(self.joint.shape[0])


def _subjects(subject, n):
    if subject is None:
        return ("1",), as_array(np.zeros(n, dtype=int), int)
    ids = [str(s) for s in subject]
    if len(ids) != n:
        raise ValueError(f"subject must have one entry per row ({n}), got {len(ids)}")
    order = list(dict.fromkeys(ids))
    lookup = {s: i for i, s in enumerate(order)}
    return tuple(order), as_array([lookup[s] for s in ids], int)


def _same_length(data, fields):
    shapes = {f: getattr(data, f).shape for f in fields}
    if any(len(s) != 1 for s in shapes.values()) or len({s[0] for s in shapes.values()}) != 1:
        raise ValueError(f"{type(data).__name__} fields must be 1-D of one length, got {shapes}")
    if shapes[fields[0]][0] == 0:
        raise ValueError(f"{type(data).__name__} needs at least one row")


# --- CSV -----------------------------------------------------------------------------------


class DataFileError(ValueError):
    """A problem in a data file, located by file, line and column."""


def _read_text(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8-sig")
    except OSError as e:
        raise DataFileError(f"{path}: cannot read: {e.strerror}") from None
    except UnicodeDecodeError as e:
        raise DataFileError(
            f"{path}: not UTF-8 text (byte {e.object[e.start]:#04x} at offset {e.start}); "
            "save the file as UTF-8 CSV"
        ) from None


def _read_rows(path, columns):
    path = Path(path)
    text = _read_text(path)
    lines = text.splitlines()
    if not any(ln.strip() for ln in lines):
        raise DataFileError(f"{path}: empty file (expected a header: {', '.join(columns)})")
    reader = csv.reader(lines)
    header = [h.strip() for h in next(reader)]
    seen = set()
    for h in header:
        if h in seen:
            raise DataFileError(
                f"{path}, line 1: column {h!r} appears more than once in the header "
                "(ambiguous: which one holds the data?)"
            )
        seen.add(h)
    for col in columns:
        if col not in header:
            raise DataFileError(
                f"{path}, line 1: missing column {col!r} (found: {', '.join(header)})"
            )
    rows = []
    for lineno, raw in enumerate(reader, start=2):
        if not any(v.strip() for v in raw):
            continue
        if len(raw) != len(header):
            raise DataFileError(
                f"{path}, line {lineno}: {len(raw)} fields, the header has {len(header)}"
            )
        rows.append((lineno, {h: v.strip() for h, v in zip(header, raw, strict=True)}))
    if not rows:
        raise DataFileError(f"{path}: no data rows after the header")
    return path, rows


def _number(path, lineno, col, text, ok, requirement):
    where = f"{path}, line {lineno}, column {col!r}"
    try:
        value = float(text)
    except ValueError:
        raise DataFileError(f"{where}: not a number: {text!r}") from None
    if math.isnan(value):
        raise DataFileError(f"{where}: NaN")
    if not ok(value):
        raise DataFileError(f"{where}: must be {requirement}, got {text}")
    return value


def _name(path, lineno, col, text, names):
    if text not in names:
        raise DataFileError(
            f"{path}, line {lineno}, column {col!r}: unknown {col} {text!r} "
            f"(known: {', '.join(names)})"
        )
    return text


def _unit_interval(v):
    return 0 < v <= 1


def _subject(path, lineno, text):
    if not text:
        raise DataFileError(f"{path}, line {lineno}, column 'subject': empty")
    return text


def load_endurance(path: str | Path) -> EnduranceData:
    """Read endurance data from a CSV file with columns
    `subject, joint, relative_load, endurance_time_s` (other columns are ignored).

    **Arguments:** `path` of the CSV file.

    **Returns:** an [`jaxfatigue.EnduranceData`][].

    **Raises:** `ValueError` naming the file, the line and the column: unreadable or empty
    file, missing column, a value that is not a number, NaN, `relative_load` outside (0, 1],
    `endurance_time_s` not > 0 or infinite, unknown joint, empty subject.
    """
    path, rows = _read_rows(path, ENDURANCE_COLUMNS)
    out = {c: [] for c in ENDURANCE_COLUMNS}
    for ln, r in rows:
        out["subject"].append(_subject(path, ln, r["subject"]))
        out["joint"].append(_name(path, ln, "joint", r["joint"], JOINT_INDEX))
        out["relative_load"].append(
            _number(path, ln, "relative_load", r["relative_load"], _unit_interval, "in (0, 1]")
        )
        out["endurance_time_s"].append(
            _number(
                path,
                ln,
                "endurance_time_s",
                r["endurance_time_s"],
                lambda v: 0 < v < math.inf,
                "> 0 s and finite",
            )
        )
    return EnduranceData(
        out["joint"], out["relative_load"], out["endurance_time_s"], subject=out["subject"]
    )


def load_capacity(path: str | Path) -> CapacityData:
    """Read a capacity time series from a CSV file with columns
    `subject, joint, group, t_s, capacity_Nm` (other columns are ignored).

    **Arguments:** `path` of the CSV file.

    **Returns:** a [`jaxfatigue.CapacityData`][].

    **Raises:** `ValueError` naming the file, the line and the column: unreadable or empty
    file, missing column, not a number, NaN, negative or infinite `t_s`, `capacity_Nm` not > 0,
    unknown joint or group, empty subject.
    """
    path, rows = _read_rows(path, CAPACITY_COLUMNS)
    out = {c: [] for c in CAPACITY_COLUMNS}
    for ln, r in rows:
        out["subject"].append(_subject(path, ln, r["subject"]))
        out["joint"].append(_name(path, ln, "joint", r["joint"], JOINT_INDEX))
        out["group"].append(_name(path, ln, "group", r["group"], GROUP_INDEX))
        out["t_s"].append(
            _number(path, ln, "t_s", r["t_s"], lambda v: 0 <= v < math.inf, ">= 0 s and finite")
        )
        out["capacity_Nm"].append(
            _number(
                path,
                ln,
                "capacity_Nm",
                r["capacity_Nm"],
                lambda v: 0 < v < math.inf,
                "> 0 N·m and finite",
            )
        )
    return CapacityData(
        out["joint"], out["group"], out["t_s"], out["capacity_Nm"], subject=out["subject"]
    )


def load_data(path: str | Path) -> EnduranceData | CapacityData:
    """Read a data file, endurance or capacity, told apart by its header (see
    [`jaxfatigue.io.load_endurance`][] and [`jaxfatigue.io.load_capacity`][])."""
    path = Path(path)
    first = _read_text(path).splitlines()[:1]
    header = {h.strip() for h in next(csv.reader(first), [])}
    if "endurance_time_s" in header:
        return load_endurance(path)
    if "capacity_Nm" in header:
        return load_capacity(path)
    if not header:
        raise DataFileError(f"{path}: empty file")
    raise DataFileError(
        f"{path}, line 1: neither endurance data ({', '.join(ENDURANCE_COLUMNS)}) nor a "
        f"capacity series ({', '.join(CAPACITY_COLUMNS)}); found: {', '.join(sorted(header))}"
    )

"""The parameters a sweep can vary, and the table of cases built from axes (grid or list)."""

import math
from collections.abc import Mapping, Sequence

import jax
import numpy as np

from .._body._anthropometry import SEXES
from .._fatigue._models import get_model
from .._task._groups import MODES, MVC_MODES
from .._task._trajectory import Task, lunch_break, rest_schedule
from .._validation import check_int

#: Numeric parameters (the `simulate` names in snake case) with their defaults and units.
NUMERIC: dict[str, tuple[float, str]] = {
    "minutes": (37.0, "work time, min"),
    "push_force": (20.0, "push force, N"),
    "pull_force": (10.0, "pull force, N"),
    "t_push": (5.0, "push phase duration, s"),
    "t_pull": (5.0, "pull phase duration, s"),
    "stature": (1.88, "operator stature, m"),
    "mass": (90.0, "operator body mass, kg"),
    "strength_shoulder": (1.0, "multiplier on Chaffin's shoulder Γ_MVC (1: the equation)"),
    "strength_elbow": (1.0, "multiplier on Chaffin's elbow Γ_MVC (1: the equation)"),
    "tool_mass": (2.0, "tool mass at the hand, kg"),
    "p0_x": (0.4, "hand start x, m"),
    "p0_z": (0.1, "hand start z, m"),
    "pf_x": (0.6, "hand end x, m"),
    "pf_z": (0.1, "hand end z, m"),
    "amplitude": (float("nan"), "push amplitude |pf − p0|, m (instead of pf_x, pf_z)"),
    "direction": (0.0, "push direction from +x, degrees, up positive (with amplitude)"),
}
#: Options with a fixed set of values; each combination is compiled once.
CHOICES: dict[str, tuple[str, ...]] = {
    "sex": SEXES,
    "mode": MODES,
    "mvc": MVC_MODES,
}
#: `rest`: a work/rest schedule string per case, e.g. "10min every 50min" (see rest_schedule);
#: `lunch`: one long break, e.g. "30min after 4h" (see lunch_break; `minutes` is then the
#: shift's clock time, the lunch included).
STRING = ("rest", "lunch")


def model_parameters(model: str) -> dict[str, str]:
    """The sweepable parameters of a named model with their units (e.g. `k_shoulder`)."""
    return dict(get_model(model).units)


def known_parameters(model: str) -> list[str]:
    return [*NUMERIC, *CHOICES, *STRING, *model_parameters(model)]


def _axis_values(name: str, values, model: str) -> np.ndarray:
    """One axis as a 1-D array, checked: a non-empty list of values of the right type."""
    if isinstance(values, Mapping):
        missing = {"start", "stop", "num"} - set(values)
        extra = set(values) - {"start", "stop", "num"}
        if missing or extra:
            raise ValueError(
                f"axis {name!r}: a range needs exactly start, stop and num, got {sorted(values)}"
            )
        num = values["num"]
        num = check_int(f"axis {name!r}: num", num)
        for key in ("start", "stop"):
            v = values[key]
            if isinstance(v, bool) or not isinstance(v, int | float):
                raise ValueError(f"axis {name!r}: {key} must be a number, got {v!r}")
        check_memory(num, (num,), what=f"axis {name!r} (num = {num:,})")  # before linspace
        values = np.linspace(float(values["start"]), float(values["stop"]), num)
    elif isinstance(values, str) or not isinstance(values, Sequence | np.ndarray):
        values = [values]
    numeric = name not in CHOICES and name not in STRING
    if numeric and isinstance(values, np.ndarray) and values.dtype.kind in "fiu":
        if values.ndim != 1 or values.size == 0:
            raise ValueError(
                f"axis {name!r} must be a non-empty 1-D array, got shape {values.shape}"
            )
        return values.astype(float)  # (checked as a whole: no per-element conversion)
    values = list(np.asarray(values).tolist()) if isinstance(values, np.ndarray) else values
    if len(values) == 0:
        raise ValueError(f"axis {name!r} is empty: give at least one value")
    if name in CHOICES or name in STRING:
        for v in values:
            if not isinstance(v, str):
                raise ValueError(f"{name} values must be strings, got {v!r}")
            if name in CHOICES and v not in CHOICES[name]:
                allowed = ", ".join(map(repr, CHOICES[name]))
                raise ValueError(f"{name} must be one of {allowed}, got {v!r}")
        return np.asarray(values, dtype=object)
    for v in values:
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise ValueError(f"{name} values must be numbers, got {v!r}")
    return np.asarray(values, dtype=float)


#: Memory (bytes) a case costs in a sweep: in the table of cases (all of them, whatever
#: `part`), and in the results of the cases evaluated (outputs, flags, reason and one row
#: of the CSV export when it is written). Upper estimates.
TABLE_BYTES, RESULT_BYTES = 400, 1200


def available_memory() -> int:
    """Bytes of memory available to this process (MemAvailable; a large number if unknown)."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 1 << 62


def check_memory(n: int, shape, parts: int = 1, *, what: str | None = None) -> None:
    """Refuse up front a sweep whose table and results would not fit in memory (`what`
    names the cases in the message; default: the grid of `shape`)."""
    need = n * TABLE_BYTES + -(-n // parts) * RESULT_BYTES
    have = available_memory()
    if need > have:
        what = what or f"the grid {' x '.join(map(str, shape))}"
        raise ValueError(
            f"{what} has {n:,} cases, which need about "
            f"{need / 1e9:.1f} GB of memory, more than the {have / 1e9:.1f} GB available: "
            "use fewer axis values, or sweep in slices with part=(i, n) on several processes "
            "(`chunk` bounds only the memory of the computation itself)"
        )


def build_cases(
    axes: Mapping[str, object],
    fixed: Mapping[str, object],
    *,
    grid: bool,
    model: str,
    parts: int = 1,
) -> tuple[dict[str, np.ndarray], tuple[int, ...] | None]:
    """The case table: every known parameter as an array of length N (fixed values and
    defaults broadcast), and the grid shape (`None` for a list of cases).

    **Raises:** `ValueError` for an unknown parameter, an empty axis, a value of the wrong
    type, a parameter both fixed and swept, list axes of unequal lengths, or `amplitude`
    together with `pf_x`/`pf_z`.
    """
    known = known_parameters(model)
    for source, table in (("axes", axes), ("fixed", fixed)):
        for key in table:
            if key in ("lunch_after", "lunch_duration"):
                raise ValueError(
                    f"{source} parameter {key!r}: give the lunch as 'lunch', e.g. '30min after 4h'"
                )
            if key not in known:
                raise ValueError(
                    f"unknown {source} parameter {key!r} for model {model!r}; known: "
                    f"{', '.join(known)}"
                )
    both = set(axes) & set(fixed)
    if both:
        raise ValueError(f"parameters both fixed and swept: {', '.join(sorted(both))}")
    given = set(axes) | set(fixed)
    if "amplitude" in given and given & {"pf_x", "pf_z"}:
        raise ValueError("give either amplitude (and direction) or pf_x/pf_z, not both")
    values = {k: _axis_values(k, v, model) for k, v in axes.items()}
    fixed_values = {}
    for k, v in fixed.items():
        arr = _axis_values(k, v, model)
        if arr.shape != (1,):
            raise ValueError(f"fixed {k!r} must be a single value, got {v!r}")
        fixed_values[k] = arr[0]

    if grid:
        shape = tuple(len(v) for v in values.values())
        n = math.prod(shape) if shape else 1
        check_memory(n, shape, parts)
        columns = {}
        if values:
            mesh = np.meshgrid(*[np.arange(len(v)) for v in values.values()], indexing="ij")
            for (k, v), idx in zip(values.items(), mesh, strict=True):
                columns[k] = v[idx.reshape(-1)]
    else:
        lengths = {k: len(v) for k, v in values.items()}
        if len(set(lengths.values())) > 1:
            raise ValueError(f"a list of cases needs axes of equal length, got {lengths}")
        n = next(iter(lengths.values()), 1)
        shape = None
        columns = dict(values)

    with jax.enable_x64(True):  # the preset's values as written, not rounded to float32
        preset = get_model(model).preset()
    defaults: dict[str, object] = {k: d for k, (d, _) in NUMERIC.items()}
    defaults.update({"sex": "male", "mode": "phase", "mvc": "variable", "rest": "none"})
    defaults["lunch"] = "none"
    defaults.update({k: float(getattr(preset, k)) for k in model_parameters(model)})
    table = {}
    for k in known:
        if k in columns:
            table[k] = columns[k]
        else:
            v = fixed_values.get(k, defaults[k])
            table[k] = filled(n, v)
    return table, shape


def filled(n: int, value) -> np.ndarray:
    """`n` copies of `value`: a float array, or an object array for a string (`np.full`
    with `dtype=object` takes 0.4 s for 10⁶ cases, filling an empty array 0.02 s)."""
    if isinstance(value, str):
        out = np.empty(n, dtype=object)
        out.fill(value)
        return out
    return np.full(n, value, dtype=float)


def unique(a) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`np.unique(a, return_index=True, return_inverse=True)` of a 1-D array, or of the
    rows of a 2-D one (`axis=0`), with a flat `inverse`; without the sort when every
    element (row) is the same, as in a sweep whose options are fixed for all its cases
    (sorting 10⁵ strings costs a sizeable part of a sweep)."""
    a = np.asarray(a)
    if len(a) and bool(np.all(a == a[:1])):
        return a[:1], np.zeros(1, dtype=np.intp), np.zeros(len(a), dtype=np.intp)
    axis = {} if a.ndim == 1 else {"axis": 0}
    uniq, first, inverse = np.unique(a, return_index=True, return_inverse=True, **axis)
    return uniq, first, inverse.reshape(-1)


def derived(table: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Numeric arrays the engines need: `pf_x`/`pf_z` from amplitude and direction where
    given, `duration` in s, the rest schedule as `rest_duration` (s) and `rest_every`
    (cycles, int), and the lunch as `lunch_duration` (s) and `lunch_after` (cycles, int)."""
    out = {k: np.asarray(v, dtype=float) for k, v in table.items() if k in NUMERIC}
    amp = out.pop("amplitude")
    direction = np.deg2rad(out.pop("direction"))
    has_amp = ~np.isnan(amp)
    out["pf_x"] = np.where(has_amp, out["p0_x"] + amp * np.cos(direction), out["pf_x"])
    out["pf_z"] = np.where(has_amp, out["p0_z"] + amp * np.sin(direction), out["pf_z"])
    out["duration"] = out.pop("minutes") * 60.0
    rest_d = np.zeros(len(amp))
    rest_m = np.zeros(len(amp), dtype=int)
    specs = np.asarray(table["rest"], dtype=object)
    for spec in dict.fromkeys(specs.tolist()):
        in_spec = specs == spec
        # One schedule per distinct (push, pull) duration pair of this spec.
        pairs, _, inverse = unique(
            np.stack([out["t_push"][in_spec], out["t_pull"][in_spec]], axis=1)
        )
        for j, (tp, tl) in enumerate(pairs):
            period_ok = tp > 0 and tl > 0
            task = Task(t_push=float(tp), t_pull=float(tl)) if period_ok else None
            try:
                sched = rest_schedule(spec, task)
            except ValueError as e:
                raise ValueError(f"rest: {e}") from None
            sel = np.flatnonzero(in_spec)[inverse == j]
            rest_d[sel] = sched["rest_duration"]
            rest_m[sel] = sched["rest_every"]
    out["rest_duration"] = rest_d
    out["rest_every"] = rest_m
    out["lunch_duration"], out["lunch_after"] = _lunches(table, out)
    return out


def _lunches(table, out):
    """Each case's lunch (`lunch_break` with that case's cycle and rests)."""
    n = len(out["rest_every"])
    lunch_d, lunch_m = np.zeros(n), np.zeros(n, dtype=int)
    specs = np.asarray(table.get("lunch", filled(n, "none")), dtype=object)
    key = np.stack(
        [out["t_push"], out["t_pull"], out["rest_duration"], out["rest_every"].astype(float)],
        axis=1,
    )
    for spec in dict.fromkeys(specs.tolist()):
        if str(spec).strip().lower() in ("", "none", "0"):
            continue
        in_spec = specs == spec
        rows, _, inverse = unique(key[in_spec])
        for j, (tp, tl, rd, every) in enumerate(rows):
            ok = tp > 0 and tl > 0 and rd >= 0
            task = (
                Task(t_push=tp, t_pull=tl, rest_every=int(every), rest_duration=rd) if ok else None
            )
            try:
                lunch = lunch_break(spec, task)
            except ValueError as e:
                raise ValueError(f"lunch: {e}") from None
            sel = np.flatnonzero(in_spec)[inverse == j]
            lunch_d[sel] = lunch["lunch_duration"]
            lunch_m[sel] = lunch["lunch_after"]
    return lunch_d, lunch_m

"""`sweep`: thousands of task geometries, operators and loads at once, chunked and sharded."""

from collections.abc import Callable, Mapping

import equinox as eqx
import numpy as np

from .._batch._cases import CHOICES, NUMERIC, build_cases, derived, model_parameters, unique
from .._batch._engine import (
    BODY_KEYS,
    FLAG_P0,
    FLAG_PATH,
    FLAG_PF,
    FLAG_ROM,
    OUTPUTS,
    STRENGTH_KEYS,
    TASK_KEYS,
    Static,
    rom_limits,
    run_groups,
)
from .._batch._reasons import case_reasons, default_chunk, lunch_starts, ode_budget
from .._body._range_of_motion import (
    RangeOfMotion,
)
from .._body._range_of_motion import resolve as resolve_range_of_motion
from .._csv import check_digits, write_csv
from .._fatigue._ma import AbstractFatigueModel
from .._fatigue._models import get_model, registry_entry
from .._io import atomic_write, output_transaction, write_csv_units
from .._solve import FLAG_MVC, Tolerances, piecewise_applies, tolerance_options
from .._task._groups import GROUPS, JOINTS, end_margin, limiting_groups
from .._validation import check_choice, check_int, refuse_traced

METHODS = ("auto", "periodic", "piecewise", "ode")


#: The units of the per-case outputs (xarray attributes; the CSV gives risk times in min).
OUTPUT_UNITS = {
    "mvc_initial": "N·m",
    "cem_final": "N·m",
    "risk_time": "s",
    "peak_load": "1 (Γ_joint/Γ_MVC)",
    "torque_peak": "N·m",
    "least_margin": "1 (Γcem/Γ_joint − 1)",
}


def _unit(name: str, model: str) -> str:
    """A swept parameter's unit (`NUMERIC`'s text after its last comma, the model's table)."""
    if name in NUMERIC:
        text = NUMERIC[name][1].split(" (")[0]
        return text.rpartition(", ")[2] if ", " in text else ""
    return model_parameters(model).get(name, "")


class SweepResult(eqx.Module):
    """The outcome of a [`jaxfatigue.sweep`][], one row per case (NumPy arrays).

    - `names`: the swept parameters, in axis order; `values[name]`: each case's value.
    - `shape`: the grid shape (one entry per axis), or `None` for a list of cases.
    - `valid` `(N,)`, `reason` (N strings, `""` where valid), `flags` `(N,)` (bit mask).
    - Per case, joint × group `(N, 2, 2)` (rows shoulder/elbow, columns push/pull), NaN
      where the case is invalid: `risk_time` (s; `inf` where the risk is not reached within
      the shift), `cem_final` and `mvc_initial` (N·m), `peak_load` (largest
      Γ_joint/Γ_MVC while working), `torque_peak` (N·m) and `least_margin` (the least
      `Γcem/Γ_joint − 1` over the shift's working samples; `inf` for a group that never
      works; from the three-compartment engine NaN for a group that reaches its risk: see
      [`margin`][jaxfatigue.SweepResult.margin]).
    - `method`: `"periodic"`, `"piecewise"` or `"ode"`; `model`: the model's name.
    - `population` (with `sweep(..., population=...)`, else empty): `quantile`, and per case
      `(N,)` `at_risk_fraction` and `unable_fraction` of the workforce and
      `risk_time_quantile` (s), the `quantile` of its earliest risk times.
    """

    names: tuple[str, ...]
    values: dict
    shape: tuple[int, ...] | None
    valid: np.ndarray
    reason: tuple[str, ...]
    flags: np.ndarray
    mvc_initial: np.ndarray
    cem_final: np.ndarray
    risk_time: np.ndarray
    peak_load: np.ndarray
    torque_peak: np.ndarray
    least_margin: np.ndarray
    method: str
    model: str
    population: dict = eqx.field(default_factory=dict)
    #: `(first, stop, total)`: which of the sweep's cases these are (all unless `part`).
    cases: tuple[int, int, int] | None = None

    def __len__(self) -> int:
        return len(self.valid)

    @property
    def end_margin(self) -> np.ndarray:
        """Per case, joint × group `(N, 2, 2)`: Γcem at the end of the shift over the group's
        peak load Γ_joint, minus 1 (≤ 0: at risk by the end; for a model without recovery a
        lower bound of the least margin over the shift); NaN for a group that carries no load
        and for invalid cases."""
        m = end_margin(self.cem_final, self.torque_peak)
        return np.where(self.valid[:, None, None], m, np.nan)

    @property
    def margin(self) -> np.ndarray:
        """Per case, joint × group `(N, 2, 2)`: the safety margin the sweep ranks by, the
        `least_margin` over the shift where the engine computes it, else (the
        three-compartment engine, for a group past its risk) the
        [`end_margin`][jaxfatigue.SweepResult.end_margin];
        NaN for a group that carries no load and for invalid cases."""
        least = np.asarray(self.least_margin, dtype=float)
        m = np.where(np.isnan(least), self.end_margin, np.where(np.isinf(least), np.nan, least))
        return np.where(self.valid[:, None, None], m, np.nan)

    @property
    def limiting_group(self) -> tuple[str, ...]:
        """Per case, the group that limits the job (e.g. `"shoulder push"`): the one that
        reaches its risk first, or where none does, the one with the least
        [`margin`][jaxfatigue.SweepResult.margin]; `""` for an invalid case."""
        names = limiting_groups(self.risk_time, self.margin)  # vectorised: a million cases
        valid = np.asarray(self.valid, dtype=bool).tolist()
        return tuple((name or "") if ok else "" for name, ok in zip(names, valid, strict=True))

    @property
    def earliest_risk_time(self) -> np.ndarray:
        """Per case, the first time (s) any group reaches risk (`inf`: none within the
        shift; NaN: invalid case)."""
        return np.where(self.valid, np.min(self.risk_time, axis=(1, 2)), np.nan)

    def grid(self, field: str) -> np.ndarray:
        """A per-case array (a field name, or `"earliest_risk_time"`) reshaped to the grid,
        with the joint × group axes last."""
        if self.shape is None:
            raise ValueError("grid(): this sweep is a list of cases, not a grid")
        arr = np.asarray(getattr(self, field))
        return arr.reshape(self.shape + arr.shape[1:])

    def best(self) -> int:
        """Index of the valid case with the latest earliest risk time; among cases that
        tie (several never reach risk within the shift), the one whose least
        [`margin`][jaxfatigue.SweepResult.margin] over its groups is largest, then the first.

        **Raises:** `ValueError` if no case is valid.
        """
        if not np.any(self.valid):
            raise ValueError("best(): no valid case in the sweep")
        t = np.where(self.valid, self.earliest_risk_time, -np.inf)
        margin = np.asarray(self.margin).reshape(len(self), -1)
        least = np.where(np.isfinite(margin), margin, np.inf).min(axis=1)
        least = np.where(self.valid & np.isfinite(least), least, -np.inf)
        order = np.lexsort((-np.arange(len(self)), least, t))  # last: largest t, then margin
        return int(order[-1])

    def on_bound(self, i: int) -> tuple[str, ...]:
        """The grid axes on whose first or last value case `i` lies (`()` inside the box,
        and for a list sweep): a best case there may have a better one outside the box."""
        if self.shape is None:
            return ()
        index = np.unravel_index(int(i), self.shape)
        return tuple(
            n for n, k, size in zip(self.names, index, self.shape, strict=True)
            if size > 1 and k in (0, size - 1)
        )  # fmt: skip

    def columns(self) -> dict[str, list]:
        """The CSV's columns in order, each a list with one value per case (Python floats,
        ints, bools or strings; `None` where empty: not reached, not computed, invalid). Risk
        times in min."""
        return {
            k: _finite_or_none(v) if isinstance(v, np.ndarray) else v
            for k, v in self._columns().items()
        }

    def _columns(self) -> dict:
        """[`columns`][], with the float columns as NumPy arrays (non-finite: empty)."""
        cols = {}
        for n in self.names:
            v = np.asarray(self.values[n])
            if v.dtype.kind == "f" and np.isfinite(v).all():
                cols[n] = v  # written as the other floats are
            else:
                cols[n] = v.tolist() if v.dtype != object else [_py(x) for x in v]
        cols["valid"] = np.asarray(self.valid, dtype=bool).tolist()
        cols["reason"] = list(self.reason)
        cols["limiting_group"] = list(self.limiting_group)
        cols["earliest_risk_time_min"] = self.earliest_risk_time / 60.0
        for kind, arr, scale in (
            ("risk_time_min", self.risk_time, 60.0),
            ("cem_final", self.cem_final, 1.0),
            ("peak_load", self.peak_load, 1.0),
            ("end_margin", self.end_margin, 1.0),
            ("least_margin", self.least_margin, 1.0),
        ):
            arr = np.asarray(arr, dtype=float)
            for j, joint in enumerate(JOINTS):
                for g, group in enumerate(GROUPS):
                    cols[f"{joint}_{group}_{kind}"] = arr[:, j, g] / scale
        if self.population:
            from ._population import quantile_column

            pop = self.population
            for k in ("at_risk_fraction", "unable_fraction"):
                cols[k] = np.asarray(pop[k], dtype=float)
            quantile = np.asarray(pop["risk_time_quantile"], dtype=float) / 60.0
            cols[quantile_column(pop["quantile"])] = quantile
        return cols

    def rows(self) -> list[dict]:
        """One dict per case in the CSV layout (risk times in min; `None` where empty)."""
        cols = self.columns()
        names = list(cols)
        return [dict(zip(names, vals, strict=True)) for vals in zip(*cols.values(), strict=True)]

    def to_csv(self, path, *, units: bool = True, digits: int | None = 12) -> None:
        """Write one row per case: the swept parameters, `valid`, `reason`,
        `limiting_group`, `earliest_risk_time_min`, then `<joint>_<group>_risk_time_min`,
        `<joint>_<group>_cem_final` (N·m), `<joint>_<group>_peak_load` (Γ_joint/Γ_MVC) and
        `<joint>_<group>_end_margin` (see [`end_margin`][jaxfatigue.SweepResult.end_margin])
        and `<joint>_<group>_least_margin` (the least `Γcem/Γ_joint − 1` over the shift;
        empty from the three-compartment engine for a group past its risk), empty where not
        reached or invalid.

        Floats are written as `"%.12g"` writes them: 12 significant digits, four orders
        finer than the fast path's agreement with an ODE solver at tight tolerance (≈ 1e-8
        relative). `digits` (1 to 15) sets another precision, and `digits=None` writes
        every float by `repr`, the shortest text that reads back to the same float (about
        3.5× slower to write: a million rows in ≈ 20 s against ≈ 5.7 s, on a 2-core CPU).

        With `units=True` (default) every column's unit
        ([`column_units`][jaxfatigue.SweepResult.column_units]) is also written next to the
        CSV, as `<path>.units.json` (`{"columns": {column: unit}}`, in the CSV's order).
        Both files are written atomically and replaced together (an interrupted write
        leaves the previous pair intact).

        **Raises:** `ValueError` for a `digits` that is not `None` or an int in 1..15,
        before anything is written."""
        digits = check_digits(digits)
        cols = self._columns()
        fields = list(cols)

        def write(tmp):
            with open(tmp, "wb") as f:
                write_csv(f, fields, list(cols.values()), digits=digits)

        with output_transaction():  # the CSV and its units replaced together, or neither
            atomic_write(path, write)
            if units:
                write_csv_units(path, fields, self.column_units())

    def column_units(self) -> dict[str, str]:
        """The unit of every CSV column (`""`: dimensionless or text): the swept parameters'
        (SI, k in 1/min), `min` for risk times, `N·m` for Γcem, `1` for ratios."""
        units = {n: _unit(n, self.model) for n in self.names}
        units.update(valid="", reason="", limiting_group="", earliest_risk_time_min="min")
        for joint in JOINTS:
            for group in GROUPS:
                units[f"{joint}_{group}_risk_time_min"] = "min"
                units[f"{joint}_{group}_cem_final"] = "N·m"
                units[f"{joint}_{group}_peak_load"] = "1 (Γ_joint/Γ_MVC)"
                units[f"{joint}_{group}_end_margin"] = "1 (Γcem/Γ_joint − 1)"
                units[f"{joint}_{group}_least_margin"] = "1 (Γcem/Γ_joint − 1)"
        if self.population:
            from ._population import quantile_column

            units["at_risk_fraction"] = "1 (share of the workforce)"
            units["unable_fraction"] = "1 (share of the workforce)"
            units[quantile_column(self.population["quantile"])] = "min"
        return units

    def to_netcdf(self, path) -> None:
        """Write [`to_xarray`][jaxfatigue.SweepResult.to_xarray]'s Dataset as NetCDF,
        atomically (temporary file, then rename)."""
        ds = self.to_xarray()
        atomic_write(path, lambda tmp: ds.to_netcdf(tmp))

    def to_xarray(self):
        """An `xarray.Dataset` over the grid axes (needs the optional `xarray` extra:
        `pip install jaxfatigue[xarray]`); write it with `.to_netcdf(path)`."""
        try:
            import xarray as xr
        except ImportError as e:
            raise ImportError("to_xarray needs xarray: pip install 'jaxfatigue[xarray]'") from e
        if self.shape is None:
            raise ValueError("to_xarray(): only a grid sweep has coordinates")
        coords = {}
        for n, size in zip(self.names, self.shape, strict=True):
            col = self.grid_values(n)
            coords[n] = col
            assert len(col) == size
        dims = [*self.names, "joint", "group"]
        data = {f: (dims, self.grid(f), {"units": OUTPUT_UNITS[f]}) for f in OUTPUTS}
        data["valid"] = (list(self.names), self.grid("valid"))
        data["earliest_risk_time"] = (
            list(self.names), self.grid("earliest_risk_time"), {"units": "s"},
        )  # fmt: skip
        ds = xr.Dataset(data, coords={**coords, "joint": list(JOINTS), "group": list(GROUPS)})
        for n in self.names:
            ds[n].attrs["units"] = _unit(n, self.model)
        return ds

    def grid_values(self, name: str) -> np.ndarray:
        """The values of one grid axis (length `shape[i]`)."""
        i = self.names.index(name)
        stride = int(np.prod(self.shape[i + 1 :]))
        return self.values[name][::stride][: self.shape[i]]


def _py(v):
    return v.item() if isinstance(v, np.generic) else v


def _finite_or_none(a: np.ndarray) -> list:
    """`a` as Python floats, `None` where not finite."""
    a = np.asarray(a, dtype=float)
    out = a.tolist()
    for i in np.flatnonzero(~np.isfinite(a)).tolist():
        out[i] = None
    return out


def group_cases(columns) -> dict[tuple, np.ndarray]:
    """The cases (indices) of each distinct row of the static `columns` (equal-length 1-D
    arrays: what one compiled program needs fixed), keyed by the row's values as Python
    scalars, in order of first appearance."""
    codes, values = [], []
    for col in columns:
        uniq, _, inverse = unique(col)
        codes.append(inverse)
        values.append(uniq.tolist())
    rows, first, inverse = unique(np.stack(codes, axis=1))
    return {
        tuple(v[i] for v, i in zip(values, rows[j], strict=True)): np.flatnonzero(inverse == j)
        for j in np.argsort(first, kind="stable")
    }


def sweep(
    axes: Mapping[str, object] | None = None,
    *,
    fixed: Mapping[str, object] | None = None,
    grid: bool = True,
    model: "AbstractFatigueModel | str" = "ma2009",
    method: str = "auto",
    chunk: int | None = None,
    samples_per_phase: int = 65,
    tolerances: Tolerances | None = None,
    part: tuple[int, int] | None = None,
    progress: Callable[[int, int], None] | None = None,
    range_of_motion: RangeOfMotion | bool | None = None,
    population=None,
    n: int = 1000,
    key=0,
    quantile: float = 0.1,
) -> SweepResult:
    """Evaluate many cases of the task at once: per case, joint and muscle group, the risk
    time, Γcem at the end of the shift and the peak relative load.

    Each group of cases with the same options (`sex`, `mode`, `mvc`, rest schedule; with
    the ODE engine also the lunch's cycle count, which the periodic engine takes per case) is
    one jit-compiled, vmapped computation, run in chunks of `chunk` cases so that memory stays
    bounded, with the chunks sharded across all local JAX devices (`jax.local_devices()`;
    on a CPU, one host device per core is faster: see the manual, Workstation sweeps).
    Computed in float64 (scoped; the global JAX config is left alone).

    **Arguments:**

    - `axes`: parameter → values: a list, or `{"start", "stop", "num"}` (a linspace). The
      parameters are `simulate`'s, in snake case: `minutes`, `push_force`, `pull_force`
      (N), `t_push`, `t_pull` (s), `stature` (m), `mass`, `tool_mass` (kg), `strength_shoulder`,
      `strength_elbow` (multipliers on Chaffin's Γ_MVC), `sex`, `mode`,
      `mvc`, `rest` (e.g. `"10min every 50min"`), the hand positions `p0_x`, `p0_z`, `pf_x`,
      `pf_z` (m) or `amplitude` (m) and `direction` (degrees from +x, up positive) instead of
      `pf`, and the model's parameters (`k_shoulder`, `k_elbow` in min⁻¹ for Ma's model).
    - `fixed`: parameter → one value, for those not swept (default: the paper's task).
    - `grid`: `True`: the product of the axes (C order, last axis fastest); `False`: the
      axes are columns of a list of cases (equal lengths).
    - `model`: a fatigue model, e.g. `jf.MaRecovery(k_shoulder=2.0)` (its rates are the
      cases' defaults; `fixed` and `axes` replace them), or the name of one from
      [`jaxfatigue.fatigue.MODELS`][] (its preset; default `"ma2009"`). An object must have
      the options (static fields) of a registered model.
    - `method`: `"periodic"` (the exact fast path, [`jaxfatigue.periodic_summary`][];
      `ma2009` and `ma-recovery`, cost independent of the shift length), `"piecewise"` (the
      three-compartment models' exact piecewise-linear engine, see [`jaxfatigue.simulate`][];
      `3cc` and `3cc-r`; exact risk times; it needs `LD == LR`, and a case with other gains
      is flagged), `"ode"` (diffrax through [`jaxfatigue.simulate`][]; any model) or
      `"auto"` (periodic or piecewise where they apply; `"ode"` when `LD` or `LR` is swept
      or fixed).
    - `chunk`: cases per compiled batch (default, the fastest on a 2-core CPU: 2048
      periodic, among 256 to 32768, but 512 for `ma-recovery`, whose larger working set
      leaves the cache beyond it; 256 piecewise; 16 ode).
    - `samples_per_phase`, `tolerances`: the ODE engine's resolution and its
      [`jaxfatigue.Tolerances`][] (default 1e-10 with float64 enabled, 1e-6 in float32, and
      a step budget sized to the longest case).
    - `part`: `(i, n)`: evaluate only the i-th of n contiguous slices of the cases (for one
      host of a multi-host run; see the manual, Workstation sweeps).
    - `progress`: called as `progress(done, total)` after every chunk.
    - `range_of_motion`: the joints' [`jaxfatigue.RangeOfMotion`][] (default `None`: the
      AAOS ranges); a case whose hand path needs a posture outside it is invalid, with a
      reason starting `range_of_motion:` that names the joint, its angle and the limit.
      `False`: no check.
    - `population`: a [`jaxfatigue.Population`][] or [`jaxfatigue.PopulationMix`][]: also
      evaluate `n` of its operators (sampled once with `key`: the same people at every
      case) at every case, for the columns `at_risk_fraction`, `unable_fraction` and the
      `quantile` of the earliest risk time (e.g. `risk_time_p10_min`). The population's
      parameters replace the case's; the others (and the task) come from the case. It
      multiplies the work by `n`.

    **Returns:** a [`jaxfatigue.SweepResult`][]. Invalid cases (unreachable positions,
    non-positive durations or rates, negative forces, Γ_MVC ≤ 0 on the path, NaN) are
    flagged `valid=False` with a `reason` and hold NaN; they never affect the other cases.

    **Raises:** `ValueError` before any work for an unknown parameter, an empty axis, a
    value of the wrong type, or an unknown `model`/`method`.

    **References:** Sakka et al. 2015, doi:10.1504/IJHFMS.2015.068117; Ma et al. 2009,
    doi:10.1016/j.ergon.2008.04.004
    """
    refuse_traced(
        "sweep",
        "it builds its table of cases in NumPy and runs them in compiled chunks",
        dict(axes or {}), dict(fixed or {}), population, model,
    )  # fmt: skip
    tolerances = tolerance_options(tolerances)
    given_model = model
    model, rates = registry_entry(model, "sweep")
    check_choice("method", method, METHODS)
    rom = resolve_range_of_motion(range_of_motion)
    rom_static = rom_limits(rom)
    exact = get_model(model).exact_periodic
    piecewise = piecewise_applies(get_model(model).preset())
    auto = method == "auto"
    if method == "auto":
        # The piecewise engine needs LD == LR: cases that vary the gains go through diffrax.
        gains = any(k in ("LD", "LR") for k in (*(axes or {}), *(fixed or {})))
        gains = gains or (not isinstance(given_model, str) and not piecewise_applies(given_model))
        method = "periodic" if exact else "piecewise" if piecewise and not gains else "ode"
    if method == "periodic" and not exact:
        raise ValueError(
            f"method='periodic' needs a model linear in Γcem ('ma2009' or 'ma-recovery'), "
            f"got {model!r}; use method='ode'"
        )
    if method == "piecewise" and not piecewise:
        raise ValueError(
            f"method='piecewise' needs a three-compartment model ('3cc' or '3cc-r'), got "
            f"{model!r}; use method='ode'"
        )
    axes, fixed = dict(axes or {}), dict(fixed or {})
    # An object's rates are the defaults of every case.
    fixed = {**{k: v for k, v in rates.items() if k not in axes}, **fixed}
    if population is not None:
        from ._population import check_population_options

        check_population_options(population, n, quantile, axes, fixed)
    n_operators = n  # `n` is the number of cases below
    if part is not None:
        ok = isinstance(part, tuple | list) and len(part) == 2
        ok = ok and all(isinstance(v, int) and not isinstance(v, bool) for v in part)
        if not (ok and 0 <= part[0] < part[1]):
            raise ValueError(f"part must be (i, n) with 0 <= i < n, got {part!r}")
    table, shape = build_cases(
        axes, fixed, grid=grid, model=model, parts=1 if part is None else part[1]
    )
    n_total = len(next(iter(table.values())))
    lo, hi = 0, n_total
    if part is not None:
        i, n_parts = part
        if n_parts > n_total:
            raise ValueError(
                f"part={tuple(part)!r}: {n_parts} slices of {n_total} case(s) would leave "
                "some slices empty; use n <= the number of cases"
            )
        lo, hi = n_total * i // n_parts, n_total * (i + 1) // n_parts
        table = {k: v[lo:hi] for k, v in table.items()}
        shape = None
    n = hi - lo
    num = derived(table)
    if method == "piecewise" and np.any(num["lunch_after"] > 0):
        if not auto:
            raise ValueError(
                "method='piecewise' takes no lunch break (its engine has one rest length): "
                "use method='ode'"
            )
        method = "ode"  # the three-compartment models take a lunch through diffrax
    chunk = check_int("chunk", default_chunk(method, model) if chunk is None else chunk)
    samples_per_phase = check_int("samples_per_phase", samples_per_phase, minimum=2)
    model_keys = tuple(model_parameters(model))
    for k in model_keys:
        num[k] = np.asarray(table[k], dtype=float)
    param_keys = (*TASK_KEYS, *BODY_KEYS, *STRENGTH_KEYS, *model_keys)
    lunch_group = num["lunch_after"]
    if method == "periodic" and np.any(num["lunch_after"] > 0):
        # The periodic engine takes each case's lunch cycle count traced: one compiled group
        # for every lunch (a clock-time lunch parses to a count per case).
        num["lunch_cycles"] = np.asarray(num["lunch_after"], dtype=float)
        param_keys = (*param_keys, "lunch_cycles")
        lunch_group = np.minimum(num["lunch_after"], 1)
    rest_group = num["rest_every"]
    if method == "periodic" and np.any(num["rest_every"] > 0):
        # Likewise the cycles between rests: one group for every schedule with rests (its
        # static `rest_every` then only says that there are rests).
        num["rest_cycles"] = np.asarray(num["rest_every"], dtype=float)
        param_keys = (*param_keys, "rest_cycles")
        rest_group = np.minimum(num["rest_every"], 1)

    groups = group_cases((table["sex"], table["mode"], table["mvc"], rest_group, lunch_group))
    n_phases, max_steps = ode_budget(num, model) if method != "periodic" else (0, 1024)
    matrix = np.stack([np.asarray(num[k], dtype=float) for k in param_keys])  # (K, n)

    statics = {}
    for gkey in groups:
        sex, mode, mvc, every, lunch = gkey
        statics[gkey] = Static(
            model,
            method,
            sex,
            mode,
            mvc,
            int(every),
            n_phases,
            int(samples_per_phase),
            *tolerances.resolved(),
            tolerances.max_steps or max_steps,
            rom_static,
            lunch_after=int(lunch),
        )
    res = run_groups(matrix, param_keys, groups, statics, model_keys, chunk, progress)
    out = {k: res[k] for k in OUTPUTS}
    flags, rmin, rmax = res["flags"], res["r_min"], res["r_max"]
    pop_columns = {}
    if population is not None:
        from ._population import population_columns

        pop_columns = population_columns(
            {k: num[k] for k in (*param_keys, "rest_every", "lunch_after")},
            groups,
            statics,
            model=model,
            population=population,
            n=n_operators,
            key=key,
            quantile=quantile,
            chunk=chunk,
            # The nominal operator's reach, posture or strength do not decide for the others.
            valid=(flags & ~(FLAG_P0 | FLAG_PF | FLAG_PATH | FLAG_ROM | FLAG_MVC)) == 0,
        )
        pop_columns["quantile"] = float(quantile)
    reasons = case_reasons(
        flags, matrix, param_keys, rmin, rmax, model_keys, rom, lunch_starts(num)
    )
    names = tuple(axes)
    values = {k: table[k] for k in names}
    return SweepResult(
        names=names,
        values=values,
        shape=shape,
        valid=flags == 0,
        reason=reasons,
        flags=flags,
        method=method,
        model=model,
        population=pop_columns,
        cases=(lo, hi, n_total),
        **out,
    )


__all__ = ["CHOICES", "NUMERIC", "SweepResult", "sweep"]

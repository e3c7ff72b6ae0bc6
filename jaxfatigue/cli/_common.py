"""What every subcommand shares: errors, TOML files, the paper's defaults as CLI settings,
output checks, interrupts, progress bars and the compilation cache."""

import argparse
import contextlib
import dataclasses
import math
import os
import re
import signal
import sys
import tomllib
from pathlib import Path

# Task-file keys and CLI options share these names (options use dashes).
FIELDS = {
    "p0": "hand start [x, z], m",
    "pf": "hand end [x, z], m",
    "minutes": "work time, min",
    "push_force": "push force, N",
    "pull_force": "pull force, N",
    "t_push": "push phase duration, s",
    "t_pull": "pull phase duration, s",
    "stature": "operator stature, m",
    "mass": "operator body mass, kg",
    "sex": "male or female",
    "tool_mass": "tool mass at the hand, kg",
    "k_shoulder": "shoulder fatigue rate, 1/min",
    "k_elbow": "elbow fatigue rate, 1/min",
    "R_shoulder": "shoulder recovery rate, 1/min (ma-recovery)",
    "R_elbow": "elbow recovery rate, 1/min (ma-recovery)",
    "mode": "phase, phase_signed or torque_direction (same as --assign)",
    "mvc": "variable or constant",
    "model": "ma2009, ma-recovery, 3cc or 3cc-r (k applies to the Ma models)",
    "assign": "muscle-group assignment: phase, phase_signed or torque_direction",
    "rest": "work/rest schedule, e.g. '10min every 50min' or '30s every 6 cycles'",
    "lunch": "one long break, e.g. '30min after 4h' (clock time from the shift's start; "
    "minutes is then the shift's clock time, the lunch included)",
    "frame": "p0/pf relative to: shoulder (default); floor (z up from the floor the operator "
    "stands on, x forward of the shoulder); bench (x forward of the bench's front edge, z up "
    "from its top; needs bench_height and bench_distance)",
    "bench_height": "bench top above the floor, m (frame = bench)",
    "bench_distance": "bench front edge forward of the shoulder, m (frame = bench)",
}
STRINGS = {"sex", "mode", "mvc", "model", "assign", "rest", "lunch", "frame"}
FRAMES = ("shoulder", "floor", "bench")
PAIRS = {"p0", "pf"}


class CliError(Exception):
    """A user error: printed as one line, exit status 2."""


class Parser(argparse.ArgumentParser):
    """argparse whose usage errors are `CliError`s (one line, exit 2)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        # `-1/2` (a bad --part) is a value to check, not an unknown option
        self._negative_number_matcher = re.compile(r"^-\d+(/-?\d+)?$|^-\d*\.\d+$")

    def error(self, message):
        raise CliError(message)


# --- files ---------------------------------------------------------------------------------


def read_toml(path: str, option: str) -> dict:
    """The TOML file given to `option` (e.g. `--task`), or a `CliError` naming both."""
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except OSError as e:
        raise CliError(f"{option}: cannot read {path}: {e.strerror}") from None
    except tomllib.TOMLDecodeError as e:
        raise CliError(f"{option}: {path} is not valid TOML: {e}") from None
    except UnicodeDecodeError:
        raise CliError(f"{option}: {path} is not UTF-8 text (TOML files must be UTF-8)") from None


def read_config_file(path: str, top_level: set, tables: tuple[str, ...]) -> dict:
    """A `--config` TOML file: only the keys in `top_level`, and each of `tables` (if
    present) a table."""
    cfg = read_toml(path, "--config")
    unknown = set(cfg) - top_level
    if unknown:
        raise CliError(
            f"--config: {path}: unknown key(s) {', '.join(sorted(unknown))} "
            f"(known: {', '.join(sorted(top_level))})"
        )
    for table in tables:
        if table in cfg and not isinstance(cfg[table], dict):
            raise CliError(f"--config: {path}: [{table}] must be a table")
    return cfg


def population_from_config(table: dict, sex: str, path: str, defaults=None):
    """A config's `[population]` table as a population (`sex`: used where the table names
    none; `defaults`: fixed values for the parameters it does not name)."""
    import jaxfatigue as jf

    table = dict(table)
    table.setdefault("sex", sex)
    try:
        return jf.population_from_table(table, defaults=defaults)
    except TypeError as e:  # a value of the wrong type in the table
        raise CliError(f"--config: {path}: [population] {e}") from None


def check_output_file(path: str, option: str, *, force: bool) -> Path:
    """`path` can be written (before any work): see `jaxfatigue._io.check_output_file`."""
    from .._io import OutputError
    from .._io import check_output_file as check

    try:
        return check(path, option=option, force=force)
    except OutputError as e:
        raise CliError(str(e)) from None


def check_output_dir(path: str, option: str) -> Path:
    """The directory `path` can be written (before any work)."""
    from .._io import OutputError
    from .._io import check_output_dir as check

    try:
        return check(path, option=option)
    except OutputError as e:
        raise CliError(str(e)) from None


# --- settings of a task --------------------------------------------------------------------


def read_task_file(path: str) -> dict:
    """The fields of a TOML task file, each checked for its type."""
    return check_task_table(read_toml(path, "--task"), f"--task: {path}")


def check_task_table(data: dict, where: str) -> dict:
    """The fields of a task table (a task file, or a config's `[task]`), each checked for
    its type; `where` starts the messages (e.g. `"--task: T.toml"`)."""
    for key, value in data.items():
        if key not in FIELDS:
            raise CliError(f"{where}: unknown field {key!r} (known: {', '.join(FIELDS)})")
        if key in STRINGS:
            if not isinstance(value, str):
                raise CliError(f"{where}: {key} must be a string, got {value!r}")
        elif key in PAIRS:
            if (
                not isinstance(value, list)
                or len(value) != 2
                or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
            ):
                raise CliError(f"{where}: {key} must be [x, z] in m, got {value!r}")
        elif not isinstance(value, int | float) or isinstance(value, bool):
            raise CliError(f"{where}: {key} must be a number, got {value!r}")
    return data


def read_fit(path: str, option: str = "--fit") -> dict:
    """The fatigue rates (1/min) of a `jaxfatigue fit --json` file of one subject, e.g.
    `{"k_shoulder": 1.19, "k_elbow": 0.71}`; a `CliError` for a file of several subjects, a
    population fit, a fit that did not converge or a value that is not a positive number."""
    import json

    try:
        with open(path, encoding="utf-8") as f:
            data = json.load(f)
    except OSError as e:
        raise CliError(f"{option}: cannot read {path}: {e.strerror}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise CliError(f"{option}: {path} is not JSON (the output of fit --json): {e}") from None
    if not isinstance(data, dict):
        raise CliError(f"{option}: {path} is not the output of `jaxfatigue fit --json`")
    if "population" in data:
        raise CliError(
            f"{option}: {path} is a population fit: use `from_fit` in a [population] table"
        )
    if "subjects" in data:
        names = ", ".join(sorted(data["subjects"]))
        raise CliError(
            f"{option}: {path} holds several subjects ({names}): fit one subject, or give "
            "--k-shoulder/--k-elbow"
        )
    if "params" not in data:
        raise CliError(f"{option}: {path} is not the output of `jaxfatigue fit --json`")
    if data.get("converged") is not True:
        raise CliError(f"{option}: the fit in {path} did not converge: its rates are not used")
    rates = {}
    for name, entry in data["params"].items():
        value = entry.get("value") if isinstance(entry, dict) else None
        if name not in FIELDS or not name.startswith(("k_", "R_")):
            raise CliError(f"{option}: {path}: unknown parameter {name!r}")
        if isinstance(value, bool) or not isinstance(value, int | float) or not value > 0:
            raise CliError(f"{option}: {path}: {name} must be a number > 0, got {value!r}")
        rates[name] = float(value)
    return rates


def defaults() -> dict:
    """The library's own defaults (the paper's task and operator), in CLI units. The model's
    rates are not among them: `finish_settings` takes those from the chosen model's preset
    (the one registry, `jaxfatigue models`), so that every command and Python agree."""
    import inspect

    import jax

    import jaxfatigue as jf

    with jax.enable_x64(True):  # the defaults exactly as written (float64)
        task = jf.Task()
    op = {k: p.default for k, p in inspect.signature(jf.winter_operator).parameters.items()}
    assignment = jf.Assignment()
    cfg = {
        k: float(getattr(task, k))
        for k in ("push_force", "pull_force", "t_push", "t_pull", "tool_mass")
    }
    cfg.update(
        p0=task.p0.tolist(),
        pf=task.pf.tolist(),
        minutes=float(task.duration) / 60.0,
        stature=op["stature"],
        mass=op["mass"],
        sex=op["sex"],
        mode=assignment.mode,
        mvc=assignment.mvc,
        model="ma2009",
        assign=None,
        rest="none",
        lunch="none",
        frame="shoulder",
        bench_height=None,
        bench_distance=None,
    )
    return cfg


def finish_settings(cfg: dict) -> dict:
    """Check the settings that the library cannot (CLI units) and resolve `assign`."""
    if not cfg["minutes"] > 0:
        raise ValueError(f"minutes must be > 0 min, got {cfg['minutes']!r}")
    for key, value in cfg.items():
        if key in STRINGS or value is None:
            continue
        values = value if key in PAIRS else [value]
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"{key} must be finite ({FIELDS[key]}), got {value!r}")
    if cfg["frame"] not in FRAMES:
        raise ValueError(f"frame must be one of {', '.join(FRAMES)}, got {cfg['frame']!r}")
    bench = {k: cfg[k] for k in ("bench_height", "bench_distance") if cfg.get(k) is not None}
    if cfg["frame"] != "bench" and bench:
        raise ValueError(f"{', '.join(bench)} need frame = bench, got frame {cfg['frame']!r}")
    if cfg["frame"] == "bench" and len(bench) < 2:
        raise ValueError("frame = bench needs bench_height and bench_distance (m)")
    if cfg["frame"] != "shoulder":  # to the library's frame: the shoulder is the origin
        import jax

        import jaxfatigue as jf

        with jax.enable_x64(True):
            height = float(jf.body.shoulder_height(cfg["stature"]))
        dx, dz = (0.0, -height) if cfg["frame"] == "floor" else (
            bench["bench_distance"], bench["bench_height"] - height
        )  # fmt: skip
        cfg["shoulder_height"] = height
        cfg["p0_given"], cfg["pf_given"] = list(cfg["p0"]), list(cfg["pf"])
        cfg["given_frame"] = cfg["frame"]
        cfg["p0"] = [cfg["p0"][0] + dx, cfg["p0"][1] + dz]
        cfg["pf"] = [cfg["pf"][0] + dx, cfg["pf"][1] + dz]
        cfg["frame"] = "shoulder"
    if cfg["assign"] is not None:
        cfg["mode"] = cfg["assign"]
    cfg["assign"] = cfg["mode"]
    from .._fatigue._models import get_model

    model = get_model(cfg["model"])  # a clear error for an unknown name, before any work
    rates = [k for k in FIELDS if k.startswith(("k_", "R_"))]  # the CLI's Ma-model rates
    own = [k for k in rates if k in model.units] if cfg["model"].startswith("ma") else []
    foreign = [k for k in rates if k in cfg and k not in own]
    if foreign:
        raise ValueError(
            f"{foreign[0]} does not apply to model {cfg['model']} (its parameters: "
            f"{', '.join(own) or 'see jaxfatigue models'})"
        )
    import jax

    with jax.enable_x64(True):  # the preset exactly as written (float64)
        preset = model.preset()
    for k in own:  # what no source set: the model's preset, as `jaxfatigue models` lists
        cfg.setdefault(k, float(getattr(preset, k)))
    breaks = [
        name
        for name in ("rest", "lunch")
        if str(cfg.get(name, "none")).strip().lower() not in ("", "none", "0")
    ]
    if breaks and not type(model.factory()).recovers:
        import warnings

        warnings.warn(
            f"model {cfg['model']} does not recover: a {' or a '.join(breaks)} only pauses its "
            "fatigue (use --model ma-recovery, 3cc or 3cc-r for recovery during breaks)",
            stacklevel=2,
        )
    return cfg


def add_task_options(parser) -> None:
    """`--task FILE` and one option per task field (`--push-force`, `--p0 X Z`, …)."""
    parser.add_argument("--task", metavar="FILE", help="TOML task file with the fields below")
    parser.add_argument(
        "--fit", metavar="FIT.json", help="take k from `jaxfatigue fit --json` (one subject)"
    )
    for key, help_ in FIELDS.items():
        opt = "--" + key.replace("_", "-")
        if key in PAIRS:
            parser.add_argument(opt, nargs=2, type=float, metavar=("X", "Z"), help=help_)
        elif key in STRINGS:
            parser.add_argument(opt, help=help_)
        else:
            parser.add_argument(opt, type=float, help=help_)


def task_settings(args, *, default_model: str | None = None, tables=()) -> dict:
    """Defaults, then the task file (and `tables`, more task tables as `(where, fields)`,
    e.g. a population file's `[task]`), then the options given on the command line; the
    model is `default_model` when none names one.

    The one rule for a parameter given twice (docs/parameters.md): a command-line option
    overrides the task file's value; any other pair of sources (`--fit` and the task file,
    `--fit` and an option) is an error naming both."""
    cfg = defaults()
    file = read_task_file(args.task) if args.task else {}
    for where, table in tables:
        both = sorted(set(file) & set(table))
        if both:
            raise CliError(f"--task {args.task} and {where} both set {both[0]}")
        file = {**file, **table}
    cfg.update(file)
    if default_model is not None and "model" not in file:
        cfg["model"] = default_model
    if getattr(args, "fit", None):
        rates = read_fit(args.fit)
        flags = sorted(k for k in rates if getattr(args, k, None) is not None)
        if flags:
            raise CliError(f"--fit and --{flags[0].replace('_', '-')} both set {flags[0]}")
        in_file = sorted(set(rates) & set(file))
        if in_file:
            raise CliError(
                f"--fit and the task file both set {in_file[0]}: remove it from one of them"
            )
        cfg.update(rates)
    for key in FIELDS:
        value = getattr(args, key)
        if value is not None:
            cfg[key] = list(value) if key in PAIRS else value
    return finish_settings(cfg)


def settings_from_file(path: str | None) -> dict:
    """The library's defaults updated from a TOML task file (`None`: defaults only)."""
    cfg = defaults()
    if path:
        cfg.update(read_task_file(path))
    return finish_settings(cfg)


def cli_task(cfg: dict):
    """The task and operator of the settings (durations in s, the rest schedule parsed)."""
    import jaxfatigue as jf

    cycle = jf.Task(t_push=cfg["t_push"], t_pull=cfg["t_pull"])
    task = jf.Task(
        p0=cfg["p0"],
        pf=cfg["pf"],
        push_force=cfg["push_force"],
        pull_force=cfg["pull_force"],
        t_push=cfg["t_push"],
        t_pull=cfg["t_pull"],
        duration=60.0 * cfg["minutes"],
        tool_mass=cfg["tool_mass"],
        **jf.rest_schedule(cfg["rest"], cycle),
    )
    lunch = jf.lunch_break(cfg.get("lunch", "none"), task)
    if lunch["lunch_after"]:
        task = dataclasses.replace(task, **lunch)
    return task, jf.winter_operator(cfg["stature"], cfg["mass"], sex=cfg["sex"])


def cli_assignment(cfg: dict):
    """The [`jaxfatigue.Assignment`][] of the settings' `mode` and `mvc`."""
    import jaxfatigue as jf

    return jf.Assignment(cfg["mode"], cfg["mvc"])


def cli_model(cfg: dict):
    """The fatigue model named by `cfg["model"]`, with `k` from the settings for Ma's models."""
    import jaxfatigue as jf

    info = jf.fatigue.get_model(cfg["model"])
    rates = {k: cfg[k] for k in info.units if k in cfg and k.startswith(("k_", "R_"))}
    if cfg["model"].startswith("ma"):
        return info.preset(**rates)
    return info.preset()


# --- progress and interrupts ---------------------------------------------------------------


def _on_sigint(signum, frame):
    """First Ctrl-C: remember it and raise `KeyboardInterrupt` (clean-up runs, temporary files
    go); should that be swallowed (Python ignores exceptions raised in some callbacks), no
    output is committed after it and the next progress update raises again. A second Ctrl-C
    exits at once."""
    from .._io import raise_if_interrupted, request_interrupt

    try:
        raise_if_interrupted()
    except KeyboardInterrupt:
        os._exit(130)
    request_interrupt()
    raise KeyboardInterrupt


def install_interrupt_handler() -> None:
    from .._io import clear_interrupt

    clear_interrupt()
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        signal.signal(signal.SIGINT, _on_sigint)


def raise_if_interrupted() -> None:
    """Raise `KeyboardInterrupt` if Ctrl-C was pressed (called between chunks of work)."""
    from .._io import raise_if_interrupted as check

    check()


@contextlib.contextmanager
def progress_bar(label: str, unit: str):
    """A progress callback `(done, total)` drawing a tqdm bar on stderr while the block runs
    (drawn from the first report, so that an error raised before the work starts prints
    only its message; closed, with its last state left on screen, when the block ends); it
    also stops the work promptly after a Ctrl-C."""
    from tqdm.auto import tqdm

    bars = []

    def update(done: int, total: int) -> None:
        raise_if_interrupted()
        if not bars:
            bars.append(tqdm(total=total, desc=label, unit=unit, file=sys.stderr))
        bar = bars[0]
        if bar.total != total:
            bar.total = total
        bar.update(done - bar.n)

    try:
        yield update
    finally:
        for bar in bars:
            bar.close()


# --- kept programs --------------------------------------------------------------------


def cached_program(name: str, fn, args, n_out: int, static: str = ""):
    """`fn(*args)`, where `fn` returns a tuple of `n_out` arrays; with the cache on, through a
    traced and serialized program kept in the cache directory (`jaxfatigue._programs`), so
    that a second process skips tracing."""
    import jax

    from .. import _programs

    out = jax.tree_util.tree_structure((0,) * n_out)
    return _programs.call(name, fn, tuple(args), out, static)


def require_finite(name: str, *arrays) -> None:
    """A `ValueError` if a result holds NaN (a check inside compiled code fired; see
    `jaxfatigue_launcher`), never a NaN printed as a number."""
    import numpy as np

    if any(np.isnan(np.asarray(a, dtype=float)).any() for a in arrays):
        raise ValueError(
            f"{name}: an internal check failed (the result holds NaN); run again with "
            "--no-cache to see which"
        )


# --- errors --------------------------------------------------------------------------------


def one_line(e: BaseException) -> str:
    """The message of an error in one line."""
    text = str(e).strip()
    if not text:
        return type(e).__name__
    return text.splitlines()[0].strip()

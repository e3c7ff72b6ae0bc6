"""Command-line interface: a thin layer over the public API.

`jaxfatigue simulate [options]` runs one task (default: the paper's 20 cm task) and prints a
summary table, or with `--json` a JSON object; `--plot DIR` writes the figures.
"""

import argparse
import json
import math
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
    "mode": "phase, phase_signed or torque_direction (same as --assign)",
    "mvc": "variable or constant",
    "model": "ma2009, ma-recovery, 3cc or 3cc-r (k applies to the Ma models)",
    "assign": "muscle-group assignment: phase, phase_signed or torque_direction",
    "rest": "work/rest schedule, e.g. '10min every 50min' or '30s every 6 cycles'",
}
STRINGS = {"sex", "mode", "mvc", "model", "assign", "rest"}
PAIRS = {"p0", "pf"}


class CliError(Exception):
    """A user error: printed as one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise CliError(message)


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="jaxfatigue", description="Muscle fatigue in repetitive push/pull work.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    s = sub.add_parser("simulate", help="simulate a task (default: the paper's 20 cm task)")
    s.add_argument("--task", metavar="FILE", help="TOML task file with the fields below")
    for key, help_ in FIELDS.items():
        opt = "--" + key.replace("_", "-")
        if key in PAIRS:
            s.add_argument(opt, nargs=2, type=float, metavar=("X", "Z"), help=help_)
        elif key in STRINGS:
            s.add_argument(opt, help=help_)
        else:
            s.add_argument(opt, type=float, help=help_)
    s.add_argument("--json", action="store_true", help="print only a JSON summary")
    s.add_argument("--plot", metavar="DIR", help="write the figures as PNG into DIR")
    from ._cli_fit import add_fit_parser
    from ._cli_models import add_model_parsers
    from ._cli_sweep import add_sweep_parser

    add_fit_parser(sub)
    add_model_parsers(sub)
    add_sweep_parser(sub)
    return p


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


def _read_task_file(path: str) -> dict:
    data = read_toml(path, "--task")
    for key, value in data.items():
        if key not in FIELDS:
            raise CliError(f"--task: {path}: unknown field {key!r} (known: {', '.join(FIELDS)})")
        if key in STRINGS:
            if not isinstance(value, str):
                raise CliError(f"--task: {path}: {key} must be a string, got {value!r}")
        elif key in PAIRS:
            if (
                not isinstance(value, list)
                or len(value) != 2
                or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
            ):
                raise CliError(f"--task: {path}: {key} must be [x, z] in m, got {value!r}")
        elif not isinstance(value, int | float) or isinstance(value, bool):
            raise CliError(f"--task: {path}: {key} must be a number, got {value!r}")
    return data


def _defaults() -> dict:
    """The library's own defaults (the paper's task, operator and rates), in CLI units."""
    import inspect

    import jax

    import jaxfatigue as jf

    with jax.enable_x64(True):  # the defaults exactly as written (float64)
        task, model = jf.Task(), jf.Ma2009()
    op = {k: p.default for k, p in inspect.signature(jf.winter_operator).parameters.items()}
    sim = {k: p.default for k, p in inspect.signature(jf.simulate).parameters.items()}
    cfg = {
        k: float(getattr(task, k))
        for k in ("push_force", "pull_force", "t_push", "t_pull", "tool_mass")
    }
    cfg.update(
        p0=task.p0.tolist(),
        pf=task.pf.tolist(),
        minutes=float(task.duration) / 60.0,
        k_shoulder=float(model.k_shoulder),
        k_elbow=float(model.k_elbow),
        stature=op["stature"],
        mass=op["mass"],
        sex=op["sex"],
        mode=sim["mode"],
        mvc=sim["mvc"],
        model="ma2009",
        assign=None,
        rest="none",
    )
    return cfg


def _settings(args) -> dict:
    cfg = _defaults()
    if args.task:
        cfg.update(_read_task_file(args.task))
    for key in FIELDS:
        value = getattr(args, key)
        if value is not None:
            cfg[key] = list(value) if key in PAIRS else value
    return _finish(cfg)


def _finish(cfg: dict) -> dict:
    if not cfg["minutes"] > 0:
        raise ValueError(f"minutes must be > 0 min, got {cfg['minutes']!r}")
    for key, value in cfg.items():
        if key in PAIRS:
            bad = [v for v in value if not math.isfinite(v)]
        elif key in STRINGS or value is None:
            continue
        else:
            bad = [value] if not math.isfinite(value) else []
        if bad:
            raise ValueError(f"{key} must be finite ({FIELDS[key]}), got {value!r}")
    if cfg["assign"] is not None:
        cfg["mode"] = cfg["assign"]
    cfg["assign"] = cfg["mode"]
    from ._models import get_model

    get_model(cfg["model"])  # a clear error for an unknown name, before any work
    return cfg


def _settings_from_file(path: str | None) -> dict:
    """The library's defaults updated from a TOML task file (`None`: defaults only)."""
    cfg = _defaults()
    if path:
        cfg.update(_read_task_file(path))
    return _finish(cfg)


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
    return task, jf.winter_operator(cfg["stature"], cfg["mass"], sex=cfg["sex"])


def _run_simulation(cfg: dict):
    import jaxfatigue as jf

    task, operator = cli_task(cfg)
    sim = jf.simulate(task, operator, cli_model(cfg), mode=cfg["mode"], mvc=cfg["mvc"])
    return task, operator, sim


def cli_model(cfg: dict):
    """The fatigue model named by `cfg["model"]`, with `k` from the settings for Ma's models."""
    import jaxfatigue as jf

    info = jf.get_model(cfg["model"])
    if cfg["model"].startswith("ma"):
        return info.preset(k_shoulder=cfg["k_shoulder"], k_elbow=cfg["k_elbow"])
    return info.preset()


def summary_dict(sim) -> dict:
    """The `--json` object: N·m, minutes, m; `risk_time_min` null when not reached."""
    from jaxfatigue import GROUPS, JOINTS

    s = sim.summary
    joints = {}
    for j, joint in enumerate(JOINTS):
        joints[joint] = {}
        for g, group in enumerate(GROUPS):
            risk = float(s.risk_time[j, g])
            joints[joint][group] = {
                "mvc_initial": float(s.mvc_initial[j, g]),
                "cem_final": float(s.cem_final[j, g]),
                "torque_peak": float(s.torque_peak[j, g]),
                "risk_time_min": risk / 60.0 if math.isfinite(risk) else None,
            }
    return {"joints": joints, "elbow_displacement": [float(v) for v in s.elbow_displacement]}


def _table(cfg: dict, out: dict) -> str:
    lines = [
        f"jaxfatigue: push/pull task P0={cfg['p0']} m -> Pf={cfg['pf']} m, "
        f"{cfg['push_force']:g} N push / {cfg['pull_force']:g} N pull, "
        f"{cfg['t_push']:g} s + {cfg['t_pull']:g} s, {cfg['minutes']:g} min",
        f"operator: {cfg['sex']}, {cfg['stature']:g} m, {cfg['mass']:g} kg, tool "
        f"{cfg['tool_mass']:g} kg; model {cfg['model']}"
        + (
            f" k_shoulder={cfg['k_shoulder']:g}, k_elbow={cfg['k_elbow']:g} 1/min"
            if cfg["model"].startswith("ma")
            else ""
        )
        + f"; assign={cfg['mode']}, mvc={cfg['mvc']}, rest={cfg['rest']}",
        "",
        f"{'joint':<9}{'group':<6}{'Γcem(0) N·m':>13}{'Γcem end N·m':>14}{'peak load N·m':>15}"
        f"{'risk time':>12}",
    ]
    for joint, groups in out["joints"].items():
        for group, v in groups.items():
            risk = v["risk_time_min"]
            risk_s = f"{risk:.1f} min" if risk is not None else "not reached"
            lines.append(
                f"{joint:<9}{group:<6}{v['mvc_initial']:>13.2f}{v['cem_final']:>14.2f}"
                f"{v['torque_peak']:>15.2f}{risk_s:>12}"
            )
    dx, dz = out["elbow_displacement"]
    lines += [
        "",
        f"elbow displacement P0 -> Pf: {100 * dx:+.1f} cm forward, {100 * dz:+.1f} cm up",
    ]
    return "\n".join(lines)


def _one_line(e: Exception) -> str:
    """The message of an error in one line; for an error raised inside a compiled function
    (Equinox prints its stacks first), the message itself."""
    text = str(e).strip()
    if not text:
        return type(e).__name__
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    for ln in lines:
        if ln.startswith("equinox.EquinoxRuntimeError:"):
            return ln.split(":", 1)[1].strip()
    if lines[0].startswith("Above is the stack"):
        body = [ln for ln in lines if not ln.startswith(("File ", "Above", "^", "-"))]
        return body[-1] if body else lines[0]
    return lines[0]


def main(argv: list[str] | None = None) -> int:
    """Entry point of the `jaxfatigue` console script."""
    try:
        args = _parser().parse_args(argv)
        if args.command == "fit":
            from ._cli_fit import run_fit

            return run_fit(args)
        if args.command == "sweep":
            from ._cli_sweep import run_sweep

            return run_sweep(args)
        if args.command in ("models", "endurance"):
            from ._cli_models import run_models_command

            return run_models_command(args)
        cfg = _settings(args)
        import jax

        with jax.enable_x64(True):  # scoped: the CLI leaves the global JAX config alone
            task, operator, sim = _run_simulation(cfg)
            out = summary_dict(sim)
            print(json.dumps(out) if args.json else _table(cfg, out))
            if args.plot:
                from jaxfatigue import plot_simulation

                paths = plot_simulation(sim, Path(args.plot), task=task, operator=operator)
                if not args.json:
                    print(f"wrote {len(paths)} figures to {args.plot}")
        return 0
    except (CliError, ValueError, TypeError, RuntimeError, OSError) as e:
        msg = _one_line(e)
        print(f"jaxfatigue: error: {msg}", file=sys.stderr)
        return 2

"""`jaxfatigue schedule [--task T.toml] [--pattern "R every P"] [--margin M]`: the least rest
that keeps the shift below the fatigue risk (`jf.design_rest`), as a table or JSON."""

import json
import re
from pathlib import Path

from ._common import (
    FIELDS,
    PAIRS,
    CliError,
    add_task_options,
    check_output_dir,
    cli_assignment,
    cli_model,
    cli_task,
    task_settings,
)

_UNITS = {"s": 1.0, "sec": 1.0, "min": 60.0, "m": 60.0, "h": 3600.0}
_TIME = r"(\d+(?:\.\d+)?)\s*(s|sec|min|m|h)"


def add_schedule_parser(sub) -> None:
    s = sub.add_parser(
        "schedule",
        help="the least rest that keeps the shift safe (default model ma-recovery)",
        description="Find the least rest that keeps every working muscle group from reaching "
        "its risk before the end of the shift (jf.design_rest), over rests of R after every "
        "P of work. The model must recover (default ma-recovery; 3cc and 3cc-r too); ma2009 "
        "cannot.",
    )
    add_task_options(s)
    s.add_argument(
        "--pattern",
        default="? every ?",
        help="'R every P' with R a rest time (30s, 2min) or '?', P a work time (50min) or a "
        "number of cycles (6 cycles) or '?'; '?' is searched (default '? every ?')",
    )
    s.add_argument(
        "--margin", type=float, default=0.0, help="safety margin: capacity >= (1 + M) x load"
    )
    s.add_argument(
        "--resolution", type=float, default=1.0, help="round the rest up to this step, s"
    )
    s.add_argument(
        "--no-verify", action="store_true", help="skip the replay with the ODE engine (faster)"
    )
    s.add_argument("--json", action="store_true", help="print only a JSON object")
    s.add_argument("--plot", metavar="DIR", help="write schedule.png into DIR")


def parse_pattern(text: str) -> dict:
    """`design_rest` keywords from `"R every P"` (`?` for the searched part)."""
    m = re.fullmatch(
        r"\s*(\?|" + _TIME + r")\s+every\s+(\?|" + _TIME + r"|(\d+)\s*cycles?)\s*",
        text.strip().lower(),
    )
    if not m:
        raise CliError(
            f"--pattern must look like '? every 6 cycles', '30s every ?', '? every 50min' or "
            f"'? every ?', got {text!r}"
        )
    out = {}
    if m.group(1) != "?":
        out["rest_s"] = float(m.group(2)) * _UNITS[m.group(3)]
    if m.group(7) is not None:
        out["every_cycles"] = int(m.group(7))
    elif m.group(4) != "?":
        out["every_s"] = float(m.group(5)) * _UNITS[m.group(6)]
    if "rest_s" in out and ("every_cycles" in out or "every_s" in out):
        raise CliError(f"--pattern: leave the rest or the period to search ('?'), got {text!r}")
    return out


def replay_command(args, cfg: dict, rest: str) -> str:
    """The `jaxfatigue simulate` command that replays a schedule: the same task sources
    (`--task`, `--fit`, every task option given), the model the schedule was designed for
    and the rest it found."""
    import shlex

    words = ["jaxfatigue", "simulate"]
    for option in ("task", "fit"):
        if getattr(args, option, None):
            words += [f"--{option}", getattr(args, option)]
    for key in FIELDS:
        value = getattr(args, key, None)
        if value is None or key in ("model", "rest"):
            continue
        flag = "--" + key.replace("_", "-")
        words += [flag, *(repr(float(v)) for v in value)] if key in PAIRS else [flag, str(value)]
    words += ["--model", cfg["model"], "--rest", rest]
    return shlex.join(words)


def _table(cfg: dict, d: dict, replay: str) -> str:
    head = (
        f"jaxfatigue schedule: {cfg['minutes']:g} min shift, model {cfg['model']}, "
        f"margin {d['margin']:g}"
    )
    if d["rest_s"] == 0:
        return head + "\n" + d["note"]
    lines = [
        head,
        f"rest {d['rest_s']:g} s after every {d['every_cycles']} cycles "
        f"({d['every_s'] / 60:.4g} min of work)",
        f"  = {d['rest_min_per_hour']:.3g} min of rest per hour of shift, "
        f"{d['rest_s_per_cycle']:.3g} s per cycle, {d['total_rest_s'] / 60:.3g} min in all",
        f"least safe rest before rounding: {d['rest_bound_s']:.4g} s; "
        f"limiting group: {d['limiting']}; least margin {100 * d['margin_min']:.3g} %",
    ]
    if d["verified"] is not None:
        lines.append(f"verified by simulation: {'yes' if d['verified'] else 'NO'}")
    if d["less_rest_at_risk"] is not None:
        what = (
            f"{d['less_rest_s']:.3g} s of rest"
            if d["less_rest_s"] is not None
            else "one cycle more"
        )
        lines.append(
            f"with {what} the risk is reached: {'yes' if d['less_rest_at_risk'] else 'no'}"
        )
    lines.append(f"replay: {replay}")
    return "\n".join(lines)


def run_schedule(args) -> int:
    cfg = task_settings(args, default_model="ma-recovery")
    if cfg["rest"] != "none":
        raise CliError("schedule searches the rest: leave the task's rest unset")
    pattern = parse_pattern(args.pattern)
    if args.plot:
        check_output_dir(args.plot, "--plot")
    import jax

    import jaxfatigue as jf

    with jax.enable_x64(True):  # scoped: the CLI leaves the global JAX config alone
        task, operator = cli_task(cfg)
        model = cli_model(cfg)
        design = jf.design_rest(
            task, operator, model, assignment=cli_assignment(cfg), margin=args.margin,
            resolution=args.resolution, verify=not args.no_verify, **pattern,
        )  # fmt: skip
        d = design.to_dict()
        if d["verified"] is False:
            raise CliError(
                "the schedule found on the fast path did not verify in the ODE engine: "
                f"{json.dumps(d)}"
            )
        print(json.dumps(d) if args.json else _table(cfg, d, replay_command(args, cfg, d["rest"])))
        if args.plot:
            from jaxfatigue.plotting import plot_schedule

            sim = jf.simulate(design.task, operator, model, assignment=cli_assignment(cfg))
            paths = plot_schedule(sim, Path(args.plot), design)
            if not args.json:
                print(f"wrote {len(paths)} figure to {args.plot}")
    return 0

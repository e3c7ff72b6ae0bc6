"""`jaxfatigue simulate [options]`: one task (default: the paper's 20 cm task), printed as a
table or, with `--json`, a JSON object; `--plot DIR` writes the figures."""

import json
import math
from pathlib import Path

from ._common import (
    CliError,
    add_task_options,
    cached_program,
    check_output_dir,
    cli_assignment,
    cli_model,
    cli_task,
    require_finite,
    task_settings,
)


def add_simulate_parser(sub) -> None:
    s = sub.add_parser("simulate", help="simulate a task (default: the paper's 20 cm task)")
    add_task_options(s)
    s.add_argument("--json", action="store_true", help="print only a JSON summary")
    s.add_argument(
        "--plot", metavar="DIR", help="write the figures as PNG into DIR (replacing them)"
    )
    s.add_argument(
        "--rtol",
        type=float,
        help="the ODE's relative tolerance (default 1e-10; the series of --plot)",
    )
    s.add_argument("--atol", type=float, help="the ODE's absolute tolerance, N·m")


def settings(args) -> dict:
    """Defaults, then the task file, then the options given on the command line."""
    return task_settings(args)


def summary_dict(
    mvc_initial, cem_final, torque_peak, risk_time, elbow_displacement, least_margin
) -> dict:
    """The `--json` object: N·m, minutes, m; `risk_time_min` null when not reached; the
    margins (dimensionless) null for a group that carries no load."""
    import numpy as np

    from jaxfatigue import GROUPS, JOINTS
    from jaxfatigue._task._groups import end_margin, limiting_group

    margins = end_margin(cem_final, torque_peak)
    least = np.where(np.isfinite(least_margin), least_margin, np.nan)
    joints = {}
    for j, joint in enumerate(JOINTS):
        joints[joint] = {}
        for g, group in enumerate(GROUPS):
            risk, margin, low = float(risk_time[j, g]), float(margins[j, g]), float(least[j, g])
            joints[joint][group] = {
                "mvc_initial": float(mvc_initial[j, g]),
                "cem_final": float(cem_final[j, g]),
                "torque_peak": float(torque_peak[j, g]),
                "risk_time_min": risk / 60.0 if math.isfinite(risk) else None,
                "end_margin": margin if math.isfinite(margin) else None,
                "least_margin": low if math.isfinite(low) else None,
            }
    limiting = limiting_group(risk_time, least)
    return {
        "joints": joints,
        "limiting_group": limiting,
        "elbow_displacement": [float(v) for v in elbow_displacement],
    }


def _xz(p) -> str:
    return f"[{p[0]:.4g}, {p[1]:.4g}]"


def _table(cfg: dict, out: dict) -> str:
    lines = [
        f"jaxfatigue: push/pull task P0={_xz(cfg['p0'])} m -> Pf={_xz(cfg['pf'])} m, "
        f"{cfg['push_force']:g} N push / {cfg['pull_force']:g} N pull, "
        f"{cfg['t_push']:g} s + {cfg['t_pull']:g} s, {cfg['minutes']:g} min",
        f"operator: {cfg['sex']}, {cfg['stature']:g} m, {cfg['mass']:g} kg, tool "
        f"{cfg['tool_mass']:g} kg; model {cfg['model']}"
        + (
            f" k_shoulder={cfg['k_shoulder']:g}, k_elbow={cfg['k_elbow']:g} 1/min"
            if cfg["model"].startswith("ma")
            else ""
        )
        + f"; assign={cfg['mode']}, mvc={cfg['mvc']}, rest={cfg['rest']}"
        + (f", lunch={cfg['lunch']}" if cfg.get("lunch", "none") != "none" else ""),
        "",
        f"{'joint':<9}{'group':<6}{'Γcem(0) N·m':>13}{'Γcem end N·m':>14}{'peak load N·m':>15}"
        f"{'least margin':>14}{'risk time':>13}",
    ]
    for joint, groups in out["joints"].items():
        for group, v in groups.items():
            risk = v["risk_time_min"]
            risk_s = f"{risk:.1f} min" if risk is not None else "not reached"
            m = v["least_margin"]
            margin_s = f"{100 * m:.0f} %" if m is not None else "-"
            lines.append(
                f"{joint:<9}{group:<6}{v['mvc_initial']:>13.2f}{v['cem_final']:>14.2f}"
                f"{v['torque_peak']:>15.2f}{margin_s:>14}{risk_s:>13}"
            )
    if "shoulder_height" in cfg:
        lines.insert(
            2,
            f"positions from the {cfg['given_frame']}: P0={_xz(cfg['p0_given'])} m, "
            f"Pf={_xz(cfg['pf_given'])} m; "
            f"shoulder height {cfg['shoulder_height']:.3f} m (0.818 x stature, Winter)",
        )
    dx, dz = out["elbow_displacement"]
    lines += [
        "",
        f"limiting group: {out['limiting_group']} (the first at risk, else the least "
        "margin = min over the work of Γcem / Γ_joint − 1)",
        f"elbow displacement P0 -> Pf: {100 * dx:+.1f} cm forward, {100 * dz:+.1f} cm up",
    ]
    return "\n".join(lines)


def _summary_arrays(cfg: dict, options: dict):
    """The summary's arrays as a function of (task, operator, model): what `cached_program`
    traces once and keeps. From the exact periodic path (`jf.periodic_summary`:
    its cost does not grow with the shift) for the models linear in Γcem; for the others from
    `jf.simulate`."""
    import jaxfatigue as jf

    if jf.fatigue.get_model(cfg["model"]).exact_periodic:

        def periodic(task, operator, model):
            s = jf.periodic_summary(
                task, operator, model, jf.ChaffinStrength(operator.sex),
                assignment=cli_assignment(cfg), range_of_motion=False,
            )  # fmt: skip
            arrays = (s.mvc_initial, s.cem_final, s.torque_peak, s.risk_time)
            return (*arrays, s.elbow_displacement, s.least_margin)

        return periodic

    def summary(task, operator, model):
        s = jf.simulate(
            task,
            operator,
            model,
            assignment=cli_assignment(cfg),
            range_of_motion=False,
            in_graph_checks=False,
            **options,
        ).summary  # fmt: skip  (checked by jf.check_inputs before)
        arrays = (s.mvc_initial, s.cem_final, s.torque_peak, s.risk_time)
        return (*arrays, s.elbow_displacement, s.least_margin)

    return summary


def run_simulate(args) -> int:
    cfg = settings(args)
    if args.plot:
        check_output_dir(args.plot, "--plot")
    import jax
    import numpy as np

    import jaxfatigue as jf

    with jax.enable_x64(True):  # scoped: the CLI leaves the global JAX config alone
        task, operator = cli_task(cfg)
        model = cli_model(cfg)
        for name, value in (("rtol", args.rtol), ("atol", args.atol)):
            if value is not None and not (math.isfinite(value) and 0 < value < 1):
                raise CliError(f"--{name} must be a number in (0, 1), got {value!r}")
        tolerances = jf.Tolerances(rtol=args.rtol, atol=args.atol)
        options = jf.check_inputs(
            task, operator, model, assignment=cli_assignment(cfg), tolerances=tolerances
        )
        if args.plot:
            sim = jf.simulate(
                task, operator, model, assignment=cli_assignment(cfg), tolerances=tolerances
            )
            s = sim.summary
            arrays = (s.mvc_initial, s.cem_final, s.torque_peak, s.risk_time)
            arrays += (s.elbow_displacement, s.least_margin)
        else:  # the summary alone, through a program kept between runs
            static = f"{cfg['mode']}|{cfg['mvc']}|{sorted(options.items())}"
            summary = _summary_arrays(cfg, options)
            arrays = cached_program("simulate", summary, (task, operator, model), 6, static)
        arrays = [np.asarray(a) for a in arrays]  # one transfer, not one per element
        require_finite("simulate", *arrays)
        out = summary_dict(*arrays)
        print(json.dumps(out) if args.json else _table(cfg, out))
        if args.plot:
            from jaxfatigue.plotting import plot_simulation

            paths = plot_simulation(sim, Path(args.plot), task=task, operator=operator)
            if not args.json:
                print(f"wrote {len(paths)} figures to {args.plot}")
    return 0

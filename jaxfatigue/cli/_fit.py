"""`jaxfatigue fit DATA.csv`: identify fatigue rates from a data file (thin layer over `fit`)."""

import json
import math
import sys
from pathlib import Path

from ._common import (
    check_output_dir,
    cli_task,
    progress_bar,
    require_finite,
    settings_from_file,
)

FITTABLE = ("k_shoulder", "k_elbow")


def add_fit_parser(sub) -> None:
    f = sub.add_parser("fit", help="fit fatigue rates to endurance or capacity data (CSV)")
    f.add_argument("data", metavar="DATA.csv", help="endurance or capacity data file")
    f.add_argument(
        "--task",
        metavar="FILE",
        help="TOML task file (as for simulate): the task of capacity data, and the starting k",
    )
    f.add_argument(
        "--params",
        default=None,
        metavar="NAMES",
        help="comma-separated parameters to fit (default: k of the joints present)",
    )
    f.add_argument("--loss", default="least_squares", help="least_squares or huber")
    f.add_argument("--optimizer", default="lbfgs", help="lbfgs or adam")
    f.add_argument("--json", action="store_true", help="print only a JSON result")
    f.add_argument(
        "--plot", metavar="DIR", help="write data-vs-fit figures as PNG into DIR (replacing them)"
    )


def _subject_dict(res, i) -> dict:
    def num(x):
        x = float(x)
        return x if math.isfinite(x) else None

    return {
        "params": {n: {"value": num(v), "stderr": num(e)} for n, (v, e) in res.params(i).items()},
        "rmse": num(res.rmse[i]),
        "r2": num(res.r2[i]),
        "converged": bool(res.converged[i]),
    }


def result_dict(res) -> dict:
    """The `--json` object: one subject flat, several under `"subjects"` (rates in 1/min)."""
    if len(res.subjects) == 1:
        return _subject_dict(res, 0)
    return {"subjects": {s: _subject_dict(res, i) for i, s in enumerate(res.subjects)}}


def _table(path, data, res, kind) -> str:
    scale = "log endurance time" if kind == "endurance" else "Γcem, N·m"
    lines = [
        f"jaxfatigue fit: {path} ({kind} data, {len(res.subjects)} subject(s), {len(data)} "
        f"points), Ma2009",
        "",
        f"{'subject':<22}{'parameter':<12}{'value 1/min':>13}{'± SE':>11}{'RMSE':>10}"
        f"{'R²':>8}  converged",
    ]
    for i, s in enumerate(res.subjects):
        for p, (n, (v, e)) in enumerate(res.params(i).items()):
            tail = (
                f"{float(res.rmse[i]):>10.4g}{float(res.r2[i]):>8.4f}  "
                f"{'yes' if bool(res.converged[i]) else 'NO'} ({int(res.num_steps[i])} steps)"
                if p == 0
                else ""
            )
            lines.append(f"{s if p == 0 else '':<22}{n:<12}{v:>13.4g}{e:>11.3g}{tail}")
    lines += [
        "",
        f"RMSE on the scale of the residuals ({scale}); SE from the Laplace "
        "approximation (inverse Hessian)",
    ]
    return "\n".join(lines)


def run_fit(args) -> int:
    cfg = settings_from_file(args.task)
    if args.plot:
        check_output_dir(args.plot, "--plot")
    import equinox as eqx
    import jax
    import numpy as np

    with jax.enable_x64(True):
        import jaxfatigue as jf

        data = jf.load_data(args.data)
        params = None
        if args.params is not None:
            params = [p.strip() for p in args.params.split(",") if p.strip()]
            unknown = [p for p in params if p not in FITTABLE]
            if unknown or not params:
                raise ValueError(
                    f"--params: unknown parameter(s) {', '.join(unknown) or '(none given)'} "
                    f"(known: {', '.join(FITTABLE)})"
                )
        kind = "endurance" if isinstance(data, jf.EnduranceData) else "capacity"
        task, operator = cli_task(cfg)
        model = jf.Ma2009(cfg["k_shoulder"], cfg["k_elbow"])
        res = jf.fit(
            model,
            data,
            params=params,
            loss=args.loss,
            optimizer=args.optimizer,
            task=task,
            operator=operator,
            mode=cfg["mode"],
            mvc=cfg["mvc"],
            progress=progress_bar("fitting", "steps"),
        )
        # One transfer of the results, not one JAX op per printed number.
        res = jax.tree_util.tree_map(lambda x: np.asarray(x) if eqx.is_array(x) else x, res)
        require_finite("fit", res.value)
        n = int(res.num_steps.max())
        print(f"\rfitting done after {n} step(s)".ljust(60), file=sys.stderr)
        print(json.dumps(result_dict(res)) if args.json else _table(args.data, data, res, kind))
        if args.plot:
            predicted = None
            if kind == "capacity":
                ts = jax.numpy.linspace(0.0, float(task.duration), 201)
                predicted = [
                    (
                        ts,
                        jf.capacity_at(
                            task,
                            operator,
                            res.subject_model(i),
                            ts,
                            mode=cfg["mode"],
                            mvc=cfg["mvc"],
                        ),
                    )
                    for i in range(min(len(res.subjects), 8))
                ]
            from jaxfatigue.plotting import plot_fit

            paths = plot_fit(data, res, Path(args.plot), predicted=predicted)
            if not args.json:
                print(f"wrote {len(paths)} figures to {args.plot}")
    return 0

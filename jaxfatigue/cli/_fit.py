"""`jaxfatigue fit DATA.csv`: identify fatigue rates from a data file (thin layer over `fit`)."""

import json
import math
import sys
from pathlib import Path

from ._common import (
    CliError,
    check_output_dir,
    check_output_file,
    cli_assignment,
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
    h = f.add_argument_group("hierarchical (population) fit, NumPyro NUTS")
    h.add_argument(
        "--population",
        action="store_true",
        help="fit every subject's k as drawn from a lognormal population (needs >= 2 subjects)",
    )
    h.add_argument("--samples", type=int, default=1000, metavar="N", help="draws per chain")
    h.add_argument("--warmup", type=int, default=1000, metavar="N", help="warm-up per chain")
    h.add_argument("--chains", type=int, default=4, metavar="C", help="chains (vectorised)")
    h.add_argument("--seed", type=int, default=0, metavar="S", help="the sampler's seed")
    h.add_argument("--out", metavar="FILE.nc", help="write the posterior draws as NetCDF (atomic)")
    h.add_argument("--force", action="store_true", help="replace an existing --out file")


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


def _population_table(path, data, res) -> str:
    pop = res.population()
    mean, sd = res.subject_mean(), res.subject_sd()
    lines = [
        f"jaxfatigue fit --population: {path} ({len(res.subjects)} subjects, {len(data)} "
        f"points), Ma2009, {res.num_chains} chains x {res.num_samples} draws",
        "",
        f"{'parameter':<12}{'median 1/min':>14}{'95 % CI':>22}{'gsd':>8}{'95 % CI':>18}",
    ]
    for n, p in pop.items():
        lo, hi = p["median_ci95"]
        glo, ghi = p["gsd_ci95"]
        lines.append(
            f"{n:<12}{p['median']:>14.4g}{f'[{lo:.4g}, {hi:.4g}]':>22}{p['gsd']:>8.3g}"
            f"{f'[{glo:.3g}, {ghi:.3g}]':>18}"
        )
    lines += ["", f"{'subject':<22}" + "".join(f"{n + ' mean ± sd':>26}" for n in res.names)]
    for i, s in enumerate(res.subjects):
        cells = "".join(
            f"{f'{mean[i, k]:.4g} ± {sd[i, k]:.2g}':>26}" for k in range(len(res.names))
        )
        lines.append(f"{s:<22}{cells}")
    lines += [
        "",
        f"diagnostics: R-hat max {res.r_hat_max:.4f}, bulk ESS min {res.ess_bulk_min:.0f}, "
        f"{res.divergences} divergence(s); median = exp(mu), gsd = exp(sigma) of the "
        "population's lognormal",
    ]
    return "\n".join(lines)


def _check_population_args(args) -> None:
    for name in ("samples", "warmup", "chains"):
        v = getattr(args, name)
        least = 4 if name == "samples" else 1
        if v < least:
            raise CliError(f"--{name} must be >= {least}, got {v}")
    if not args.population:
        used = [o for o in ("out", "force") if getattr(args, o)]
        if used:
            raise CliError(f"--{used[0]} needs --population")
    if args.loss != "least_squares" or args.optimizer != "lbfgs":
        if args.population:
            raise CliError("--loss and --optimizer apply to the independent fit, not --population")


def run_population_fit(args, cfg, out_path) -> int:
    import jax

    import jaxfatigue as jf

    data = jf.io.load_data(args.data)
    if not isinstance(data, jf.EnduranceData):
        raise CliError(
            f"{args.data}: --population fits endurance data (subject, joint, relative_load, "
            "endurance_time_s); capacity series: use jf.fit_population in Python"
        )
    params = _params(args)
    model = jf.Ma2009(cfg["k_shoulder"], cfg["k_elbow"])
    print("sampling (NUTS) ...", file=sys.stderr, flush=True)
    res = jf.fit_population(
        model,
        data,
        params=params,
        num_warmup=args.warmup,
        num_samples=args.samples,
        num_chains=args.chains,
        key=jax.random.PRNGKey(args.seed),
    )
    require_finite("fit --population", res.mu)
    for w in res.warnings():
        print(f"jaxfatigue: warning: {w}", file=sys.stderr)
    print(json.dumps(res.to_dict()) if args.json else _population_table(args.data, data, res))
    if out_path is not None:
        res.to_netcdf(out_path)
        if not args.json:
            print(f"wrote the posterior draws to {out_path}")
    if args.plot:
        from jaxfatigue.plotting import plot_population_fit

        try:
            independent = {
                n: jf.independent_fits(model, data, params=[n])[:, 0] for n in res.names
            }
        except ValueError as e:  # e.g. a subject whose holds the model cannot predict
            print(f"jaxfatigue: no shrinkage figure: {e}", file=sys.stderr)
            independent = None
        paths = plot_population_fit(data, res, Path(args.plot), independent=independent)
        if not args.json:
            print(f"wrote {len(paths)} figures to {args.plot}")
    return 0


def _params(args):
    if args.params is None:
        return None
    params = [p.strip() for p in args.params.split(",") if p.strip()]
    unknown = [p for p in params if p not in FITTABLE]
    if unknown or not params:
        raise ValueError(
            f"--params: unknown parameter(s) {', '.join(unknown) or '(none given)'} "
            f"(known: {', '.join(FITTABLE)})"
        )
    return params


def run_fit(args) -> int:
    _check_population_args(args)
    cfg = settings_from_file(args.task)
    if args.plot:
        check_output_dir(args.plot, "--plot")
    out_path = None
    if args.population and args.out:
        out_path = check_output_file(args.out, "--out", force=args.force)
    if args.population:
        import jax

        with jax.enable_x64(True):
            return run_population_fit(args, cfg, out_path)
    import equinox as eqx
    import jax
    import numpy as np

    with jax.enable_x64(True):
        import jaxfatigue as jf

        data = jf.io.load_data(args.data)
        params = _params(args)
        kind = "endurance" if isinstance(data, jf.EnduranceData) else "capacity"
        task, operator = cli_task(cfg)
        model = jf.Ma2009(cfg["k_shoulder"], cfg["k_elbow"])
        with progress_bar("fitting", "steps") as progress:
            res = jf.fit(
                model,
                data,
                params=params,
                loss=args.loss,
                optimizer=args.optimizer,
                task=task,
                operator=operator,
                assignment=cli_assignment(cfg),
                progress=progress,
            )
        # One transfer of the results, not one JAX op per printed number.
        res = jax.tree_util.tree_map(lambda x: np.asarray(x) if eqx.is_array(x) else x, res)
        require_finite("fit", res.value)
        n = int(res.num_steps.max())
        print(f"fitting done after {n} step(s)", file=sys.stderr)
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
                            assignment=cli_assignment(cfg),
                        ),
                    )
                    for i in range(min(len(res.subjects), 8))
                ]
            from jaxfatigue.plotting import plot_fit

            paths = plot_fit(data, res, Path(args.plot), predicted=predicted)
            if not args.json:
                print(f"wrote {len(paths)} figures to {args.plot}")
    return 0

"""`jaxfatigue population --config POP.toml`: a thin layer over `population_risk`."""

import json
import math
import sys
import time

import numpy as np

from ._common import (
    CliError,
    check_output_dir,
    check_output_file,
    check_task_table,
    cli_assignment,
    cli_model,
    cli_task,
    defaults,
    finish_settings,
    population_from_config,
    progress_bar,
    read_config_file,
    read_fit,
)

TOP_LEVEL = {"model", "n", "seed", "task", "population", "method"}
GROUP_NAMES = ("shoulder_push", "shoulder_pull", "elbow_push", "elbow_pull")  # row-major (2, 2)


def add_population_parser(sub) -> None:
    s = sub.add_parser(
        "population", help="fatigue risk over a workforce (percent capable over the shift)"
    )
    s.add_argument(
        "--config",
        required=True,
        metavar="POP.toml",
        help="a [task] table (simulate --task's fields), a [population] table "
        "(parameters as numbers or {dist = ..., ...}), and model, n, seed at the top",
    )
    s.add_argument("--n", type=int, help="operators to sample (default 10000, or the config's)")
    s.add_argument("--seed", type=int, help="random seed (default 0, or the config's)")
    s.add_argument("--json", action="store_true", help="print the summary as JSON")
    s.add_argument("--plot", metavar="DIR", help="write the percent-capable and risk-time PNGs")
    s.add_argument(
        "--out",
        metavar="samples.csv",
        help="CSV of the sampled operators and their risk times (atomic; needs --force to "
        "replace)",
    )
    s.add_argument("--force", action="store_true", help="replace an existing --out file")
    s.add_argument(
        "--fit", metavar="FIT.json", help="take k from `jaxfatigue fit --json` (one subject)"
    )


def read_config(path: str, args) -> dict:
    """The config as the arguments of `population_risk`, every key checked."""
    cfg = read_config_file(path, TOP_LEVEL, ("task", "population"))
    settings = defaults()
    settings.update(check_task_table(dict(cfg.get("task", {})), f"--config: {path}: [task]"))
    if "model" in cfg:
        if not isinstance(cfg["model"], str):
            raise CliError(f"--config: {path}: model must be a string, got {cfg['model']!r}")
        settings["model"] = cfg["model"]
    if getattr(args, "fit", None):
        rates = read_fit(args.fit)
        both = sorted(set(rates) & set(cfg.get("task", {})))
        if both:
            raise CliError(f"--fit and the config's [task] {both[0]} both set {both[0]}")
        settings.update(rates)
    settings = finish_settings(settings)
    out = {}
    for key, default in (("n", 10_000), ("seed", 0)):
        value = getattr(args, key)
        if value is None:
            value = cfg.get(key, default)
        if not isinstance(value, int) or isinstance(value, bool):
            raise CliError(f"--config: {path}: {key} must be an int, got {value!r}")
        out[key] = value
    if out["n"] < 1:
        raise CliError(f"--n must be >= 1, got {out['n']}")
    out["method"] = cfg.get("method", "auto")
    out["settings"] = settings
    out["population"] = dict(cfg.get("population", {}))
    return out


def _minutes(v: float) -> str:
    return "not reached" if not math.isfinite(v) else f"{v / 60.0:.1f}"


def report(res, settings, label: str) -> str:
    """The summary as sentences and a table, as an ergonomist would write it."""
    hours = res.duration / 3600.0
    work = f"{hours:g}-h shift" if hours >= 1 else f"{res.duration / 60.0:g}-min work"
    lines = [
        f"jaxfatigue population: {res.n} operators ({label}), {settings['model']}",
        "",
    ]
    frac, se = 100 * res.any_at_risk_fraction, 100 * res.any_at_risk_se
    lines.append(
        f"{frac:.1f} % (± {se:.1f} %) of operators reach a fatigue risk before the end of the "
        f"{work}."
    )
    if res.unable_fraction > 0:
        lines.append(
            f"{100 * res.unable_fraction:.1f} % cannot do the task at all (a hand position "
            "out of reach or a posture outside the range of motion; counted as at risk)."
        )
    worst = max(range(4), key=lambda j: res.at_risk_fraction.reshape(-1)[j])
    name = GROUP_NAMES[worst]
    reached = res.risk_time.reshape(res.n, -1)[:, worst]
    mask = res.valid & (reached < math.inf)
    if mask.any():
        w = res.weight[mask]
        order = np.argsort(reached[mask])
        cum = np.cumsum(w[order]) / w.sum()
        median = reached[mask][order][np.searchsorted(cum, 0.5)]
        lines.append(
            f"The {name.replace('_', '-')} group limits the job: "
            f"{100 * res.at_risk_fraction.reshape(-1)[worst]:.1f} % reach its risk; median "
            f"time among them {median / 60.0:.1f} min."
        )
    lines += ["", f"{'group':<16}{'at risk %':>10}{'± SE':>7}   risk time, min: p10 / p50 / p90"]
    for j, g in enumerate(GROUP_NAMES):
        p = res.percentiles[g]
        lines.append(
            f"{g.replace('_', ' '):<16}{100 * res.at_risk_fraction.reshape(-1)[j]:>10.1f}"
            f"{100 * res.at_risk_se.reshape(-1)[j]:>7.1f}   "
            f"{_minutes(p[10])} / {_minutes(p[50])} / {_minutes(p[90])}"
        )
    p = res.percentiles["earliest"]
    lines.append(
        f"{'earliest':<16}{frac:>10.1f}{se:>7.1f}   "
        f"{_minutes(p[10])} / {_minutes(p[50])} / {_minutes(p[90])}"
    )
    marks = [0.25, 0.5, 0.75, 1.0]
    capable = []
    for m in marks:
        i = min(round(m * (len(res.times) - 1)), len(res.times) - 1)
        capable.append(f"{res.percent_capable[i]:.1f} % at {res.times[i] / 60.0:.0f} min")
    lines += ["", "percent capable: " + ", ".join(capable)]
    return "\n".join(lines)


def run_population(args) -> int:
    cfg = read_config(args.config, args)
    out_path = check_output_file(args.out, "--out", force=args.force) if args.out else None
    if args.plot:
        check_output_dir(args.plot, "--plot")
    import jax

    with jax.enable_x64(True):
        import jaxfatigue as jf

        settings = cfg["settings"]
        task, _ = cli_task(settings)
        model = cli_model(settings)
        fill = {"stature": settings["stature"], "mass": settings["mass"]}
        if settings["model"].startswith("ma"):
            fill.update(k_shoulder=settings["k_shoulder"], k_elbow=settings["k_elbow"])
        pop = population_from_config(cfg["population"], settings["sex"], args.config, fill)
        t0 = time.perf_counter()
        with progress_bar("population", "operators") as progress:
            res = jf.population_risk(
                task,
                pop,
                model,
                n=cfg["n"],
                key=cfg["seed"],
                assignment=cli_assignment(settings),
                method=cfg["method"],
                progress=progress,
            )
        seconds = time.perf_counter() - t0
    if out_path is not None:
        replaced = out_path.exists()
        res.to_csv(out_path)
        if replaced:
            print(f"jaxfatigue: replaced {out_path} (--force)", file=sys.stderr)
    summary = res.summary()
    summary["seconds"] = round(seconds, 3)
    if isinstance(pop, jf.PopulationMix):
        label = ", ".join(
            f"{100 * w:g} % {m.sex}" for w, m in zip(pop.weights, pop.members, strict=True)
        )
    else:
        label = pop.name or f"{pop.sex}, custom"
    if args.plot:
        from jaxfatigue.plotting import plot_population

        summary["plots"] = [str(p) for p in plot_population(res, args.plot)]
    if args.json:
        print(json.dumps(summary))
    else:
        print(report(res, settings, label))
        if out_path is not None:
            print(f"wrote {out_path}")
        for p in summary.get("plots", []):
            print(f"wrote {p}")
    return 0

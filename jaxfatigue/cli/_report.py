"""`jaxfatigue report [--task T.toml] [--population POP.toml] [--out report.html] [--pdf]`:
the ergonomist's report, one self-contained HTML file (a thin layer over
`jaxfatigue.reporting`)."""

from ._common import (
    CliError,
    add_task_options,
    check_output_file,
    check_task_table,
    cli_assignment,
    cli_task,
    population_from_config,
    progress_bar,
    read_toml,
    task_settings,
)


def add_report_parser(sub) -> None:
    s = sub.add_parser(
        "report",
        help="an HTML report of a task for a plant manager (default: the paper's task)",
        description="Compute and write one self-contained HTML report: the task, fatigue "
        "over the shift, who is at risk (with --population), what to change (layout, force, "
        "rest), how sure we are, and a published acceptable-effort limit beside the model.",
    )
    add_task_options(s)
    s.add_argument(
        "--population",
        metavar="POP.toml",
        help="a [population] table (as in `jaxfatigue population --config`): adds 'who is "
        "at risk'",
    )
    s.add_argument(
        "--n", type=int, help="operators sampled (default 2000, or the --population file's n)"
    )
    s.add_argument(
        "--seed", type=int, help="random seed of the population (default 0, or the file's)"
    )
    s.add_argument(
        "--box", type=float, default=0.10, help="half-width of the layout search box, m"
    )
    s.add_argument("--grid", type=int, default=21, help="layout search points per axis")
    s.add_argument("--out", default="report.html", help="the HTML file (default report.html)")
    s.add_argument("--force", action="store_true", help="replace existing output files")
    s.add_argument(
        "--pdf", action="store_true", help="also print it to PDF (needs Chromium) beside --out"
    )


def _population_file(path: str) -> dict:
    """A `--population` file (as `jaxfatigue population --config` reads it): its
    `[population]` table, and the `[task]`, `model`, `n` and `seed` that the report uses as
    a task file and as `--n` / `--seed` would be used."""
    data = read_toml(path, "--population")
    unknown = set(data) - {"population", "model", "n", "seed", "task"}
    if "method" in unknown:
        raise CliError(f"--population: {path}: method does not apply to report (it has one)")
    if unknown or not isinstance(data.get("population"), dict):
        raise CliError(
            f"--population: {path} needs a [population] table (and takes [task], model, n, "
            f"seed){'; unknown: ' + ', '.join(sorted(unknown)) if unknown else ''}"
        )
    for key in ("n", "seed"):
        if key in data and (not isinstance(data[key], int) or isinstance(data[key], bool)):
            raise CliError(f"--population: {path}: {key} must be an int, got {data[key]!r}")
    task = data.get("task", {})
    if not isinstance(task, dict):
        raise CliError(f"--population: {path}: [task] must be a table")
    task = check_task_table(dict(task), f"--population: {path}: [task]")
    if "model" in data:
        if "model" in task:
            raise CliError(f"--population: {path}: model is set twice (top level and [task])")
        task["model"] = data["model"]
    return {"table": data["population"], "task": task, "n": data.get("n"),
            "seed": data.get("seed")}  # fmt: skip


def _population(table: dict, path: str, sex: str, settings: dict):
    """The population of a `--population` file's `[population]` table."""
    fill = {"stature": settings["stature"], "mass": settings["mass"]}
    if settings["model"].startswith("ma"):
        fill.update(k_shoulder=settings["k_shoulder"], k_elbow=settings["k_elbow"])
    return population_from_config(table, sex, path, fill)


def population_options(args, pop_file: dict | None) -> tuple[int, int]:
    """`(n, seed)`: `--n` / `--seed` where given (an option overrides a file,
    docs/parameters.md), else the `--population` file's, else 2000 and 0."""

    def pick(key, default):
        if getattr(args, key) is not None:
            return getattr(args, key)
        return default if pop_file is None or pop_file[key] is None else pop_file[key]

    return pick("n", 2000), pick("seed", 0)


def run_report(args) -> int:
    pop_file = _population_file(args.population) if args.population else None
    tables = [("the --population file's [task]", pop_file["task"])] if pop_file else []
    cfg = task_settings(args, tables=tables)

    n, seed = population_options(args, pop_file)
    if n < 1:
        raise CliError(f"--n must be >= 1, got {n}")
    out = check_output_file(args.out, "--out", force=args.force)
    if out.suffix.lower() not in (".html", ".htm"):
        raise CliError(f"--out must be an .html file, got {args.out!r}")
    pdf = None
    if args.pdf:
        from jaxfatigue._report._render import find_chromium

        pdf = check_output_file(str(out.with_suffix(".pdf")), "--pdf", force=args.force)
        if find_chromium() is None:
            raise CliError("--pdf needs Chromium (Debian: apt-get install chromium)")
    import jax

    with jax.enable_x64(True):  # scoped: the CLI leaves the global JAX config alone
        import jaxfatigue as jf
        from jaxfatigue import reporting

        task, _ = cli_task(cfg)
        info = jf.fatigue.get_model(cfg["model"])
        params = {}
        if cfg["model"].startswith("ma"):
            params = {k: cfg[k] for k in info.units if k in cfg}
        population = None
        if pop_file:
            population = _population(pop_file["table"], args.population, cfg["sex"], cfg)
        with progress_bar("report", "steps") as progress:
            report = reporting.build_report(
                task, cfg["model"], params=params, stature=cfg["stature"], mass=cfg["mass"],
                sex=cfg["sex"], assignment=cli_assignment(cfg), population=population,
                n=n, key=seed, box=args.box, grid=args.grid, progress=progress,
            )  # fmt: skip
        path = reporting.write_report(report, out, force=args.force)
    print(f"wrote {path}")
    if pdf is not None:
        try:
            print(f"wrote {reporting.write_pdf(path, pdf)}")
        except RuntimeError as e:
            raise CliError(str(e)) from None
    return 0

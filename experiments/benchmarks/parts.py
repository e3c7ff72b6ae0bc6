"""Sweep in parts: two processes with one core each against one process with both cores, on
the same grid (default 1000 × 1000 = 1M cases, 8-h shift, the periodic path), and the merge.

Each run is a whole `jaxfatigue sweep` process (`python -m jaxfatigue`, no compilation cache),
pinned with `taskset`; its JSON summary gives the sweep's own time, the rest of the wall time is
start-up, compilation and writing the CSV. Run: `python experiments/benchmarks/parts.py
[--num 1000]`; writes experiments/PARTS_BENCHMARK.md.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

OUT = Path(__file__).resolve().parents[1] / "PARTS_BENCHMARK.md"


def sweep(cfg, out, cores, part=None):
    cmd = ["taskset", "-c", cores, sys.executable, "-m", "jaxfatigue", "sweep", "--config",
           str(cfg), "--out", str(out), "--json"]  # fmt: skip
    if part:
        cmd += ["--part", part]
    t = time.perf_counter()
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    return p, t


def finish(p, t):
    out, _ = p.communicate()
    assert p.returncode == 0
    return time.perf_counter() - t, json.loads(out.strip().splitlines()[-1])["seconds"]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--num", type=int, default=1000)
    num = ap.parse_args().num
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        cfg = d / "grid.toml"
        cfg.write_text(
            "[fixed]\nminutes = 480\namplitude = 0.2\n\n[axes]\n"
            f"p0_x = {{ start = 0.15, stop = 0.45, num = {num} }}\n"
            f"p0_z = {{ start = -0.3, stop = 0.2, num = {num} }}\n"
        )
        one_wall, one_sweep = finish(*sweep(cfg, d / "single.csv", "0,1"))
        runs = [sweep(cfg, d / "r_{part}.csv", str(i), f"{i}/2") for i in range(2)]
        t0 = time.perf_counter()
        two = [finish(*r) for r in runs]
        two_wall = time.perf_counter() - t0
        t = time.perf_counter()
        subprocess.run(
            [
                sys.executable,
                "-m",
                "jaxfatigue",
                "sweep",
                "merge",
                str(d / "r_0.csv"),
                str(d / "r_1.csv"),
                "--out",
                str(d / "all.csv"),
            ],
            check=True,
            capture_output=True,
        )
        merge = time.perf_counter() - t
        same = (d / "all.csv").read_bytes() == (d / "single.csv").read_bytes()
        size = os.path.getsize(d / "all.csv") / 1e6
    n = num * num
    lines = [
        "# Sweep in parts",
        "",
        f"`python experiments/benchmarks/parts.py --num {num}`: a {num} × {num} grid "
        f"({n:,} cases, 8-h shift, periodic path), whole processes, this 2-core machine, no "
        "compilation cache.",
        "",
        "| run | wall | of which the sweep | start-up, compile, CSV |",
        "|---|---|---|---|",
        f"| one process, 2 cores | {one_wall:.1f} s | {one_sweep:.1f} s | "
        f"{one_wall - one_sweep:.1f} s |",
    ]
    for i, (w, s) in enumerate(two):
        lines.append(f"| part {i}/2, 1 core | {w:.1f} s | {s:.1f} s | {w - s:.1f} s |")
    lines += [
        f"| both parts side by side | {two_wall:.1f} s | | |",
        "",
        f"Two one-core processes / one two-core process: **{two_wall / one_wall:.2f}×** the "
        f"wall time. Merge of the two parts ({n:,} rows, {size:.0f} MB): **{merge:.2f} s** "
        f"(whole process); merged file byte-identical to the single run's: {same}.",
    ]
    tmp = OUT.with_name(OUT.name + ".tmp")
    tmp.write_text("\n".join(lines) + "\n")
    tmp.replace(OUT)  # atomic: an interrupted run leaves the previous report
    print("\n".join(lines))


if __name__ == "__main__":
    main()

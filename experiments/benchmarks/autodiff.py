"""Cost of derivatives: forward value, `jax.jacfwd`, `jax.grad`, `jax.jacrev` and
`jax.hessian` of the library's differentiable functions, each jit-compiled, cold (trace +
compile + first run) and warm (median of repeated runs), with respect to two inputs (the hand
start x and the shoulder rate k). All in this one process (baselines in the same run).

Functions: `periodic_summary` (paper's task, 607 s, earliest risk cycles + elbow-push Γcem at
the end), `simulate` (60 s, shoulder-push Γcem at the end; `ForwardMode` adjoint for the
forward-mode columns), `simulate (8 h)` (the same over 8 hours, reverse mode only),
`capacity_at` (at 30 s), `endurance_time` (shoulder, f = 0.4; inputs
k and f). Run: `python experiments/benchmarks/autodiff.py [--skip-simulate-hessian]`; writes
experiments/AUTODIFF_BENCHMARK.md.
"""

import argparse
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

import diffrax
import jax
import jax.numpy as jnp

import jaxfatigue as jf

jax.config.update("jax_enable_x64", True)
OUT = Path(__file__).resolve().parents[1] / "AUTODIFF_BENCHMARK.md"
OP, ST = jf.winter_operator(), jf.ChaffinStrength()


def task_at(x, duration):
    return jf.Task(p0=jnp.stack([x, 0.1]), pf=jnp.stack([x + 0.2, 0.1]), duration=duration)


def periodic(x, k):
    s = jf.periodic_summary(task_at(x, 607.0), OP, jf.Ma2009(k, 0.70), ST)
    return jnp.min(s.risk_cycles) + s.cem_final[1, 0]


def simulate(x, k, adjoint=None):
    sim = jf.simulate(task_at(x, 60.0), OP, jf.Ma2009(k, 0.70), max_phases=12, adjoint=adjoint)
    return sim.summary.cem_final[0, 0]


def simulate_8h(x, k):
    sim = jf.simulate(task_at(x, 8 * 3600.0), OP, jf.Ma2009(k, 0.70), max_phases=5760)
    return sim.summary.cem_final[0, 0]


def capacity(x, k, adjoint=None):
    t = jnp.asarray([30.0])
    model = jf.Ma2009(k, 0.70)
    cem = jf.capacity_at(task_at(x, 60.0), OP, model, t, max_phases=12, adjoint=adjoint)
    return cem[0, 0, 0]


def endurance(f, k, adjoint=None):
    return jf.endurance_time(jf.Ma2009(k, 0.70), "shoulder", f, adjoint=adjoint)


def timed(fn, args, repeat=5):
    t = time.perf_counter()
    jax.block_until_ready(fn(*args))
    cold = time.perf_counter() - t
    warm = []
    for _ in range(repeat):
        t = time.perf_counter()
        jax.block_until_ready(fn(*args))
        warm.append(time.perf_counter() - t)
    return cold, statistics.median(warm)


def split(fn, args):
    """Trace (`jit(fn).lower`) and XLA compile (`.compile()`) seconds, separately: wall
    time, then this process's CPU time (all threads; the time the hypervisor steals from
    a shared machine is in neither the CPU time nor the work, only in the wall time)."""
    t, c = time.perf_counter(), time.process_time()
    lowered = jax.jit(fn).lower(*args)
    t1, c1 = time.perf_counter(), time.process_time()
    lowered.compile()
    return t1 - t, time.perf_counter() - t1, c1 - c, time.process_time() - c1


def split_in_fresh_process(transform: str) -> tuple[float, ...]:
    out = subprocess.run(
        [sys.executable, __file__, "--split", transform],
        capture_output=True, text=True, check=True,
    )  # fmt: skip
    return tuple(json.loads(out.stdout.strip().splitlines()[-1]))


def compile_rounds(rounds: int) -> dict:
    """`split` of the value, grad and jacrev of `periodic_summary`, each in a fresh
    interpreter, in `rounds` rounds of the three (so that a slow phase of the machine hits
    all three): per transform the median of each number over the rounds, and per round the
    grad's and the jacrev's trace + compile over the value's (wall, and CPU)."""
    runs = [{t: split_in_fresh_process(t) for t in ("value", "grad", "jacrev")}
            for _ in range(rounds)]  # fmt: skip
    out = {t: [statistics.median(r[t][i] for r in runs) for i in range(4)] for t in runs[0]}
    for t in ("grad", "jacrev"):
        out[f"{t}/value wall"] = [sum(r[t][:2]) / sum(r["value"][:2]) for r in runs]
        out[f"{t}/value cpu"] = [sum(r[t][2:]) / sum(r["value"][2:]) for r in runs]
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--skip-simulate-hessian", action="store_true")
    ap.add_argument("--split", choices=("value", "grad", "jacrev"), help=argparse.SUPPRESS)
    ap.add_argument(
        "--compile-only", action="store_true",
        help="only the trace / compile rounds of periodic_summary (printed, no report)",
    )  # fmt: skip
    ap.add_argument("--rounds", type=int, default=3, help="trace / compile rounds (3)")
    opts = ap.parse_args()
    if opts.split:  # child process of split_in_fresh_process
        both = (0, 1)
        fn = {
            "value": periodic,
            "grad": jax.grad(periodic, argnums=both),
            "jacrev": jax.jacrev(periodic, argnums=both),
        }[opts.split]
        print(json.dumps(split(fn, (jnp.asarray(0.4), jnp.asarray(1.19)))))
        return
    skip = opts.skip_simulate_hessian
    fwd = diffrax.ForwardMode()
    x0 = (jnp.asarray(0.4), jnp.asarray(1.19))
    # Trace and compile separately, each transform in a fresh interpreter (nothing cached).
    phases = compile_rounds(opts.rounds)
    print("periodic_summary trace/compile", json.dumps(phases), flush=True)
    if opts.compile_only:
        return
    cases = {
        "periodic_summary": (periodic, periodic, x0),
        "simulate": (simulate, lambda x, k: simulate(x, k, fwd), x0),
        "simulate (8 h)": (simulate_8h, None, x0),
        "capacity_at": (capacity, lambda x, k: capacity(x, k, fwd), x0),
        "endurance_time": (endurance, lambda f, k: endurance(f, k, fwd), x0),
    }
    rows = []
    for name, (f_rev, f_fwd, args) in cases.items():
        both = (0, 1)
        transforms = {
            "value": jax.jit(f_rev),
            "jacfwd": f_fwd and jax.jit(jax.jacfwd(f_fwd, argnums=both)),
            "grad": jax.jit(jax.grad(f_rev, argnums=both)),
            "jacrev": jax.jit(jax.jacrev(f_rev, argnums=both)),
            "hessian": f_fwd
            and jax.jit(jax.jacfwd(jax.jacfwd(f_fwd, argnums=both), argnums=both)),
        }
        if name == "simulate" and skip:
            transforms.pop("hessian")
        if f_fwd is None:  # reverse mode only (an 8-h forward-mode solve is not the point)
            transforms = {t: transforms[t] for t in ("value", "grad", "jacrev")}
        out = {}
        for tname, fn in transforms.items():
            out[tname] = timed(fn, args)
            print(name, tname, out[tname], flush=True)
        rows.append((name, out))
    lines = [
        "# Derivatives: cost",
        "",
        "`python experiments/benchmarks/autodiff.py` on this 2-core CPU, float64, one process; "
        "each transform jit-compiled; cold = trace + compile + first run, warm = median of 5. "
        "Derivatives with respect to two inputs (see the script). Hessian = forward over "
        "forward (`jacfwd(jacfwd)`, with `diffrax.ForwardMode()` for the diffrax solves).",
        "",
        "| function | value | jacfwd | grad | jacrev | hessian |",
        "|---|---|---|---|---|---|",
    ]
    for name, out in rows:
        cells = []
        for t in ("value", "jacfwd", "grad", "jacrev", "hessian"):
            if t in out:
                cold, warm = out[t]
                cells.append(f"{cold:.1f} s / {1e3 * warm:.2f} ms")
            else:
                cells.append("–")
        lines.append(f"| `{name}` | " + " | ".join(cells) + " |")
    lines += [
        "",
        "Each cell: cold / warm. `simulate (8 h)`: the paper's task over an 8-hour shift "
        "(374,000 saved samples); its summary's derivatives come from the exact periodic "
        "path (`simulate` stops the solver's gradient for the summary), so reverse mode "
        "costs about what the forward run does.",
        "",
        "`periodic_summary`, trace / XLA compile alone (`jax.jit(...).lower(...)`, then "
        "`.compile()`, each in a fresh interpreter; median of "
        f"{opts.rounds} rounds of the three, wall / CPU seconds): "
        + "; ".join(
            f"{t} {a:.1f} / {b:.1f} s wall, {c:.1f} / {d:.1f} s CPU"
            for t, (a, b, c, d) in ((t, phases[t]) for t in ("value", "grad", "jacrev"))
        )
        + ". Trace + compile of the grad over the value's, per round: "
        + ", ".join(f"{x:.2f}×" for x in phases["grad/value wall"])
        + f" wall (median {statistics.median(phases['grad/value wall']):.2f}×), "
        + ", ".join(f"{x:.2f}×" for x in phases["grad/value cpu"])
        + f" CPU (median {statistics.median(phases['grad/value cpu']):.2f}×; XLA compiles "
        "on both cores: CPU seconds exceed wall seconds; the CPU time leaves out what the "
        "hypervisor steals on a shared machine).",
        "",
        "History of this ratio: the root finders (torque zeros, risk crossings) are "
        "differentiated by the implicit function theorem "
        "(`_solve/samples/_quadrature.py::implicit_root`), not through their secant steps; before "
        "that change (value, then grad, traced and compiled in one process) "
        "the grad compiled in 7.1 s against 1.6 s, and after it in 4.9 s against 1.7 s. "
        "Refining both joints' torque zeros in one computation, with the secant steps on "
        "gradient-stopped inputs (reverse mode had linearised and transposed them for "
        "nothing), then took the grad from 3.9–6.1 s trace and 5.9–6.6 s compile to "
        "3.1–3.7 s and 5.5–5.7 s (the value: 1.45 / 2.06 s to 1.4 / 2.0 s; fresh processes, "
        "same machine and session). Stop 35 wrote the derivative of a phase's samples out "
        "(`_solve/samples/_node_motion.py`: each torque zero's implicit derivative read from the "
        "samples' own derivative pass, instead of a second evaluation of the torque and "
        "its slope at the zero), and passed the joint rates to the dynamics as pairs: the "
        "grad's optimised program went from 22,681 to 18,240 instructions (the value's "
        "7,069), and in 4 alternating rounds of fresh processes against its parent the "
        "grad's trace + compile over the value's went from 2.54–3.13× (median 2.70) to "
        "2.05–2.45× (median 2.34) in CPU time, 2.46–2.95× to 2.12–2.47× in wall time. "
        "Stop 36 gave the derivative of all of a shift's samples (both phases', the end "
        "piece's) one rule (`_solve/samples/_node_motion.py::shift_nodes`): one forward-mode pass "
        "of the kinematics over every sample and direction gives the explicit Jacobian, "
        "which reverse mode reads instead of running each sample's chain backwards (a "
        "column only for the inputs that move). The grad's program went from 18,900 to "
        "10,040 instructions, counted as lines of the optimised HLO text (the value's 7,325 "
        "and 7,328; stop 35 counted 18,285 and 7,069 another way), and in 4 alternating "
        "rounds of fresh "
        "processes against stop 35's code the ratio went from 2.37–2.51× (median 2.46) to "
        "1.69–1.99× (median 1.77) in CPU time; the grad's own trace + compile from "
        "7.5–7.9 s to 5.1–5.9 s CPU.",
    ]
    text = "\n".join(lines) + "\n"
    jf.io.atomic_write(OUT, lambda tmp: tmp.write_text(text, encoding="utf-8"))  # no half report
    print("\n".join(lines))


if __name__ == "__main__":
    main()

"""Line-search benchmark: does `jaxfatigue.fit` need its own backtracking, or does optax's do?

`fit` takes its L-BFGS directions from `optax.lbfgs(linesearch=None)` and backtracks itself
(Armijo, c1 = 1e-4, halving), evaluating the loss **and** its forward-mode gradient at each
trial point ("ours" below). optax's `scale_by_backtracking_linesearch`
evaluates trial points by value only; its `store_grad=True` would get the gradient by
transposing a linearisation (reverse mode), which a forward-mode adjoint through diffrax does
not allow, so the gradient at the accepted point is one more solve ("optax"). This script
runs both on the same problems in this process, with the same L-BFGS, Armijo constant,
halving factor and step budget (`fit` keeps its own search: see the report):

- **capacity**: MaRecovery capacity series (4 rates: k and R per joint), 4 synthetic
  subjects, 10-min task with rests, least squares and Huber (10 % outliers);
- **endurance**: Ma2009 endurance times, Huber, 200 synthetic subjects with 10 % outliers.

Both searches are written here on the public API (`jf.capacity_at`/`jf.endurance_time` with
`adjoint=diffrax.ForwardMode()`, `jax.jacfwd`), `S` subjects `vmap`ped in one `lax.scan`
of steps with `fit`'s retry and stopping rules (see `run`), and `jf.fit` itself is timed on
the same data as the production reference (its result must match ours). Synthetic data are
generated here (seeded); nothing is read from data/. A trial point whose solve fails (a
stiff rate) is rejected by both searches (`EQX_ON_ERROR=nan`, set below before Equinox is
imported).

Run: `python experiments/benchmarks/fit_linesearch.py` (writes
experiments/FIT_LINESEARCH_BENCHMARK.md).
"""

import math
import os
import time
from pathlib import Path

os.environ.setdefault("EQX_ON_ERROR", "nan")

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax

jax.config.update("jax_enable_x64", True)

import jaxfatigue as jf  # noqa: E402

OUT = Path(__file__).parents[1] / "FIT_LINESEARCH_BENCHMARK.md"
TOL = 1e-10
TASK = jf.Task(duration=600.0, rest_every=6, rest_duration=20.0)
T = np.linspace(0.0, 600.0, 31)
RATES = ("k_shoulder", "k_elbow", "R_shoulder", "R_elbow")


def huber(r, delta):
    return optax.losses.huber_loss(r, delta=delta)


def capacity_problem(outliers, seed=2, S=4):
    rng = np.random.default_rng(seed)
    truth = np.column_stack(
        [rng.lognormal(0, 0.3, S), rng.lognormal(0, 0.3, S)]
        + [rng.lognormal(np.log(0.3), 0.3, S) for _ in range(2)]
    )
    obs, rows = [], []
    for s in range(S):
        cem = np.asarray(
            jf.capacity_at(
                TASK, None, jf.MaRecovery(*truth[s]), T, tolerances=jf.Tolerances(TOL, TOL)
            )
        )
        cem = cem + 0.1 * rng.standard_normal(cem.shape)
        if outliers:
            cem = cem + np.where(rng.random(cem.shape) < 0.1, 2.0, 0.0)
        obs.append(cem)
        rows += [
            (j, g, ti, cem[i, j, g], f"s{s}")
            for i, ti in enumerate(T)
            for j in (0, 1)
            for g in (0, 1)
        ]
    cols = list(zip(*rows, strict=True))
    data = jf.CapacityData(*(np.asarray(c) for c in cols[:4]), subject=list(cols[4]))
    delta = 0.3 if outliers else None

    def loss(u, y):
        m = jf.MaRecovery(*jnp.exp(jnp.clip(u, -40.0, 40.0)))
        cem = jf.capacity_at(
            TASK, None, m, T, tolerances=jf.Tolerances(TOL, TOL), adjoint=diffrax.ForwardMode()
        )
        r = cem - y
        return jnp.sum(0.5 * r**2) if delta is None else jnp.sum(huber(r, delta))

    u0 = np.log([1.0, 1.0, 0.3, 0.3])
    kw = dict(task=TASK, params=list(RATES), tolerances=jf.Tolerances(TOL, TOL))
    if delta is not None:
        kw.update(loss="huber", huber_delta=delta)
    return loss, u0, jnp.asarray(np.stack(obs)), (jf.MaRecovery(), data, kw)


def endurance_problem(seed=1, S=200):
    rng = np.random.default_rng(seed)
    loads = np.linspace(0.1, 0.9, 9)
    k = rng.lognormal(0.0, 0.4, (S, 2))
    et = (
        -np.log(loads)
        / (k[:, :, None] / 60.0 * loads)
        * np.exp(0.1 * rng.standard_normal((S, 2, 9)))
    )
    flip = rng.random((S, 2, 9)) < 0.1
    et = et * np.where(flip, np.exp(rng.choice([-1.0, 1.0], (S, 2, 9))), 1.0)
    subject = np.repeat([f"s{i}" for i in range(S)], 18)
    joint = np.tile(np.repeat([0, 1], 9), S)
    data = jf.EnduranceData(joint, np.tile(loads, 2 * S), et.reshape(-1), subject=subject)
    m0 = jf.Ma2009()

    def loss(u, y):
        th = jnp.exp(jnp.clip(u, -40.0, 40.0))
        m = jf.Ma2009(th[0], th[1])
        pred = jax.vmap(
            lambda j: jax.vmap(
                lambda f: jf.endurance_time(
                    m, j, f, tolerances=jf.Tolerances(TOL, TOL), adjoint=diffrax.ForwardMode()
                )
            )(jnp.asarray(loads))
        )(jnp.arange(2))
        return jnp.sum(huber(jnp.log(pred) - jnp.log(y), 0.1))

    u0 = np.log([float(m0.k_shoulder), float(m0.k_elbow)])
    kw = dict(loss="huber", huber_delta=0.1, tolerances=jf.Tolerances(TOL, TOL))
    return loss, u0, jnp.asarray(et), (m0, data, kw)


def value_and_grad(loss):
    def both(u, y):
        v = loss(u, y)
        return v, v

    def vg(u, y):
        g, v = jax.jacfwd(both, has_aux=True)(u, y)
        return v, g

    return vg


def run(loss, search, steps):
    """At most `steps` L-BFGS steps per subject with one of the two searches and `fit`'s rules
    around them: a step without decrease forgets the curvature pairs and retries from the
    best point, a second in a row (or `max|∂L/∂u| <= 1e-8 (1 + L)`) ends that subject's
    search, and a step is skipped once every subject has ended. Returns a jitted function of
    (u0 (S, p), y (S, ...)) -> (final loss (S,), u (S, p), model solves (S,), steps (S,))."""
    vg = value_and_grad(loss)
    if search == "ours":
        opt = optax.lbfgs(linesearch=None)
    else:
        ls = optax.scale_by_backtracking_linesearch(
            max_backtracking_steps=20,
            slope_rtol=1e-4,
            decrease_factor=0.5,
            increase_factor=math.inf,
        )
        opt = optax.lbfgs(linesearch=ls)

    def converged(v, g):
        return jnp.max(jnp.abs(g)) <= 1e-8 * (1.0 + jnp.abs(v))

    def one(c, y):
        u, s, v, g, solves, fails, done, n = c
        if search == "ours":
            upd, s2 = opt.update(g, s, u)
            slope = jnp.vdot(upd, g)

            def bad(x):
                t, _, vt, _, _ = x
                armijo = vt <= v + 1e-4 * t * slope
                return ~done & (t > 2.0**-20) & ~(jnp.isfinite(vt) & armijo)

            def halve(x):
                t = 0.5 * x[0]
                return (t, u + t * upd, *vg(u + t * upd, y), x[4] + 1)

            x0 = (jnp.asarray(1.0), u + upd, *vg(u + upd, y), solves + ~done)
            _, un, vn, gn, solves = jax.lax.while_loop(bad, halve, x0)
        else:
            upd, s2 = opt.update(g, s, u, value=v, grad=g, value_fn=lambda w: loss(w, y))
            n_ls = optax.tree_utils.tree_get(s2, "num_linesearch_steps")
            un = u + upd
            vn, gn = vg(un, y)  # the gradient at the accepted point: one more solve
            solves = solves + jnp.where(done, 0, n_ls + 1)
        ok = jnp.isfinite(vn) & (vn < v)
        new = (un, s2, vn, gn, solves, jnp.asarray(0), converged(vn, gn), n + 1)
        retry = (u, opt.init(u), v, g, solves, fails + 1, fails >= 1, n + 1)
        new = jax.tree_util.tree_map(lambda a, b: jnp.where(ok, a, b), new, retry)
        return jax.tree_util.tree_map(lambda a, b: jnp.where(done, a, b), c, new)

    def all_subjects(u0, y):
        v0, g0 = jax.vmap(vg)(u0, y)
        zero = jnp.zeros(u0.shape[0], dtype=int)
        c0 = (
            u0,
            jax.vmap(opt.init)(u0),
            v0,
            g0,
            zero + 1,
            zero,
            jax.vmap(converged)(v0, g0),
            zero,
        )

        def step(c, _):
            c = jax.lax.cond(jnp.all(c[6]), lambda c: c, lambda c: jax.vmap(one)(c, y), c)
            return c, None

        c, _ = jax.lax.scan(step, c0, None, length=steps)
        return c[2], c[0], c[4], c[7]

    return eqx.filter_jit(all_subjects)


def timed(fn):
    t0 = time.perf_counter()
    out = jax.block_until_ready(fn())
    return time.perf_counter() - t0, out


def bench(name, problem, steps):
    loss, u0, y, (model, data, kw) = problem
    U0 = jnp.broadcast_to(jnp.asarray(u0), (y.shape[0], len(u0)))
    rows, finals = [], {}
    for search in ("ours", "optax"):
        f = run(loss, search, steps)
        cold, _ = timed(lambda f=f: f(U0, y))
        warm, (v, u, solves, n) = timed(lambda f=f: f(U0, y))
        finals[search] = (np.asarray(v), np.asarray(u))
        rows.append(
            (search, cold, warm, float(np.sum(v)), float(np.mean(solves)), float(np.mean(n)))
        )
    cold, res = timed(lambda: jf.fit(model, data, **kw).value)
    warm, res = timed(lambda: jf.fit(model, data, **kw).value)
    (vo, uo), (vx, ux) = finals["ours"], finals["optax"]
    lines = [
        f"### {name} ({y.shape[0]} subjects, {len(u0)} rates, {steps} steps each)",
        "",
        "| search | cold (s) | warm (s) | warm vs ours | Σ final loss | steps | model solves |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    base = rows[0][2]
    for s, c, w, v, solves, n in rows:
        lines.append(
            f"| {s} | {c:.2f} | {w:.2f} | {w / base:.2f}× | {v:.10g} | {n:.1f} | {solves:.1f} |"
        )
    lines += [
        f"| `jf.fit` (as shipped: ours, plus its `xtol` rule) | {cold:.2f} | {warm:.2f} | "
        f"{warm / base:.2f}× | | | |",
        "",
        f"- final loss, optax − ours: max {np.max(vx - vo):+.3g}, min {np.min(vx - vo):+.3g}; "
        f"subjects where ours ends lower by > 1e-9: {int(np.sum(vo < vx - 1e-9))}, optax lower: "
        f"{int(np.sum(vx < vo - 1e-9))}",
        "- largest relative difference of the fitted rates: "
        f"{np.max(np.abs(np.exp(ux - uo) - 1)):.2g}",
        f"- `jf.fit` against ours: largest relative difference of the rates "
        f"{np.max(np.abs(np.asarray(res) / np.exp(uo) - 1)):.2g}",
        "",
    ]
    print("\n".join(lines))
    return lines


def main():
    head = [
        "# Line search of `jaxfatigue.fit`: ours against optax's backtracking",
        "",
        f"`python experiments/benchmarks/fit_linesearch.py`, {os.cpu_count()} CPU cores, "
        f"jax {jax.__version__}, optax {optax.__version__}, float64, solver tolerances {TOL:g}. "
        "Both searches in this process, same L-BFGS directions, Armijo c1 = 1e-4, halving, "
        "20 trial steps at most, `fit`'s retry and stopping rules (see `run`). *Steps* and "
        "*model solves* are means per subject; a model solve is one diffrax solve (value-only, "
        "or forward-mode value and gradient).",
        "",
    ]
    body = []
    body += bench("MaRecovery capacity series, least squares", capacity_problem(False), 40)
    body += bench("MaRecovery capacity series, Huber", capacity_problem(True), 40)
    body += bench("Ma2009 endurance times, Huber", endurance_problem(), 30)
    tmp = OUT.with_suffix(".md.tmp")
    tmp.write_text("\n".join(head + body))
    tmp.replace(OUT)


if __name__ == "__main__":
    main()

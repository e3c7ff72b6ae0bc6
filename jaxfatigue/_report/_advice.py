"""The advice and the checks of a report: a published limit (Potvin), the best layout in a
search box, force sensitivity, the least rest, the spread of k, and a population's risk."""

import dataclasses
import math

import equinox as eqx
import numpy as np

from ._standards import POTVIN_2012, potvin_mae, potvin_max_duty_cycle
from ._summary import GROUPS, JOINTS, K_SPREAD, earliest, summary


def standards(jf, task, operator, model, kw):
    """Duty cycle and relative load of each group over one cycle against Potvin's limit."""
    one = dataclasses.replace(
        task, duration=task.t_push + task.t_pull, rest_duration=0.0, rest_every=0,
        lunch_duration=0.0, lunch_after=0,
    )  # fmt: skip
    sim = jf.simulate(one, operator, model, samples_per_phase=201, **kw)
    t, valid = np.asarray(sim.t), np.asarray(sim.valid)
    active = np.asarray(sim.active) & valid[:, None, None]
    rel = np.asarray(sim.load) / np.asarray(sim.mvc)
    period = float(task.t_push + task.t_pull)
    every, rest = int(task.rest_every), float(task.rest_duration)
    # rests lower the duty cycle: work share of the shift's time
    work_share = 1.0 if every == 0 else every * period / (every * period + rest)
    rows = []
    for j, joint in enumerate(JOINTS):
        for g, group in enumerate(GROUPS):
            on = active[:, j, g]
            if not on.any():
                continue
            # the group's working time in the cycle, and its mean relative load (trapezoid
            # over the samples of each phase while it works)
            dt = np.diff(t)
            both = on[1:] & on[:-1]
            seconds = float(np.sum(dt[both]))
            mean = float(np.sum(0.5 * (rel[1:, j, g] + rel[:-1, j, g])[both] * dt[both]) / seconds)
            dc = min(seconds / period * work_share, 1.0)
            mae = float(potvin_mae(dc))
            rows.append(
                {
                    "joint": joint,
                    "group": group,
                    "duty_cycle": dc,
                    "mean_effort": mean,
                    "peak_effort": float(np.max(rel[on, j, g])),
                    "potvin_mae": mae,
                    "potvin_max_dc": potvin_max_duty_cycle(min(max(mean, 0.0), 1.0)),
                    "within": mean <= mae,
                }
            )
    return {"rows": rows, "citation": POTVIN_2012}


def layout(jf, settings, task, info, model, horizon, box, n):
    """The best start position within the box (the hand's motion kept), by a grid sweep."""
    p0, pf = np.asarray(task.p0, dtype=float), np.asarray(task.pf, dtype=float)
    d = pf - p0
    amplitude = float(np.hypot(*d))
    direction = float(np.degrees(np.arctan2(d[1], d[0])))
    fixed = {
        "minutes": horizon / 60.0,
        "amplitude": amplitude,
        "direction": direction,
        "push_force": settings["push_force"],
        "pull_force": settings["pull_force"],
        "t_push": settings["t_push"],
        "t_pull": settings["t_pull"],
        "stature": settings["stature"],
        "mass": settings["mass"],
        "tool_mass": settings["tool_mass"],
        "sex": settings["sex"],
        "mode": settings["mode"],
        "mvc": settings["mvc"],
        "rest": settings["rest"],
        "lunch": settings["lunch"],
        **settings["model_params"],
    }
    axes = {
        "p0_x": {"start": p0[0] - box, "stop": p0[0] + box, "num": n},
        "p0_z": {"start": p0[1] - box, "stop": p0[1] + box, "num": n},
    }
    res = jf.sweep(axes, fixed=fixed, model=settings["model"])
    earliest = res.grid("earliest_risk_time")  # (nx, nz), NaN invalid
    valid = res.grid("valid")
    remaining = np.min(res.grid("cem_final") / res.grid("mvc_initial"), axis=(-2, -1))
    xs, zs = res.grid_values("p0_x"), res.grid_values("p0_z")
    here = (n // 2, n // 2)
    out = {
        "box_m": box,
        "x_range": [float(xs[0]), float(xs[-1])],
        "z_range": [float(zs[0]), float(zs[-1])],
        "horizon_s": horizon,
        "valid_cases": int(valid.sum()),
        "cases": int(valid.size),
        "current_s": float(earliest[here]),
        "grid": {"x": xs, "z": zs, "earliest": earliest, "valid": valid},
    }
    if not valid.any():
        out["best"] = None
        return out
    score = np.where(valid, earliest, -np.inf)
    if np.isfinite(score).any() and np.all(~valid | np.isfinite(earliest)):
        tie = "latest risk time"
        best = np.unravel_index(np.argmax(score), score.shape)
    else:
        # some cases never reach risk within the horizon: among them, the largest
        # remaining capacity (min over groups of Γcem(end)/Γcem(0))
        never = valid & ~np.isfinite(earliest)
        tie = "no risk within the horizon, then the largest remaining capacity"
        best = np.unravel_index(np.argmax(np.where(never, remaining, -np.inf)), score.shape)
    bx, bz = float(xs[best[0]]), float(zs[best[1]])
    out["best"] = {
        "p0": [bx, bz],
        "pf": [bx + d[0], bz + d[1]],
        "risk_s": float(earliest[best]),
        "remaining": float(remaining[best]),
        "on_bound": bool(best[0] in (0, n - 1) or best[1] in (0, n - 1)),
        "rule": tie,
    }
    out["current_remaining"] = float(remaining[here])
    return out


def force_sensitivity(jf, task, operator, model, kw, horizon, *, base, step=0.1):
    """How the earliest risk time moves with each hand force: the exact summary at the
    force × (1 ∓ `step`), all else kept, and (for the models with the exact periodic path)
    the derivative of the smooth risk time by `jax.grad`.

    The risk time itself is a sawtooth in the force: the risk is reached in some cycle at the
    instant the capacity first meets the load, and a change of force can move it to the cycle
    before, a jump of up to one cycle; between jumps it moves only within its cycle (paper's
    task: 1 s/N). Its trend is the derivative of the real-valued number of cycles to the risk
    (`Summary.risk_cycles`) times the time a cycle takes (rests included):
    `trend_s_per_N` (paper's task: 32 s/N). `base`: `(earliest risk time, its group)` over
    the horizon, as the fatigue section computed them.
    """
    import jax

    longer = dataclasses.replace(task, duration=horizon)
    base, group = base
    out = {"base_s": base, "group": group, "step": step, "horizon_s": horizon}
    for which in ("push_force", "pull_force"):
        f0 = float(getattr(longer, which))
        times = []
        for f in (f0 * (1 - step), f0 * (1 + step)):
            tk = dataclasses.replace(longer, **{which: f})
            times.append(earliest(summary(jf, tk, operator, model, kw)["risk_time"])[0])
        out[which] = {"force_N": f0, "less_s": times[0], "more_s": times[1]}
    if group is not None and type(model).exact_periodic:
        j, g = JOINTS.index(group.split()[0]), GROUPS.index(group.split()[1])
        strength = jf.ChaffinStrength(operator.sex)
        period = float(task.t_push + task.t_pull)
        every, rest_s = int(task.rest_every), float(task.rest_duration)
        cycle_time = period if every == 0 else period + rest_s / every

        def smooth_risk(forces):
            tk = eqx.tree_at(lambda x: (x.push_force, x.pull_force), longer, tuple(forces))
            s = jf.periodic_summary(tk, operator, model, strength, **kw)
            return s.risk_cycles[j, g] * cycle_time

        forces = jax.numpy.stack([longer.push_force, longer.pull_force])
        # One compiled program (forward and backward): an eager `jax.grad` around the
        # summary's own `jit` compiles its forward and its transpose apart, about twice the
        # time (lunch task: 29 s against 17 s on a 2-core machine).
        trend = np.asarray(eqx.filter_jit(jax.grad(smooth_risk))(forces))
        out["push_force"]["trend_s_per_N"] = float(trend[0])
        out["pull_force"]["trend_s_per_N"] = float(trend[1])
    return out


def rest(jf, task, operator, model, name, kw):
    """The least rest that keeps the shift safe (design_rest), with a recovering model."""
    if int(task.rest_every) > 0:
        return {"available": False, "why": "the task already has a rest schedule"}
    use = model
    note = None
    if not type(model).recovers:
        use = jf.MaRecovery(k_shoulder=model.k_shoulder, k_elbow=model.k_elbow)
        note = (
            f"{name} does not recover during rests (a rest only pauses its decay), so the rest "
            "is designed with Ma's recovery model with the same k and its default recovery "
            f"rates R = {float(use.R_shoulder):g} / {float(use.R_elbow):g} 1/min, a "
            "placeholder not identified for these muscles"
        )
    try:
        design = jf.design_rest(task, operator, use, **kw)
    except ValueError as e:
        return {"available": False, "why": str(e).splitlines()[0], "note": note}
    d = design.to_dict()
    d["available"] = True
    d["note"] = note
    return d


def confidence(jf, task, operator, model, info, kw, horizon):
    """The k uncertainty: the limiting group's risk time with k at the 16th and 84th
    percentiles of the published spread between people (lognormal, same coefficient of
    variation around the model's k)."""
    out = {"k_spread": K_SPREAD, "available": False}
    if not all(hasattr(model, k) for k in K_SPREAD):
        return out
    longer = dataclasses.replace(task, duration=horizon)
    times = {}
    for label, z in (("low_k", -1.0), ("high_k", 1.0)):
        scaled = {}
        for k, (mean, sd) in K_SPREAD.items():
            s = math.sqrt(math.log1p((sd / mean) ** 2))
            scaled[k] = float(np.asarray(getattr(model, k))) * math.exp(z * s)
        names = tuple(scaled)
        m = eqx.tree_at(
            lambda x, names=names: [getattr(x, k) for k in names],
            model,
            [np.asarray(v) for v in scaled.values()],
        )
        t, group = earliest(summary(jf, longer, operator, m, kw)["risk_time"])
        times[label] = {"k": scaled, "risk_s": t, "group": group}
    out.update(times)
    out["available"] = True
    out["horizon_s"] = horizon
    return out


def _who(population) -> str:
    """`"female operators"`, or for a mix `"operators (50 % female, 50 % male)"`."""
    members = getattr(population, "members", None)
    if members is None:
        return f"{population.sex} operators"
    shares = ", ".join(
        f"{100 * w:g} % {m.sex}" for w, m in zip(population.weights, members, strict=True)
    )
    return f"operators ({shares})"


def population(jf, task, population, model, kw, n, key):
    res = jf.population_risk(task, population, model, n=n, key=key, **kw)
    flat = res.at_risk_fraction.reshape(-1)
    se = res.at_risk_se.reshape(-1)
    groups = [
        {
            "joint": JOINTS[i // 2],
            "group": GROUPS[i % 2],
            "fraction": float(flat[i]),
            "se": float(se[i]),
            "percentiles_s": {
                int(p): float(v)
                for p, v in res.percentiles[f"{JOINTS[i // 2]}_{GROUPS[i % 2]}"].items()
            },
        }
        for i in range(4)
    ]
    summary = {
        "n": len(res.earliest_risk_time),
        "label": _who(population),
        "any_fraction": float(res.any_at_risk_fraction),
        "any_se": float(res.any_at_risk_se),
        "unable_fraction": float(res.unable_fraction),
        "groups": groups,
        "earliest_percentiles_s": {
            int(p): float(v) for p, v in res.percentiles["earliest"].items()
        },
        "duration_s": float(res.duration),
        "parameters": {
            name: {
                "p5": float(np.percentile(v, 5)),
                "p50": float(np.percentile(v, 50)),
                "p95": float(np.percentile(v, 95)),
            }
            for name, v in res.samples.items()
        },
    }
    return summary, res

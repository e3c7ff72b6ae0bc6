"""The report's figures as inline SVG text (matplotlib, imported only here, no pyplot)."""

import io

import numpy as np

_COLORS = {"push": "#c0392b", "pull": "#2471a3"}
_JOINTS = ("shoulder", "elbow")
_GROUPS = ("push", "pull")


def _figure(size):
    from matplotlib.figure import Figure

    return Figure(figsize=size, layout="constrained")


def to_svg(fig) -> str:
    """The figure as an `<svg>` element (no XML prolog, deterministic ids, no date)."""
    import matplotlib

    buf = io.StringIO()
    with matplotlib.rc_context({"svg.hashsalt": "jaxfatigue", "svg.fonttype": "path"}):
        fig.savefig(buf, format="svg", metadata={"Date": None})
    import matplotlib.pyplot as plt

    plt.close(fig)  # a no-op unless pyplot made it (jaxfatigue.plotting's figures)
    text = buf.getvalue()
    return text[text.index("<svg") :]


def figure_task(settings: dict, arm_points: dict):
    """Stick figures of the arm at P0 and Pf with the hand path and the hand forces (cm,
    relative to the shoulder)."""
    fig = _figure((5.2, 4.2))
    ax = fig.subplots()
    for label, color in (("P0", "#555555"), ("Pf", "#000000")):
        e, h = (100 * np.asarray(arm_points[label][k]) for k in ("elbow", "hand"))
        ax.plot([0, e[0], h[0]], [0, e[1], h[1]], "-", color=color, lw=3, alpha=0.8)
        ax.plot([e[0]], [e[1]], "o", color=color, ms=6)
        ax.annotate(label, h, xytext=(-8, 8), textcoords="offset points", fontsize=10)
    path = 100 * np.asarray(arm_points["path"])
    ax.plot(path[:, 0], path[:, 1], "--", color="#7d3c98", lw=1.5, label="hand path")
    mid = path[len(path) // 2]
    span = 8.0
    push, pull = settings["push_force"], settings["pull_force"]
    ax.annotate(
        "", xy=(mid[0] + span, mid[1] + 3), xytext=(mid[0], mid[1] + 3),
        arrowprops={"arrowstyle": "->", "color": _COLORS["push"], "lw": 2},
    )  # fmt: skip
    ax.text(mid[0], mid[1] + 4.5, f"push {push:g} N", color=_COLORS["push"], fontsize=9)
    ax.annotate(
        "", xy=(mid[0] - span, mid[1] - 3), xytext=(mid[0], mid[1] - 3),
        arrowprops={"arrowstyle": "->", "color": _COLORS["pull"], "lw": 2},
    )  # fmt: skip
    ax.text(mid[0] - span, mid[1] - 7, f"pull {pull:g} N", color=_COLORS["pull"], fontsize=9)
    ax.plot([0], [0], "o", color="#c0392b", ms=10, label="shoulder")
    ax.margins(0.12)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("forward of the shoulder [cm]")
    ax.set_ylabel("above the shoulder [cm]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    ax.set_title("Arm posture at the start (P0) and end (Pf) of a push", fontsize=10)
    return fig


def envelope(t, y, on, period: float, bins: int):
    """Per stretch of whole cycles (`period` long, as many per stretch as keep at most
    `bins` stretches), the min and max of `y` where `on` (NaN in stretches with none): the
    band a load draws over a shift, instead of one line per cycle. Returns
    `(centres, lo, hi)`."""
    t, y, on = np.asarray(t), np.asarray(y), np.asarray(on, dtype=bool)
    span = period * max(1, int(np.ceil((t[-1] - t[0]) / (period * bins))))
    bins = max(1, int(np.ceil((t[-1] - t[0]) / span - 1e-9)))
    edges = t[0] + span * np.arange(bins + 1)
    idx = np.clip(np.searchsorted(edges, t, side="right") - 1, 0, bins - 1)
    lo = np.full(bins, np.inf)
    hi = np.full(bins, -np.inf)
    np.minimum.at(lo, idx[on], y[on])
    np.maximum.at(hi, idx[on], y[on])
    empty = ~np.isfinite(lo)
    lo[empty], hi[empty] = np.nan, np.nan
    return 0.5 * (edges[1:] + edges[:-1]), lo, hi


def figure_capacity(series: dict, risk: np.ndarray, period: float, *, bins: int = 300):
    """Per joint, each group's capacity Γcem (line) and load Γ_joint (band: its range in each
    stretch of time while the group works) over the work, in N·m; risk times dashed."""
    fig = _figure((8.0, 5.2))
    axes = fig.subplots(2, 1, sharex=True)
    t = series["t"] / 60.0
    for j, ax in enumerate(axes):
        for g, group in enumerate(_GROUPS):
            on = series["active"][:, j, g]
            if not on.any():
                continue
            c = _COLORS[group]
            centre, lo, hi = envelope(t, series["load"][:, j, g], on, period / 60.0, bins)
            ax.fill_between(centre, lo, hi, color=c, alpha=0.25, lw=0, label=f"{group} load")
            # the capacity's lowest value in each stretch (the one that meets the load)
            cem = series["cem"][:, j, g]
            _, low, _ = envelope(t, cem, np.ones_like(on), period / 60.0, bins)
            ax.plot(centre, low, color=c, lw=2, label=f"{group} capacity")
            if np.isfinite(risk[j, g]):
                ax.axvline(risk[j, g] / 60.0, color=c, ls="--", lw=1)
        ax.set_ylabel(f"{_JOINTS[j]} torque [N·m]")
        ax.set_ylim(bottom=0)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, ncols=4, loc="upper right")
    axes[-1].set_xlabel("time at work [min]")
    axes[0].set_title(
        "Capacity (line) against the load it must carry (band); dashed: the risk time",
        fontsize=10,
    )
    return fig


def figure_layout(layout: dict, grid: dict):
    """The earliest risk time (min) over the start position P0 of the hand (cm), the hand's
    motion kept: green where no risk is reached within the horizon, grey where the posture
    is impossible; the current and the best layout marked."""
    from matplotlib.colors import ListedColormap

    fig = _figure((6.0, 4.6))
    ax = fig.subplots()
    xs, zs = 100 * np.asarray(grid["x"]), 100 * np.asarray(grid["z"])
    t = np.asarray(grid["earliest"]).T / 60.0  # (z, x)
    valid = np.asarray(grid["valid"]).T
    finite = np.where(valid & np.isfinite(t), t, np.nan)
    if np.isfinite(finite).any():
        mesh = ax.pcolormesh(xs, zs, finite, shading="nearest", cmap="viridis")
        fig.colorbar(mesh, ax=ax, label="earliest risk time [min]")
    never = np.where(valid & ~np.isfinite(t), 1.0, np.nan)
    ax.pcolormesh(xs, zs, never, shading="nearest", cmap=ListedColormap(["#27ae60"]))
    bad = np.where(~valid, 1.0, np.nan)
    ax.pcolormesh(xs, zs, bad, shading="nearest", cmap=ListedColormap(["#bbbbbb"]))
    cx, cz = 100 * np.mean(layout["x_range"]), 100 * np.mean(layout["z_range"])
    ax.plot([cx], [cz], "o", mfc="none", mec="#e74c3c", mew=2.5, ms=12, label="current P0")
    if layout.get("best") is not None:
        bx, bz = (100 * v for v in layout["best"]["p0"])
        ax.plot([bx], [bz], "*", color="#f1c40f", mec="k", ms=16, label="best P0")
    ax.set_xlabel("hand start P0, forward of the shoulder [cm]")
    ax.set_ylabel("hand start P0, above the shoulder [cm]")
    ax.set_aspect("equal")
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.15), ncols=2)
    ax.set_title(
        f"Earliest risk time over {layout['horizon_s'] / 3600:g} h "
        "(green: none, grey: posture impossible)",
        fontsize=10,
    )
    return fig


def figure_standards(rows: list, mae):
    """Potvin's maximum acceptable effort over the duty cycle, with each working group's
    mean effort (fraction of its strength) at its duty cycle."""
    fig = _figure((5.6, 3.8))
    ax = fig.subplots()
    dc = np.linspace(0.0, 1.0, 201)
    ax.plot(dc, mae(dc), color="k", lw=2, label="Potvin 2012: acceptable effort")
    markers = {"shoulder": "o", "elbow": "s"}
    for r in rows:
        ax.plot(
            [r["duty_cycle"]], [r["mean_effort"]], markers[r["joint"]], ms=9,
            color=_COLORS[r["group"]], label=f"{r['joint']} {r['group']} (mean effort)",
        )  # fmt: skip
    ax.set_xlabel("duty cycle (share of the time the group works)")
    ax.set_ylabel("effort [fraction of strength]")
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Effort against a published acceptable-effort limit", fontsize=10)
    return fig

"""Figures of a grid sweep: a heatmap of the earliest risk time over two axes, or the risk
times over one axis."""

import numpy as np

from .._batch._cases import NUMERIC
from .._solve import FLAG_ROM
from .._sweep._sweep import SweepResult


def _label(name: str) -> str:
    """An axis label with its unit, e.g. `p0_x: hand start x (m)`."""
    if name not in NUMERIC:
        return name
    text = NUMERIC[name][1].split(" (")[0]
    what, _, unit = text.rpartition(", ")
    return f"{name}: {what} ({unit})" if what else f"{name} ({text})"


def figure_sweep_heatmap(result: SweepResult, x: str | None = None, y: str | None = None):
    """Heatmap of the earliest risk time (min) over grid axes `x` and `y` (default: the
    first two axes). Over any other axes the worst case (earliest time) is shown. Cases
    that never reach risk within the shift are green, invalid cases grey.

    **Returns:** a matplotlib `Figure`.

    **Raises:** `ValueError` for a list sweep, an unknown axis, or fewer than two axes.
    """
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap

    if result.shape is None:
        raise ValueError("a heatmap needs a grid sweep (grid=True)")
    if len(result.names) < 2:
        raise ValueError(f"a heatmap needs two axes, the sweep has {list(result.names)}")
    x = x or result.names[0]
    y = y or next(n for n in result.names if n != x)
    for name in (x, y):
        if name not in result.names:
            raise ValueError(f"heatmap axis {name!r} is not swept; axes: {list(result.names)}")
    if x == y:
        raise ValueError(f"heatmap axes must differ, got {x!r} twice")
    t = result.grid("earliest_risk_time") / 60.0
    valid = result.grid("valid")
    ix, iy = result.names.index(x), result.names.index(y)
    others = tuple(i for i in range(len(result.names)) if i not in (ix, iy))
    t = np.moveaxis(t, (iy, ix), (0, 1))
    valid = np.moveaxis(valid, (iy, ix), (0, 1))
    if others:
        axes = tuple(range(2, t.ndim))
        t = np.min(np.where(valid, t, np.inf), axis=axes)
        valid = np.any(valid, axis=axes)
    xs = np.asarray(result.grid_values(x), dtype=float)
    ys = np.asarray(result.grid_values(y), dtype=float)
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    reached = valid & np.isfinite(t)
    finite = np.where(reached, t, np.nan)
    mesh = ax.pcolormesh(xs, ys, finite, shading="nearest", cmap="viridis")
    fig.colorbar(mesh, ax=ax, label="earliest risk time (min)")
    never = np.where(valid & ~np.isfinite(t), 1.0, np.nan)
    ax.pcolormesh(xs, ys, never, shading="nearest", cmap=ListedColormap(["#9be29b"]))
    rom_only = np.moveaxis(result.grid("flags") == FLAG_ROM, (iy, ix), (0, 1))
    if others:  # a cell with no valid case, and one that fails only on the range of motion
        rom_only = np.any(rom_only, axis=tuple(range(2, rom_only.ndim)))
    bad = np.where(~valid & ~rom_only, 1.0, np.nan)
    ax.pcolormesh(xs, ys, bad, shading="nearest", cmap=ListedColormap(["#bbbbbb"]))
    outside = np.where(~valid & rom_only, 1.0, np.nan)
    ax.pcolormesh(xs, ys, outside, shading="nearest", cmap=ListedColormap(["#f2b6a0"]))
    if np.any(reached):
        i = np.unravel_index(np.nanargmax(np.where(reached, t, np.nan)), t.shape)
        ax.plot(xs[i[1]], ys[i[0]], "r*", ms=12, label="latest risk (reached)")
        ax.legend(loc="best", fontsize=8)
    ax.set_xlabel(_label(x))
    ax.set_ylabel(_label(y))
    title = (
        "earliest risk time; green: not reached; salmon: outside the joints' range of "
        "motion;\ngrey: other invalid cases (out of reach, bad inputs)"
    )
    if others:
        title += "\n(worst case over " + ", ".join(result.names[i] for i in others) + ")"
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    return fig


def figure_sweep_line(result: SweepResult, x: str | None = None):
    """Each muscle group's risk time (min) over one grid axis `x` (default: the first): the
    figure of a one-axis sweep. Cases that do not reach risk within the shift are marked at
    the top edge, invalid cases left out; with more axes, the worst case over the others.

    **Returns:** a matplotlib `Figure`.

    **Raises:** `ValueError` for a list sweep or an unknown axis.
    """
    import matplotlib.pyplot as plt

    if result.shape is None:
        raise ValueError("a line plot needs a grid sweep (grid=True)")
    x = x or result.names[0]
    if x not in result.names:
        raise ValueError(f"axis {x!r} is not swept; axes: {list(result.names)}")
    i = result.names.index(x)
    risk = np.moveaxis(result.grid("risk_time"), i, 0) / 60.0  # (nx, ..., 2, 2)
    valid = np.moveaxis(result.grid("valid"), i, 0)
    others = tuple(range(1, valid.ndim))
    if others:  # the earliest over the other axes' valid cases
        risk = np.min(np.where(valid[..., None, None], risk, np.inf), axis=others)
        valid = np.any(valid, axis=others)
    risk = np.where(valid[:, None, None], risk, np.nan)
    xs = np.asarray(result.grid_values(x), dtype=float)
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    top = np.nanmax(np.where(np.isfinite(risk), risk, np.nan)) if np.isfinite(risk).any() else 1.0
    for j, joint in enumerate(("shoulder", "elbow")):
        for g, group in enumerate(("push", "pull")):
            t = risk[:, j, g]
            style = "-" if g == 0 else "--"
            (line,) = ax.plot(
                xs, np.where(np.isfinite(t), t, np.nan), style, marker="o", ms=3,
                label=f"{joint} {group}",
            )  # fmt: skip
            never = valid & np.isinf(t)
            if never.any():  # at the top edge, in the group's colour
                ax.plot(xs[never], np.full(never.sum(), (1.03 + 0.03 * (2 * j + g)) * top),
                        "^", color=line.get_color(), ms=5)  # fmt: skip
    ax.set_xlabel(_label(x))
    ax.set_ylabel("risk time (min)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("risk time per muscle group; triangles at the top: not reached", fontsize=9)
    fig.tight_layout()
    return fig

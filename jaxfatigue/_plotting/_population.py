"""Figures of a population's risk: percent capable over the shift, risk-time distributions."""

from pathlib import Path

import numpy as np

from .._io import save_figure
from .._population._risk import GROUP_NAMES, PopulationRisk


def figure_percent_capable(result: PopulationRisk):
    """The share of the workforce none of whose groups has reached its fatigue risk, over
    the work (%, time in min)."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    ax.plot(result.times / 60.0, result.percent_capable, color="tab:blue", lw=2)
    ax.set_xlabel("time at work (min)")
    ax.set_ylabel("operators capable (%)")
    ax.set_ylim(0, 101)
    ax.set_xlim(0, result.duration / 60.0)
    ax.grid(alpha=0.3)
    unable = 100.0 * result.unable_fraction
    title = f"Percent capable over the work ({result.n} operators)"
    if unable > 0:
        title += f"; {unable:.1f} % cannot do the task"
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    return fig


def figure_risk_times(result: PopulationRisk):
    """Per muscle group, the distribution of the risk times (min) of the operators who reach
    the risk within the work (weighted histograms), with the share that reaches it."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(8.0, 5.6), sharex=True)
    flat = result.risk_time.reshape(result.n, -1)
    bins = np.linspace(0.0, result.duration / 60.0, 41)
    for j, (ax, name) in enumerate(zip(axes.reshape(-1), GROUP_NAMES, strict=True)):
        t = flat[:, j] / 60.0
        reached = np.isfinite(t) & result.valid
        ax.hist(t[reached], bins=bins, weights=100.0 * result.weight[reached], color="tab:red")
        frac = 100.0 * result.at_risk_fraction.reshape(-1)[j]
        ax.set_title(f"{name.replace('_', ' ')}: {frac:.1f} % reach the risk", fontsize=9)
        ax.set_ylabel("operators (%)")
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("risk time (min)")
    fig.tight_layout()
    return fig


def plot_population(result: PopulationRisk, out_dir) -> list[Path]:
    """Write `population_capable.png` and `population_risk_times.png` into `out_dir`
    (atomically); returns their paths."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, make in (
        ("population_capable.png", figure_percent_capable),
        ("population_risk_times.png", figure_risk_times),
    ):
        paths.append(save_figure(make(result), out_dir / name, dpi=120))  # closes it
    return paths

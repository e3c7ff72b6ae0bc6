"""Figures of a hierarchical fit: data with the posterior-predictive band, and the shrinkage of
the subjects' estimates against independent fits."""

from pathlib import Path

import numpy as np

from .._fit._data import EnduranceData
from .._hierarchical._result import PopulationFit
from .._io import save_figure


def figure_population_endurance(data: EnduranceData, result: PopulationFit, joint: str):
    """Endurance time (s, log scale) against relative load for one joint: every subject's
    holds (points), the population-median subject's curve with its 95 % credible band, and
    the 95 % posterior-predictive band of a new measurement of a new subject."""
    import matplotlib.pyplot as plt

    if result.curves is None or joint not in result.curves.joints:
        raise ValueError(f"the fit has no endurance curves for the {joint}")
    c = result.curves
    i = c.joints.index(joint)
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    f = c.relative_load
    ax.fill_between(f, c.predictive[i, 0], c.predictive[i, 2], color="tab:blue", alpha=0.15,
                    label="new subject, 95 % predictive")  # fmt: skip
    ax.fill_between(f, c.median[i, 0], c.median[i, 2], color="tab:blue", alpha=0.35,
                    label="median subject, 95 % credible")  # fmt: skip
    ax.plot(f, c.median[i, 1], color="tab:blue", lw=2, label="median subject")
    j = ("shoulder", "elbow").index(joint)
    m = np.asarray(data.joint) == j
    ax.plot(np.asarray(data.relative_load)[m], np.asarray(data.endurance_time)[m], "o",
            ms=3.5, color="k", alpha=0.6, label=f"data ({len(set(np.asarray(data.subject_index)[m]))} subjects)")  # fmt: skip  # noqa: E501
    ax.set_yscale("log")
    ax.set(xlabel="relative load f = load / MVC", ylabel="endurance time [s]")
    ax.set_title(f"{joint}: hierarchical fit ({type(result.model).__name__})", fontsize=10)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize="small")
    fig.tight_layout()
    return fig


def figure_shrinkage(result: PopulationFit, independent: np.ndarray, name: str):
    """Each subject's parameter `name`: the independent fit (`independent[s]`, NaN where a
    subject could not be fitted alone) against the hierarchical posterior mean (± 1 SD), with
    the population median; points pulled towards it are the shrinkage."""
    import matplotlib.pyplot as plt

    k = result.names.index(name)
    mean, sd = result.subject_mean()[:, k], result.subject_sd()[:, k]
    pop = result.population()[name]
    order = np.argsort(mean)
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    x = np.arange(len(order))
    ax.errorbar(x, mean[order], yerr=sd[order], fmt="o", ms=4, color="tab:blue",
                label="hierarchical (posterior mean ± SD)")  # fmt: skip
    ind = np.asarray(independent, dtype=float)[order]
    ok = np.isfinite(ind)
    ax.plot(x[ok], ind[ok], "x", color="tab:red", label="independent fit (each subject alone)")
    ax.axhline(pop["median"], color="k", lw=1, ls="--", label="population median")
    ax.axhspan(*pop["median_ci95"], color="k", alpha=0.08)
    ax.set_yscale("log")
    unit = result.units[k]
    ax.set(xlabel="subject (sorted by posterior mean)", ylabel=f"{name} [{unit}]")
    ax.set_title(f"{name}: shrinkage towards the population", fontsize=10)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize="small")
    fig.tight_layout()
    return fig


def plot_population_fit(
    data: EnduranceData, result: PopulationFit, directory, *, independent=None
) -> list[Path]:
    """Write the figures of a hierarchical fit as PNG into `directory`: `population_<joint>.png`
    per joint with endurance curves, and `shrinkage_<name>.png` per parameter when
    `independent = {name: (S,) array}` (independent fits) is given."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    if result.curves is not None:
        for joint in result.curves.joints:
            path = directory / f"population_{joint}.png"
            save_figure(figure_population_endurance(data, result, joint), path, dpi=110)
            paths.append(path)
    for name, values in dict(independent or {}).items():
        path = directory / f"shrinkage_{name}.png"
        save_figure(figure_shrinkage(result, values, name), path, dpi=110)
        paths.append(path)
    return paths

"""Figures (matplotlib, imported only when a figure is drawn): `import jaxfatigue.plotting`.

Each `figure_*` returns a matplotlib figure; each `plot_*` writes PNG files atomically and
returns their paths.
"""

from ._plotting._fit import figure_capacity_fit as figure_capacity_fit
from ._plotting._fit import figure_endurance_fit as figure_endurance_fit
from ._plotting._fit import plot_fit as plot_fit
from ._plotting._hierarchical import figure_population_endurance as figure_population_endurance
from ._plotting._hierarchical import figure_shrinkage as figure_shrinkage
from ._plotting._hierarchical import plot_population_fit as plot_population_fit
from ._plotting._population import figure_percent_capable as figure_percent_capable
from ._plotting._population import figure_risk_times as figure_risk_times
from ._plotting._population import plot_population as plot_population
from ._plotting._schedule import figure_schedule as figure_schedule
from ._plotting._schedule import plot_schedule as plot_schedule
from ._plotting._simulation import figure_capacity as figure_capacity
from ._plotting._simulation import figure_joint_motion as figure_joint_motion
from ._plotting._simulation import figure_mvc as figure_mvc
from ._plotting._simulation import figure_posture as figure_posture
from ._plotting._simulation import figure_torques as figure_torques
from ._plotting._simulation import plot_simulation as plot_simulation
from ._plotting._sweep import figure_sweep_heatmap as figure_sweep_heatmap
from ._plotting._sweep import figure_sweep_line as figure_sweep_line

"""jaxfatigue: differentiable muscle-fatigue prediction for repetitive push/pull work.

The public API: what a user builds on. Figures are in `jaxfatigue.plotting`, the report in
`jaxfatigue.reporting`; everything else is private (ARCHITECTURE.md).
"""

import importlib.metadata as _metadata

from . import body as body
from . import fatigue as fatigue
from . import io as io
from . import task as task
from ._body._anthropometry import Arm as Arm
from ._body._anthropometry import Operator as Operator
from ._body._anthropometry import winter_operator as winter_operator
from ._body._range_of_motion import RangeOfMotion as RangeOfMotion
from ._body._range_of_motion import RangeOfMotionWarning as RangeOfMotionWarning
from ._body._strength import AbstractStrength as AbstractStrength
from ._body._strength import ChaffinStrength as ChaffinStrength
from ._body._strength import ScaledStrength as ScaledStrength
from ._fatigue._ma import AbstractFatigueModel as AbstractFatigueModel
from ._fatigue._ma import Ma2009 as Ma2009
from ._fatigue._ma import MaRecovery as MaRecovery
from ._fatigue._three_compartment import ThreeCompartment as ThreeCompartment
from ._fit._data import CapacityData as CapacityData
from ._fit._data import EnduranceData as EnduranceData
from ._fit._fit import FitResult as FitResult
from ._fit._fit import fit as fit
from ._hierarchical._fit_population import fit_population as fit_population
from ._hierarchical._independent import independent_fits as independent_fits
from ._hierarchical._result import PopulationFit as PopulationFit
from ._hierarchical._result import Posterior as Posterior
from ._layout import LayoutResult as LayoutResult
from ._layout import optimize_layout as optimize_layout
from ._population._distributions import AbstractDistribution as AbstractDistribution
from ._population._distributions import LogNormal as LogNormal
from ._population._distributions import Normal as Normal
from ._population._distributions import PosteriorPredictive as PosteriorPredictive
from ._population._distributions import Uniform as Uniform
from ._population._population import Population as Population
from ._population._population import PopulationMix as PopulationMix
from ._population._population import population_from_table as population_from_table
from ._population._risk import PopulationRisk as PopulationRisk
from ._population._risk import population_risk as population_risk
from ._rest._design import RestDesign as RestDesign
from ._rest._design import design_rest as design_rest
from ._solve import RESULTS as RESULTS
from ._solve import Simulation as Simulation
from ._solve import Summary as Summary
from ._solve import Tolerances as Tolerances
from ._solve import capacity_at as capacity_at
from ._solve import check_inputs as check_inputs
from ._solve import endurance_time as endurance_time
from ._solve import periodic_summary as periodic_summary
from ._solve import simulate as simulate
from ._sweep._sweep import SweepResult as SweepResult
from ._sweep._sweep import sweep as sweep
from ._task._assignment import Assignment as Assignment
from ._task._groups import GROUPS as GROUPS
from ._task._groups import JOINTS as JOINTS
from ._task._trajectory import Task as Task
from ._task._trajectory import lunch_break as lunch_break
from ._task._trajectory import paper_task as paper_task
from ._task._trajectory import rest_schedule as rest_schedule
from ._validation import Float32Warning as Float32Warning

try:
    __version__ = _metadata.version("jaxfatigue")
except _metadata.PackageNotFoundError:  # a source tree that is not installed
    __version__ = "0+unknown"

"""jaxfatigue: differentiable muscle-fatigue prediction for repetitive push/pull work.

The public API: what a user builds on. Figures are in `jaxfatigue.plotting`, the report in
`jaxfatigue.reporting`; everything else is private (ARCHITECTURE.md).
"""

import importlib.metadata as _metadata

from ._body._anthropometry import Arm as Arm
from ._body._anthropometry import Operator as Operator
from ._body._anthropometry import Segment as Segment
from ._body._anthropometry import shoulder_height as shoulder_height
from ._body._anthropometry import winter_operator as winter_operator
from ._body._dynamics import closed_form_dynamics as closed_form_dynamics
from ._body._dynamics import inverse_dynamics as inverse_dynamics
from ._body._dynamics import kinetic_energy as kinetic_energy
from ._body._dynamics import lagrangian as lagrangian
from ._body._dynamics import potential_energy as potential_energy
from ._body._kinematics import JointState as JointState
from ._body._kinematics import dh_forward_kinematics as dh_forward_kinematics
from ._body._kinematics import elbow_position as elbow_position
from ._body._kinematics import forward_kinematics as forward_kinematics
from ._body._kinematics import inverse_kinematics as inverse_kinematics
from ._body._kinematics import is_reachable as is_reachable
from ._body._kinematics import jacobian as jacobian
from ._body._kinematics import joint_motion as joint_motion
from ._body._kinematics import reach_bounds as reach_bounds
from ._body._range_of_motion import RangeOfMotion as RangeOfMotion
from ._body._range_of_motion import RangeOfMotionWarning as RangeOfMotionWarning
from ._body._strength import AbstractStrength as AbstractStrength
from ._body._strength import ChaffinStrength as ChaffinStrength
from ._body._strength import ScaledStrength as ScaledStrength
from ._fatigue._ma import AbstractFatigueModel as AbstractFatigueModel
from ._fatigue._ma import Ma2009 as Ma2009
from ._fatigue._ma import MaRecovery as MaRecovery
from ._fatigue._ma import ma_remaining_fraction as ma_remaining_fraction
from ._fatigue._models import MODELS as MODELS
from ._fatigue._models import ModelInfo as ModelInfo
from ._fatigue._models import get_model as get_model
from ._fatigue._three_compartment import CompartmentState as CompartmentState
from ._fatigue._three_compartment import ThreeCompartment as ThreeCompartment
from ._fatigue._three_compartment import (
    three_compartment_endurance_time as three_compartment_endurance_time,
)
from ._fit._data import CapacityData as CapacityData
from ._fit._data import DataFileError as DataFileError
from ._fit._data import EnduranceData as EnduranceData
from ._fit._data import load_capacity as load_capacity
from ._fit._data import load_data as load_data
from ._fit._data import load_endurance as load_endurance
from ._fit._fit import FitResult as FitResult
from ._fit._fit import fit as fit
from ._hierarchical._fit_population import fit_population as fit_population
from ._hierarchical._independent import independent_fits as independent_fits
from ._hierarchical._result import EnduranceCurves as EnduranceCurves
from ._hierarchical._result import PopulationFit as PopulationFit
from ._hierarchical._result import Posterior as Posterior
from ._hierarchical._result import load_posterior as load_posterior
from ._io import OutputError as OutputError
from ._io import atomic_write as atomic_write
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
from ._solve._capacity import capacity_at as capacity_at
from ._solve._endurance import endurance_time as endurance_time
from ._solve._periodic import periodic_summary as periodic_summary
from ._solve._simulate import GROUPS as GROUPS
from ._solve._simulate import JOINTS as JOINTS
from ._solve._simulate import Simulation as Simulation
from ._solve._simulate import check_inputs as check_inputs
from ._solve._simulate import simulate as simulate
from ._solve._summary import RESULTS as RESULTS
from ._solve._summary import PeriodicSummary as PeriodicSummary
from ._solve._summary import Summary as Summary
from ._sweep._sweep import SweepResult as SweepResult
from ._sweep._sweep import sweep as sweep
from ._task._trajectory import HandState as HandState
from ._task._trajectory import Task as Task
from ._task._trajectory import cubic_time_law as cubic_time_law
from ._task._trajectory import hand_state as hand_state
from ._task._trajectory import lunch_break as lunch_break
from ._task._trajectory import num_phases as num_phases
from ._task._trajectory import paper_task as paper_task
from ._task._trajectory import rest_schedule as rest_schedule
from ._validation import Float32Warning as Float32Warning

try:
    __version__ = _metadata.version("jaxfatigue")
except _metadata.PackageNotFoundError:  # a source tree that is not installed
    __version__ = "0+unknown"

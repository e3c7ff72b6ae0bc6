"""Solve engines, one folder each: `ode/` (diffrax: simulate, capacity, endurance),
`periodic/` (Ma's models exactly, from one cycle), `piecewise/` (the 3CC family exactly),
`samples/` (what the exact engines share); `_summary` (the one result type and its failure
vocabulary) and `_engine` (defaults, the phase budget, which engine a model takes) serve all.

This module is the engines' internal API: the other layers import from `jaxfatigue._solve`
only (`tests/test_imports.py`), never from a module inside it."""

from ._engine import MAX_PHASES as MAX_PHASES
from ._summary import FLAG_BODY as FLAG_BODY
from ._summary import FLAG_DURATION as FLAG_DURATION
from ._summary import FLAG_FINITE as FLAG_FINITE
from ._summary import FLAG_FORCE as FLAG_FORCE
from ._summary import FLAG_LUNCH as FLAG_LUNCH
from ._summary import FLAG_MODEL as FLAG_MODEL
from ._summary import FLAG_MVC as FLAG_MVC
from ._summary import FLAG_P0 as FLAG_P0
from ._summary import FLAG_PATH as FLAG_PATH
from ._summary import FLAG_PF as FLAG_PF
from ._summary import FLAG_ROM as FLAG_ROM
from ._summary import FLAG_ROOTS as FLAG_ROOTS
from ._summary import RESULT_FLAGS as RESULT_FLAGS
from ._summary import RESULTS as RESULTS
from ._summary import Summary as Summary
from ._summary import raise_flags as raise_flags
from .ode._capacity import capacity_at as capacity_at
from .ode._capacity import capacity_at_compiled as capacity_at_compiled
from .ode._endurance import DEFAULT_HORIZON as DEFAULT_HORIZON
from .ode._endurance import DEFAULT_MAX_STEPS as DEFAULT_MAX_STEPS
from .ode._endurance import JOINT_INDEX as JOINT_INDEX
from .ode._endurance import endurance_time as endurance_time
from .ode._endurance import endurance_time_compiled as endurance_time_compiled
from .ode._simulate import Simulation as Simulation
from .ode._simulate import check_inputs as check_inputs
from .ode._simulate import constant_mvc as constant_mvc
from .ode._simulate import piecewise_applies as piecewise_applies
from .ode._simulate import simulate as simulate
from .ode._simulate import simulate_compiled as simulate_compiled
from .ode._simulate import simulation_options as simulation_options
from .ode._tolerances import Tolerances as Tolerances
from .ode._tolerances import tolerance_options as tolerance_options
from .periodic._periodic import initial_constant_mvc as initial_constant_mvc
from .periodic._periodic import periodic_summary as periodic_summary
from .periodic._periodic import periodic_summary_unchecked as periodic_summary_unchecked
from .periodic._periodic import recovery_cycle as recovery_cycle
from .periodic._recovery_periodic import outcome as recovery_outcome
from .periodic._recovery_periodic import outcome_with_lunch as recovery_outcome_with_lunch
from .piecewise._compartment_path import regime_d as compartment_regime_d
from .piecewise._compartment_path import rest_table as compartment_rest_table
from .piecewise._compartment_path import tables as compartment_tables
from .samples._phase_samples import MAX_ROOTS as MAX_ROOTS
from .samples._phase_samples import NODES as NODES
from .samples._phase_samples import PIECES as PIECES
from .samples._quadrature import lobatto_tables as lobatto_tables

"""The fatigue models' building blocks: Ma's closed form, the three-compartment model's
state and closed-form endurance, and the registry of models by name (the names the CLI and
TOML files use; Python code passes model objects, [`jaxfatigue.Ma2009`][] etc.).
"""

from ._fatigue._ma import ma_remaining_fraction as ma_remaining_fraction
from ._fatigue._models import MODELS as MODELS
from ._fatigue._models import ModelInfo as ModelInfo
from ._fatigue._models import get_model as get_model
from ._fatigue._models import registry_entry as registry_entry
from ._fatigue._three_compartment import CompartmentState as CompartmentState
from ._fatigue._three_compartment import (
    three_compartment_endurance_time as three_compartment_endurance_time,
)

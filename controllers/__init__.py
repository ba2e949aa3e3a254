"""The experts: the paper's NMPFC and the classic potential field, behind one protocol."""

__distribution__ = "nmpfc-tracking"  # read by train.check_package_names

from controllers import nmpfc
from controllers.nmpfc import *  # noqa: F403 - the NMPFC's public names (nmpfc.__all__)
from controllers.planning import DistanceFields, PlannerConfig, build_fields
from controllers.potential_field import PotentialField, PotentialFieldConfig
from controllers.protocol import (
    Controller,
    Policy,
    PredictCall,
    RandomPolicy,
    ZeroPolicy,
    run_per_agent,
)
from controllers.search import SearchConfig

__all__ = [
    "Controller",
    "DistanceFields",
    "PlannerConfig",
    "Policy",
    "PredictCall",
    "PotentialField",
    "PotentialFieldConfig",
    "RandomPolicy",
    "SearchConfig",
    "ZeroPolicy",
    "build_fields",
    "run_per_agent",
]
__all__ += nmpfc.__all__

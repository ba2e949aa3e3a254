"""The experts: the paper's NMPFC and the classic potential field, behind one protocol."""

__distribution__ = "nmpfc-tracking"  # read by train.check_package_names

from controllers.nmpfc import (
    NMPFC,
    BatchSolveResult,
    NMPFCConfig,
    NMPFCState,
    NMPFCStats,
    SolveResult,
)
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
    "NMPFC",
    "BatchSolveResult",
    "Controller",
    "DistanceFields",
    "NMPFCConfig",
    "NMPFCState",
    "NMPFCStats",
    "PlannerConfig",
    "Policy",
    "PredictCall",
    "PotentialField",
    "PotentialFieldConfig",
    "RandomPolicy",
    "SearchConfig",
    "SolveResult",
    "ZeroPolicy",
    "build_fields",
    "run_per_agent",
]

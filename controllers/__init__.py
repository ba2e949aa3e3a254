"""The experts: the paper's NMPFC and the classic potential field, behind one protocol."""

from controllers.nmpfc import NMPFC, BatchSolveResult, NMPFCConfig, NMPFCStats, SolveResult
from controllers.potential_field import PotentialField, PotentialFieldConfig
from controllers.protocol import Controller, RandomPolicy, ZeroPolicy, run_per_agent

__all__ = [
    "NMPFC",
    "BatchSolveResult",
    "Controller",
    "NMPFCConfig",
    "NMPFCStats",
    "PotentialField",
    "PotentialFieldConfig",
    "RandomPolicy",
    "SolveResult",
    "ZeroPolicy",
    "run_per_agent",
]

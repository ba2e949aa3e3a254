"""The NMPFC expert, split like do-mpc and acados: predictor, cost, solver, controller."""

from controllers.nmpfc.controller import (
    NMPFC,
    BatchSolveResult,
    NMPFCConfig,
    NMPFCState,
    NMPFCStats,
    SolveResult,
)

__all__ = ["NMPFC", "BatchSolveResult", "NMPFCConfig", "NMPFCState", "NMPFCStats", "SolveResult"]

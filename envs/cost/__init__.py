"""The cost of eq. (1): one equation for the env's reward and the NMPFC expert's objective.

- :mod:`envs.cost.params`: :class:`CostParams` (weights, distances, protection zones) and
  :func:`compile_cost`, which packs them once into the typed record compiled code reads;
- :mod:`envs.cost.terms`: each term as a compiled function of one state;
- :mod:`envs.cost.stage`: the one stage kernel (:func:`stage_values`) and the one
  protection-zone switch (:func:`zone_weights`); the env's reward (:func:`team_weighted_terms`)
  and the NMPFC (:mod:`controllers.nmpfc.cost`) are both built on them.

The env owns the equation; controllers import it from here.
"""

from __future__ import annotations

from envs.cost.params import (
    AVOIDANCE_FORMS,
    COST_RECORD,
    OBSTACLE_AGGREGATES,
    TERM_KEYS,
    AvoidanceForm,
    CostParams,
    ObstacleAggregate,
    compile_cost,
)
from envs.cost.stage import stage_values, switched_weights, team_weighted_terms, zone_weights
from envs.cost.terms import mate_clearance

__all__ = [
    "AVOIDANCE_FORMS",
    "COST_RECORD",
    "OBSTACLE_AGGREGATES",
    "TERM_KEYS",
    "AvoidanceForm",
    "CostParams",
    "ObstacleAggregate",
    "compile_cost",
    "mate_clearance",
    "stage_values",
    "switched_weights",
    "team_weighted_terms",
    "zone_weights",
]

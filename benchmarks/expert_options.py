"""The expert options the result tables share (``expert_table.py``, ``navigation_table.py``).

Each field left at None keeps the expert's own default (:class:`NMPFCConfig`, and
``EXPERT_PLANNER`` for the planner), never the reward's: the tables run the expert as it ships
unless an option is given.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import Any, Literal

from controllers.nmpfc.config import EXPERT_PLANNER
from envs.cost import ObstacleAggregate


@dataclass(frozen=True, kw_only=True)
class ExpertOptions:
    obstacle_aggregate: ObstacleAggregate | None = None
    """The NMPFC's obstacle term over the capsules (``NMPFCConfig.obstacle_aggregate``: sum,
    nearest); None keeps the expert's default."""
    target_clearance_m: float | None = None
    """D_T of the NMPFC's obstacle term on the target (``NMPFCConfig.target_clearance_m``, m);
    None keeps the expert's default."""
    target_clearance_gain: float | None = None
    """Factor on the target's share of Ob (``NMPFCConfig.target_clearance_gain``); None keeps
    the expert's default."""
    obstacle_weight: float | None = None
    """lambda_4 of the NMPFC's obstacle term (``NMPFCConfig.obstacle_weight``); None keeps the
    expert's default."""
    information_balance: float | None = None
    """kappa of the NMPFC (``NMPFCConfig.information_balance``); None keeps its default."""
    zone_switch: Literal["now", "predicted"] | None = None
    """Where the NMPFC's protection zones switch (``NMPFCConfig.zone_switch``: once per solve
    from the clearances now, or at every predicted state); None keeps the expert's default."""
    zone_ramp_m: float | None = None
    """The depth over which the NMPFC's zone factors grow to their full value
    (``NMPFCConfig.zone_ramp_m``, m; 0: the paper's switch); None keeps the expert's default."""
    still_effort_weight: float | None = None
    """The NMPFC's effort weight while its target is still
    (``NMPFCConfig.still_effort_weight``); None keeps the expert's default."""
    orbit_coordinates: bool | None = None
    """Whether the NMPFC searches the yaw rate in orbit coordinates
    (``NMPFCConfig.orbit_coordinates``); None keeps the expert's default."""
    field_boundary: bool | None = None
    """Whether the planner treats the field's edge as a wall (``PlannerConfig.field_boundary``
    of the expert's planner, which does by default); None keeps the expert's planner."""

    def expert_options(self) -> dict[str, Any]:
        """The options given, by name (the None ones left out)."""
        names = [f.name for f in fields(ExpertOptions)]
        return {name: getattr(self, name) for name in names if getattr(self, name) is not None}

    def expert_overrides(self) -> dict[str, Any]:
        """The given options as :meth:`NMPFC.from_env` overrides."""
        overrides = self.expert_options()
        if "field_boundary" in overrides:
            overrides["planner"] = replace(
                EXPERT_PLANNER, field_boundary=overrides.pop("field_boundary")
            )
        return overrides

    def expert_label(self) -> str:
        """The given options for a row's label, e.g. ``obstacle_weight 500.0`` (empty: none)."""
        return ", ".join(f"{name} {value}" for name, value in self.expert_options().items())

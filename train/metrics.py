"""Episode metrics, as defined in DESIGN.md section 6.

- contact: a physical touch reported by pymunk (robot-obstacle, robot-robot, robot-target).
- converged: every robot within ``distance_tolerance_m`` (0.15 m) of D_val from the target and the
  bearings spread within ``spread_tolerance_deg`` (20 degrees) of the ideal spread, held for
  ``hold_s`` (1 s).
- success: converged before the time limit with no contact in the episode.

The ideal spread: the camera noise is symmetric under a half turn, so the merged covariance only
depends on the bearings modulo 180 degrees and is smallest when the N lines of sight are evenly
spaced, 180/N degrees apart (perpendicular for two robots). The spread error is the largest
deviation of the sorted, circular gaps between bearings (mod 180) from 180/N.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from envs.physics import CONTACT_KINDS


@dataclass(frozen=True, kw_only=True)
class ConvergenceCriteria:
    """Thresholds of the convergence test."""

    distance_tolerance_m: float = 0.15
    """Largest allowed abs(distance - D_val) for every robot (m)."""
    spread_tolerance_deg: float = 20.0
    """Largest allowed deviation of the bearing gaps from the ideal spread (deg)."""
    hold_s: float = 1.0
    """How long both conditions must hold (s)."""

    def __post_init__(self) -> None:
        for name in ("distance_tolerance_m", "spread_tolerance_deg", "hold_s"):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0:
                raise ValueError(f"ConvergenceCriteria.{name} must be positive, got {value!r}")


def spread_error_deg(bearings_rad: NDArray[np.float64]) -> float:
    """Largest deviation (deg) of the gaps between bearings, taken mod 180 deg, from 180/N."""
    n = len(bearings_rad)
    if n < 2:
        return 0.0
    lines = np.sort(np.mod(bearings_rad, np.pi))
    gaps = np.diff(np.concatenate([lines, lines[:1] + np.pi]))
    return float(np.degrees(np.max(np.abs(gaps - np.pi / n))))


@dataclass
class EpisodeRecord:
    """What one episode produced, step by step (arrays over steps, robots)."""

    scenario: str
    seed: int
    period_s: float
    distance_m: list[NDArray[np.float64]] = field(default_factory=list)
    bearing_rad: list[NDArray[np.float64]] = field(default_factory=list)
    contacts: list[NDArray[np.int64]] = field(default_factory=list)
    """Per step: ``(N, 3)`` counts keyed robot_obstacle, robot_robot, robot_target."""
    visible: list[NDArray[np.bool_]] = field(default_factory=list)
    merged_covariance_det: list[float] = field(default_factory=list)
    cost_terms: list[NDArray[np.float64]] = field(default_factory=list)
    robot_xy: list[NDArray[np.float64]] = field(default_factory=list)
    target_xy: list[NDArray[np.float64]] = field(default_factory=list)
    action_time_s: list[float] = field(default_factory=list)
    mate_clearance_m: list[float] = field(default_factory=list)
    """Per step: the smallest surface-to-surface gap between two robots (inf for one robot)."""
    obstacle_clearance_m: list[float] = field(default_factory=list)
    """Per step: the smallest gap between a robot and an obstacle (m)."""


@dataclass(frozen=True)
class EpisodeSummary:
    """The metrics of one episode."""

    seed: int
    success: bool
    converged: bool
    time_to_converge_s: float | None
    distance_error_m: float | None
    contacts: dict[str, int]
    any_contact: bool
    logdet_cov_mean: float
    target_seen_fraction: float
    min_mate_clearance_m: float
    min_obstacle_clearance_m: float


def summarise(
    record: EpisodeRecord, desired_distance_m: float, criteria: ConvergenceCriteria
) -> EpisodeSummary:
    """Metrics of one episode from its record."""
    distance = np.asarray(record.distance_m)
    bearings = np.asarray(record.bearing_rad)
    close = np.all(np.abs(distance - desired_distance_m) <= criteria.distance_tolerance_m, axis=1)
    spread = np.array([spread_error_deg(b) for b in bearings]) <= criteria.spread_tolerance_deg
    ok = close & spread
    hold_steps = max(1, int(round(criteria.hold_s / record.period_s)))
    converged_at: int | None = None
    run = 0
    for step, good in enumerate(ok):
        run = run + 1 if good else 0
        if run >= hold_steps:
            converged_at = step - hold_steps + 1
            break
    contacts = np.asarray(record.contacts)
    # A robot-step with a contact of a kind counts once, however many shapes it touches.
    by_kind = (contacts > 0).sum(axis=(0, 1))
    contact_counts = {k: int(v) for k, v in zip(CONTACT_KINDS, by_kind, strict=True)}
    any_contact = bool(by_kind.sum() > 0)
    error = None
    if converged_at is not None:
        error = float(np.mean(np.abs(distance[converged_at:] - desired_distance_m)))
    dets = np.maximum(np.asarray(record.merged_covariance_det), 1e-300)
    return EpisodeSummary(
        seed=record.seed,
        success=converged_at is not None and not any_contact,
        converged=converged_at is not None,
        time_to_converge_s=None if converged_at is None else converged_at * record.period_s,
        distance_error_m=error,
        contacts=contact_counts,
        any_contact=any_contact,
        logdet_cov_mean=float(np.mean(np.log(dets))),
        target_seen_fraction=float(np.mean(np.any(np.asarray(record.visible), axis=1))),
        min_mate_clearance_m=float(np.min(record.mate_clearance_m)),
        min_obstacle_clearance_m=float(np.min(record.obstacle_clearance_m)),
    )


def aggregate(summaries: list[EpisodeSummary], action_times_s: list[float]) -> dict[str, object]:
    """The evaluation JSON: the same keys for every policy."""
    times = [s.time_to_converge_s for s in summaries if s.time_to_converge_s is not None]
    errors = [s.distance_error_m for s in summaries if s.distance_error_m is not None]
    ms = np.asarray(action_times_s) * 1e3
    n = len(summaries)
    return {
        "episodes": n,
        "success_rate": float(np.mean([s.success for s in summaries])) if n else 0.0,
        "converged_rate": float(np.mean([s.converged for s in summaries])) if n else 0.0,
        "contacts": {
            k: float(np.mean([s.contacts[k] for s in summaries])) if n else 0.0
            for k in CONTACT_KINDS
        },
        "episodes_with_contact": int(sum(s.any_contact for s in summaries)),
        "time_to_converge_s": {
            "mean": float(np.mean(times)) if times else None,
            "median": float(np.median(times)) if times else None,
        },
        "distance_error_m": float(np.mean(errors)) if errors else None,
        "logdet_cov_mean": float(np.mean([s.logdet_cov_mean for s in summaries])) if n else None,
        "target_seen_fraction": (
            float(np.mean([s.target_seen_fraction for s in summaries])) if n else None
        ),
        "action_time_ms": {
            "median": float(np.median(ms)) if len(ms) else None,
            "p95": float(np.percentile(ms, 95)) if len(ms) else None,
        },
        "min_mate_clearance_m": _finite_min([s.min_mate_clearance_m for s in summaries]),
        "min_obstacle_clearance_m": _finite_min([s.min_obstacle_clearance_m for s in summaries]),
        "failed_seeds": [s.seed for s in summaries if not s.success],
    }


def _finite_min(values: list[float]) -> float | None:
    """The smallest value, or None when there is none (e.g. a one-robot team has no mates)."""
    finite = [v for v in values if np.isfinite(v)]
    return float(min(finite)) if finite else None

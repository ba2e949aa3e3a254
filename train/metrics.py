"""Episode metrics, as defined in DESIGN.md section 6.

- contact: a physical touch reported by pymunk (robot-obstacle, robot-robot, robot-target).
- covariance efficiency: ``det_opt / det(Sigma_merged)`` at the robots' true positions, where
  ``det_opt`` is the smallest determinant the same robots could reach by moving round the target
  at their current distances (:func:`covariance_efficiency`).
- converged: every robot within ``distance_tolerance_m`` (0.15 m) of D_val from the target and
  covariance efficiency at least ``min_efficiency`` (0.95), held for ``hold_s`` (1 s).
- success: converged before the time limit with no contact in the episode.

Diagnostics that are not criteria: the spread error (how far the lines of sight are from being
evenly spaced 180/N degrees apart, one optimal layout among many), the share of the last
``final_window_s`` in which the convergence test holds (a 1 s hold can pass a transient), and, over
the last half of the episode, the path each robot drives and the spread of its commands (a team
at rest around a still ball should stand still).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from envs.info_keys import CONTACT_KINDS
from envs.sensing import NoiseModel

AT_REST_PATH_GOAL_M = 0.5
"""The most one robot should drive in the last half of an episode round a still ball (m): the
goal the evaluation JSON counts episodes against (``path_at_rest_m.episodes_over_goal``, and
``path_at_rest_m.over_goal``: the path of each of those episodes by its seed)."""


@dataclass(frozen=True, kw_only=True)
class ConvergenceCriteria:
    """Thresholds of the convergence test."""

    distance_tolerance_m: float = 0.15
    """Largest allowed abs(distance - D_val) for every robot (m)."""
    min_efficiency: float = 0.95
    """Smallest allowed covariance efficiency (dimensionless, in (0, 1])."""
    hold_s: float = 1.0
    """How long both conditions must hold (s)."""
    final_window_s: float = 5.0
    """Length of the episode's end over which the share of steps meeting the test is reported
    (s)."""

    def __post_init__(self) -> None:
        for name in ("distance_tolerance_m", "hold_s", "final_window_s"):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0:
                raise ValueError(f"ConvergenceCriteria.{name} must be positive, got {value!r}")
        if not 0.0 < self.min_efficiency <= 1.0:
            raise ValueError(
                f"ConvergenceCriteria.min_efficiency must be in (0, 1], got {self.min_efficiency!r}"
            )


def covariance_efficiency(
    distance_m: NDArray[np.float64], bearing_rad: NDArray[np.float64], noise: NoiseModel
) -> float:
    """``det_opt / det(Sigma_merged)`` of robots at these distances (m) and bearings (rad).

    Robot i adds information ``p_i = 1 / sr_i^2`` along its line of sight and ``q_i = 1 / st_i^2``
    across it, so the merged information has ``det = (T/2)^2 - |A|^2`` with
    ``T = sum(p_i + q_i)`` and ``A = sum(a_i exp(2j beta_i))``, ``a_i = (p_i - q_i) / 2``. Moving
    round the target changes only the angles of the ``a_i``: the smallest ``|A|`` they can make is
    zero when no ``|a_i|`` exceeds the sum of the others (the doubled bearings balance), else that
    excess (a lone robot, or one much nearer than the rest). ``det_opt`` follows from it.
    """
    radial, tangential = noise.std(np.asarray(distance_m, dtype=np.float64))
    along, across = 1.0 / radial**2, 1.0 / tangential**2
    half_total = 0.5 * float(np.sum(along + across))
    amplitude = 0.5 * np.abs(along - across)
    resultant = float(np.abs(np.sum(amplitude * np.exp(2j * np.asarray(bearing_rad)))))
    smallest = max(0.0, 2.0 * float(np.max(amplitude)) - float(np.sum(amplitude)))
    return (half_total**2 - resultant**2) / (half_total**2 - smallest**2)


def spread_error_deg(bearings_rad: NDArray[np.float64]) -> float:
    """Largest deviation (deg) of the gaps between bearings, taken mod 180 deg, from 180/N.

    A diagnostic only: evenly spaced lines of sight are one of many layouts of the best
    covariance (:func:`covariance_efficiency`).
    """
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
    cov_efficiency: list[float] = field(default_factory=list)
    """Per step: :func:`covariance_efficiency` at the true positions."""
    contacts: list[NDArray[np.int64]] = field(default_factory=list)
    """Per step: ``(N, 3)`` counts keyed robot_obstacle, robot_robot, robot_target."""
    visible: list[NDArray[np.bool_]] = field(default_factory=list)
    merged_covariance_det: list[float] = field(default_factory=list)
    cost_terms: list[NDArray[np.float64]] = field(default_factory=list)
    robot_xy: list[NDArray[np.float64]] = field(default_factory=list)
    target_xy: list[NDArray[np.float64]] = field(default_factory=list)
    actions: list[NDArray[np.float64]] = field(default_factory=list)
    """Per control step: ``(N, 3)`` normalised actions (one row fewer than the states)."""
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
    cov_efficiency_mean: float
    """Mean covariance efficiency over the whole episode."""
    cov_efficiency_min_converged: float | None
    """Smallest covariance efficiency from convergence on (None if never converged)."""
    final_window_share: float
    """Share of the steps of the last ``final_window_s`` meeting the convergence test."""
    spread_error_deg: float
    """Spread error at the last step (a diagnostic, not a criterion)."""
    path_at_rest_m: float
    """Largest path driven by one robot in the last half of the episode (m)."""
    command_std_at_rest: float
    """Standard deviation of the normalised commands over the last half of the episode, mean
    over robots and the three components."""
    missed: str | None
    """Why the episode failed: ``contact``, ``distance``, ``efficiency``, ``distance and
    efficiency`` (neither held alone for the hold time) or ``hold`` (each held, never together);
    None on success."""


def _first_hold(ok: NDArray[np.bool_], hold_steps: int) -> int | None:
    """First step of the first run of ``hold_steps`` True values (None if there is none)."""
    run = 0
    for step, good in enumerate(ok.tolist()):
        run = run + 1 if good else 0
        if run >= hold_steps:
            return step - hold_steps + 1
    return None


def summarise(
    record: EpisodeRecord, desired_distance_m: float, criteria: ConvergenceCriteria
) -> EpisodeSummary:
    """Metrics of one episode from its record."""
    distance = np.asarray(record.distance_m)
    efficiency = np.asarray(record.cov_efficiency)
    close = np.all(np.abs(distance - desired_distance_m) <= criteria.distance_tolerance_m, axis=1)
    informative = efficiency >= criteria.min_efficiency
    ok = close & informative
    hold_steps = max(1, int(round(criteria.hold_s / record.period_s)))
    converged_at = _first_hold(ok, hold_steps)
    contacts = np.asarray(record.contacts)
    # A robot-step with a contact of a kind counts once, however many shapes it touches.
    by_kind = (contacts > 0).sum(axis=(0, 1))
    contact_counts = {k: int(v) for k, v in zip(CONTACT_KINDS, by_kind, strict=True)}
    any_contact = bool(by_kind.sum() > 0)
    error = None
    if converged_at is not None:
        error = float(np.mean(np.abs(distance[converged_at:] - desired_distance_m)))
    missed = None
    if any_contact:
        missed = "contact"
    elif converged_at is None:
        distance_held = _first_hold(close, hold_steps) is not None
        efficiency_held = _first_hold(informative, hold_steps) is not None
        missed = (
            "hold"
            if distance_held and efficiency_held
            else "efficiency"
            if distance_held
            else "distance"
            if efficiency_held
            else "distance and efficiency"
        )
    window = max(1, int(round(criteria.final_window_s / record.period_s)))
    half = len(record.robot_xy) // 2
    xy = np.asarray(record.robot_xy)[half:]
    path = np.hypot(*np.diff(xy, axis=0).transpose(2, 0, 1)).sum(axis=0) if len(xy) > 1 else [0.0]
    actions = np.asarray(record.actions)[len(record.actions) // 2 :]
    command_std = float(np.mean(np.std(actions, axis=0))) if len(actions) > 1 else 0.0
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
        cov_efficiency_mean=float(np.mean(efficiency)),
        cov_efficiency_min_converged=(
            None if converged_at is None else float(np.min(efficiency[converged_at:]))
        ),
        final_window_share=float(np.mean(ok[-window:])),
        spread_error_deg=spread_error_deg(np.asarray(record.bearing_rad[-1])),
        path_at_rest_m=float(np.max(path)),
        command_std_at_rest=command_std,
        missed=missed,
    )


def aggregate(summaries: list[EpisodeSummary], action_times_s: list[float]) -> dict[str, object]:
    """The evaluation JSON: the same keys for every policy."""
    times = [s.time_to_converge_s for s in summaries if s.time_to_converge_s is not None]
    errors = [s.distance_error_m for s in summaries if s.distance_error_m is not None]
    ms = np.asarray(action_times_s) * 1e3
    n = len(summaries)
    restless = [s for s in summaries if s.path_at_rest_m > AT_REST_PATH_GOAL_M]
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
        "cov_efficiency": {
            "mean": _mean([s.cov_efficiency_mean for s in summaries]),
            "min": _finite_min(
                [
                    s.cov_efficiency_min_converged
                    for s in summaries
                    if s.cov_efficiency_min_converged is not None
                ]
            ),
        },
        "final_window_share": _mean([s.final_window_share for s in summaries]),
        "spread_error_deg": _mean([s.spread_error_deg for s in summaries]),
        "path_at_rest_m": {
            "mean": _mean([s.path_at_rest_m for s in summaries]),
            "max": _max([s.path_at_rest_m for s in summaries]),
            "goal_m": AT_REST_PATH_GOAL_M,
            "episodes_over_goal": len(restless),
            "over_goal": {str(s.seed): s.path_at_rest_m for s in restless},
        },
        "command_std_at_rest": {
            "mean": _mean([s.command_std_at_rest for s in summaries]),
            "max": _max([s.command_std_at_rest for s in summaries]),
        },
        "failed_seeds": [s.seed for s in summaries if not s.success],
        "missed": {str(s.seed): s.missed for s in summaries if s.missed is not None},
    }


def _mean(values: list[float]) -> float | None:
    return float(np.mean(values)) if values else None


def _max(values: list[float]) -> float | None:
    return float(np.max(values)) if values else None


def _finite_min(values: list[float]) -> float | None:
    """The smallest value, or None when there is none (e.g. a one-robot team has no mates)."""
    finite = [v for v in values if np.isfinite(v)]
    return float(min(finite)) if finite else None

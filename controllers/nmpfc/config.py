"""The NMPFC's own settings: horizons, the solver's, the distance term's path, the gates.

Its own module so that the predictor (:mod:`controllers.nmpfc.model`), the objective and the
policy (:mod:`controllers.nmpfc.controller`) can all read it without importing one another.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np

from controllers.nmpfc.solver import RpropSettings
from controllers.planning import PARKED_MATE_SPEED_MPS, PlannerConfig
from controllers.search import SearchConfig
from envs.cost import OBSTACLE_AGGREGATES, CostParams, ObstacleAggregate
from envs.validation import require, require_integers, require_positive

DISTANCE_PATHS: tuple[str, ...] = ("geodesic", "detour", "straight")
"""The distance term's paths (:attr:`NMPFCConfig.distance_path`)."""
ZONE_SWITCHES: tuple[str, ...] = ("now", "predicted")
"""Where the expert's protection zones switch (:attr:`NMPFCConfig.zone_switch`)."""
EXPERT_PLANNER = PlannerConfig(field_boundary=True, way_clearance_m=0.2)
"""The expert's planner (the default since 2026-12-24; ``PlannerConfig()`` before): the field's
boundary in the map (a robot that observes only its nearest walls is not led round a wall's end
outside the field), and a goal node only where the robot's disc keeps 0.2 m (the obstacle
protection radius) along its straight way to the ring, so that the field leads onto a door's
axis before the straight term takes over instead of leaving the robot beside a jamb."""
GRADIENTS: tuple[str, ...] = ("differences", "analytic")
"""How the solver gets the objective's gradient (:attr:`NMPFCConfig.gradient`)."""


@dataclass(frozen=True, kw_only=True)
class NMPFCConfig:
    """Horizons, cost and optimiser settings of the NMPFC; the world it commands (model,
    timing, radius, noise) is its :class:`envs.plant.Plant`."""

    cost: CostParams = field(default_factory=CostParams)
    """Weights and distances of eq. (1); the defaults are the paper's weights."""
    prediction_start: int = 1
    """N1: first predicted step summed in the cost (steps, 1-based)."""
    prediction_horizon: int = 7
    """Np: last predicted step summed in the cost (steps of ``control_period_s``)."""
    control_horizon: int = 2
    """Nc: controls optimised; the last one is held up to ``Np`` (steps)."""
    information_balance: float = 5.0
    """kappa: weight of the information balance, relative to the C weight lambda_a
    (dimensionless; see :mod:`controllers.nmpfc.cost`; 0: the paper's C alone). 5 since
    2026-12-24 (1 before): the spread is pulled harder than the walls' and mates' terms
    can hold it back in a maze."""
    position_coefficient: float | None = -0.7071
    """P_val of the expert's P term, in [-1, 1]; None takes ``cost.position_coefficient`` (the
    reward's). -0.7071 trails the target at +-45 degrees from its heading, where two robots'
    lines of sight are perpendicular; the reward's 0 puts them abeam on either side of the
    track, on one line of sight."""
    obstacle_aggregate: ObstacleAggregate | None = "nearest"
    """How the expert's Ob term combines the obstacles (:attr:`CostParams.obstacle_aggregate`);
    None takes ``cost.obstacle_aggregate`` (the reward's). ``"nearest"`` since
    2026-12-24 (None before): the nearest capsule alone, so that a corridor's two walls do not
    add up to a push no gap can answer."""
    obstacle_weight: float | None = 250.0
    """lambda_4 of the expert's Ob term; None takes ``cost.weight_obstacles`` (the reward's,
    the paper's 500). 250 since 2026-12-24 (None before).
    The linear term's slope is ``lambda_4 / D_O`` per metre of clearance; the paper's 500 /
    0.5 m exceeds D's 918 per metre, so the cost holds a robot D_O clear of a wall rather than
    on the ring where the ring passes closer than D_O to a wall. The protection zone still
    multiplies the weight inside ``obstacle_protection_m``."""
    target_clearance_m: float | None = 0.4
    """D_T of the expert's Ob term, the clearance from the robot's surface to the target's
    centre below which the target is penalised as an obstacle
    (:attr:`CostParams.target_clearance_m`, m; 0: none); None takes
    ``cost.target_clearance_m`` (the reward's, 0). 0.4 since 2026-12-24 (None before): a robot
    approaching a moving ball no longer cuts across its track."""
    target_clearance_gain: float | None = None
    """Factor on the target's share of the expert's Ob term
    (:attr:`CostParams.target_clearance_gain`): the share weighs gain x lambda_4; None takes
    ``cost.target_clearance_gain`` (1)."""
    obstacle_barrier_m: float | None = None
    """The expert's :attr:`CostParams.obstacle_barrier_m`: below this clearance its Ob slope is
    the protection zone's, as a term of the prediction (m); None takes the cost's (the
    reward's, 0: none)."""
    zone_ramp_m: float | None = 0.1
    """The expert's :attr:`CostParams.zone_ramp_m`, the depth over which a protection zone's
    factors grow to their full value by a smoothstep (m); None takes ``cost.zone_ramp_m`` (the
    reward's, 0: the paper's switch). 0.1 since 2026-12-25 (None before): a robot whose best
    place is at a zone's edge no longer chatters across it, the switch being read once per
    solve from the clearances where it stands (README, "The NMPFC expert", where the choice
    and its measurements are)."""
    zone_switch: Literal["now", "predicted"] = "now"
    """Where the protection zones switch the expert's weights: ``"now"``, once per solve from
    the clearances where the robot stands, for the whole horizon (the paper's reading); or
    ``"predicted"``, at every predicted state from that state's clearances, as the reward
    switches them at every state it scores. With a :attr:`zone_ramp_m` the predicted switch is
    continuous in the controls and the analytic gradient carries its slope, so the solve sees
    that driving into a zone raises its own repulsion: a robot whose best place is at a zone's
    edge can rest there, where the switch read once per solve toggles with the robot's own
    motion."""
    information_gate_m: float | None = None
    """Where set, a robot's C term (with its information balance) is off while its way to the
    ring, along its distance field from where it stands, is longer than the straight distance
    term by more than this (m; :attr:`Scene.path_excess_m`); None: always on. Information
    counts where the robot can see from: a robot still rounding a wall or queueing at a door
    that spreads out for a better layout on the ring stands beside its mate in the doorway.
    Only with ``distance_path="geodesic"`` (without a field the excess is 0)."""
    rprop_iterations: int = 20
    """iRprop- iterations per solve (each one batched cost call). On the V-shaped ``|.|``
    terms iRprop- halves a step only every second iteration (a sign change zeroes the
    gradient), so the budget sets how finely an equilibrium is resolved."""
    initial_step: float = 0.1
    """First iRprop- step of the stop and direction starts, as a fraction of each control's
    half range."""
    warm_initial_step: float = 0.03
    """First iRprop- step from the warm start (the previous plan shifted, or the last command
    held), fraction of each control's half range."""
    step_min: float = 1e-3
    """Smallest iRprop- step, fraction of the half range."""
    step_max: float = 1.0
    """Largest iRprop- step, fraction of the half range."""
    eta_plus: float = 1.2
    """Step growth while a gradient keeps its sign (> 1)."""
    eta_minus: float = 0.5
    """Step shrink on a gradient sign change (in (0, 1))."""
    fd_step: float = 1e-4
    """Central finite-difference spacing, fraction of the half range (``gradient`` =
    ``differences``)."""
    gradient: Literal["differences", "analytic"] = "analytic"
    """How iRprop- gets the objective's gradient: ``analytic`` (the default since the seventh
    session), the chain rule through the rollout and the terms (:mod:`controllers.nmpfc.gradient`,
    about three evaluations' work), or ``differences``, central differences of all ``2 n``
    perturbations (``2 n + 1`` evaluations an iteration), the default before it."""
    start_from_stop: bool = True
    """Also run iRprop- from the stop command, keeping the better result: fewer poor local
    minima."""
    direction_start_speed_mps: float = 0.75
    """Direction starts: moving forward, back, left and right at this speed over the control
    horizon (m/s; 0 disables them). The four are screened by their cost and the best one joins
    the warm start and the stop as an iRprop- start. From the warm start alone iRprop- can stay
    in a shallow basin where a slide along the ring would cost less, and a pair of robots stalls
    short of the best spread (the README's results compare the two)."""
    still_effort_weight: float | None = None
    """Around a still target (its velocity zero after the speed gate), the effort term measures
    the plan from the stop instead of from the last command, with this weight:
    ``lambda (|U_0| + |U_1 - U_0|)`` (None: the paper's ``|Delta U|`` with the cost's
    ``weight_effort``). The cost of a ring around a still ball is the same turned by any angle,
    so under ``|Delta U|`` a team that orbits the ball at a steady speed pays nothing for it;
    from the stop, every motion costs."""
    orbit_coordinates: bool = False
    """Search each control step's yaw rate as ``omega + v_n / D`` (D the cost's desired
    distance), with the box sheared alike (:mod:`controllers.nmpfc.solver`): a step in the
    lateral speed alone is then an orbit round a point D ahead, the motion that slides a robot
    along the ring facing the ball. In the plain controls the slide runs along a crease across
    two variables, where iRprop-'s steps, one variable at a time, stall short of it. The cost
    and the optimum are the same; only the path of the search changes."""
    all_starts_iterations: int = 2
    """iRprop- iterations run from every start; then only the best one continues. Set it to
    ``rprop_iterations`` to run all to the end (more cost evaluations)."""
    distance_path: Literal["geodesic", "detour", "straight"] = "geodesic"
    """How the distance term measures the way to the ring (choice, see
    :mod:`controllers.nmpfc.model`): ``geodesic`` along the shortest collision-free path through
    the obstacles the robot observes (:mod:`controllers.planning`), ``detour`` round the nearer
    end of the one obstacle blocking the straight way, ``straight`` the paper's form."""
    target_speed_gate_mps: float = 0.25
    """CTE target speeds below this are taken as a still target: the predictor holds the
    target where it is and the P term is off (m/s). The CTE's velocity of a still ball is noise,
    and a target predicted to drift with it drags the whole formation along."""
    mate_speed_gate_mps: float = PARKED_MATE_SPEED_MPS
    """Mates whose RTDB speed is below this are predicted to hold still (m/s; 0: every mate
    moves at its last known velocity, as in the paper). Near rest, a mate's small motion
    extrapolated over the horizon makes its neighbours dodge, and their dodging makes it dodge
    back: a team packed at the mate clearance (six on the ring) chatters and never settles."""
    still_mate_speed_gate_mps: float | None = 0.6
    """With a still target (its velocity taken as zero: below ``target_speed_gate_mps`` or
    within ``track_settle_s`` of the track's start), mates slower than this are predicted to
    hold still instead (m/s); None: ``mate_speed_gate_mps`` whatever the target does. Around a
    still ball the mates are settling, and a mate extrapolated at its last velocity, when the
    RTDB delivers it late, drags its neighbours along with it: the team circles the ball. With
    a moving ball the mates move with it and are extrapolated as before. 0.6 since
    2026-12-25 (None before); on validation seeds 0.8 cost five robots one episode of 20 and six
    twice the time to converge, and 1.0 for every target six robots their spread."""
    track_settle_s: float = 1.0
    """For this long after a track starts (the CTE's velocity starts with a large variance),
    :meth:`NMPFC.predict` takes the target as still whatever its estimated speed (s)."""
    still_target_smoothing_s: float = 1.0
    """Time constant of the low-pass filter :meth:`NMPFC.predict` applies to the estimated
    position of a still target (s; 0: none). At rest the optimum follows every millimetre of
    the CTE's estimate noise, and the robots drive without getting anywhere."""
    detour_margin_m: float = 0.3
    """Clearance the detour keeps from the end of the obstacle it rounds (m)."""
    planner: PlannerConfig = field(default_factory=lambda: EXPERT_PLANNER)
    """The distance field's grid and costs, for ``distance_path="geodesic"``:
    :data:`EXPERT_PLANNER` by default."""
    search: SearchConfig | None = field(default_factory=SearchConfig)
    """How :meth:`NMPFC.predict` searches while nobody has a track; ``None`` holds still
    instead."""
    obstacle_memory: int = 0
    """Capsules each robot remembers of the static ones it has observed (0: no memory). The
    planner's map then holds the remembered capsules it does not observe now, after the observed
    ones; the cost's obstacle term keeps the observed ones (:mod:`controllers.nmpfc.memory`)."""

    def __post_init__(self) -> None:
        for name, kind in (
            ("cost", CostParams),
            ("start_from_stop", bool),
            ("orbit_coordinates", bool),
            ("planner", PlannerConfig),
        ):
            if not isinstance(getattr(self, name), kind):
                raise ValueError(f"NMPFCConfig.{name} must be a {kind.__name__}")
        if self.distance_path not in DISTANCE_PATHS:
            raise ValueError(
                f"NMPFCConfig.distance_path must be one of {DISTANCE_PATHS}, "
                f"got {self.distance_path!r}"
            )
        if (
            self.obstacle_aggregate is not None
            and self.obstacle_aggregate not in OBSTACLE_AGGREGATES
        ):
            raise ValueError(
                f"NMPFCConfig.obstacle_aggregate must be None or one of {OBSTACLE_AGGREGATES}, "
                f"got {self.obstacle_aggregate!r}"
            )
        if self.zone_switch not in ZONE_SWITCHES:
            raise ValueError(
                f"NMPFCConfig.zone_switch must be one of {ZONE_SWITCHES}, got {self.zone_switch!r}"
            )
        if self.gradient not in GRADIENTS:
            raise ValueError(
                f"NMPFCConfig.gradient must be one of {GRADIENTS}, got {self.gradient!r}"
            )
        if self.search is not None and not isinstance(self.search, SearchConfig):
            raise ValueError("NMPFCConfig.search must be a SearchConfig or None")
        require_integers(self, ("obstacle_memory",), 0)
        require_integers(
            self,
            (
                "prediction_start",
                "prediction_horizon",
                "control_horizon",
                "rprop_iterations",
                "all_starts_iterations",
            ),
            1,
        )
        for name in ("prediction_start", "control_horizon"):
            if getattr(self, name) > self.prediction_horizon:
                raise ValueError(
                    f"NMPFCConfig.{name} must not exceed prediction_horizon "
                    f"({self.prediction_horizon}), got {getattr(self, name)!r}"
                )
        require_positive(
            self,
            "initial_step",
            "warm_initial_step",
            "step_min",
            "step_max",
            "fd_step",
            "detour_margin_m",
        )
        for name in (
            "target_speed_gate_mps",
            "mate_speed_gate_mps",
            "track_settle_s",
            "information_balance",
            "still_target_smoothing_s",
        ):
            value = getattr(self, name)
            if not isinstance(value, int | float) or not np.isfinite(value) or value < 0:
                raise ValueError(f"NMPFCConfig.{name} must be a non-negative number, got {value!r}")
        for name in (
            "obstacle_weight",
            "target_clearance_m",
            "target_clearance_gain",
            "information_gate_m",
            "still_mate_speed_gate_mps",
            "zone_ramp_m",
            "obstacle_barrier_m",
            "still_effort_weight",
        ):
            if getattr(self, name) is not None:
                require(self, name, lambda v: v >= 0, "None or a non-negative number")
        coefficient = self.position_coefficient
        if coefficient is not None and (
            not isinstance(coefficient, int | float) or not -1.0 <= coefficient <= 1.0
        ):
            raise ValueError(
                f"NMPFCConfig.position_coefficient must be None or in [-1, 1], got {coefficient!r}"
            )
        for name in ("initial_step", "warm_initial_step"):
            if not self.step_min <= getattr(self, name) <= self.step_max:
                raise ValueError(
                    f"NMPFCConfig.{name} must lie in [step_min, step_max], got "
                    f"{getattr(self, name)!r} not in [{self.step_min!r}, {self.step_max!r}]"
                )
        if not (isinstance(self.eta_plus, int | float) and self.eta_plus > 1):
            raise ValueError(f"NMPFCConfig.eta_plus must be > 1, got {self.eta_plus!r}")
        if not (isinstance(self.eta_minus, int | float) and 0 < self.eta_minus < 1):
            raise ValueError(f"NMPFCConfig.eta_minus must be in (0, 1), got {self.eta_minus!r}")
        speed = self.direction_start_speed_mps
        if not isinstance(speed, int | float) or not np.isfinite(speed) or speed < 0.0:
            raise ValueError(
                "NMPFCConfig.direction_start_speed_mps must be a non-negative number, "
                f"got {speed!r}"
            )

    @property
    def expert_cost(self) -> CostParams:
        """``cost`` with the expert's own P_val (:attr:`position_coefficient`), obstacle
        aggregate (:attr:`obstacle_aggregate`), Ob weight (:attr:`obstacle_weight`), target
        clearance (:attr:`target_clearance_m`) and its gain (:attr:`target_clearance_gain`) and
        zone ramp (:attr:`zone_ramp_m`) and barrier (:attr:`obstacle_barrier_m`), where they are
        set."""
        cost = self.cost
        if self.position_coefficient is not None:
            cost = replace(cost, position_coefficient=float(self.position_coefficient))
        if self.obstacle_aggregate is not None:
            cost = replace(cost, obstacle_aggregate=self.obstacle_aggregate)
        if self.obstacle_weight is not None:
            cost = replace(cost, weight_obstacles=float(self.obstacle_weight))
        if self.target_clearance_m is not None:
            cost = replace(cost, target_clearance_m=float(self.target_clearance_m))
        if self.target_clearance_gain is not None:
            cost = replace(cost, target_clearance_gain=float(self.target_clearance_gain))
        if self.zone_ramp_m is not None:
            cost = replace(cost, zone_ramp_m=float(self.zone_ramp_m))
        if self.obstacle_barrier_m is not None:
            cost = replace(cost, obstacle_barrier_m=float(self.obstacle_barrier_m))
        return cost

    @property
    def rprop(self) -> RpropSettings:
        return RpropSettings(
            iterations=self.rprop_iterations,
            initial_step=self.initial_step,
            warm_initial_step=self.warm_initial_step,
            step_min=self.step_min,
            step_max=self.step_max,
            eta_plus=self.eta_plus,
            eta_minus=self.eta_minus,
            fd_step=self.fd_step,
            all_starts_iterations=self.all_starts_iterations,
        )

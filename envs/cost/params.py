"""The weights and distances of eq. (1), and the one record compiled code reads them from.

:class:`CostParams` is the user's view: a frozen dataclass, validated field by field.
:func:`compile_cost` packs it once, with the camera noise the covariance term needs, into a numpy
structured record (:data:`COST_RECORD`): compiled kernels read its fields by name
(``cost.weights[t]``, ``cost.desired_distance_m``), so nothing downstream depends on the order
in which numbers were packed. A one-element structured array costs about as little to pass to a
compiled function as a float64 array (numba types it in C), its fields are loads at fixed
offsets, and kernels that take it can be cached; numba's structref and jitclass objects, and
NamedTuples, are typed in Python on every call (``benchmarks/bench_cost_record.py`` measures
the options).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np
from numpy.typing import NDArray

from envs.sensing import NoiseModel
from envs.validation import is_real_number, require

TERM_KEYS: tuple[str, ...] = ("C", "D", "Or", "P", "M", "Ob", "CE")
"""Cost term keys in the order of eq. (1): covariance, distance, orientation, position, mates,
obstacles, control effort."""

AvoidanceForm = Literal["linear", "inverse_square", "repulsive"]
AVOIDANCE_FORMS: tuple[AvoidanceForm, ...] = get_args(AvoidanceForm)
ObstacleAggregate = Literal["sum", "nearest"]
OBSTACLE_AGGREGATES: tuple[ObstacleAggregate, ...] = get_args(ObstacleAggregate)


@dataclass(frozen=True, kw_only=True)
class CostParams:
    """Weights and distances of eq. (1); defaults are the paper's weights (section 5)."""

    weight_covariance: float = 505.0
    """lambda_a, covariance term weight."""
    weight_distance: float = 918.0
    """lambda_0, distance term weight (per metre)."""
    weight_orientation: float = 297.0
    """lambda_1, orientation term weight (per radian)."""
    weight_position: float = 510.0
    """lambda_2, position term weight."""
    weight_mates: float = 500.0
    """lambda_3, mate avoidance weight."""
    weight_obstacles: float = 500.0
    """lambda_4, obstacle avoidance weight."""
    weight_effort: float = 5.0
    """lambda_5, control effort weight (per unit of |Delta U|, SI units)."""
    desired_distance_m: float = 1.0
    """D_val: distance to keep from the target, centre to centre (m)."""
    position_coefficient: float = 0.0
    """P_val in [-1, 1]: the term is zero when ``p_hat . v_hat = -P_val``, ``p_hat`` pointing from
    the robot to the target. With 0 robots sit across the target's track; for two robots -0.7071
    (trailing at +-45 degrees, 90 degrees apart) agrees with the covariance term better, see the
    README's results."""
    mate_distance_m: float = 0.5
    """D_M: clearance between robot surfaces below which mates are penalised (m)."""
    obstacle_distance_m: float = 0.5
    """D_O: clearance from robot surface to obstacle below which it is penalised (m)."""
    avoidance_form: AvoidanceForm = "linear"
    """Form of the M and Ob terms: ``linear`` (eq. 5, 6), ``inverse_square`` (eq. 4) or
    ``repulsive`` (eq. 2)."""
    obstacle_aggregate: ObstacleAggregate = "sum"
    """How Ob combines the obstacles: ``sum`` over every capsule (eq. 1), or ``nearest``, the
    penalty of the capsule of least clearance only (one obstacle region; ties: the first). Under
    ``sum`` two obstacles at ``D_O`` either side of a gap push twice as hard as one. The
    protection-zone switch reads every capsule either way."""
    target_clearance_m: float = 0.0
    """D_T: clearance from the robot's surface to the target's centre below which Ob also
    penalises the target, linearly, ``max(1 - c_T / D_T, 0)`` on top of the capsules' penalty
    (m; 0: no such term, eq. (1) as the paper writes it). The paper keeps the target away only
    through D; a robot that D, M or Ob drive past the ring at speed meets the ball. The env's
    reward leaves it at 0; the expert sets it (``NMPFCConfig.target_clearance_m``)."""
    target_clearance_gain: float = 1.0
    """Factor on the target's share of Ob (dimensionless): the share weighs
    ``target_clearance_gain * lambda_4``, so that lowering lambda_4 for the walls need not lower
    the target's guard with it (1: weighted as an obstacle)."""
    min_clearance_m: float = 0.02
    """Clearance floor for the inverse-square and repulsive forms (m)."""
    protection_zones: bool = True
    """Switch the weights when a mate or obstacle is inside its protection clearance."""
    mate_protection_m: float = 0.25
    """Clearance to a mate that triggers the mate protection zone (m)."""
    obstacle_protection_m: float = 0.2
    """Clearance to an obstacle that triggers the obstacle protection zone (m)."""
    attraction_cut: float = 0.1
    """Factor on C, D, Or, P weights inside a protection zone."""
    repulsion_boost: float = 10.0
    """Factor on the M (or Ob) weight inside its protection zone."""
    obstacle_barrier_m: float = 0.0
    """Clearance below which the Ob term's slope is ``repulsion_boost`` times its own, a state
    term the prediction sees (m; 0: none, the paper's cost): Ob gains ``(repulsion_boost - 1)
    max(barrier - c, 0) / D_O`` on each capsule it reads. The protection zone switches the
    same raise on from the clearance now, once per solve; where the ring passes inside a zone,
    a robot drawn to its edge toggles the switch and chatters across it at full command. A
    barrier a little outside the zone holds it at the barrier instead. Linear form only."""
    zone_ramp_m: float = 0.0
    """Depth inside a protection zone over which its factors grow from 1 to ``attraction_cut``
    and ``repulsion_boost`` (m; 0: the paper's switch, full at the zone's edge), along a
    smoothstep of the depth, flat at both ends. A switch read once per solve from the clearance
    now is a step in the cost that the robot's own motion toggles: where the ring passes inside
    a zone, a robot chatters across its edge at full speed. A ramp makes the step a slope, with
    no kink at the edge where a robot would rest against it."""
    static_target_speed_mps: float = 0.15
    """Target speed below which the position term is zero (m/s)."""

    def __post_init__(self) -> None:
        for name in (
            "weight_covariance",
            "weight_distance",
            "weight_orientation",
            "weight_position",
            "weight_mates",
            "weight_obstacles",
            "weight_effort",
            "static_target_speed_mps",
            "target_clearance_m",
            "target_clearance_gain",
        ):
            require(self, name, lambda v: v >= 0, "non-negative")
        for name in (
            "desired_distance_m",
            "mate_distance_m",
            "obstacle_distance_m",
            "min_clearance_m",
            "attraction_cut",
            "repulsion_boost",
        ):
            require(self, name, lambda v: v > 0, "positive")
        for name in (
            "mate_protection_m",
            "obstacle_protection_m",
            "zone_ramp_m",
            "obstacle_barrier_m",
        ):
            require(self, name, lambda v: v >= 0, "non-negative")
        require(self, "position_coefficient", lambda v: -1.0 <= v <= 1.0, "in [-1, 1]")
        for name, choices in (
            ("avoidance_form", AVOIDANCE_FORMS),
            ("obstacle_aggregate", OBSTACLE_AGGREGATES),
        ):
            if getattr(self, name) not in choices:
                raise ValueError(
                    f"CostParams.{name} must be one of {choices}, got {getattr(self, name)!r}"
                )

    @property
    def weights(self) -> NDArray[np.float64]:
        """Nominal weights in :data:`TERM_KEYS` order."""
        return np.array(
            [
                self.weight_covariance,
                self.weight_distance,
                self.weight_orientation,
                self.weight_position,
                self.weight_mates,
                self.weight_obstacles,
                self.weight_effort,
            ]
        )


COST_RECORD = np.dtype(
    [
        ("weights", np.float64, (len(TERM_KEYS),)),
        ("desired_distance_m", np.float64),
        ("position_coefficient", np.float64),
        ("static_target_speed_mps", np.float64),
        ("mate_distance_m", np.float64),
        ("obstacle_distance_m", np.float64),
        ("target_clearance_m", np.float64),
        ("target_clearance_gain", np.float64),
        ("min_clearance_m", np.float64),
        ("mate_protection_m", np.float64),
        ("obstacle_protection_m", np.float64),
        ("attraction_cut", np.float64),
        ("repulsion_boost", np.float64),
        ("zone_ramp_m", np.float64),
        ("obstacle_barrier_m", np.float64),
        ("single_robot_determinant", np.float64),
        ("noise_coefficients", np.float64, (4,)),
        ("information_balance", np.float64),
        ("avoidance_form", np.int64),
        ("obstacle_aggregate", np.int64),
        ("protection_zones", np.bool_),
        ("zones_predicted", np.bool_),
    ],
    align=True,
)
"""What compiled kernels read of the cost: :class:`CostParams`' fields (``avoidance_form`` and
``obstacle_aggregate`` as their indices in :data:`AVOIDANCE_FORMS` and
:data:`OBSTACLE_AGGREGATES`), the camera's :attr:`NoiseModel.coefficients` and the determinant
of one robot's observation covariance at ``D_val`` (the normaliser of C), and two of the
expert's own: its information-balance weight (0 for the env's reward, which has no such term)
and whether its protection zones switch at every predicted state (``zones_predicted``; the
reward switches them at every state it scores, so the flag is the expert's reading only)."""


def compile_cost(
    params: CostParams,
    noise: NoiseModel,
    information_balance: float = 0.0,
    zones_predicted: bool = False,
) -> NDArray[np.void]:
    """``params`` and ``noise`` as one :data:`COST_RECORD`, a one-element array.

    Args:
        params: the weights and distances.
        noise: the camera noise model behind the covariance term.
        information_balance: kappa, the weight of the information balance relative to C
            (:mod:`controllers.nmpfc.cost`); dimensionless, non-negative.
        zones_predicted: the expert's protection zones switch at every predicted state, from
            that state's clearances, instead of once per solve from the clearances now
            (:mod:`controllers.nmpfc.cost`).
    """
    if not is_real_number(information_balance) or information_balance < 0:
        raise ValueError(
            f"information_balance must be a non-negative number, got {information_balance!r}"
        )
    if not isinstance(zones_predicted, bool | np.bool_):
        raise ValueError(f"zones_predicted must be a bool, got {zones_predicted!r}")
    record = np.zeros(1, dtype=COST_RECORD)
    fields = record[0]
    fields["weights"] = params.weights
    for name in (
        "desired_distance_m",
        "position_coefficient",
        "static_target_speed_mps",
        "mate_distance_m",
        "obstacle_distance_m",
        "target_clearance_m",
        "target_clearance_gain",
        "min_clearance_m",
        "mate_protection_m",
        "obstacle_protection_m",
        "attraction_cut",
        "repulsion_boost",
        "zone_ramp_m",
        "obstacle_barrier_m",
    ):
        fields[name] = getattr(params, name)
    fields["single_robot_determinant"] = noise.single_robot_determinant(params.desired_distance_m)
    fields["noise_coefficients"] = noise.coefficients
    fields["information_balance"] = information_balance
    fields["avoidance_form"] = AVOIDANCE_FORMS.index(params.avoidance_form)
    fields["obstacle_aggregate"] = OBSTACLE_AGGREGATES.index(params.obstacle_aggregate)
    fields["protection_zones"] = params.protection_zones
    fields["zones_predicted"] = zones_predicted
    record.flags.writeable = False
    return record

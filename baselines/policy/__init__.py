"""Learned policies: an SB3 ``ActorCriticPolicy`` as a :class:`controllers.Controller`.

Three modules: :mod:`~baselines.policy.architecture` (the network and its observation scaler),
:mod:`~baselines.policy.checkpoint` (the weights-only ``.pt`` format) and
:mod:`~baselines.policy.learned` (:class:`LearnedPolicy`, the controller adapter). Every name
they export is importable from ``baselines.policy`` as well.
"""

from baselines.policy.architecture import (
    ACTION_SPACE,
    ACTIVATIONS,
    MIN_SCALE,
    SCALED_OBSERVATION_CLIP,
    ObservationScaler,
    PolicyArchitecture,
    action_gaussian,
    build_policy,
    observation_space,
)
from baselines.policy.checkpoint import (
    CHECKPOINT_VERSION,
    PICKLE_REFUSAL,
    Checkpoint,
    check_trained_layout,
    read_checkpoint,
    write_checkpoint,
)
from baselines.policy.learned import EnvLike, LearnedPolicy

__all__ = [
    "ACTION_SPACE",
    "ACTIVATIONS",
    "CHECKPOINT_VERSION",
    "Checkpoint",
    "EnvLike",
    "LearnedPolicy",
    "MIN_SCALE",
    "ObservationScaler",
    "PICKLE_REFUSAL",
    "PolicyArchitecture",
    "SCALED_OBSERVATION_CLIP",
    "action_gaussian",
    "build_policy",
    "check_trained_layout",
    "observation_space",
    "read_checkpoint",
    "write_checkpoint",
]

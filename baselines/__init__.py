"""Learned policies benchmarked against the NMPFC: behaviour cloning, DAgger, PPO.

Expert data come from :func:`roll_out` (the batched NMPFC labelling every robot of several
environments in lockstep) and are stored with :func:`save_demonstrations`. Every trained policy
is a :class:`LearnedPolicy` (an SB3 ``ActorCriticPolicy`` behind the
:class:`controllers.Controller` protocol); :mod:`baselines.registry` resolves a policy name or
file for an environment (:func:`make_controllers`, :func:`load_policy`). Command lines:
``python -m train collect|bc|dagger|ppo``.
"""

__distribution__ = "nmpfc-tracking"  # read by train.check_package_names

from baselines.bc import BCConfig, BCResult, EpochStats, split_episodes, train_bc
from baselines.dagger import DAggerConfig, DAggerResult, run_dagger
from baselines.dataset import (
    FORMAT_VERSION,
    Demonstrations,
    load_demonstrations,
    save_demonstrations,
)
from baselines.policy import (
    CHECKPOINT_VERSION,
    LearnedPolicy,
    ObservationScaler,
    PolicyArchitecture,
    build_policy,
)
from baselines.ppo import PPOConfig, chosen_vec_env, load_ppo, make_ppo, ppo_student, train_ppo
from baselines.registry import (
    NAMED_POLICIES,
    POLICY_FILES,
    check_policy,
    load_policy,
    make_controllers,
    policy_factory,
    policy_names,
)
from baselines.rllib import RLlibPolicy, RLlibPPOConfig, load_rllib_policy, train_rllib_ppo
from baselines.rollout import ExpertLabeller, roll_out

__all__ = [
    "BCConfig",
    "BCResult",
    "CHECKPOINT_VERSION",
    "NAMED_POLICIES",
    "POLICY_FILES",
    "DAggerConfig",
    "DAggerResult",
    "Demonstrations",
    "EpochStats",
    "ExpertLabeller",
    "FORMAT_VERSION",
    "LearnedPolicy",
    "ObservationScaler",
    "PPOConfig",
    "PolicyArchitecture",
    "RLlibPPOConfig",
    "RLlibPolicy",
    "build_policy",
    "check_policy",
    "load_demonstrations",
    "load_policy",
    "load_ppo",
    "load_rllib_policy",
    "chosen_vec_env",
    "make_controllers",
    "make_ppo",
    "policy_factory",
    "policy_names",
    "ppo_student",
    "roll_out",
    "run_dagger",
    "save_demonstrations",
    "split_episodes",
    "train_bc",
    "train_ppo",
    "train_rllib_ppo",
]

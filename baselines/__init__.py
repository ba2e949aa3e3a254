"""Learned policies benchmarked against the NMPFC: behaviour cloning, DAgger, PPO.

Expert data come from :func:`roll_out` (the batched NMPFC labelling every robot of several
environments in lockstep) and are stored with :func:`save_demonstrations`. Every trained policy
is a :class:`LearnedPolicy` (an SB3 ``ActorCriticPolicy`` behind the
:class:`controllers.Controller` protocol); :func:`load_policy` reads any of them back for an
environment. Command lines: ``python -m train collect|bc|dagger|ppo``.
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
from baselines.loading import load_policy
from baselines.policy import (
    CHECKPOINT_VERSION,
    LearnedPolicy,
    ObservationScaler,
    PolicyArchitecture,
    build_policy,
)
from baselines.ppo import PPOConfig, chosen_vec_env, load_ppo, make_ppo, ppo_student, train_ppo
from baselines.rllib import RLlibPolicy, RLlibPPOConfig, load_rllib_policy, train_rllib_ppo
from baselines.rollout import ExpertLabeller, roll_out

__all__ = [
    "BCConfig",
    "BCResult",
    "CHECKPOINT_VERSION",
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
    "load_demonstrations",
    "load_policy",
    "load_ppo",
    "load_rllib_policy",
    "chosen_vec_env",
    "make_ppo",
    "ppo_student",
    "roll_out",
    "run_dagger",
    "save_demonstrations",
    "split_episodes",
    "train_bc",
    "train_ppo",
    "train_rllib_ppo",
]

"""Multi-agent PPO with RLlib (Ray's new API stack), and its trained modules as controllers.

Everything RLlib-specific lives here. Ray is an optional extra (``pip install -e '.[ray]'``,
``make setup-ray``): this module imports without it and imports Ray only inside the functions
that need it, which raise ``ImportError`` naming the extra when it is missing.

:func:`train_rllib_ppo` trains PPO on the ``ParallelEnv`` through RLlib's
``ParallelPettingZooEnv`` wrapper, either with one RLModule shared by every robot (``shared``,
parameter sharing) or with one RLModule per robot (``per_robot``). The PPO settings that RLlib
and Stable-Baselines3 default differently follow SB3 (GAE lambda 0.95, clip 0.2, gradient norm
0.5, no KL penalty, an unclipped value loss, a state-independent log std), so that this PPO and
:mod:`baselines.ppo` differ by library rather than by recipe. Observations are not normalised.

A checkpoint is the directory RLlib's ``Algorithm.save_to_path`` writes, plus this project's
metadata file :data:`RLLIB_METADATA_FILE`:

==========================================  ==================================================
path in the checkpoint directory            content
==========================================  ==================================================
``nmpfc_tracking_rllib.json``               this project's metadata (below)
``rllib_checkpoint.json``, ``*.pkl``        RLlib's ``Algorithm`` (config and state)
``learner_group/learner/rl_module/<id>/``   one RLModule per module id, read by
                                            ``RLModule.from_checkpoint``
``env_runner/``                             the env runner's connector state
==========================================  ==================================================

The metadata (JSON, format version :data:`RLLIB_FORMAT_VERSION`) holds ``kind``
(``rllib_ppo``), ``scenario``, ``layout`` (:meth:`ObservationLayout.describe`; older ones hold
only its sizes and are read as layout version 1), ``policies`` (``shared`` or ``per_robot``),
``agent_to_module``, ``iterations``, ``episode_return_mean`` (one per iteration),
``env_steps``, ``timesteps``, ``config`` and ``ray_version``. :func:`load_rllib_policy` checks
it and returns one :class:`RLlibPolicy` per agent; acting needs torch and the RLlib classes,
not a Ray cluster. RLlib checkpoints are pickles: load only directories you trust.

Three modules: :mod:`~baselines.rllib.training` (:func:`train_rllib_ppo`),
:mod:`~baselines.rllib.checkpoint` (the metadata, :func:`load_rllib_policy`) and
:mod:`~baselines.rllib.policy` (:class:`RLlibPolicy`); every name they export is importable
from ``baselines.rllib`` as well.
"""

from baselines.rllib.checkpoint import (
    POLICY_MODES,
    RLLIB_FORMAT_VERSION,
    RLLIB_METADATA_FILE,
    SHARED_MODULE_ID,
    AgentsEnvLike,
    check_rllib_checkpoint,
    load_rllib_policy,
    read_rllib_metadata,
)
from baselines.rllib.policy import RLlibPolicy
from baselines.rllib.training import (
    ENV_NAME,
    RLlibPPOConfig,
    agent_to_module,
    build_rllib_ppo,
    make_rllib_env,
    train_rllib_ppo,
)

__all__ = [
    "ENV_NAME",
    "POLICY_MODES",
    "RLLIB_FORMAT_VERSION",
    "RLLIB_METADATA_FILE",
    "SHARED_MODULE_ID",
    "AgentsEnvLike",
    "RLlibPPOConfig",
    "RLlibPolicy",
    "agent_to_module",
    "build_rllib_ppo",
    "check_rllib_checkpoint",
    "load_rllib_policy",
    "make_rllib_env",
    "read_rllib_metadata",
    "train_rllib_ppo",
]

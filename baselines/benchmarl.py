"""The environment as a BenchMARL task: MAPPO, IPPO, MASAC... on any scenario, no user code.

Needs the ``marl`` extra (``pip install 'nmpfc-tracking[marl]'`` after torch; ``make setup-marl``)::

    from benchmarl.algorithms import MappoConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models.mlp import MlpConfig
    from baselines.benchmarl import TargetTrackingTask

    task = TargetTrackingTask.of("open_field", max_cycles=250)
    experiment = Experiment(task=task, algorithm_config=MappoConfig.get_from_yaml(),
                            model_config=MlpConfig.get_from_yaml(), seed=0,
                            config=ExperimentConfig.get_from_yaml())
    experiment.run()

The robots form one group, ``robot`` (TorchRL's default grouping of ``robot_<i>``), with
continuous actions. The task has a global state, ``env.state()`` (:mod:`envs.state`), which
MAPPO's critic and QMIX-style mixers take instead of concatenated observations. Infos reach
BenchMARL as ``("robot", "info", <key>)`` under the flat keys of :data:`envs.INFO_KEYS`.
:func:`mappo_experiment` builds a short MAPPO run on the CPU (``benchmarks/benchmarl_mappo.py``
runs it on a scenario and prints what it measured).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path
from typing import Any

from benchmarl.algorithms import MappoConfig
from benchmarl.environments.pettingzoo.common import PettingZooClass
from benchmarl.experiment import Experiment, ExperimentConfig
from benchmarl.models.mlp import MlpConfig
from torchrl.envs import EnvBase, PettingZooWrapper

from envs.env import TargetTrackingEnv
from envs.scenarios import ScenarioSpec

TASK_NAME = "target_tracking"


class TargetTrackingTask(PettingZooClass):  # type: ignore[misc]
    """A BenchMARL task on one scenario; ``config`` holds the env's keyword arguments.

    ``config`` keys: ``scenario`` (a name, JSON path or dict), ``max_cycles`` and ``n_robots``
    (None keeps the scenario's), as :func:`envs.target_tracking_v3.parallel_env` takes them.
    Plain values only, so BenchMARL can copy and log the task's config.
    """

    def __init__(self, name: str = TASK_NAME, config: dict[str, Any] | None = None) -> None:
        config = {"scenario": "open_field", "max_cycles": None, "n_robots": None, **(config or {})}
        unknown = sorted(set(config) - {"scenario", "max_cycles", "n_robots"})
        if unknown:
            raise ValueError(f"TargetTrackingTask config has unknown key(s) {unknown}")
        super().__init__(name=name, config=config)
        # Built once here so that a bad scenario fails now, naming the field, not in a worker.
        self._max_steps = TargetTrackingEnv(**config).max_steps

    @classmethod
    def of(
        cls,
        scenario: ScenarioSpec = "open_field",
        max_cycles: int | None = None,
        n_robots: int | None = None,
    ) -> TargetTrackingTask:
        """The task on ``scenario``, with PettingZoo's ``max_cycles`` and the team size."""
        return cls(config={"scenario": scenario, "max_cycles": max_cycles, "n_robots": n_robots})

    def get_env_fun(
        self,
        num_envs: int,
        continuous_actions: bool,
        seed: int | None,
        device: Any,
    ) -> Callable[[], EnvBase]:
        config = dict(self.config)

        def make() -> EnvBase:
            return PettingZooWrapper(
                TargetTrackingEnv(**config),
                return_state=True,
                use_mask=False,
                categorical_actions=True,
                seed=seed,
                device=device,
            )

        return make

    def supports_continuous_actions(self) -> bool:
        return True

    def supports_discrete_actions(self) -> bool:
        return False

    def has_state(self) -> bool:
        return True

    def has_render(self, env: EnvBase) -> bool:
        return False

    def max_steps(self, env: EnvBase) -> int:
        return self._max_steps

    @staticmethod
    def env_name() -> str:
        return "nmpfc_tracking"


def mappo_experiment(
    task: TargetTrackingTask,
    *,
    frames: int,
    frames_per_batch: int,
    minibatch_size: int,
    minibatch_iters: int,
    save_folder: Path,
    loggers: list[str],
    seed: int = 0,
) -> Experiment:
    """BenchMARL's MAPPO with its default models on ``task``, run on the CPU: no evaluation,
    rendering or checkpoints, only the ``loggers`` writing into ``save_folder``.

    Args:
        task: the task.
        frames: environment steps to collect (``max_n_frames``).
        frames_per_batch: environment steps per PPO iteration.
        minibatch_size: PPO minibatch size (environment steps).
        minibatch_iters: minibatches per iteration.
        save_folder: BenchMARL's output folder.
        loggers: BenchMARL's logger names (``["csv"]``, or none).
        seed: the experiment's seed.

    Returns:
        The experiment, not yet run.
    """
    config = dataclasses.replace(
        ExperimentConfig.get_from_yaml(),
        max_n_frames=frames,
        on_policy_collected_frames_per_batch=frames_per_batch,
        on_policy_n_envs_per_worker=1,
        on_policy_minibatch_size=minibatch_size,
        on_policy_n_minibatch_iters=minibatch_iters,
        evaluation=False,
        render=False,
        loggers=loggers,
        create_json=False,
        save_folder=str(save_folder),
        checkpoint_interval=0,
        checkpoint_at_end=False,
        sampling_device="cpu",
        train_device="cpu",
        buffer_device="cpu",
    )
    return Experiment(
        task=task,
        algorithm_config=MappoConfig.get_from_yaml(),
        model_config=MlpConfig.get_from_yaml(),
        critic_model_config=MlpConfig.get_from_yaml(),
        seed=seed,
        config=config,
    )

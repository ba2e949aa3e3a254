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
``benchmarks/benchmarl_mappo.py`` runs MAPPO on a scenario and prints what it measured.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from benchmarl.environments.pettingzoo.common import PettingZooClass
from torchrl.envs import EnvBase, PettingZooWrapper

from envs.env import TargetTrackingEnv
from envs.scenarios import ScenarioSpec

TASK_NAME = "target_tracking"


class TargetTrackingTask(PettingZooClass):  # type: ignore[misc]
    """A BenchMARL task on one scenario; ``config`` holds the env's keyword arguments.

    ``config`` keys: ``scenario`` (a name, JSON path or dict), ``max_cycles`` and ``n_robots``
    (None keeps the scenario's), as :func:`envs.target_tracking_v1.parallel_env` takes them.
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

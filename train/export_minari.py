"""Export NMPFC episodes as a Minari dataset: one robot's view, its teammates NMPFC too.

``python -m train export-minari --scenario paper_wall --learner robot_1 --episodes 20`` plays
the Gymnasium view (``TargetTracking-v3``: one robot's observation, action, reward and infos)
with the NMPFC driving the recorded robot and its teammates, and writes the episodes with
Minari's ``DataCollector``. Minari has no multi-agent format, so a dataset holds one robot's
side of each episode; export one dataset per robot for all of them. The dataset records the
env's spec (scenario as a dict), so ``dataset.recover_environment()`` rebuilds the same env.

Needs the ``marl`` extra (``pip install 'nmpfc-tracking[marl]'``) for Minari.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from envs import GYMNASIUM_ID, EnvConfig
from envs.validation import require_integers
from train.scenario_options import ScenarioOptions


@dataclass(frozen=True, kw_only=True)
class ExportMinariArgs(ScenarioOptions):
    """Write NMPFC episodes of one robot's view as a Minari dataset."""

    learner: str = "robot_0"
    """The robot whose observations, actions, rewards and infos are recorded."""
    episodes: int = 10
    """Episodes to record; episode k is reset with seed ``seed + k``."""
    seed: int = 0
    dataset_id: str | None = None
    """Minari dataset id; default ``target_tracking/<scenario>-<learner>-nmpfc-v0``."""
    root: Path | None = None
    """Folder of Minari datasets (sets ``MINARI_DATASETS_PATH``); None keeps Minari's default."""

    def __post_init__(self) -> None:
        require_integers(self, ("episodes",), 1)
        if self.env != EnvConfig():
            raise ValueError(
                "ExportMinariArgs.env: Minari stores the env's spec as JSON, which holds the "
                "scenario but not an EnvConfig; export with the default EnvConfig"
            )


def export_minari(args: ExportMinariArgs) -> dict[str, Any]:
    """Record the episodes and return the dataset's id, path and size."""
    try:
        import minari
        from minari.storage import get_dataset_path
    except ImportError:
        raise ValueError("export-minari needs Minari: pip install 'nmpfc-tracking[marl]'") from None
    import gymnasium

    from controllers import NMPFC

    scenario = args.build_scenario()
    dataset_id = args.dataset_id or f"target_tracking/{scenario.name}-{args.learner}-nmpfc-v0"
    if args.root is not None:
        args.root.mkdir(parents=True, exist_ok=True)
        os.environ["MINARI_DATASETS_PATH"] = str(args.root.resolve())
    env = gymnasium.make(
        GYMNASIUM_ID, scenario=scenario.to_dict(), learner=args.learner, teammate_policy="nmpfc"
    )
    recorder = minari.DataCollector(env, record_infos=True)
    learner = NMPFC.from_env(env.unwrapped.team)  # type: ignore[attr-defined]
    steps = 0
    for k in range(args.episodes):
        observation, _ = recorder.reset(seed=args.seed + k)
        learner.reset(args.seed + k)
        done = False
        while not done:
            action, _ = learner.predict(observation, deterministic=True)
            observation, _, terminated, truncated, _ = recorder.step(action)
            done = terminated or truncated
            steps += 1
    dataset = recorder.create_dataset(
        dataset_id=dataset_id,
        algorithm_name="NMPFC (controllers.NMPFC), teammates NMPFC",
        description=(
            f"{args.learner}'s view of {args.episodes} NMPFC episodes on {scenario.name}, "
            f"reset seeds {args.seed}..{args.seed + args.episodes - 1}"
        ),
        requirements=["nmpfc-tracking"],
    )
    recorder.close()
    return {
        "dataset_id": dataset_id,
        "path": str(Path(get_dataset_path(dataset_id))),
        "episodes": dataset.total_episodes,
        "steps": dataset.total_steps,
        "recorded_steps": steps,
    }

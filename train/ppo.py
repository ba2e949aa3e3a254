"""PPO: ``python -m train ppo --scenario paper_wall --timesteps 200000 --out ppo.zip``.

Parameter-sharing PPO on the team (:func:`baselines.train_ppo`), optionally started from a BC or
DAgger checkpoint with ``--init-from bc.pt``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any

import tyro

from baselines import LearnedPolicy, PPOConfig, chosen_vec_env, train_ppo
from baselines.scalars import check_tensorboard
from envs import ObservationLayout
from train.scenario_options import ScenarioOptions


@dataclass(frozen=True, kw_only=True)
class PPOArgs(ScenarioOptions):
    """Train a policy with PPO, every robot sharing it."""

    out: Path = Path("runs/ppo.zip")
    """SB3 model to write."""
    init_from: Path | None = None
    """A BC or DAgger checkpoint (.pt) to start from."""
    tensorboard: Path | None = None
    """TensorBoard log directory (none by default)."""
    progress: bool = True
    """Show a progress bar."""
    ppo: Annotated[PPOConfig, tyro.conf.arg(name="")] = field(default_factory=PPOConfig)

    def __post_init__(self) -> None:
        check_tensorboard(self.tensorboard, "PPOArgs.tensorboard")


def ppo(args: PPOArgs) -> dict[str, Any]:
    """Train, write ``args.out`` and return a summary."""
    start = time.perf_counter()
    layout = ObservationLayout(args.env.max_team_size, args.env.max_obstacles_observed)
    init = None if args.init_from is None else LearnedPolicy.load(args.init_from, layout)
    model = train_ppo(
        args.build_scenario(),
        args.env,
        args.ppo,
        init_from=init,
        tensorboard_dir=args.tensorboard,
        progress=args.progress,
    )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    model.save(args.out)
    return {
        "out": str(args.out),
        "init_from": None if args.init_from is None else str(args.init_from),
        "timesteps": model.num_timesteps,
        "vec_env": chosen_vec_env(args.env, args.ppo),
        "seconds": time.perf_counter() - start,
    }

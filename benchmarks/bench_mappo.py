"""MAPPO / IPPO throughput: robot-steps per second through the batched env against separate envs.

Trains :func:`baselines.mappo.train_mappo` for ``--robot-steps`` with every combination of the
given ``--num-envs`` and the two env paths (``MAPPOConfig.batched_env`` True, then False),
everything else equal, and prints the wall time and robot-steps per second of each run (rollout
and PPO update together, as training pays them). Prints figures; asserts nothing. Run
``OMP_NUM_THREADS=1 python benchmarks/bench_mappo.py --scenario open_field``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Literal

import torch
import tyro

from baselines.mappo import MAPPOConfig, train_mappo


@dataclass(frozen=True)
class Args:
    scenario: str = "open_field"
    robot_steps: int = 200_000
    """Robot-steps per training run."""
    num_envs: tuple[int, ...] = (8, 64, 256)
    """Team counts to try (every robot of every team is a row)."""
    critic_input: Literal["state", "observation"] = "state"
    """``state``: MAPPO, ``observation``: IPPO."""
    separate_envs_up_to: int = 64
    """Run the separate-env path only for team counts up to this (it scales linearly)."""
    seed: int = 0


def main(args: Args) -> list[dict[str, float]]:
    torch.set_num_threads(1)
    rows = []
    for num_envs in args.num_envs:
        for batched in (True, False):
            if not batched and num_envs > args.separate_envs_up_to:
                continue
            config = MAPPOConfig(
                critic_input=args.critic_input,
                total_robot_steps=args.robot_steps,
                num_envs=num_envs,
                batched_env=batched,
                seed=args.seed,
            )
            start = time.perf_counter()
            result = train_mappo(args.scenario, None, config)
            seconds = time.perf_counter() - start
            steps = result.policy.metadata["robot_steps"]
            row = {
                "num_envs": num_envs,
                "batched_env": batched,
                "robot_steps": steps,
                "seconds": seconds,
                "robot_steps_per_s": steps / seconds,
            }
            rows.append(row)
            print(
                f"{args.critic_input} {args.scenario} num_envs={num_envs:4d} "
                f"{'batched ' if batched else 'separate'}: {steps} robot-steps in "
                f"{seconds:7.1f} s = {steps / seconds:8.0f} robot-steps/s",
                flush=True,
            )
    return rows


if __name__ == "__main__":
    main(tyro.cli(Args))

"""PPO through the batched adapter against PPO through SuperSuit: equal steps, one seed.

Trains :func:`baselines.make_ppo` twice with the same :class:`baselines.PPOConfig` except
``vec_env`` (``supersuit``, then ``batched``) and prints, for each, the wall time, the mean
episode return (robot rows) after each rollout, and whether the final weights are identical.
Prints figures; asserts nothing. Run
``python benchmarks/bench_ppo_vec.py --timesteps 100000 --scenario paper_wall``.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
import tyro
from stable_baselines3.common.callbacks import BaseCallback

from baselines import PPOConfig, make_ppo
from envs import EnvConfig, get_scenario


@dataclass(frozen=True)
class Args:
    scenario: str = "paper_wall"
    timesteps: int = 100_000
    """Robot-steps per training run."""
    num_envs: int = 4
    """Worlds (each with every robot as a row)."""
    seed: int = 0
    time_limit_s: float = 10.0
    """Episode length (s): 250 steps, so that episodes end within a rollout or two."""


class _Returns(BaseCallback):
    """Returns of the episodes that ended, per row, and the mean after each rollout."""

    def __init__(self, rows: int) -> None:
        super().__init__()
        self.running = np.zeros(rows)
        self.finished: list[float] = []
        self.curve: list[tuple[int, float]] = []

    def _on_step(self) -> bool:
        self.running += self.locals["rewards"]
        for row in np.flatnonzero(self.locals["dones"]).tolist():
            self.finished.append(float(self.running[row]))
            self.running[row] = 0.0
        return True

    def _on_rollout_end(self) -> None:
        if self.finished:
            self.curve.append((self.num_timesteps, float(np.mean(self.finished[-20:]))))


def main(args: Args) -> dict[str, Any]:
    torch.set_num_threads(1)
    scenario = get_scenario(args.scenario, time_limit_s=args.time_limit_s)
    base = PPOConfig(timesteps=args.timesteps, num_envs=args.num_envs, seed=args.seed)
    runs: dict[str, Any] = {}
    for kind in ("supersuit", "batched"):
        config = dataclasses.replace(base, vec_env=kind)
        start = time.perf_counter()
        model = make_ppo(scenario, EnvConfig(), config)
        callback = _Returns(model.get_env().num_envs)  # type: ignore[union-attr]
        model.learn(total_timesteps=config.timesteps, callback=callback)
        seconds = time.perf_counter() - start
        weights = [p.detach().clone() for p in model.policy.parameters()]
        runs[kind] = {"seconds": seconds, "curve": callback.curve, "weights": weights}
        print(f"{kind:10s} {seconds:8.1f} s for {model.num_timesteps} robot-steps", flush=True)
    same = all(
        torch.equal(a, b)
        for a, b in zip(runs["supersuit"]["weights"], runs["batched"]["weights"], strict=True)
    )
    print(f"final weights identical: {same}")
    print(
        f"wall time batched / supersuit: "
        f"{runs['batched']['seconds'] / runs['supersuit']['seconds']:.2f}"
    )
    print(f"  {'robot-steps':>11s} {'return, supersuit':>18s} {'return, batched':>16s}")
    for (steps, a), (_, b) in zip(
        runs["supersuit"]["curve"], runs["batched"]["curve"], strict=True
    ):
        print(f"  {steps:11d} {a:18.2f} {b:16.2f}")
    return {
        kind: {"seconds": run["seconds"], "curve": run["curve"]} for kind, run in runs.items()
    } | {"identical_weights": same}


if __name__ == "__main__":
    main(tyro.cli(Args))

"""Benchmark of the NMPFC expert: solve latency, batched throughput, solution quality.

Prints, on synthetic states (random poses, targets, mates, walls and discs):

- single-robot solve time, median and p95 (ms), cold and warm-started;
- batched robot-solves per second through ``NMPFC.solve_batch``;
- solution quality: the NMPFC's cost over the best of 20 random starts of
  ``scipy.optimize.minimize(method="L-BFGS-B")`` on the same ``NMPFC.cost``;
- the planner (:mod:`controllers.planning`): time per robot per control step to build one
  robot's distance field from its own observation, as the predictor does, over closed-loop
  episodes of the navigation scenarios (median and p95 over every robot-step, and over the
  steps that need a field).

Targets are printed next to the figures and never asserted. Run:
``.venv/bin/python benchmarks/bench_nmpfc.py [--states 200] [--quality-states 30]``.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize

from controllers.nmpfc import NMPFC, NMPFCConfig
from controllers.nmpfc.solver import shift_controls
from controllers.planning import build_fields
from envs import target_tracking_v1
from envs.geometry import capsule_clearance
from envs.layout import ObservationLayout
from envs.scenarios import get_scenario

TARGET_MEDIAN_MS = 1.0
TARGET_SOLVES_PER_S = 5000.0
TARGET_QUALITY_RATIO = 1.01
TARGET_PLANNER_MS = 0.3
PLANNER_SCENARIOS = ("paper_wall", "u_trap", "l_corner", "door", "lost_ball")


@dataclass(frozen=True)
class Figures:
    """What one benchmark run measured."""

    cold_median_ms: float
    cold_p95_ms: float
    warm_median_ms: float
    warm_p95_ms: float
    batch_solves_per_s: float
    quality_mean_ratio: float
    quality_max_ratio: float
    reference_ms: float


def synthetic_observations(
    layout: ObservationLayout, count: int, seed: int, robot_radius_m: float = 0.25
) -> NDArray[np.float32]:
    """Observations ``(count, size)`` of random but physically valid formations."""
    rng = np.random.default_rng(seed)
    out = np.zeros((count, layout.size), dtype=np.float32)
    for row in out:
        theta = rng.uniform(-np.pi, np.pi)
        speed = rng.uniform(0.0, 1.0)
        direction = rng.uniform(-np.pi, np.pi)
        n_mates = int(rng.integers(0, min(4, layout.n_mates) + 1))
        n_obstacles = int(rng.integers(0, min(4, layout.max_obstacles) + 1))
        capsules = np.zeros((layout.max_obstacles, 5))
        for k in range(n_obstacles):
            while True:
                a = rng.uniform(-2.5, 2.5, size=2)
                b = a + rng.uniform(-1.5, 1.5, size=2) * (rng.random() < 0.6)
                capsule = np.array([*a, *b, rng.uniform(0.05, 0.3)])
                if capsule_clearance(np.zeros(2), capsule[None], robot_radius_m)[0] > 0.05:
                    capsules[k] = capsule
                    break
        # Obstacle slots are nearest first, as the environment fills them.
        order = np.argsort(capsule_clearance(np.zeros(2), capsules[:n_obstacles], robot_radius_m))
        mates = rng.uniform(-3.0, 3.0, size=(layout.n_mates, 2))
        mates = mates * (np.hypot(mates[:, 0], mates[:, 1]) > 2.2 * robot_radius_m)[:, None]
        fields: dict[str, Any] = {
            "self_position": rng.uniform(-3.0, 3.0, size=2),
            "self_heading": [np.cos(theta), np.sin(theta)],
            "self_velocity": [
                speed * np.cos(direction),
                speed * np.sin(direction),
                rng.uniform(-1.0, 1.0),
            ],
            "last_action": rng.uniform(-0.5, 0.5, size=3),
            "mate_mask": np.arange(layout.n_mates) < n_mates,
            "mate_position": mates,
            "mate_velocity": rng.normal(0.0, 0.3, size=(layout.n_mates, 2)),
            "mate_heading": np.tile([1.0, 0.0], (layout.n_mates, 1)),
            "target_known": [1.0],
            "target_position": rng.uniform(-3.5, 3.5, size=2),
            "target_velocity": rng.normal(0.0, 0.3, size=2) * (rng.random() < 0.5),
            "obstacle_mask": np.arange(layout.max_obstacles) < n_obstacles,
            "obstacle_capsule": np.concatenate(
                [capsules[:n_obstacles][order], capsules[n_obstacles:]]
            ),
        }
        layout.pack(fields, row)
    return out


def _timed_ms(call: Callable[[Any], object], items: Sequence[Any]) -> NDArray[np.float64]:
    """Wall time of ``call(item)`` for each item (ms)."""
    times = np.empty(len(items))
    for i, item in enumerate(items):
        start = time.perf_counter()
        call(item)
        times[i] = (time.perf_counter() - start) * 1e3
    return times


def reference_cost(
    controller: NMPFC, observation: NDArray[np.float32], starts: int, seed: int
) -> float:
    """Best L-BFGS-B cost over ``starts`` random starts on ``controller.cost``.

    The gradient is the same central difference the NMPFC takes, from one batched ``cost`` call.
    """
    rng = np.random.default_rng(seed)
    nc = controller.config.control_horizon
    lower = np.tile(controller.config.control_lower, nc)
    upper = np.tile(controller.config.control_upper, nc)
    spacing = 1e-4 * 0.5 * (upper - lower)
    eye = np.diag(spacing)

    def value_and_gradient(x: NDArray[np.float64]) -> tuple[float, NDArray[np.float64]]:
        points = np.clip(np.concatenate([x[None], x + eye, x - eye]), lower, upper)
        values = controller.costs(observation, points.reshape(-1, nc, 3))
        steps = np.diagonal(points[1 : 1 + x.size] - points[1 + x.size :])
        return float(values[0]), (values[1 : 1 + x.size] - values[1 + x.size :]) / steps

    best = np.inf
    for _ in range(starts):
        result = minimize(
            value_and_gradient,
            rng.uniform(lower, upper),
            jac=True,
            method="L-BFGS-B",
            bounds=list(zip(lower, upper, strict=True)),
        )
        best = min(best, float(result.fun))
    return best


def run(states: int, quality_states: int, batch: int, seed: int) -> Figures:
    """Measure every figure on fresh synthetic states."""
    layout = ObservationLayout(max_team_size=8, max_obstacles=8)
    controller = NMPFC(NMPFCConfig(), layout)
    observations = synthetic_observations(layout, states, seed)
    for observation in observations[:10]:
        controller.solve(observation)

    cold = _timed_ms(controller.solve, list(observations))
    # Warm: the same state solved again from its own shifted solution, as in closed loop.
    shifted = [shift_controls(controller.solve(o).controls) for o in observations]
    warm = _timed_ms(
        lambda pair: controller.solve(*pair), list(zip(observations, shifted, strict=True))
    )

    many = synthetic_observations(layout, batch, seed + 1)
    controller.solve_batch(many[:100])
    start = time.perf_counter()
    controller.solve_batch(many)
    solves_per_s = batch / (time.perf_counter() - start)

    ratios, reference_times = [], []
    for i, observation in enumerate(observations[:quality_states]):
        ours = controller.solve(observation).cost
        start = time.perf_counter()
        reference = reference_cost(controller, observation, starts=20, seed=seed + i)
        reference_times.append((time.perf_counter() - start) * 1e3)
        ratios.append(ours / reference)
    return Figures(
        cold_median_ms=float(np.median(cold)),
        cold_p95_ms=float(np.percentile(cold, 95)),
        warm_median_ms=float(np.median(warm)),
        warm_p95_ms=float(np.percentile(warm, 95)),
        batch_solves_per_s=solves_per_s,
        quality_mean_ratio=float(np.mean(ratios)),
        quality_max_ratio=float(np.max(ratios)),
        reference_ms=float(np.median(reference_times)),
    )


def planner_times(
    scenarios: Sequence[str], seed: int
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Per robot-step planner time (ms) and whether a field was built, over one closed-loop
    episode of each scenario (starts jittered by 0.3 m, reset with ``seed``)."""
    times: list[float] = []
    built: list[bool] = []
    for name in scenarios:
        env = target_tracking_v1.parallel_env(scenario=get_scenario(name, start_jitter_m=0.3))
        observations, _ = env.reset(seed=seed)
        controller = NMPFC.from_env(env)
        predictor = controller.predictor
        agents = env.possible_agents
        while env.agents:
            batch = np.stack([observations[a] for a in agents])
            scene = predictor.decode(batch)
            named = env.layout.unpack(batch.astype(np.float64))
            reach = np.where(scene.target_known, predictor.reach_m(scene), -np.inf)
            for row in range(len(agents)):
                start = time.perf_counter()
                fields = build_fields(
                    predictor.planner,
                    named["target_position"][row : row + 1],
                    scene.capsules[row : row + 1],
                    scene.capsule_mask[row : row + 1],
                    robot_radius_m=predictor.robot_radius_m,
                    desired_distance_m=predictor.desired_distance_m,
                    reach_m=reach[row : row + 1],
                )
                times.append((time.perf_counter() - start) * 1e3)
                built.append(bool(fields.status[0] != 0))
            actions, _ = controller.predict(batch)
            observations, *_ = env.step({a: actions[i] for i, a in enumerate(agents)})
    return np.asarray(times), np.asarray(built)


def main(args: argparse.Namespace) -> Figures:
    if args.planner_episodes_seed is not None:
        times, built = planner_times(PLANNER_SCENARIOS, args.planner_episodes_seed)
        print(
            f"planner, per robot-step over {len(times)} robot-steps of "
            f"{', '.join(PLANNER_SCENARIOS)}: median {np.median(times):.3f} ms, "
            f"p95 {np.percentile(times, 95):.3f} ms (target <= {TARGET_PLANNER_MS} ms); "
            f"a field is built on {built.mean():.0%} of them: median "
            f"{np.median(times[built]):.3f} ms, p95 {np.percentile(times[built], 95):.3f} ms"
        )
    figures = run(args.states, args.quality_states, args.batch, args.seed)
    print(
        f"single solve, cold: median {figures.cold_median_ms:.2f} ms, "
        f"p95 {figures.cold_p95_ms:.2f} ms (target median <= {TARGET_MEDIAN_MS} ms)"
    )
    print(
        f"single solve, warm: median {figures.warm_median_ms:.2f} ms, "
        f"p95 {figures.warm_p95_ms:.2f} ms"
    )
    print(
        f"batched: {figures.batch_solves_per_s:.0f} robot-solves/s over {args.batch} robots "
        f"(target >= {TARGET_SOLVES_PER_S:.0f})"
    )
    print(
        f"quality: mean cost ratio {figures.quality_mean_ratio:.4f}, worst "
        f"{figures.quality_max_ratio:.4f} vs L-BFGS-B x 20 starts "
        f"(target mean <= {TARGET_QUALITY_RATIO}); reference {figures.reference_ms:.0f} ms "
        "per state (median)"
    )
    return figures


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--states", type=int, default=200)
    parser.add_argument("--quality-states", type=int, default=30)
    parser.add_argument("--batch", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--planner-episodes-seed",
        type=int,
        default=500_000_000,
        help="reset seed of the planner's closed-loop episodes (one per scenario)",
    )
    main(parser.parse_args())

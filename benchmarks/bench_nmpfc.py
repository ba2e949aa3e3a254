"""Benchmark of the NMPFC expert: solve latency, batched throughput, solution quality.

Prints, on synthetic states (random poses, targets, mates, walls and discs):

- single-robot solve time, median and p95 (ms), cold and warm-started;
- batched robot-solves per second through ``NMPFC.solve_batch``;
- solution quality: the NMPFC's cost over the best of 20 random starts of
  ``scipy.optimize.minimize(method="L-BFGS-B")`` on the same ``NMPFC.cost``;
- the planner (:mod:`controllers.planning`): time per robot per control step of the expert's
  own calls to build its distance field from its observation (walls and observed mates), over
  closed-loop episodes of the navigation scenarios (median and p95 over every robot-step, and
  over the steps that need a field); ``--planner-only`` prints this figure alone.

and on states recorded in closed loop (the expert driving the env, every ``--every`` steps of one
episode of paper_wall, open_field, moving_target and team_of_n with N = 4, each robot's
observation with the warm start it had): the solve time and the same quality ratio. Closed-loop
states are what the expert meets, mostly near an equilibrium, where synthetic states flatter it.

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
from controllers.nmpfc import model as nmpfc_model
from controllers.nmpfc.solver import shift_controls
from controllers.planning import build_fields
from envs import EVALUATION_START_JITTER_M, EnvConfig, Plant, target_tracking_v3
from envs.geometry import capsule_clearance
from envs.layout import ObservationLayout
from envs.scenarios import get_scenario

CLOSED_LOOP_SCENARIOS: tuple[tuple[str, int | None], ...] = (
    ("paper_wall", None),
    ("open_field", None),
    ("moving_target", None),
    ("team_of_n", 4),
)

TARGET_MEDIAN_MS = 1.0
TARGET_SOLVES_PER_S = 5000.0
TARGET_QUALITY_RATIO = 1.01
TARGET_PLANNER_MS = 0.3
PLANNER_SCENARIOS = ("paper_wall", "u_trap", "l_corner", "door", "maze", "lost_ball")
TARGET_CLOSED_LOOP_WORST = 1.05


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
    closed_loop_states: int
    closed_loop_median_ms: float
    closed_loop_p95_ms: float
    closed_loop_mean_ratio: float
    closed_loop_max_ratio: float
    closed_loop_worst_by_scenario: dict[str, float]
    """The worst cost ratio among each closed-loop scenario's states."""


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
    controller: NMPFC, observation: NDArray[np.floating], starts: int, seed: int
) -> float:
    """Best L-BFGS-B cost over ``starts`` random starts on ``controller.cost``.

    The gradient is the same central difference the NMPFC takes, from one batched ``cost`` call.
    """
    rng = np.random.default_rng(seed)
    nc = controller.config.control_horizon
    lower = np.tile(controller.plant.model.lower, nc)
    upper = np.tile(controller.plant.model.upper, nc)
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


@dataclass(frozen=True)
class ClosedLoopState:
    """One robot's solve as the expert met it in an episode."""

    scenario: str
    observation: NDArray[np.float64]
    """The observation the solver saw (after the controller's target smoothing)."""
    warm_start: NDArray[np.float64] | None
    """``(Nc, 3)`` the warm start it had (None: cold)."""
    still_target: bool
    """Whether the controller took the target as still."""


def closed_loop_states(
    every: int,
    seed: int,
    time_limit_s: float = 30.0,
    gradient: str = NMPFCConfig().gradient,
    overrides: dict[str, Any] | None = None,
) -> list[ClosedLoopState]:
    """Solves recorded every ``every`` steps of one expert episode per closed-loop scenario,
    the expert taking its ``gradient`` and the :class:`NMPFCConfig` ``overrides``."""
    out: list[ClosedLoopState] = []
    for name, n_robots in CLOSED_LOOP_SCENARIOS:
        options: dict[str, Any] = {
            "start_jitter_m": EVALUATION_START_JITTER_M,
            "time_limit_s": time_limit_s,
        }
        if n_robots is not None:
            options["n_robots"] = n_robots
        env = target_tracking_v3.parallel_env(scenario=get_scenario(name, **options))
        controllers = {
            a: NMPFC.from_env(env, gradient=gradient, **(overrides or {}))
            for a in env.possible_agents
        }
        recorded: list[tuple[NDArray[np.float64], NDArray[np.float64] | None, bool]] = []
        for controller in controllers.values():
            solve_batch = controller.solve_batch

            def recording(
                observations: Any,
                warm_starts: Any = None,
                search: Any = None,
                still_target: Any = None,
                remembered: Any = None,
                solve_batch: Any = solve_batch,
                recorded: list[Any] = recorded,
            ) -> Any:
                recorded.append(
                    (
                        np.array(observations[0], dtype=np.float64),
                        None if warm_starts is None else np.array(warm_starts[0]),
                        bool(still_target is not None and still_target[0]),
                    )
                )
                return solve_batch(
                    observations,
                    warm_starts,
                    search=search,
                    still_target=still_target,
                    remembered=remembered,
                )

            controller.solve_batch = recording  # type: ignore[method-assign]
        observations, _ = env.reset(seed=seed)
        step = 0
        while env.agents:
            recorded.clear()
            actions = {a: controllers[a].predict(observations[a])[0] for a in env.agents}
            if step % every == every - 1:
                out.extend(ClosedLoopState(name, *entry) for entry in recorded)
            observations, *_ = env.step(actions)
            step += 1
    return out


def closed_loop_quality(
    controller: NMPFC, states: Sequence[ClosedLoopState], references: Sequence[float]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Solve time (ms) and cost over the reference of each closed-loop state."""
    times, ratios = np.empty(len(states)), np.empty(len(states))
    for i, state in enumerate(states):
        warm = None if state.warm_start is None else state.warm_start[None]
        start = time.perf_counter()
        result = controller.solve_batch(
            state.observation[None], warm, still_target=np.array([state.still_target])
        )
        times[i] = (time.perf_counter() - start) * 1e3
        ratios[i] = result.cost[0] / references[i]
    return times, ratios


def closed_loop_references(
    controller: NMPFC, states: Sequence[ClosedLoopState], seed: int
) -> list[float]:
    """Best of 20 L-BFGS-B starts on each state's cost (the solver's target, as it saw it)."""
    return [
        reference_cost(controller, _still_as_seen(controller, state), starts=20, seed=seed + i)
        for i, state in enumerate(states)
    ]


def _still_as_seen(controller: NMPFC, state: ClosedLoopState) -> NDArray[np.float64]:
    """The state's observation with the target velocity zeroed if the solver took it as still
    (``NMPFC.cost`` applies only the speed gate)."""
    observation = state.observation.copy()
    if state.still_target:
        observation[controller.layout.slices["target_velocity"]] = 0.0
    return observation


def run(
    states: int,
    quality_states: int,
    batch: int,
    seed: int,
    every: int = 25,
    gradient: str = NMPFCConfig().gradient,
    overrides: dict[str, Any] | None = None,
) -> Figures:
    """Measure every figure on fresh synthetic states, the NMPFC taking its ``gradient``
    (:attr:`NMPFCConfig.gradient`) and the :class:`NMPFCConfig` ``overrides``."""
    overrides = overrides or {}
    layout = ObservationLayout(max_team_size=8, max_obstacles=8)
    # Synthetic states of the default world, stated: the NMPFC assumes no world of its own.
    controller = NMPFC(
        NMPFCConfig(gradient=gradient, **overrides),  # type: ignore[arg-type]
        Plant.of(EnvConfig(), get_scenario("paper_wall")),
        layout,
    )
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

    loop_states = closed_loop_states(every, seed, gradient=gradient, overrides=overrides)
    env_controller = NMPFC.from_env(
        target_tracking_v3.parallel_env(scenario="paper_wall"), gradient=gradient, **overrides
    )
    references = closed_loop_references(env_controller, loop_states, seed)
    loop_times, loop_ratios = closed_loop_quality(env_controller, loop_states, references)
    return Figures(
        cold_median_ms=float(np.median(cold)),
        cold_p95_ms=float(np.percentile(cold, 95)),
        warm_median_ms=float(np.median(warm)),
        warm_p95_ms=float(np.percentile(warm, 95)),
        batch_solves_per_s=solves_per_s,
        quality_mean_ratio=float(np.mean(ratios)),
        quality_max_ratio=float(np.max(ratios)),
        reference_ms=float(np.median(reference_times)),
        closed_loop_states=len(loop_states),
        closed_loop_median_ms=float(np.median(loop_times)),
        closed_loop_p95_ms=float(np.percentile(loop_times, 95)),
        closed_loop_mean_ratio=float(np.mean(loop_ratios)),
        closed_loop_max_ratio=float(np.max(loop_ratios)),
        closed_loop_worst_by_scenario={
            name: float(
                max(r for s, r in zip(loop_states, loop_ratios, strict=True) if s.scenario == name)
            )
            for name in dict.fromkeys(s.scenario for s in loop_states)
        },
    )


def planner_times(
    scenarios: Sequence[str], seed: int, time_limit_s: float | None = None
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Per robot-step planner time (ms) and whether a field was built, over one closed-loop
    episode of each scenario (starts jittered by 0.3 m, reset with ``seed``; ``time_limit_s``:
    the scenario's own limit when ``None``).

    Each robot has its own expert, as in the evaluator, and every call its predictor makes to
    :func:`controllers.planning.build_fields` is timed as it is made: the robot's own map with
    its observed mates, one robot per call.
    """
    times: list[float] = []
    built: list[bool] = []

    def timed(*args: Any, **kwargs: Any) -> Any:
        start = time.perf_counter()
        fields = build_fields(*args, **kwargs)
        times.append((time.perf_counter() - start) * 1e3)
        built.append(bool(np.any(fields.status != 0)))
        return fields

    # The predictor's module reads its own name for the function: replace it there, for the
    # episodes only.
    nmpfc_model.build_fields = timed
    try:
        for name in scenarios:
            options: dict[str, Any] = {"start_jitter_m": EVALUATION_START_JITTER_M}
            if time_limit_s is not None:
                options["time_limit_s"] = time_limit_s
            env = target_tracking_v3.parallel_env(scenario=get_scenario(name, **options))
            controllers = {a: NMPFC.from_env(env) for a in env.possible_agents}
            observations, _ = env.reset(seed=seed)
            while env.agents:
                actions = {a: controllers[a].predict(observations[a])[0] for a in env.agents}
                observations, *_ = env.step(actions)
    finally:
        nmpfc_model.build_fields = build_fields
    return np.asarray(times), np.asarray(built)


def main(args: argparse.Namespace) -> Figures | None:
    """Print every figure, or with ``args.planner_only`` the planner's alone (then ``None``)."""
    if args.planner_episodes_seed is not None:
        times, built = planner_times(PLANNER_SCENARIOS, args.planner_episodes_seed)
        print(
            f"planner, per robot-step over {len(times)} robot-steps of "
            f"{', '.join(PLANNER_SCENARIOS)}: median {np.median(times):.3f} ms, "
            f"p95 {np.percentile(times, 95):.3f} ms (target <= {TARGET_PLANNER_MS} ms); "
            f"a field is built on {built.mean():.0%} of them: median "
            f"{np.median(times[built]):.3f} ms, p95 {np.percentile(times[built], 95):.3f} ms"
        )
        if args.planner_only:
            return None
    overrides: dict[str, Any] = {}
    if args.orbit_coordinates:
        overrides["orbit_coordinates"] = True
    if args.still_effort_weight is not None:
        overrides["still_effort_weight"] = args.still_effort_weight
    figures = run(
        args.states,
        args.quality_states,
        args.batch,
        args.seed,
        args.every,
        args.gradient,
        overrides,
    )
    print(f"gradient: {args.gradient}; other NMPFCConfig fields given: {overrides or 'none'}")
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
    print(
        f"closed loop, {figures.closed_loop_states} states: solve median "
        f"{figures.closed_loop_median_ms:.2f} ms, p95 {figures.closed_loop_p95_ms:.2f} ms; cost "
        f"ratio mean {figures.closed_loop_mean_ratio:.4f}, worst "
        f"{figures.closed_loop_max_ratio:.4f} vs L-BFGS-B x 20 starts (target mean <= "
        f"{TARGET_QUALITY_RATIO}, worst <= {TARGET_CLOSED_LOOP_WORST})"
    )
    worst = ", ".join(
        f"{name} {ratio:.4f}" for name, ratio in figures.closed_loop_worst_by_scenario.items()
    )
    print(f"closed loop, the worst ratio by scenario: {worst}")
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
    parser.add_argument(
        "--planner-only",
        action="store_true",
        help="measure the planner's closed-loop episodes only, not the solver",
    )
    parser.add_argument("--every", type=int, default=25, help="closed-loop state every N steps")
    parser.add_argument(
        "--gradient",
        choices=("differences", "analytic"),
        default=NMPFCConfig().gradient,
        help="the NMPFC's gradient (NMPFCConfig.gradient)",
    )
    parser.add_argument(
        "--orbit-coordinates",
        action="store_true",
        help="search the yaw rate in orbit coordinates (NMPFCConfig.orbit_coordinates)",
    )
    parser.add_argument(
        "--still-effort-weight",
        type=float,
        default=None,
        help="the effort weight, from the stop, around a still target "
        "(NMPFCConfig.still_effort_weight)",
    )
    main(parser.parse_args())

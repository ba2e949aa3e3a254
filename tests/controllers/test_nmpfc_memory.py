"""The NMPFC's memory of static capsules (controllers/nmpfc/memory.py) and its planner map."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

import controllers.nmpfc.model as model
from controllers import NMPFC, NMPFCConfig
from controllers.nmpfc.memory import MATCH_TOLERANCE_M, ObstacleMemory, PlannerCapsules
from controllers.planning import PlannerConfig, build_fields
from envs import get_scenario, target_tracking_v3
from envs.config import EnvConfig
from envs.layout import ObservationLayout
from envs.plant import Plant
from tests.controllers.conftest import build_observation

WALL_A = (1.0, -1.0, 1.0, 1.0, 0.05)
WALL_B = (-2.0, 2.0, 2.0, 2.0, 0.05)
DISC = (0.0, -1.5, 0.0, -1.5, 0.2)
PLANT = Plant.of(EnvConfig(), get_scenario("paper_wall"))
PLANNER = PlannerConfig()
"""The planner's map without the field's boundary (the expert's default adds it): the maps
below hold the observed and remembered walls alone."""


def observe(
    memory: ObstacleMemory,
    here: tuple[float, float],
    capsules: list[tuple[float, ...]],
    velocities: list[tuple[float, float]] | None = None,
    slots: int = 4,
) -> PlannerCapsules | None:
    """One update of a one-row ``memory`` by a robot at ``here`` observing world ``capsules``
    (in the given order, relative to the robot as the observation holds them)."""
    relative = np.zeros((1, slots, 5), dtype=np.float32)
    velocity = np.zeros((1, slots, 2), dtype=np.float32)
    mask = np.zeros((1, slots), dtype=bool)
    for k, capsule in enumerate(capsules):
        relative[0, k] = np.asarray(capsule) - np.array([*here, *here, 0.0])
        mask[0, k] = True
        if velocities is not None:
            velocity[0, k] = velocities[k]
    position = np.asarray(here, dtype=np.float32)[None]
    return memory.update(position, relative, velocity, mask)


def held(memory: ObstacleMemory, row: int = 0) -> NDArray[np.float64]:
    return memory.capsules[row][memory.mask[row]]


def test_memory_fills_with_the_static_capsules_in_the_world_frame() -> None:
    memory = ObstacleMemory(8, 1)
    assert observe(memory, (0.5, 0.25), [WALL_A, DISC], [(0.0, 0.0), (0.0, 0.0)]) is None
    np.testing.assert_allclose(held(memory), [WALL_A, DISC], atol=1e-6)


def test_moving_capsules_are_not_remembered() -> None:
    memory = ObstacleMemory(8, 1)
    observe(memory, (0.0, 0.0), [WALL_A, DISC], [(0.0, 0.0), (0.0, 0.4)])
    np.testing.assert_allclose(held(memory), [WALL_A], atol=1e-6)


def test_one_capsule_seen_again_is_held_once() -> None:
    """Ends within the tolerance, either way round, and the same radius: one capsule; a capsule
    moved by more than the tolerance, or of another radius, is another."""
    memory = ObstacleMemory(8, 1)
    observe(memory, (0.0, 0.0), [WALL_A])
    nudged = (1.0 + 0.5 * MATCH_TOLERANCE_M, -1.0, 1.0, 1.0 - 0.5 * MATCH_TOLERANCE_M, 0.05)
    reversed_wall = (1.0, 1.0, 1.0, -1.0, 0.05)
    observe(memory, (0.3, -0.2), [nudged, reversed_wall, WALL_A])
    assert memory.mask.sum() == 1
    moved = (1.0 + 2 * MATCH_TOLERANCE_M, -1.0, 1.0 + 2 * MATCH_TOLERANCE_M, 1.0, 0.05)
    thicker = (1.0, -1.0, 1.0, 1.0, 0.06)
    observe(memory, (0.0, 0.0), [WALL_A, moved, thicker])
    assert memory.mask.sum() == 3


@pytest.fixture
def maps(monkeypatch: pytest.MonkeyPatch) -> list[tuple[NDArray[np.float64], NDArray[np.bool_]]]:
    """The planner maps (capsules, mask) the predictor builds fields on, call by call."""
    seen: list[tuple[NDArray[np.float64], NDArray[np.bool_]]] = []
    original = model.build_fields

    def spy(config: Any, target: Any, map_capsules: Any, mask: Any, **kwargs: Any) -> Any:
        seen.append((np.array(map_capsules), np.array(mask)))
        return original(config, target, map_capsules, mask, **kwargs)

    monkeypatch.setattr(model, "build_fields", spy)
    return seen


def rows_of(capsules: Any) -> list[tuple[float, ...]]:
    """Capsules as a sorted list of rounded rows, to compare sets."""
    return sorted(tuple(np.round(np.asarray(c, dtype=np.float64), 5)) for c in capsules)


def test_a_wall_seen_from_elsewhere_after_turning_stays_at_its_world_place(
    layout: ObservationLayout, maps: list[tuple[NDArray[np.float64], NDArray[np.bool_]]]
) -> None:
    """Through the controller: a robot that moves and turns keeps one copy of each wall, at its
    world place, and once walls leave its four slots the planner's map gets them relative to
    where the robot is now."""
    controller = NMPFC(NMPFCConfig(obstacle_memory=8, planner=PLANNER), PLANT, layout)
    near = [(x, -1.0, x, 1.0, 0.05) for x in (-1.0, -0.5, 0.5)] + [WALL_A]
    far = [(3.0, -1.0, 3.0, 1.0, 0.05), (5.5, -1.0, 5.5, 1.0, 0.05)]
    state = controller.initial_state(1)
    for position, heading in (((0.0, 0.0), 0.0), ((0.2, 0.4), 2.0)):
        observation = build_observation(
            layout, position=position, heading=heading, target=(7.0, 0.0), capsules=near
        )
        _, state = controller.predict(observation, state)
        assert state.obstacles is not None
        assert rows_of(held(state.obstacles)) == rows_of(near)
    here = np.array([4.2, 0.0])
    observation = build_observation(
        layout, position=here, heading=-1.0, target=(7.0, 0.0), capsules=near + far
    )
    maps.clear()
    _, state = controller.predict(observation, state)
    assert state.obstacles is not None
    assert rows_of(held(state.obstacles)) == rows_of(near + far)
    # The nearest four from x = 4.2: both far walls, WALL_A and the wall at 0.5. The walls at
    # -1 and -0.5 are beyond them, so may still be there: the map adds them, where they are.
    relative, mask = maps[-1]
    offset = np.array([*here, *here, 0.0])
    expected = [np.asarray(c) - offset for c in near + far]
    assert rows_of(relative[0][mask[0]]) == rows_of(expected)


def test_a_remembered_capsule_that_should_be_observed_and_is_not_is_forgotten() -> None:
    """Fewer slots in use than the layout has: every capsule is observed, so a remembered one
    that is missing is gone (a mover the env reported still at the first step). With every slot
    in use, only one nearer than the farthest observed is."""
    memory = ObstacleMemory(8, 1)
    observe(memory, (0.0, 0.0), [WALL_A, DISC])
    moved = (0.5, -1.5, 0.5, -1.5, 0.2)
    assert observe(memory, (0.0, 0.0), [WALL_A, moved], [(0.0, 0.0), (0.4, 0.0)]) is None
    np.testing.assert_allclose(held(memory), [WALL_A], atol=1e-6)

    memory = ObstacleMemory(8, 1)
    walls = [(x, -1.0, x, 1.0, 0.05) for x in (0.5, 1.0, 1.5, 2.0)]
    observe(memory, (0.0, 0.0), walls)
    beyond = (3.0, -1.0, 3.0, 1.0, 0.05)
    # From x = 2.5 the nearest four are 1.5, 2.0, 3.0 and 1.0: the wall at 0.5, beyond the
    # farthest observed, may still be there; the wall at 2.0 is nearer and missing: gone.
    extra = observe(memory, (2.5, 0.0), [walls[2], beyond, walls[1], (2.5, 2.0, 2.5, 2.5, 0.05)])
    assert extra is not None
    np.testing.assert_allclose(
        extra.capsules[0][extra.mask[0]], [np.asarray(walls[0]) - [2.5, 0, 2.5, 0, 0]], atol=1e-6
    )
    assert not np.any(np.all(np.abs(held(memory) - walls[3]) < 1e-6, axis=1))


def test_a_full_memory_replaces_the_capsule_seen_longest_ago() -> None:
    memory = ObstacleMemory(2, 1)
    first, second, third = [(x, 5.0, x, 6.0, 0.05) for x in (0.0, 1.0, 2.0)]
    observe(memory, (0.0, 0.0), [first, second])
    observe(memory, (0.0, 0.0), [second])
    observe(memory, (0.0, 0.0), [second, third], slots=2)
    np.testing.assert_allclose(held(memory), [third, second], atol=1e-6)


def test_rows_are_independent_and_skipped_rows_are_untouched() -> None:
    memory = ObstacleMemory(4, 2)
    relative = np.zeros((2, 2, 5))
    relative[:, 0] = WALL_A
    velocity = np.zeros((2, 2, 2))
    mask = np.array([[True, False], [True, False]])
    memory.update(np.zeros((2, 2)), relative, velocity, mask, valid=np.array([True, False]))
    assert memory.mask.sum(axis=1).tolist() == [1, 0]


def test_memory_resets_per_episode_and_with_the_controller(
    layout: ObservationLayout,
) -> None:
    """Far walls seen first stay remembered behind four nearer ones (they may still be there),
    until an episode starts or the controller is reset."""
    controller = NMPFC(NMPFCConfig(obstacle_memory=8), PLANT, layout)
    far = [(x, -1.0, x, 1.0, 0.05) for x in (4.0, 5.0)]
    nearer = [(x, -1.0, x, 1.0, 0.05) for x in (-1.0, -0.5, 0.5, 1.0)]
    first = build_observation(layout, target=(3.0, 2.0), capsules=far)
    later = build_observation(layout, target=(3.0, 2.0), capsules=nearer + far)

    def count(state: Any) -> list[int]:
        assert state.obstacles is not None
        return [int(n) for n in state.obstacles.mask.sum(axis=1)]

    _, state = controller.predict(first, controller.initial_state(1))
    assert count(state) == [2]
    _, kept = controller.predict(later, state)
    assert count(kept) == [6]
    assert count(state) == [2]  # the call returns a new state
    _, fresh = controller.predict(later, kept, episode_start=np.array([True]))
    assert count(fresh) == [4]
    controller.predict(first)
    _, own = controller.predict(later)
    assert count(own) == [6]
    controller.reset()
    _, after = controller.predict(later)
    assert count(after) == [4]
    both = controller.initial_state(2)
    _, part = controller.predict(first, both.take(np.array([1])))
    both.put(np.array([1]), part)
    assert count(both) == [0, 2]


def test_without_a_capacity_there_is_no_memory(layout: ObservationLayout) -> None:
    assert NMPFC(NMPFCConfig(), PLANT, layout).initial_state(1).obstacles is None


@pytest.mark.parametrize("capacity", [-1, 1.5, True, "8", None])
def test_a_bad_capacity_is_refused_by_name(capacity: Any) -> None:
    with pytest.raises(ValueError, match="NMPFCConfig.obstacle_memory"):
        NMPFCConfig(obstacle_memory=capacity)


def test_the_planner_map_holds_the_remembered_walls_and_the_cost_does_not(
    layout: ObservationLayout,
) -> None:
    """A remembered wall across the way to the target: the field goes round it, while the
    scene's capsules (the cost's obstacle term) stay the observed ones."""
    predictor = NMPFC(NMPFCConfig(planner=PLANNER), PLANT, layout).predictor
    observation = build_observation(
        layout, target=(4.0, 0.0), capsules=[(-1.0, -3.0, -1.0, 3.0, 0.05)]
    )[None]
    wall = np.array([[[2.0, -1.5, 2.0, 1.5, 0.05]]])
    remembered = PlannerCapsules(wall, np.ones((1, 1), dtype=bool))
    alone = predictor.decode(observation)
    mapped = predictor.decode(observation, remembered)
    np.testing.assert_array_equal(mapped.capsules, alone.capsules)
    np.testing.assert_array_equal(mapped.capsule_mask, alone.capsule_mask)
    assert alone.field_status[0] == 0  # straight: nothing observed in the way
    assert mapped.field_status[0] == 1  # a field round the remembered wall
    reference = build_fields(
        PLANNER,
        np.array([[4.0, 0.0]]),
        np.concatenate([alone.capsules, wall], axis=1),
        np.ones((1, 2), dtype=bool),
        robot_radius_m=0.25,
        desired_distance_m=NMPFCConfig().cost.desired_distance_m,
        reach_m=predictor.reach_m(alone),
    )
    np.testing.assert_array_equal(mapped.field_values, reference.values)


def _episode_actions(scenario: str, capacity: int, steps: int) -> tuple[NDArray[Any], int]:
    """The team's actions over ``steps`` steps of seed 5e8, and the most capsules any robot's
    memory held."""
    env = target_tracking_v3.parallel_env(scenario=get_scenario(scenario, start_jitter_m=0.3))
    observations, _ = env.reset(seed=500_000_000)
    controllers = {a: NMPFC.from_env(env, obstacle_memory=capacity) for a in env.possible_agents}
    actions, most = [], 0
    for _ in range(steps):
        step = {a: controllers[a].predict(o)[0] for a, o in observations.items()}
        for controller in controllers.values():
            memory = controller._memory
            if memory is not None and memory.obstacles is not None:
                most = max(most, int(memory.obstacles.mask.sum()))
        actions.append(np.stack([step[a] for a in env.possible_agents]))
        observations, *_ = env.step(step)
        if not env.agents:
            break
    return np.stack(actions), most


@pytest.mark.parametrize("scenario", ["paper_wall", "u_trap", "moving_obstacles"])
def test_with_every_capsule_observed_the_memory_changes_nothing(scenario: str) -> None:
    """Bit for bit. On moving_obstacles the env reports the movers still at the first step:
    the memory must forget them once they move, or the planner would map them where they were."""
    env = target_tracking_v3.parallel_env(scenario=scenario)
    env.reset(seed=0)
    assert env.capsule_clearance.shape[-1] <= env.config.max_obstacles_observed
    off, _ = _episode_actions(scenario, 0, 150)
    on, most = _episode_actions(scenario, 32, 150)
    assert most >= len(env.scenario.static_capsules()) > 0  # the memory did fill
    np.testing.assert_array_equal(on, off)


def test_the_maze_keeps_the_top_boundary_in_the_planner_map_once_it_leaves_the_view(
    maps: list[tuple[NDArray[np.float64], NDArray[np.bool_]]],
) -> None:
    """Validation seed 5e8 + 15, the README's limit cycle: robot 1 sees the field's top wall,
    then, a little further on, eight nearer capsules push it out of its observation. The
    planner's map still holds it, where it is."""
    env = target_tracking_v3.parallel_env(scenario=get_scenario("maze", start_jitter_m=0.3))
    observations, _ = env.reset(seed=500_000_015)
    capsules = np.concatenate(
        [env.scenario.static_capsules(), *[w.capsules() for w in env.random_discs]]
    )
    assert len(capsules) > env.config.max_obstacles_observed
    top = capsules[int(np.argmax(np.minimum(capsules[:, 1], capsules[:, 3])))]
    agent = "robot_1"
    controller = NMPFC.from_env(env, obstacle_memory=32)
    others = {a: NMPFC.from_env(env) for a in env.possible_agents if a != agent}
    layout = env.layout

    def holds(relative: NDArray[np.float64], mask: NDArray[np.bool_], here: Any) -> bool:
        ends = top[:4] - np.tile(here, 2)
        return bool(np.any(mask & np.all(np.abs(relative[..., :4] - ends) < 1e-3, axis=-1)))

    seen = False
    after = 0
    for _ in range(400):
        named = layout.unpack(observations[agent].astype(np.float64))
        here = named["self_position"]
        observed = holds(named["obstacle_capsule"], named["obstacle_mask"] > 0.5, here)
        maps.clear()
        step = {agent: controller.predict(observations[agent])[0]}
        relative, mask = maps[-1]
        assert holds(relative[0], mask[0], here) == (observed or seen)
        seen |= observed
        after += seen and not observed
        if after == 25:
            break
        step.update({a: c.predict(observations[a])[0] for a, c in others.items()})
        observations, *_ = env.step(step)
    assert after == 25  # the top wall left robot 1's observation for 25 steps

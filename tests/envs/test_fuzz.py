"""Fuzzing Scenario JSON and EnvConfig: every input either builds an env that runs 200 steps with
finite observations, no robot outside the field and no robot inside an obstacle, or is refused
with a ValueError naming a field. A small budget runs in the default suite; ``-m slow`` runs
10^4 examples."""

from __future__ import annotations

import math
import re
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from envs import EnvConfig, OmniModel, Scenario, target_tracking_v3
from envs.config import RewardConfig, RobotConfig, RTDBConfig, SensorConfig, TargetConfig
from envs.scenario import TARGET_MOTION_KINDS

from .conftest import unsound_state

STEPS = 200

NAMED_FIELD = re.compile(
    r"\b(Scenario|EnvConfig|RobotStart|Wall|Disc|Polygon|MovingObstacle|TargetMotion|"
    r"RandomObstacles|RobotConfig|TargetConfig|SensorConfig|RTDBConfig|CTEConfig|RewardConfig|"
    r"OmniModel|NoiseModel|CostParams)\.\w+"
)
"""What a refusal must name: ``Owner.field``."""

hostile = st.one_of(
    st.sampled_from([0, -1, 1e300, -1e300, math.inf, -math.inf, math.nan, 10**400, True, False]),
    st.none(),
    st.text(max_size=3),
    st.lists(st.integers(-2, 2), max_size=3),
    st.dictionaries(st.text(max_size=2), st.integers(), max_size=1),
)
"""Values no field should take."""


def sometimes_hostile(sensible: st.SearchStrategy[Any]) -> st.SearchStrategy[Any]:
    """Mostly a sensible value, at times a hostile one."""
    return st.one_of(sensible, sensible, sensible, sensible, sensible, sensible, hostile)


def sensible(strategy: st.SearchStrategy[Any]) -> st.SearchStrategy[Any]:
    return strategy


Hostility = Any
""":func:`sensible` or :func:`sometimes_hostile`: how a field's strategy is wrapped."""


def coordinate(limit: float) -> st.SearchStrategy[float]:
    return st.floats(-limit, limit, allow_nan=False)


def point(h: Hostility, limit: float = 3.5) -> st.SearchStrategy[Any]:
    return h(st.lists(coordinate(limit), min_size=2, max_size=2))


@st.composite
def regular_polygon(draw: st.DrawFn) -> list[list[float]]:
    centre = draw(st.tuples(coordinate(3.0), coordinate(2.5)))
    radius = draw(st.floats(0.05, 1.0))
    sides = draw(st.integers(3, 7))
    step = draw(st.sampled_from([1, 1, 1, 2]))  # 2 draws a star for odd sides
    start = draw(st.floats(0, 2 * math.pi))
    return [
        [
            centre[0] + radius * math.cos(start + 2 * math.pi * step * k / sides),
            centre[1] + radius * math.sin(start + 2 * math.pi * step * k / sides),
        ]
        for k in range(sides)
    ]


def scenario_json(h: Hostility) -> st.SearchStrategy[dict[str, Any]]:
    """Scenario JSON objects; with ``h=sometimes_hostile``, any field may hold a hostile value."""
    obstacle = st.one_of(
        st.fixed_dictionaries(
            {"kind": st.just("wall"), "a": point(h), "b": point(h)},
            optional={"thickness_m": h(st.floats(0.005, 0.5))},
        ),
        st.fixed_dictionaries(
            {"kind": st.just("disc"), "center": point(h), "radius_m": h(st.floats(0.01, 1.0))}
        ),
        st.fixed_dictionaries(
            {
                "kind": h(st.just("polygon")),
                "vertices": h(st.one_of(regular_polygon(), st.lists(point(h), max_size=5))),
            }
        ),
    )
    moving_obstacle = st.fixed_dictionaries(
        {
            "radius_m": h(st.floats(0.05, 0.6)),
            "path": h(st.lists(point(h, 3.0), min_size=1, max_size=3)),
        },
        optional={
            "speed_mps": h(st.floats(0.0, 3.0)),
            "mode": h(st.sampled_from(["loop", "pingpong"])),
        },
    )
    target_motion = st.fixed_dictionaries(
        {"kind": h(st.sampled_from(TARGET_MOTION_KINDS))},
        optional={
            "velocity_mps": point(h, 3.0),
            "waypoints": h(st.lists(point(h, 3.0), min_size=1, max_size=4)),
            "speed_mps": h(st.floats(0.0, 4.0)),
            "accel_std_mps2": h(st.floats(0.0, 3.0)),
            "max_speed_mps": h(st.floats(0.0, 4.0)),
        },
    )
    robot = st.fixed_dictionaries(
        {"x": h(coordinate(3.5)), "y": h(coordinate(2.5))},
        optional={"theta": h(st.floats(-10.0, 10.0))},
    )
    return st.fixed_dictionaries(
        {"robots": h(st.lists(robot, min_size=1, max_size=4))},
        optional={
            "name": h(st.text(min_size=1, max_size=8)),
            "field_width_m": h(st.floats(4.0, 20.0)),
            "field_height_m": h(st.floats(4.0, 20.0)),
            "target_start": point(h),
            "target_motion": h(target_motion),
            "obstacles": h(st.lists(obstacle, max_size=3)),
            "moving_obstacles": h(st.lists(moving_obstacle, max_size=2)),
            "random_obstacles": h(
                st.fixed_dictionaries(
                    {"count": h(st.integers(0, 8))},
                    optional={
                        "radius_min_m": st.floats(0.01, 0.5),
                        "radius_max_m": st.floats(0.01, 1.5),
                        "clearance_m": st.floats(0.0, 0.6),
                    },
                )
            ),
            "time_limit_s": h(st.floats(0.05, 20.0)),
            "start_jitter_m": h(st.floats(0.0, 0.8)),
            "robot_radius_m": h(st.floats(0.02, 0.5)),
            "target_radius_m": h(st.floats(0.01, 0.3)),
        },
    )


@st.composite
def env_config(draw: st.DrawFn, h: Hostility) -> EnvConfig:
    """An EnvConfig built from drawn fields: a ValueError from any constructor is a refusal."""
    lower = draw(st.tuples(*[st.floats(-4.0, -0.1)] * 3))
    model = OmniModel(
        max_wheel_speed_mps=draw(h(st.floats(0.2, 6.0))),
        lag_tau_s=draw(h(st.floats(0.01, 1.0))),
        control_lower=lower,
        control_upper=tuple(-v for v in lower),
    )
    return EnvConfig(
        control_period_s=draw(h(st.floats(0.005, 0.5))),
        physics_substeps=draw(h(st.integers(1, 10))),
        solver_iterations=draw(h(st.integers(1, 20))),
        max_team_size=draw(h(st.integers(4, 8))),
        max_obstacles_observed=draw(h(st.integers(1, 10))),
        robot=RobotConfig(model=model, drive_max_force_n=draw(h(st.floats(10.0, 5000.0)))),
        target=TargetConfig(elasticity=draw(h(st.floats(0.0, 1.0)))),
        sensor=SensorConfig(
            range_m=draw(h(st.floats(0.1, 20.0))), noise_enabled=draw(h(st.booleans()))
        ),
        rtdb=RTDBConfig(
            latency_steps=draw(h(st.integers(0, 4))),
            drop_probability=draw(h(st.floats(0.0, 0.9))),
        ),
        reward=RewardConfig(terminate_on_contact=draw(h(st.booleans()))),
    )


@st.composite
def fuzz_inputs(draw: st.DrawFn) -> tuple[Any, Any, int]:
    """A scenario JSON object, a deferred EnvConfig and a seed: all sensible three times in four
    (so that most such examples run), with hostile values sprinkled in otherwise."""
    h = draw(st.sampled_from([sensible, sensible, sensible, sometimes_hostile]))
    return draw(scenario_json(h)), env_config(h), draw(st.integers(0, 2**31))


def _refused(error: ValueError) -> None:
    assert NAMED_FIELD.search(str(error)) or "a scenario must be" in str(error), (
        f"a refusal that names no field: {error}"
    )


def run_fuzz_case(inputs: tuple[Any, Any, int], draw: st.DataObject) -> None:
    data, config_strategy, seed = inputs
    try:
        scenario = Scenario.from_dict(data)
        config = draw.draw(config_strategy)
        env = target_tracking_v3.parallel_env(scenario=scenario, config=config)
        observations, _ = env.reset(seed=seed)
    except ValueError as error:
        _refused(error)
        return
    rng = np.random.default_rng(seed)
    for step in range(STEPS):
        assert all(np.isfinite(o).all() for o in observations.values()), f"step {step}"
        problem = unsound_state(env)
        assert problem is None, f"step {step}: {problem}"
        if not env.agents:
            observations, _ = env.reset(seed=seed + step + 1)
            continue
        # Flat out more often than not: that is what drives bodies into obstacles.
        actions = {
            agent: (rng.choice([-1.0, 1.0], 3) if rng.random() < 0.7 else rng.uniform(-1, 1, 3))
            for agent in env.agents
        }
        observations, *_ = env.step(actions)


FUZZ_SETTINGS = {
    "deadline": None,
    "suppress_health_check": [HealthCheck.too_slow, HealthCheck.data_too_large],
    "derandomize": True,
}


@settings(max_examples=100, **FUZZ_SETTINGS)
@given(fuzz_inputs(), st.data())
def test_fuzzed_scenarios_and_configs_run_soundly_or_are_refused_by_name(inputs, draw):
    run_fuzz_case(inputs, draw)


@pytest.mark.slow
@settings(max_examples=10_000, **FUZZ_SETTINGS)
@given(fuzz_inputs(), st.data())
def test_fuzzed_scenarios_and_configs_at_length(inputs, draw):
    run_fuzz_case(inputs, draw)

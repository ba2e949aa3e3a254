"""v3 (track re-acquisition), v2 (none, closed form) and v1 (none, on LAPACK), side by side."""

from __future__ import annotations

import math

import gymnasium
import numpy as np
import pettingzoo
import pytest

from envs import (
    CTEConfig,
    EnvConfig,
    RTDBConfig,
    target_tracking_v1,
    target_tracking_v2,
    target_tracking_v3,
)
from envs.pinned_version import PinnedVersion

# A ball_random_walk episode, random actions, in which a robot's track is lost and re-acquired
# (zero actions lose none on seeds 0-29).
REACQUIRED_SEED = 1
REACQUIRED_STEPS = 750

CTE_FIELDS = {  # version: (linear_algebra, reacquire_after_s) of its default config
    3: ("closed_form", 0.3),
    2: ("closed_form", math.inf),
    1: ("lapack", math.inf),
}


def _cte_fields(cte: CTEConfig) -> tuple[str, float]:
    return (cte.linear_algebra, cte.reacquire_after_s)


def _estimates(env, seed: int, steps: int) -> list[np.ndarray]:
    """Every robot's CTE state and covariance after each step, zero actions."""
    env.reset(seed=seed)
    rows = []
    zero = {agent: np.zeros(3) for agent in env.possible_agents}
    for _ in range(steps):
        env.step(zero)
        rows.append(np.concatenate([env.cte.state.ravel(), env.cte.covariance.ravel()]))
    return rows


def _episode(
    env, seed: int, steps: int, random_actions: bool = False
) -> tuple[list[np.ndarray], list[float]]:
    """The team's observations and the CTE's longest unfused time after reset and each step,
    until the episode ends; zero actions, or uniform ones drawn from ``seed``."""
    observations, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    rows, unfused_s = [], []
    for _ in range(steps + 1):
        rows.append(np.concatenate([observations[agent] for agent in env.possible_agents]))
        unfused_s.append(float(env.cte.unseen_time_s.max()))
        if not env.agents:
            break
        draw = (lambda: rng.uniform(-1.0, 1.0, 3)) if random_actions else (lambda: np.zeros(3))
        observations, *_ = env.step({agent: draw().astype(np.float32) for agent in env.agents})
    return rows, unfused_s


def test_v3_reacquires_and_v2_and_v1_do_not() -> None:
    modules = {3: target_tracking_v3, 2: target_tracking_v2, 1: target_tracking_v1}
    for version, module in modules.items():
        env = module.parallel_env(scenario="open_field")
        assert _cte_fields(env.config.cte) == CTE_FIELDS[version]
        assert env.metadata["name"] == f"target_tracking_v{version}"
    assert target_tracking_v3.parallel_env().config == EnvConfig()


@pytest.mark.parametrize("module", [target_tracking_v2, target_tracking_v1])
def test_an_old_version_forces_its_cte_fields_and_keeps_the_rest_of_the_config(module) -> None:
    """v2 forces no re-acquisition; v1 forces that and LAPACK; every other field is the caller's,
    through the parallel, AEC and Gymnasium entry points alike."""
    version = int(module.__name__.rsplit("_v", 1)[1])
    cte = CTEConfig(gate_sigma=4.0, reacquire_after_s=0.5, linear_algebra="closed_form")
    config = EnvConfig(rtdb=RTDBConfig(latency_steps=3), cte=cte)
    env = module.parallel_env("paper_wall", config=config)
    assert _cte_fields(env.config.cte) == CTE_FIELDS[version]
    assert env.config.cte.gate_sigma == 4.0
    assert env.config.rtdb.latency_steps == 3
    aec = module.env(scenario="paper_wall", config=config)
    assert _cte_fields(aec.unwrapped.config.cte) == CTE_FIELDS[version]
    view = module.gym_env(scenario="open_field", config=config, teammate_policy="zero")
    assert _cte_fields(view.team.config.cte) == CTE_FIELDS[version]
    assert view.team.config.cte.gate_sigma == 4.0
    with pytest.raises(ValueError, match="config"):
        module.parallel_env(config="closed_form")


def test_a_pinned_version_names_only_cte_fields() -> None:
    with pytest.raises(ValueError, match="cte_fields.*reacquire_after"):
        PinnedVersion(name="target_tracking_v9", cte_fields={"reacquire_after": math.inf})


def test_v1_and_v2_differ_only_in_the_estimates_last_bits() -> None:
    """Zero actions: the robots stay put, so the only difference is the filter's arithmetic."""
    v1 = _estimates(target_tracking_v1.parallel_env(scenario="paper_wall"), 3, 40)
    v2 = _estimates(target_tracking_v2.parallel_env(scenario="paper_wall"), 3, 40)
    for a, b in zip(v1, v2, strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-15)
    assert any(not np.array_equal(a, b) for a, b in zip(v1, v2, strict=True))


def test_v3_is_v2_bit_for_bit_while_no_track_is_lost() -> None:
    """paper_wall, zero actions: robot 1 never sees the ball, robot 2 never loses it."""
    v3, _ = _episode(target_tracking_v3.parallel_env(scenario="paper_wall"), 3, 200)
    v2, _ = _episode(target_tracking_v2.parallel_env(scenario="paper_wall"), 3, 200)
    assert len(v3) == 201
    for a, b in zip(v3, v2, strict=True):
        np.testing.assert_array_equal(a, b)


def test_v3_differs_from_v2_only_after_a_track_is_lost() -> None:
    """ball_random_walk: the ball leaves a track's gate; v3 restarts the track from the rejected
    measurements, v2 drifts on. Until some track has gone unfused for v3's 0.3 s the two are the
    same to the bit."""
    v3, _ = _episode(
        target_tracking_v3.parallel_env(scenario="ball_random_walk"),
        REACQUIRED_SEED,
        REACQUIRED_STEPS,
        random_actions=True,
    )
    v2, v2_unfused = _episode(
        target_tracking_v2.parallel_env(scenario="ball_random_walk"),
        REACQUIRED_SEED,
        REACQUIRED_STEPS,
        random_actions=True,
    )
    assert len(v3) == len(v2) == REACQUIRED_STEPS + 1
    assert max(v2_unfused) > 1.0  # v2's track stays lost
    lost = next(step for step, unfused in enumerate(v2_unfused) if unfused >= 0.3 - 1e-9)
    for a, b in zip(v3[:lost], v2[:lost], strict=True):
        np.testing.assert_array_equal(a, b)
    assert any(not np.array_equal(a, b) for a, b in zip(v3[lost:], v2[lost:], strict=True))


def test_every_version_is_registered() -> None:
    for version, fields in CTE_FIELDS.items():
        parallel = pettingzoo.make(
            "parallel", f"nmpfc/target_tracking-v{version}", scenario="open_field"
        )
        assert isinstance(parallel, pettingzoo.ParallelEnv)
        assert _cte_fields(parallel.config.cte) == fields
        aec = pettingzoo.make("aec", f"nmpfc/target_tracking-v{version}", max_cycles=5)
        assert isinstance(aec, pettingzoo.AECEnv)
        assert _cte_fields(aec.unwrapped.config.cte) == fields
        view = gymnasium.make(
            f"TargetTracking-v{version}", scenario="open_field", teammate_policy="zero"
        )
        assert _cte_fields(view.unwrapped.team.config.cte) == fields


@pytest.mark.parametrize("value", ["LAPACK", "", None, 1, "gauss"])
def test_bad_linear_algebra_names_the_field(value) -> None:
    with pytest.raises(ValueError, match="linear_algebra"):
        CTEConfig(linear_algebra=value)

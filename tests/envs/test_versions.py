"""v2 (the CTE in closed form) and v1 (the CTE on LAPACK), side by side."""

from __future__ import annotations

import gymnasium
import numpy as np
import pettingzoo
import pytest

from envs import CTEConfig, EnvConfig, RTDBConfig, target_tracking_v1, target_tracking_v2


def _estimates(env, seed: int, steps: int) -> list[np.ndarray]:
    """Every robot's CTE state and covariance after each step, zero actions."""
    env.reset(seed=seed)
    rows = []
    zero = {agent: np.zeros(3) for agent in env.possible_agents}
    for _ in range(steps):
        env.step(zero)
        rows.append(np.concatenate([env.cte.state.ravel(), env.cte.covariance.ravel()]))
    return rows


def test_v2_fuses_in_closed_form_and_v1_on_lapack() -> None:
    v2 = target_tracking_v2.parallel_env(scenario="open_field")
    v1 = target_tracking_v1.parallel_env(scenario="open_field")
    assert v2.config.cte.linear_algebra == "closed_form"
    assert v1.config.cte.linear_algebra == "lapack"
    assert v2.metadata["name"] == "target_tracking_v2"
    assert v1.metadata["name"] == "target_tracking_v1"


def test_v1_forces_lapack_and_keeps_the_rest_of_the_config() -> None:
    closed_form = CTEConfig(gate_sigma=4.0, linear_algebra="closed_form")
    config = EnvConfig(rtdb=RTDBConfig(latency_steps=3), cte=closed_form)
    env = target_tracking_v1.parallel_env("paper_wall", config=config)
    assert env.config.cte.linear_algebra == "lapack"
    assert env.config.cte.gate_sigma == 4.0
    assert env.config.rtdb.latency_steps == 3
    aec = target_tracking_v1.env(scenario="paper_wall", config=config)
    assert aec.unwrapped.config.cte.linear_algebra == "lapack"
    with pytest.raises(ValueError, match="config"):
        target_tracking_v1.parallel_env(config="lapack")


def test_the_versions_differ_only_in_the_estimates_last_bits() -> None:
    """Zero actions: the robots stay put, so the only difference is the filter's arithmetic."""
    v1 = _estimates(target_tracking_v1.parallel_env(scenario="paper_wall"), 3, 40)
    v2 = _estimates(target_tracking_v2.parallel_env(scenario="paper_wall"), 3, 40)
    for a, b in zip(v1, v2, strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-15)
    assert any(not np.array_equal(a, b) for a, b in zip(v1, v2, strict=True))


def test_both_versions_are_registered() -> None:
    for version, algebra in ((1, "lapack"), (2, "closed_form")):
        parallel = pettingzoo.make(
            "parallel", f"nmpfc/target_tracking-v{version}", scenario="open_field"
        )
        assert parallel.config.cte.linear_algebra == algebra
        aec = pettingzoo.make("aec", f"nmpfc/target_tracking-v{version}", max_cycles=5)
        assert aec.unwrapped.config.cte.linear_algebra == algebra
        view = gymnasium.make(
            f"TargetTracking-v{version}", scenario="open_field", teammate_policy="zero"
        )
        assert view.unwrapped.team.config.cte.linear_algebra == algebra


@pytest.mark.parametrize("value", ["LAPACK", "", None, 1, "gauss"])
def test_bad_linear_algebra_names_the_field(value) -> None:
    with pytest.raises(ValueError, match="linear_algebra"):
        CTEConfig(linear_algebra=value)

"""Shared data of the baselines tests: a tiny expert data set and a policy trained on it."""

from __future__ import annotations

import pytest

from baselines import BCConfig, Demonstrations, LearnedPolicy, roll_out, train_bc
from envs import EnvConfig, Scenario, get_scenario

TINY_SCENARIO = get_scenario("paper_wall", time_limit_s=0.8, start_jitter_m=0.3)
"""20 steps per episode, robot starts perturbed so that episodes differ."""

TINY_SEEDS = (0, 1, 2, 3)


@pytest.fixture(scope="session")
def tiny_scenario() -> Scenario:
    return TINY_SCENARIO


@pytest.fixture(scope="session")
def tiny_demos() -> Demonstrations:
    """Four expert episodes of 20 steps, two robots: 160 rows."""
    return roll_out(TINY_SCENARIO, EnvConfig(), TINY_SEEDS, num_envs=4)


@pytest.fixture(scope="session")
def tiny_policy(tiny_demos: Demonstrations) -> LearnedPolicy:
    """A student behaviour-cloned on :func:`tiny_demos` for a few epochs."""
    return train_bc(tiny_demos, BCConfig(epochs=5, batch_size=64)).policy

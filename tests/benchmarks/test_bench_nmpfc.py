"""benchmarks/bench_nmpfc.py: the closed-loop recorder plays the expert as the expert plays."""

from __future__ import annotations

import numpy as np

from tests.benchmarks.scripts import load_script


def test_closed_loop_states_records_a_short_episode_of_each_scenario() -> None:
    """The recorder wraps ``NMPFC.solve_batch``: it must take every keyword the controller
    passes (it once missed ``remembered`` and the benchmark stopped with a TypeError)."""
    module = load_script("bench_nmpfc")
    states = module.closed_loop_states(every=5, seed=0, time_limit_s=0.5)
    assert len(states) > 0
    names = {state.scenario for state in states}
    assert names == {name for name, _ in module.CLOSED_LOOP_SCENARIOS}


def test_closed_loop_states_play_the_expert_with_its_overrides() -> None:
    """``overrides`` reach the experts that play the episodes: with orbit coordinates their
    states (and so their warm starts) differ from the default expert's."""
    module = load_script("bench_nmpfc")
    plain = module.closed_loop_states(every=5, seed=0, time_limit_s=0.6)
    orbit = module.closed_loop_states(
        every=5, seed=0, time_limit_s=0.6, overrides={"orbit_coordinates": True}
    )
    assert len(plain) == len(orbit)
    assert any(
        not np.array_equal(a.observation, b.observation) for a, b in zip(plain, orbit, strict=True)
    )


def test_planner_times_times_every_call_the_expert_makes() -> None:
    """One timed call per robot per step in every scenario (each robot has its own expert,
    whose predictor calls the planner once a step), and the predictor's own function back in
    place afterwards."""
    from controllers.nmpfc import model

    module = load_script("bench_nmpfc")
    before = model.build_fields
    times, built = module.planner_times(("door", "paper_wall"), seed=0, time_limit_s=0.2)
    # 0.2 s of 40 ms steps, two robots each.
    assert times.shape == built.shape == (2 * 5 * 2,)
    assert np.all(times > 0.0)
    assert model.build_fields is before

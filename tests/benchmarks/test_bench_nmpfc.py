"""benchmarks/bench_nmpfc.py: the closed-loop recorder plays the expert as the expert plays."""

from __future__ import annotations

from tests.benchmarks.scripts import load_script


def test_closed_loop_states_records_a_short_episode_of_each_scenario() -> None:
    """The recorder wraps ``NMPFC.solve_batch``: it must take every keyword the controller
    passes (it once missed ``remembered`` and the benchmark stopped with a TypeError)."""
    module = load_script("bench_nmpfc")
    states = module.closed_loop_states(every=5, seed=0, time_limit_s=0.5)
    assert len(states) > 0
    names = {state.scenario for state in states}
    assert names == {name for name, _ in module.CLOSED_LOOP_SCENARIOS}

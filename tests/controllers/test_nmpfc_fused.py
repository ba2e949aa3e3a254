"""The fused solve (one compiled call per batch) against iRprop- over the Python objective."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from controllers import NMPFC, NMPFCConfig
from controllers.nmpfc.solver import irprop_minus
from envs.config import EnvConfig
from envs.layout import ObservationLayout
from envs.plant import Plant
from envs.scenarios import get_scenario

PLANT = Plant.of(EnvConfig(), get_scenario("paper_wall"))


def _oracle(controller: NMPFC, observations, warm, searching):
    """The solve as iRprop- over the Python objective runs it."""
    scene = controller.predictor.decode(observations)
    objective = controller._batch_objective(scene, searching)
    nc = controller.config.control_horizon
    held = np.tile(scene.previous_command, nc)
    first = np.where(np.all(np.isfinite(warm), axis=1, keepdims=True), warm, held)
    chosen = [first, np.zeros_like(first)] if controller.config.start_from_stop else [first]
    moves = controller._moves
    if moves.shape[0]:
        candidates = np.ascontiguousarray(np.broadcast_to(moves, (scene.size, *moves.shape)))
        chosen.append(moves[np.argmin(objective(candidates), axis=1)])
    result = irprop_minus(
        objective,
        np.stack(chosen, axis=1),
        controller._lower,
        controller._upper,
        controller._settings,
    )
    return result.x, result.value, scene


@pytest.mark.parametrize(
    "overrides",
    [
        {},
        {"direction_start_speed_mps": 0.0, "start_from_stop": False},
        {"all_starts_iterations": 20, "rprop_iterations": 7},
        {"distance_path": "detour"},
    ],
)
def test_fused_solve_matches_irprop_over_the_python_objective_bit_for_bit(
    layout: ObservationLayout, random_observations, overrides
):
    controller = NMPFC(dataclasses.replace(NMPFCConfig(), **overrides), PLANT, layout)
    observations = random_observations(24, 7)
    rng = np.random.default_rng(8)
    nc = controller.config.control_horizon
    warm = rng.uniform(controller._lower, controller._upper, size=(24, nc * 3))
    warm[::3] = np.nan
    searching = rng.random(24) < 0.25
    x, value, scene = _oracle(controller, observations, warm, searching)
    fused_x, fused_value, _ = controller._minimise(scene, warm.reshape(24, nc, 3), searching)
    assert np.isfinite(value).all()
    np.testing.assert_array_equal(fused_x, x)
    np.testing.assert_array_equal(fused_value, value)

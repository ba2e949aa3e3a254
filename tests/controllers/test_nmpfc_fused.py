"""The fused solve (one compiled call per batch) against iRprop- over the Python objective."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from controllers import NMPFC, NMPFCConfig
from controllers.nmpfc.solver import (
    clip_into,
    from_sheared,
    irprop_minus,
    rprop_move,
    to_sheared,
)
from envs.config import EnvConfig
from envs.layout import ObservationLayout
from envs.plant import Plant
from envs.scenarios import get_scenario

PLANT = Plant.of(EnvConfig(), get_scenario("paper_wall"))


def _starts(controller: NMPFC, scene, warm, objective):
    """The warm (or held) start, the stop, and the best direction start by its cost."""
    nc = controller.config.control_horizon
    held = np.tile(scene.previous_command, nc)
    first = np.where(np.all(np.isfinite(warm), axis=1, keepdims=True), warm, held)
    chosen = [first, np.zeros_like(first)] if controller.config.start_from_stop else [first]
    moves = controller._moves
    if moves.shape[0]:
        candidates = np.ascontiguousarray(np.broadcast_to(moves, (scene.size, *moves.shape)))
        chosen.append(moves[np.argmin(objective(candidates), axis=1)])
    return np.stack(chosen, axis=1)


def _shear(controller: NMPFC):
    """The search's shear, zeros where the controls are searched as they are."""
    shear = controller._shear
    return np.zeros_like(controller._lower) if shear is None else shear


def _oracle(controller: NMPFC, observations, warm, searching):
    """The solve as iRprop- over the Python objective runs it, in the search's coordinates."""
    scene = controller.predictor.decode(observations)
    objective = controller._batch_objective(scene, searching)
    shear = _shear(controller)
    result = irprop_minus(
        lambda points: objective(from_sheared(points, shear)),
        to_sheared(_starts(controller, scene, warm, objective), shear),
        controller._lower,
        controller._upper,
        controller._settings,
        shear,
    )
    return from_sheared(result.x, shear), result.value, scene


def _analytic_oracle(controller: NMPFC, observations, warm, searching):
    """iRprop- on Objective.gradient, one step per variable from its analytic gradient, with
    the bookkeeping of irprop_minus written out in Python."""
    scene = controller.predictor.decode(observations)
    pruned, weights = controller._weighted_scene(scene, searching)
    shear = _shear(controller)
    x = _starts(controller, scene, warm, controller._batch_objective(scene, searching))
    settings = controller._settings
    box = settings.box(controller._lower, controller._upper, shear)
    x = clip_into(to_sheared(x, shear), box)
    step = np.broadcast_to(box.initial_step, x.shape).copy()
    step[:, 0] = box.warm_initial_step
    previous = np.zeros_like(x)
    rows = np.arange(scene.size)
    best_x, best_value = x[:, 0].copy(), np.full(scene.size, np.inf)
    for iteration in range(settings.iterations):
        values, gradients = controller.objective.gradient(
            pruned,
            weights,
            controller.predictor.rollout,
            from_sheared(x, shear).reshape(*x.shape[:2], -1, 3),
        )
        gradients = gradients.reshape(x.shape)
        for i in np.flatnonzero(shear):  # the chain rule into the sheared coordinates
            gradients[..., i - 1] -= shear[i] * gradients[..., i]
        start = np.argmin(values, axis=1)
        better = values[rows, start] < best_value
        best_value[better] = values[rows, start][better]
        best_x[better] = x[rows, start][better]
        if iteration == settings.iterations - 1:
            break
        if iteration + 1 == settings.all_starts_iterations and x.shape[1] > 1:
            keep = (rows, start)
            x, step, previous = x[keep][:, None], step[keep][:, None], previous[keep][:, None]
            gradients = gradients[keep][:, None]
        for b, s, i in np.ndindex(*x.shape):
            rprop_move(i, gradients[b, s, i], x[b, s], step[b, s], previous[b, s], box)
    return from_sheared(best_x, shear), best_value, scene


ORACLES = {"differences": _oracle, "analytic": _analytic_oracle}
"""The Python solve each gradient's fused solve must reproduce."""


@pytest.mark.parametrize("gradient", sorted(ORACLES))
@pytest.mark.parametrize(
    "overrides",
    [
        {},
        {"direction_start_speed_mps": 0.0, "start_from_stop": False},
        {"all_starts_iterations": 20, "rprop_iterations": 7},
        {"distance_path": "detour"},
        {"orbit_coordinates": True},
        {"orbit_coordinates": True, "all_starts_iterations": 20, "rprop_iterations": 7},
    ],
)
def test_fused_solve_matches_irprop_over_the_python_objective_bit_for_bit(
    layout: ObservationLayout, random_observations, gradient, overrides
):
    config = dataclasses.replace(NMPFCConfig(), gradient=gradient, **overrides)
    controller = NMPFC(config, PLANT, layout)
    observations = random_observations(24, 7)
    rng = np.random.default_rng(8)
    nc = controller.config.control_horizon
    warm = rng.uniform(controller._lower, controller._upper, size=(24, nc * 3))
    warm[::3] = np.nan
    searching = rng.random(24) < 0.25
    x, value, scene = ORACLES[gradient](controller, observations, warm, searching)
    fused_x, fused_value, _ = controller._minimise(scene, warm.reshape(24, nc, 3), searching)
    assert np.isfinite(value).all()
    np.testing.assert_array_equal(fused_x, x)
    np.testing.assert_array_equal(fused_value, value)

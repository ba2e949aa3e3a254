"""The NMPFC policy: configuration, solving, warm starts, determinism, batching, safe stops."""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest

from controllers import NMPFC, Controller, NMPFCConfig
from controllers.nmpfc.controller import NMPFCState
from controllers.nmpfc.cost import Objective
from controllers.nmpfc.solver import shift_controls
from envs.config import EnvConfig
from envs.cost import CostParams
from envs.kinematics import OmniModel
from envs.layout import ObservationLayout
from envs.plant import Plant
from envs.scenarios import get_scenario

PLANT = Plant.of(EnvConfig(), get_scenario("paper_wall"))
"""The default world, stated: the controllers take no default of their own."""


@pytest.fixture
def controller(layout: ObservationLayout) -> NMPFC:
    return NMPFC(NMPFCConfig(), PLANT, layout)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("prediction_horizon", 0),
        ("control_horizon", 8),
        ("prediction_start", 8),
        ("rprop_iterations", True),
        ("all_starts_iterations", 0),
        ("direction_start_speed_mps", -0.1),
        ("step_min", 0.0),
        ("initial_step", 2.0),
        ("eta_plus", 1.0),
        ("eta_minus", 1.0),
        ("fd_step", 0.0),
        ("fd_step", True),  # a bool is no step size (JSON's true would read as 1)
        ("detour_margin_m", 0.0),
        ("information_gate_m", -0.5),
        ("information_gate_m", float("nan")),
        ("cost", "paper"),
        ("orbit_coordinates", 1),
        ("still_effort_weight", -1.0),
        ("still_effort_weight", float("inf")),
    ],
)
def test_config_rejects_bad_values_naming_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        NMPFCConfig(**{field: value})


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("physics_substeps", 1.5),
        ("control_period_s", -0.04),
        ("robot_radius_m", float("nan")),
        ("model", "omni"),
        ("noise", None),
    ],
)
def test_the_plant_rejects_bad_values_naming_the_field(field, value):
    with pytest.raises(ValueError, match=f"Plant.{field}"):
        dataclasses.replace(PLANT, **{field: value})


def test_the_controller_rejects_a_plant_without_the_stop_command(layout):
    model = OmniModel(control_lower=(0.1, -1.0, -1.0), control_upper=(1.0, 1.0, 1.0))
    with pytest.raises(ValueError, match="Plant.model bounds must contain the zero"):
        NMPFC(NMPFCConfig(), dataclasses.replace(PLANT, model=model), layout)
    slow = OmniModel(control_lower=(-0.5, -0.5, -1.0), control_upper=(0.5, 0.5, 1.0))
    with pytest.raises(ValueError, match="direction_start_speed_mps must be in \\[0, 0.5\\]"):
        NMPFC(NMPFCConfig(), dataclasses.replace(PLANT, model=slow), layout)
    with pytest.raises(ValueError, match="NMPFC needs a Plant"):
        NMPFC(NMPFCConfig(), layout, layout)  # type: ignore[arg-type]


def test_config_defaults_follow_the_paper():
    config = NMPFCConfig()
    assert (config.prediction_start, config.prediction_horizon, config.control_horizon) == (1, 7, 2)
    assert (config.eta_plus, config.eta_minus) == (1.2, 0.5)
    np.testing.assert_array_equal(config.cost.weights, [505, 918, 297, 510, 500, 500, 5])


def _fake_env(layout: ObservationLayout, config: EnvConfig) -> SimpleNamespace:
    scenario = dataclasses.replace(get_scenario("paper_wall"), robot_radius_m=0.2)
    return SimpleNamespace(layout=layout, config=config, scenario=scenario)


def test_from_env_reads_the_env_and_takes_overrides(layout):
    env_config = EnvConfig(control_period_s=0.05, physics_substeps=5)
    controller = NMPFC.from_env(_fake_env(layout, env_config), rprop_iterations=4)
    assert controller.layout is layout
    assert controller.plant == Plant(
        model=env_config.robot.model,
        control_period_s=0.05,
        physics_substeps=5,
        robot_radius_m=0.2,
        noise=env_config.sensor.noise,
        field_width_m=8.0,
        field_height_m=6.0,
    )
    assert controller.config.cost is env_config.reward.cost
    assert controller.config.rprop_iterations == 4
    with pytest.raises(ValueError, match="horizon_steps"):
        NMPFC.from_env(_fake_env(layout, env_config), horizon_steps=3)
    # The plant is the env's, not a setting of the controller.
    with pytest.raises(ValueError, match="robot_radius_m"):
        NMPFC.from_env(_fake_env(layout, env_config), robot_radius_m=0.3)


def test_satisfies_the_controller_protocol(controller):
    assert isinstance(controller, Controller)


def test_solve_improves_on_its_starts_and_stays_in_bounds(controller, random_observations):
    for observation in random_observations(6, seed=0):
        result = controller.solve(observation)
        assert result.status == "ok" and result.iterations == controller.config.rprop_iterations
        assert result.controls.shape == (2, 3)
        assert np.all(result.controls >= controller.plant.model.lower)
        assert np.all(result.controls <= controller.plant.model.upper)
        held = np.tile(controller.predictor.decode(observation[None]).previous_command, (2, 1))
        assert result.cost <= controller.cost(observation, np.zeros((2, 3)))
        assert result.cost <= controller.cost(observation, held)
        assert result.cost == pytest.approx(
            controller.cost(observation, result.controls), rel=1e-12
        )
        np.testing.assert_allclose(
            result.action, controller.plant.model.command_to_action(result.controls[0]), atol=1e-6
        )


def test_drives_toward_a_distant_target(controller, make_observation):
    result = controller.solve(make_observation(target=(3.0, 0.0)))
    assert result.controls[0, 0] > 0.5 and abs(result.controls[0, 1]) < 0.3


def _multistart_reference(controller: NMPFC, observation, starts: int = 8) -> float:
    """Best L-BFGS-B cost over random starts on the NMPFC's own cost (the bench's reference)."""
    from scipy.optimize import minimize

    rng = np.random.default_rng(0)
    nc = controller.config.control_horizon
    lower = np.tile(controller.plant.model.lower, nc)
    upper = np.tile(controller.plant.model.upper, nc)
    best = np.inf
    for _ in range(starts):
        result = minimize(
            lambda x: controller.cost(observation, x.reshape(nc, 3)),
            rng.uniform(lower, upper),
            method="L-BFGS-B",
            bounds=list(zip(lower, upper, strict=True)),
        )
        best = min(best, float(result.fun))
    return best


def test_warm_started_solves_stay_near_a_multistart_optimum(controller, make_observation):
    # A still target round which the robot has nearly settled: the closed-loop case where a
    # large first step from the warm start threw the solution out of its basin.
    first = make_observation(position=(0.0, 0.0), target=(1.05, 0.1), mates=((1.2, 1.3),))
    second = make_observation(
        position=(0.005, 0.002), target=(1.05, 0.1), mates=((1.2, 1.3),), velocity=(0.02, 0.0, 0)
    )
    warm = shift_controls(controller.solve(first).controls)
    result = controller.solve(second, warm_start=warm)
    assert result.cost <= 1.02 * _multistart_reference(controller, second)


def test_cold_solves_are_near_a_multistart_optimum(controller, random_observations):
    ratios = [
        controller.solve(o).cost / _multistart_reference(controller, o)
        for o in random_observations(4, seed=1)
    ]
    assert max(ratios) <= 1.05, ratios


def test_predict_warm_starts_from_the_shifted_solution(layout, make_observation):
    first = make_observation(target=(2.0, 1.0), velocity=(0.2, 0.0, 0.0))
    second = make_observation(position=(0.01, 0.0), target=(2.0, 1.0), velocity=(0.3, 0.0, 0.1))
    policy, reference = NMPFC(NMPFCConfig(), PLANT, layout), NMPFC(NMPFCConfig(), PLANT, layout)
    policy.predict(first)
    action, state = policy.predict(second)
    expected = reference.solve(second, warm_start=shift_controls(reference.solve(first).controls))
    np.testing.assert_array_equal(action, expected.action)
    # The state handed back holds the next warm start: this solution shifted by one period.
    assert isinstance(state, NMPFCState) and state.size == 1
    np.testing.assert_allclose(state.warm_starts[0], shift_controls(expected.controls), atol=1e-12)
    # An episode start forgets the plan: the same as a freshly reset controller.
    restarted, _ = policy.predict(second, episode_start=np.array([True]))
    np.testing.assert_array_equal(restarted, reference.solve(second).action)
    policy.reset()
    np.testing.assert_array_equal(policy.predict(second)[0], reference.solve(second).action)


def test_a_threaded_state_gives_the_actions_of_the_controllers_own_memory(
    layout, random_observations
):
    observations = random_observations(6, seed=4).reshape(3, 2, -1)
    remembering, threaded = NMPFC(NMPFCConfig(), PLANT, layout), NMPFC(NMPFCConfig(), PLANT, layout)
    state = threaded.initial_state(2)
    for step in observations:
        before = state.warm_starts.copy()
        expected, _ = remembering.predict(step)
        actions, following = threaded.predict(step, state)
        np.testing.assert_array_equal(actions, expected)
        # The call is pure in its state: the one passed in is left as it was.
        np.testing.assert_array_equal(state.warm_starts, before)
        state = following
    # Passing a state leaves the controller's own memory unused.
    assert threaded._memory is None


def test_streams_of_one_state_are_independent_rows(layout, random_observations):
    observations = random_observations(6, seed=5).reshape(3, 2, -1)
    together = NMPFC(NMPFCConfig(), PLANT, layout)
    state = together.initial_state(3)
    alone = [NMPFC(NMPFCConfig(), PLANT, layout) for _ in range(2)]
    for step in observations:
        # Streams 2 and 0, in that order, of a state holding three.
        rows = np.array([2, 0])
        actions, part = together.predict(step, state.take(rows))
        state.put(rows, part)
        for k in range(2):
            np.testing.assert_array_equal(actions[k], alone[k].predict(step[k])[0])
    np.testing.assert_array_equal(state.warm_starts[1], np.full((2, 3), np.nan))


def test_a_state_of_another_size_is_refused_by_name(layout, random_observations):
    observations = random_observations(3, seed=6)
    policy = NMPFC(NMPFCConfig(), PLANT, layout)
    with pytest.raises(ValueError, match="state holds 2 rows but the observations hold 3"):
        policy.predict(observations, policy.initial_state(2))
    with pytest.raises(ValueError, match="state must be an NMPFCState"):
        policy.predict(observations, {})
    policy.predict(observations)
    # The memory of state-less calls is not silently dropped for another batch size.
    with pytest.raises(ValueError, match="memory of the state-less calls holds 3 rows"):
        policy.predict(observations[:2])
    policy.reset()
    assert policy.predict(observations[:2])[0].shape == (2, 3)


def test_same_observations_give_bit_identical_actions(layout, random_observations):
    observations = random_observations(5, seed=2)
    runs = []
    for _ in range(2):
        policy = NMPFC(NMPFCConfig(), PLANT, layout)
        runs.append(np.stack([policy.predict(o)[0] for o in observations]))
    np.testing.assert_array_equal(runs[0], runs[1])
    assert runs[0].dtype == np.float32 and runs[0].shape == (5, 3)


def test_batched_solve_equals_per_robot_solves(controller, random_observations):
    observations = random_observations(8, seed=3)
    batch = controller.solve_batch(observations)
    assert len(batch) == 8
    for i, observation in enumerate(observations):
        single = controller.solve(observation)
        np.testing.assert_allclose(batch[i].controls, single.controls, rtol=0, atol=1e-12)
        assert batch[i].cost == pytest.approx(single.cost, rel=1e-12)
    actions, _ = controller.predict(observations)
    assert actions.shape == (8, 3)


def test_no_target_holds_still(controller, make_observation):
    result = controller.solve(make_observation(target=None))
    assert result.status == "no_target"
    np.testing.assert_array_equal(result.controls, np.zeros((2, 3)))
    np.testing.assert_array_equal(result.action, np.zeros(3))
    assert controller.stats.no_target == 1 and controller.stats.fallbacks == 1
    assert controller.stats.nonfinite == 0


def test_nan_observation_stops_and_is_counted(controller, make_observation):
    # Choice: a corrupted observation stops that robot (and is counted) instead of raising,
    # so one bad message does not end the team's episode.
    good = make_observation(target=(2.0, 1.0))
    bad = good.copy()
    bad[controller.layout.slices["target_position"]] = np.nan
    batch = controller.solve_batch(np.stack([good, bad]))
    assert batch.status == ("ok", "nonfinite_observation")
    np.testing.assert_array_equal(batch.actions[1], np.zeros(3))
    assert np.isnan(batch.cost[1])
    np.testing.assert_allclose(batch[0].controls, controller.solve(good).controls, atol=1e-12)
    assert controller.stats.nonfinite == 1 and controller.stats.fallbacks == 1
    assert controller.stats.solves == 3
    action, _ = controller.predict(bad)
    np.testing.assert_array_equal(action, np.zeros(3))
    assert controller.stats.nonfinite == 2
    assert np.isnan(controller.cost(bad, np.zeros((2, 3))))


def test_non_finite_cost_falls_back_to_the_stop(controller, make_observation, monkeypatch):
    def broken(self, scene, weights, rollout, starts, *args, **kwargs):
        return starts[:, 0], np.full(starts.shape[0], np.nan)

    monkeypatch.setattr(Objective, "minimise", broken)
    result = controller.solve(make_observation())
    assert result.status == "nonfinite_solution"
    np.testing.assert_array_equal(result.action, np.zeros(3))
    assert controller.stats.nonfinite == 1 and controller.stats.fallbacks == 1


def test_tuned_cost_params_pass_through(layout, make_observation):
    observation = make_observation(target=(2.0, 0.0))
    default = NMPFC(NMPFCConfig(), PLANT, layout).cost(observation, np.zeros((2, 3)))
    doubled = NMPFC(NMPFCConfig(cost=CostParams(weight_distance=2 * 918.0)), PLANT, layout)
    # Distance gap 1 m at each of the 7 steps, weight 918 per metre.
    assert doubled.cost(observation, np.zeros((2, 3))) == pytest.approx(default + 7 * 918.0)


def test_a_slow_target_is_taken_as_still(layout, make_observation):
    controller = NMPFC(NMPFCConfig(), PLANT, layout)
    controls = np.array([[0.5, 0.2, 0.1], [0.5, 0.2, 0.1]])
    still = controller.cost(make_observation(target=(2.0, 0.5)), controls)
    slow = controller.cost(
        make_observation(target=(2.0, 0.5), target_velocity=(0.2, 0.0)), controls
    )
    fast = controller.cost(
        make_observation(target=(2.0, 0.5), target_velocity=(0.5, 0.0)), controls
    )
    assert slow == still
    assert fast != still


def test_a_new_track_is_taken_as_still_until_it_settles(layout, make_observation):
    # At rest in a perpendicular pair, unless the target moves.
    moving = make_observation(target=(1.0, 0.0), target_velocity=(0.6, 0.0), mates=[(1.0, -1.0)])
    still = make_observation(target=(1.0, 0.0), mates=[(1.0, -1.0)])
    controller = NMPFC(NMPFCConfig(), PLANT, layout)
    reference = NMPFC(NMPFCConfig(), PLANT, layout)
    steps = round(controller.config.track_settle_s / controller.plant.control_period_s)
    for _ in range(steps):
        action, _ = controller.predict(moving)
        expected, _ = reference.predict(still)
        np.testing.assert_array_equal(action, expected)
    settled, _ = controller.predict(moving)
    assert not np.array_equal(settled, reference.predict(still)[0])


def test_the_estimate_of_a_still_target_is_smoothed(layout, make_observation):
    # The estimate jumps 5 cm once: an unsmoothed controller answers it in full, the smoothed
    # one by the filter's share of it.
    def seen_at(x):
        return make_observation(target=(x, 0.0), mates=[(1.0, -1.0)])

    smoothed = NMPFC(NMPFCConfig(), PLANT, layout)
    raw = NMPFC(NMPFCConfig(still_target_smoothing_s=0.0), PLANT, layout)
    fresh = NMPFC(NMPFCConfig(still_target_smoothing_s=0.0), PLANT, layout)
    for controller in (smoothed, raw, fresh):
        for _ in range(50):
            controller.predict(seen_at(1.0))
    config = smoothed.config
    period = PLANT.control_period_s
    alpha = period / (config.still_target_smoothing_s + period)
    answer, _ = smoothed.predict(seen_at(1.05))
    np.testing.assert_allclose(answer, fresh.predict(seen_at(1.0 + 0.05 * alpha))[0], atol=1e-6)
    assert not np.allclose(raw.predict(seen_at(1.05))[0], answer, atol=1e-3)


def test_orbit_coordinates_change_the_search_not_the_cost(layout, random_observations):
    plain = NMPFC(NMPFCConfig(), PLANT, layout)
    orbit = NMPFC(NMPFCConfig(orbit_coordinates=True), PLANT, layout)
    rng = np.random.default_rng(4)
    for observation in random_observations(6, seed=2):
        controls = rng.uniform(PLANT.model.lower, PLANT.model.upper, size=(5, 2, 3))
        np.testing.assert_array_equal(
            orbit.costs(observation, controls), plain.costs(observation, controls)
        )
        result = orbit.solve(observation)
        assert np.all(result.controls >= PLANT.model.lower)
        assert np.all(result.controls <= PLANT.model.upper)
        assert result.cost <= orbit.cost(observation, np.zeros((2, 3)))
        assert result.cost == pytest.approx(orbit.cost(observation, result.controls), rel=1e-12)


def test_still_effort_weight_measures_a_plan_around_a_still_target_from_the_stop(
    layout, make_observation
):
    controls = np.array([[0.5, -0.2, 0.3], [0.4, 0.1, 0.3]])
    last_action = (0.2, -0.4, 0.1)
    default = NMPFC(NMPFCConfig(), PLANT, layout)
    damped = NMPFC(NMPFCConfig(still_effort_weight=20.0), PLANT, layout)
    still = make_observation(target=(2.0, 0.5), last_action=last_action)
    previous = default.predictor.decode(still[None]).previous_command[0]
    rate = np.abs(controls[1] - controls[0]).sum()
    paper = 5.0 * (np.abs(controls[0] - previous).sum() + rate)
    from_stop = 20.0 * (np.abs(controls[0]).sum() + rate)
    assert damped.cost(still, controls) == pytest.approx(
        default.cost(still, controls) - paper + from_stop, rel=1e-9
    )
    moving = make_observation(
        target=(2.0, 0.5), target_velocity=(0.6, 0.0), last_action=last_action
    )
    assert damped.cost(moving, controls) == default.cost(moving, controls)

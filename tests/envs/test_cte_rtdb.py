"""The cooperative target estimator and the real-time database, alone and inside the env."""

from __future__ import annotations

import numpy as np
import pytest

from envs import CTEConfig, EnvConfig, RTDBConfig
from envs.cte import CooperativeTargetEstimator, TeamMeasurements
from envs.rtdb import RTDB, Publication

PERIOD = 0.04
TARGET = np.array([1.0, -0.5])
MEASUREMENT_STD = 0.05


def _fuse(cte, observed, observation, std=MEASUREMENT_STD, predict=False, received=None):
    """One period of :meth:`fuse_team`: robot ``i`` sees ``observation[i]`` where ``observed[i]``;
    ``received`` is ``(reader, writer, value, age_s)``, one observation delivered by the RTDB.

    Returns which robots' covariance changed: after a prediction, every known track's; else,
    the robots that fused something.
    """
    n = cte.n_robots
    covariance = std**2 * np.eye(2)
    received_valid = np.zeros((n, n), dtype=bool)
    received_observation = np.zeros((n, n, 2))
    received_time_s = np.zeros((n, n))
    if received is not None:
        reader, writer, value, age_s = received
        received_valid[reader, writer] = True
        received_observation[reader, writer] = value
        received_time_s[reader, writer] = -age_s
    before = cte.covariance.copy()
    cte.fuse_team(
        predict,
        TeamMeasurements(
            np.asarray(observed, dtype=bool),
            np.asarray(observation, dtype=float).reshape(n, 2),
            np.broadcast_to(covariance, (n, 2, 2)).copy(),
            0.0,
            received_valid,
            received_observation,
            np.broadcast_to(covariance, (n, n, 2, 2)).copy(),
            received_time_s,
        ),
    )
    return ~np.all(cte.covariance == before, axis=(1, 2))


def _measure(cte, value, std=MEASUREMENT_STD):
    """Fuse one measurement into robot 0 (the others see nothing); whether it passed the gate."""
    observed = np.arange(cte.n_robots) == 0
    observation = np.broadcast_to(np.asarray(value, dtype=float), (cte.n_robots, 2))
    return bool(_fuse(cte, observed, observation, std)[0])


def _predict(cte):
    _fuse(cte, np.zeros(cte.n_robots, dtype=bool), np.zeros((cte.n_robots, 2)), predict=True)


def _converged(steps=200, seed=0, velocity=(0.0, 0.0), n_robots=1, config=None):
    rng = np.random.default_rng(seed)
    cte = CooperativeTargetEstimator(n_robots, config or CTEConfig(), PERIOD)
    for k in range(steps):
        truth = TARGET + np.asarray(velocity) * k * PERIOD
        if k:
            _predict(cte)
        _measure(cte, truth + rng.normal(0.0, MEASUREMENT_STD, 2))
    return cte, truth


# -- CTE ---------------------------------------------------------------------------------------


def test_first_measurement_starts_a_track():
    cte = CooperativeTargetEstimator(2, CTEConfig(), PERIOD)
    assert not cte.known.any()
    fused = _fuse(cte, [True, False], np.stack([TARGET, TARGET + 10.0]))
    np.testing.assert_array_equal(fused, [True, False])
    assert cte.known[0] and not cte.known[1]
    np.testing.assert_allclose(cte.state[0], [*TARGET, 0.0, 0.0])
    np.testing.assert_allclose(cte.covariance[0, 0:2, 0:2], MEASUREMENT_STD**2 * np.eye(2))
    assert cte.covariance[0, 2, 2] == pytest.approx(CTEConfig().initial_velocity_std_mps ** 2)


def test_static_target_observed_with_noise_converges():
    cte, truth = _converged()
    assert np.hypot(*(cte.state[0, 0:2] - truth)) < 0.02
    assert np.hypot(*cte.state[0, 2:4]) < 0.05
    assert np.all(np.diag(cte.covariance[0])[0:2] < MEASUREMENT_STD**2 / 4)
    np.testing.assert_allclose(cte.covariance[0], cte.covariance[0].T)
    assert np.all(np.linalg.eigvalsh(cte.covariance[0]) > 0)


def test_moving_target_velocity_is_estimated():
    cte, truth = _converged(steps=300, velocity=(0.5, -0.3))
    assert np.hypot(*(cte.state[0, 0:2] - truth)) < 0.05
    np.testing.assert_allclose(cte.state[0, 2:4], [0.5, -0.3], atol=0.1)


def test_two_equal_measurements_halve_the_first_variance():
    # Robot 0's own observation and the same one received from robot 1, as old as its own.
    cte = CooperativeTargetEstimator(2, CTEConfig(), PERIOD)
    _fuse(cte, [True, False], np.stack([TARGET, TARGET]), received=(0, 1, TARGET, 0.0))
    np.testing.assert_allclose(cte.covariance[0, 0:2, 0:2], MEASUREMENT_STD**2 * np.eye(2) / 2)


def test_old_measurement_is_moved_forward_by_the_velocity_estimate():
    cte, truth = _converged(steps=300, velocity=(0.5, 0.0), n_robots=2)
    _predict(cte)
    now = truth + np.array([0.5 * PERIOD, 0.0])
    before = cte.state[0, 0:2].copy()
    # Robot 1's report of where the target was 0.2 s ago, fused by robot 0 as a very precise one.
    nobody = np.zeros(2, dtype=bool)
    old = now - np.array([0.5 * 0.2, 0.0])
    fused = _fuse(cte, nobody, np.zeros((2, 2)), std=1e-4, received=(0, 1, old, 0.2))
    assert fused.tolist() == [True, False]
    assert np.hypot(*(cte.state[0, 0:2] - now)) < 0.03
    assert np.hypot(*(cte.state[0, 0:2] - now)) <= np.hypot(*(before - now)) + 0.01


def test_covariance_grows_while_nothing_is_observed():
    cte, _ = _converged()
    traces = []
    for _ in range(100):
        _predict(cte)
        traces.append(np.trace(cte.covariance[0, 0:2, 0:2]))
    assert np.all(np.diff(traces) > 0)
    assert cte.unseen_time_s[0] == pytest.approx(100 * PERIOD)


def test_covariance_stays_below_the_cap_while_nothing_is_observed():
    config = CTEConfig()
    cte, _ = _converged()
    for _ in range(750):  # a whole 30 s episode without a sighting
        _predict(cte)
        variances = np.diag(cte.covariance[0])[0:2]
        assert np.all(variances <= config.max_position_variance_m2 * 1.01), variances


def test_unseen_time_resets_on_fusion():
    cte, _ = _converged(steps=20)
    for _ in range(10):
        _predict(cte)
    assert cte.unseen_time_s[0] == pytest.approx(10 * PERIOD)
    _measure(cte, TARGET)
    assert cte.unseen_time_s[0] == 0.0


def test_outlier_is_gated_out():
    cte, _ = _converged()
    state, covariance = cte.state.copy(), cte.covariance.copy()
    assert _measure(cte, TARGET + np.array([2.0, 0.0])) is False
    np.testing.assert_array_equal(cte.state, state)
    np.testing.assert_array_equal(cte.covariance, covariance)
    assert _measure(cte, TARGET + np.array([0.01, 0.0])) is True


@pytest.mark.parametrize("reacquire_after_s", [0.18, np.inf])
def test_a_lost_track_restarts_from_what_it_rejects_after_the_reacquisition_time(
    reacquire_after_s,
):
    cte, _ = _converged(config=CTEConfig(reacquire_after_s=reacquire_after_s))
    jumped = TARGET + np.array([2.0, 0.0])  # the target seen far beyond the gate
    passed = []
    for _ in range(10):
        _predict(cte)
        passed.append(_measure(cte, jumped))
    if np.isinf(reacquire_after_s):  # v2's filter: rejected for good
        assert not any(passed)
        assert np.linalg.norm(cte.state[0, :2] - TARGET) < 0.1
        return
    # Rejected while the track has gone unfused less than 0.18 s (4 periods of 0.04 s), then a
    # new track at the measurement, velocity unknown, and fused as usual after it.
    assert passed == [False] * 4 + [True] * 6
    np.testing.assert_allclose(cte.state[0, :2], jumped, atol=0.02)
    assert cte.unseen_time_s[0] == 0.0


@pytest.mark.parametrize("value", [0.0, -1.0, float("nan"), True, "1"])
def test_a_bad_reacquisition_time_is_refused_by_name(value):
    with pytest.raises(ValueError, match="CTEConfig.reacquire_after_s"):
        CTEConfig(reacquire_after_s=value)


# -- RTDB --------------------------------------------------------------------------------------

N = 3


def _publication(k: int) -> Publication:
    """Step k's publication: every robot's x is k, so what a reader holds tells its step."""
    pose = np.zeros((N, 3))
    pose[:, 0] = k
    pose[:, 1] = np.arange(N)
    return Publication(
        time_s=k * PERIOD,
        pose=pose,
        velocity=np.full((N, 3), float(k)),
        observed=np.array([True, k % 2 == 0, False]),
        observation=np.full((N, 2), float(k)),
        covariance=np.tile(np.eye(2) * (1.0 + k), (N, 1, 1)),
    )


def _off_diagonal(matrix):
    return matrix[~np.eye(N, dtype=bool)]


@pytest.mark.parametrize("latency", [0, 1, 3])
def test_rtdb_delivers_after_the_latency(latency):
    rtdb = RTDB(RTDBConfig(latency_steps=latency), np.random.default_rng(0))
    rtdb.reset(_publication(0))
    np.testing.assert_array_equal(rtdb.pose[..., 0], 0.0)
    assert rtdb.observed[:, 0].all(), "the first publication is delivered at reset"
    for k in range(1, 10):
        rtdb.publish_and_deliver(_publication(k))
        sent = max(k - latency, 0)
        np.testing.assert_array_equal(_off_diagonal(rtdb.pose[..., 0]), sent)
        np.testing.assert_array_equal(rtdb.pose[0, :, 1], np.arange(N), "rows are writers")
        np.testing.assert_allclose(_off_diagonal(rtdb.time_s), sent * PERIOD)
        np.testing.assert_array_equal(_off_diagonal(rtdb.observation[..., 0]), sent)
        np.testing.assert_array_equal(rtdb.covariance[1, 0], np.eye(2) * (1.0 + sent))
        assert not np.diag(rtdb.fresh).any(), "a robot does not receive its own entry"
        if k > latency:  # a new publication arrived (see the next test for k <= latency)
            np.testing.assert_array_equal(rtdb.fresh[1:, 0], True)
            np.testing.assert_array_equal(rtdb.fresh[:, 2], False)
            np.testing.assert_array_equal(rtdb.fresh[0, 1], sent % 2 == 0)


@pytest.mark.parametrize("latency", [1, 3])
def test_rtdb_reset_entry_is_not_fresh_again(latency):
    # The reset publication is delivered (and fused by the env) at reset; while the history
    # still holds only copies of it, nothing new arrives and nothing may be fused again.
    rtdb = RTDB(RTDBConfig(latency_steps=latency), np.random.default_rng(0))
    rtdb.reset(_publication(0))
    for k in range(1, latency + 1):
        rtdb.publish_and_deliver(_publication(k))
        assert not rtdb.fresh.any(), f"the reset entry is delivered as fresh again at step {k}"


def test_rtdb_drop_keeps_the_old_entry_and_its_age_grows():
    rtdb = RTDB(RTDBConfig(latency_steps=1, drop_probability=0.999999), np.random.default_rng(0))
    rtdb.reset(_publication(0))
    for k in range(1, 30):
        rtdb.publish_and_deliver(_publication(k))
        np.testing.assert_array_equal(rtdb.pose[..., 0], 0.0)
        age = k * PERIOD - rtdb.time_s
        np.testing.assert_allclose(_off_diagonal(age), k * PERIOD)
        assert not rtdb.received.any()
        assert not rtdb.fresh.any()


def test_rtdb_drop_rate_matches_the_probability():
    rtdb = RTDB(RTDBConfig(latency_steps=0, drop_probability=0.3), np.random.default_rng(1))
    rtdb.reset(_publication(0))
    received = []
    for k in range(1, 400):
        rtdb.publish_and_deliver(_publication(k))
        received.append(_off_diagonal(rtdb.received))
    assert np.mean(received) == pytest.approx(0.7, abs=0.03)


# -- inside the env ----------------------------------------------------------------------------


@pytest.mark.parametrize("latency", [0, 3])
def test_env_mates_are_seen_with_the_latency(make_env, actions_for, latency):
    config = EnvConfig(rtdb=RTDBConfig(latency_steps=latency))
    env, observations, _ = make_env("paper_wall", config=config)
    history = [env.world.robot_pose.copy()]
    for _ in range(8):
        observations, *_ = env.step(actions_for(env, (0.8, 0.2, 0.3)))
        history.append(env.world.robot_pose.copy())
    fields = env.layout.unpack(observations["robot_0"])
    assert fields["mate_age"][0] == pytest.approx(latency * 0.04, abs=1e-6)
    mate_then = history[-1 - latency][1, 0:2]
    np.testing.assert_allclose(
        fields["self_position"] + fields["mate_position"][0], mate_then, atol=1e-5
    )


def test_env_no_new_information_does_not_shrink_the_covariance(make_env, actions_for):
    # paper_wall: robot_0 never sees the ball; with latency 3 the first new message from robot_1
    # arrives at step 4, so until then robot_0's filter may only predict.
    config = EnvConfig(rtdb=RTDBConfig(latency_steps=3))
    env, observations, _ = make_env("paper_wall", config=config)
    at_reset = env.layout.unpack(observations["robot_0"])["target_covariance"][[0, 2]]
    for step in range(1, 4):
        observations, *_ = env.step(actions_for(env))
        variances = env.layout.unpack(observations["robot_0"])["target_covariance"][[0, 2]]
        assert np.all(variances >= at_reset), f"step {step}: {variances} < {at_reset}"


def test_env_age_grows_when_every_message_is_dropped(make_env, actions_for):
    config = EnvConfig(rtdb=RTDBConfig(drop_probability=0.999999))
    env, _, _ = make_env("paper_wall", config=config)
    for step in range(1, 11):
        observations, *_ = env.step(actions_for(env, (0.5, 0.0, 0.0)))
        fields = env.layout.unpack(observations["robot_0"])
        assert fields["mate_age"][0] == pytest.approx(step * 0.04, abs=1e-5)
        # robot_0 never sees the ball behind the wall; it keeps the track from t = 0, unfed.
        assert fields["target_known"][0] == 1.0
        assert fields["target_unseen_time"][0] == pytest.approx(step * 0.04, abs=1e-5)


def test_env_observation_covariance_respects_the_cap(make_env, actions_for):
    config = EnvConfig(rtdb=RTDBConfig(drop_probability=0.999999))
    env, _, _ = make_env("paper_wall", config=config)
    cap = config.cte.max_position_variance_m2
    for _ in range(750):
        observations, *_ = env.step(actions_for(env))
        if not env.agents:
            break
    variances = env.layout.unpack(observations["robot_0"])["target_covariance"][[0, 2]]
    assert np.all(variances <= cap * 1.01), variances


def test_the_gate_decides_as_lapack_near_and_far_from_the_threshold():
    """The closed form decides the gate only when clear of it; the decision is LAPACK's."""
    from envs import lapack
    from envs.cte import _beyond_gate

    rng = np.random.default_rng(3)
    work = lapack.workspace()
    decided = {True: 0, False: 0}
    for trial in range(3000):
        root = rng.normal(size=(2, 2)) * 10.0 ** rng.uniform(-3, 1)
        covariance = root @ root.T + np.eye(2) * 10.0 ** rng.uniform(-12, -2)
        deviation = rng.normal(size=2) * 10.0 ** rng.uniform(-3, 1)
        exact = lapack.quadratic_form_of_inverse(covariance, deviation, work)
        # At, next to and far from LAPACK's own value: both sides of the gate.
        for gate_sq in (exact, np.nextafter(exact, 0.0), np.nextafter(exact, np.inf), exact * 3):
            beyond = _beyond_gate(covariance, deviation, gate_sq, (False, work))
            assert beyond == (exact > gate_sq), (trial, covariance, deviation, gate_sq)
            decided[bool(beyond)] += 1
    assert decided[True] > 0 and decided[False] > 0
    singular = np.ones((2, 2))
    with pytest.raises(np.linalg.LinAlgError):
        _beyond_gate(singular, np.ones(2), 1.0, (False, work))

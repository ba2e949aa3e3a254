"""Rendering: frame format, content, lazy pygame import, human mode under the dummy video driver."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

from envs import EnvConfig, Polygon, RobotStart, Scenario, TargetTrackingEnv, target_tracking_v3
from envs.rendering import (
    FLOOR_COLOUR,
    OBSTACLE_COLOUR,
    ROBOT_COLOURS,
    SIGHT_BLOCKED_COLOUR,
    SIGHT_VISIBLE_COLOUR,
    TARGET_COLOUR,
    RenderConfig,
    Renderer,
)


def _zero_actions(env: TargetTrackingEnv) -> dict[str, NDArray[np.float32]]:
    return {a: np.zeros(3, np.float32) for a in env.agents}


def _screen(renderer: Renderer, xy: Any) -> NDArray[np.int64]:
    return np.rint(renderer.world_to_screen(np.asarray(xy, dtype=np.float64))).astype(np.int64)


def _pixel(
    frame: NDArray[np.uint8], renderer: Renderer, xy: tuple[float, float]
) -> tuple[int, ...]:
    column, row = _screen(renderer, xy)
    return tuple(int(c) for c in frame[row, column])


@pytest.fixture
def env() -> Any:
    env = target_tracking_v3.parallel_env(scenario="paper_wall", render_mode="rgb_array")
    env.reset(seed=0)
    yield env
    env.close()


def test_rgb_array_frames_are_uint8_of_constant_shape(env: TargetTrackingEnv) -> None:
    scenario = env.scenario
    config = RenderConfig()
    expected = (
        round(scenario.field_height_m * config.pixels_per_metre) + 2 * config.margin_px,
        round(scenario.field_width_m * config.pixels_per_metre) + 2 * config.margin_px,
        3,
    )
    frames = [env.render()]
    for _ in range(3):
        env.step(_zero_actions(env))
        frames.append(env.render())
    for frame in frames:
        assert isinstance(frame, np.ndarray)
        assert frame.dtype == np.uint8
        assert frame.shape == expected


def test_frame_is_not_blank(env: TargetTrackingEnv) -> None:
    frame = env.render()
    assert frame is not None
    colours = np.unique(frame.reshape(-1, 3), axis=0)
    assert len(colours) >= 8


def test_frames_change_when_robots_move(env: TargetTrackingEnv) -> None:
    first = env.render()
    for _ in range(10):
        env.step({a: np.array([1.0, 0.0, 0.5], np.float32) for a in env.agents})
    later = env.render()
    assert first is not None and later is not None
    assert np.any(first != later)


def test_paper_wall_frame_shows_the_scene(env: TargetTrackingEnv) -> None:
    env.render()
    renderer = env._renderer
    snapshot = env.snapshot()
    # The estimates sit on the ball, at noisy places: leave them out to test the ball's pixels.
    snapshot["estimate_known"][:] = False
    frame = renderer.render(snapshot)
    assert frame is not None
    assert list(snapshot["visible"]) == [False, True]
    (x0, y0, _), (x1, y1, _) = snapshot["robot_pose"]
    tx, ty = snapshot["target_xy"]
    assert _pixel(frame, renderer, (0.5, 2.5)) == FLOOR_COLOUR
    assert _pixel(frame, renderer, (1.1, 0.5)) == OBSTACLE_COLOUR
    assert _pixel(frame, renderer, (tx, ty + 0.08)) == TARGET_COLOUR
    assert _pixel(frame, renderer, (x0, y0 + 0.15)) == ROBOT_COLOURS[0]
    assert _pixel(frame, renderer, (x1, y1 + 0.15)) == ROBOT_COLOURS[1]
    # Robot 1 sees the ball: a solid green line; robot 0 does not: red dashes, with gaps.
    column, row = _screen(renderer, ((x1 + tx) / 2, ty))
    near_line = {tuple(int(c) for c in frame[r, column]) for r in (row - 1, row, row + 1)}
    assert SIGHT_VISIBLE_COLOUR in near_line
    start, end = _screen(renderer, [[tx + 0.2, ty], [1.0, ty]])
    band = frame[start[1] - 1 : start[1] + 2, start[0] : end[0]]
    red = np.all(band == SIGHT_BLOCKED_COLOUR, axis=-1).any(axis=0)
    assert 0.3 < red.mean() < 0.9


def test_polygons_contacts_and_estimates() -> None:
    square = Polygon(vertices=((1.0, 1.0), (2.0, 1.0), (2.0, 2.0), (1.0, 2.0)))
    scenario = Scenario(name="square", robots=(RobotStart(x=-2.0, y=0.0),), obstacles=(square,))
    renderer = Renderer(scenario, EnvConfig(), "rgb_array")
    snapshot = {
        "time_s": 0.0,
        "robot_pose": np.array([[-2.0, 0.0, 0.0]]),
        "target_xy": np.array([0.0, 0.0]),
        "capsules": scenario.static_capsules(),
        "polygons": [square.vertices],
        "visible": np.array([True]),
        "estimate_known": np.array([True]),
        "estimate_xy": np.array([[0.0, -1.5]]),
        "estimate_covariance": np.diag([0.25**2, 0.1**2])[None],
        "contacts": np.array([[1, 0, 0]]),
    }
    frame = renderer.render(snapshot)
    assert frame is not None
    assert _pixel(frame, renderer, (1.5, 1.5)) == OBSTACLE_COLOUR
    rim = _pixel(frame, renderer, (-2.0, scenario.robot_radius_m + 0.01))
    assert rim[0] > 200 and rim[1] < 40 and rim[2] < 40
    # The estimate: a cross at its mean, the 2-sigma ellipse 0.5 m and 0.2 m away, floor between.
    assert _pixel(frame, renderer, (0.0, -1.5)) == ROBOT_COLOURS[0]
    for edge in ((0.5, -1.5), (-0.5, -1.5), (0.0, -1.3), (0.0, -1.7)):
        column, row = _screen(renderer, edge)
        patch = frame[row - 1 : row + 2, column - 1 : column + 2].reshape(-1, 3)
        assert np.all(patch == ROBOT_COLOURS[0], axis=1).any(), edge
    assert _pixel(frame, renderer, (0.25, -1.5)) == FLOOR_COLOUR
    renderer.close()


def test_render_without_render_mode_raises() -> None:
    env = target_tracking_v3.parallel_env(scenario="paper_wall")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="render_mode"):
        env.render()


def test_renderer_rejects_unknown_mode_and_bad_config() -> None:
    scenario = target_tracking_v3.parallel_env().scenario
    with pytest.raises(ValueError, match="render_mode"):
        Renderer(scenario, EnvConfig(), "ansi")
    with pytest.raises(ValueError, match="pixels_per_metre"):
        RenderConfig(pixels_per_metre=0.0)


def test_render_fps_matches_env_metadata() -> None:
    assert RenderConfig().fps == TargetTrackingEnv.metadata["render_fps"]


def test_pygame_is_imported_only_by_a_renderer() -> None:
    script = textwrap.dedent(
        """
        import sys
        import numpy as np
        import envs
        import envs.rendering
        from envs import target_tracking_v3
        for mode in (None, "rgb_array"):
            env = target_tracking_v3.parallel_env(scenario="paper_wall", render_mode=mode)
            env.reset(seed=0)
            env.step({a: np.zeros(3, np.float32) for a in env.agents})
        assert "pygame" not in sys.modules, "pygame imported without rendering"
        env.render()
        assert "pygame" in sys.modules
        """
    )
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr


def test_human_mode_under_dummy_video_driver(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    env = target_tracking_v3.parallel_env(scenario="paper_wall", render_mode="human")
    env.reset(seed=0)
    env.step(_zero_actions(env))
    assert env.render() is None
    env.close()
    env.close()

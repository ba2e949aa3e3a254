"""Top-down drawing of the scene with pygame: field, obstacles, ball, robots, what each one knows.

pygame is imported when a :class:`Renderer` is created, never when this module is imported, so
``import envs`` and an env without ``render_mode`` stay free of it. The renderer draws from the
plain arrays of :meth:`envs.TargetTrackingEnv.snapshot` and nothing else.

Legend: dark grey capsules and polygons are obstacles (field boundary included); the orange disc
is the ball; each robot is a coloured disc with its index and a heading line, a faint circle of
its camera range, its line of sight to the ball (solid green when its camera sees the ball, thin
dashed red when not), and its CTE estimate (a cross in its colour inside the 2-sigma ellipse). A
robot with a contact this step is outlined in red.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from envs.config import EnvConfig
from envs.scenario import Scenario

if TYPE_CHECKING:
    import pygame

RENDER_MODES: tuple[str, ...] = ("human", "rgb_array")

Colour = tuple[int, int, int]

OUTSIDE_COLOUR: Colour = (236, 236, 236)
FLOOR_COLOUR: Colour = (204, 224, 204)
GRID_COLOUR: Colour = (190, 212, 190)
OBSTACLE_COLOUR: Colour = (72, 72, 72)
TARGET_COLOUR: Colour = (255, 140, 0)
OUTLINE_COLOUR: Colour = (30, 30, 30)
CONTACT_COLOUR: Colour = (220, 0, 0)
SIGHT_VISIBLE_COLOUR: Colour = (0, 170, 0)
SIGHT_BLOCKED_COLOUR: Colour = (215, 30, 30)
TEXT_COLOUR: Colour = (20, 20, 20)
ROBOT_COLOURS: tuple[Colour, ...] = (
    (31, 119, 180),
    (148, 103, 189),
    (23, 170, 190),
    (140, 86, 75),
    (227, 119, 194),
    (150, 150, 20),
    (57, 59, 121),
    (0, 128, 128),
)
"""One colour per robot index, cycled for larger teams; none is orange, green or red, which
stand for the ball, a seen ball and a hidden ball or a contact."""

CAMERA_RANGE_FADE = 0.65
"""How far the camera-range circle's colour is blended towards the floor (0: robot colour)."""
ESTIMATE_CROSS_PX = 6
"""Half the size of the estimate cross (px)."""
ELLIPSE_POINTS = 40
"""Vertices of the polygon that draws a covariance ellipse."""
HEADING_TAIL = 0.45
"""Where the heading line starts, as a fraction of the robot radius from its centre."""
DASH_PX, GAP_PX = 8, 6
"""Dash and gap lengths of a hidden line of sight (px)."""


@dataclass(frozen=True, kw_only=True)
class RenderConfig:
    """Size and pace of the rendered frames."""

    pixels_per_metre: float = 100.0
    """Scale of the drawing (px/m)."""
    margin_px: int = 40
    """Border around the field, where the time is written (px)."""
    fps: int = 25
    """Frames per second of the human window: ``TargetTrackingEnv.metadata["render_fps"]``."""
    max_frame_px: int = 4096
    """Largest frame width or height (px): a field too large for ``pixels_per_metre`` is drawn
    at the scale that fits (a frame is width x height x 3 bytes, twice over in pygame)."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.pixels_per_metre) and self.pixels_per_metre > 0):
            raise ValueError(
                f"RenderConfig.pixels_per_metre must be positive, got {self.pixels_per_metre!r}"
            )
        if not (isinstance(self.margin_px, int) and self.margin_px >= 0):
            raise ValueError(
                f"RenderConfig.margin_px must be a non-negative int, got {self.margin_px!r}"
            )
        if not (isinstance(self.fps, int) and self.fps >= 1):
            raise ValueError(f"RenderConfig.fps must be a positive int, got {self.fps!r}")
        if not (
            isinstance(self.max_frame_px, int)
            and not isinstance(self.max_frame_px, bool)
            and self.max_frame_px > 2 * self.margin_px
        ):
            raise ValueError(
                "RenderConfig.max_frame_px must be an int larger than twice margin_px, got "
                f"{self.max_frame_px!r}"
            )


class Renderer:
    """Draws snapshots of one scenario; an RGB array per frame, or a pygame window.

    Args:
        scenario: the scene's field, robot and ball sizes and static obstacles.
        config: the env's configuration (the camera range is drawn).
        render_mode: ``"rgb_array"`` (frames as arrays, headless) or ``"human"`` (a window).
        render_config: frame size and window pace.

    Attributes:
        size: frame size ``(width, height)`` in pixels, fixed for the scenario.
    """

    def __init__(
        self,
        scenario: Scenario,
        config: EnvConfig,
        render_mode: str,
        render_config: RenderConfig | None = None,
    ) -> None:
        if render_mode not in RENDER_MODES:
            raise ValueError(f"render_mode must be one of {RENDER_MODES}, got {render_mode!r}")
        self.scenario = scenario
        self.config = config
        self.render_mode = render_mode
        self.render_config = RenderConfig() if render_config is None else render_config
        if render_mode == "rgb_array":
            os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
        os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
        import pygame

        self._pygame = pygame
        margin = self.render_config.margin_px
        room_px = self.render_config.max_frame_px - 2 * margin
        largest_side_m = max(scenario.field_width_m, scenario.field_height_m)
        self.pixels_per_metre = min(self.render_config.pixels_per_metre, room_px / largest_side_m)
        """The drawing's scale (px/m): ``RenderConfig.pixels_per_metre`` unless capped."""
        scale = self.pixels_per_metre
        self.size = (
            int(round(scenario.field_width_m * scale)) + 2 * margin,
            int(round(scenario.field_height_m * scale)) + 2 * margin,
        )
        pygame.font.init()
        self._font = pygame.font.Font(None, 24)
        self._label_font = pygame.font.Font(None, max(12, int(scenario.robot_radius_m * scale)))
        self._static_capsules = scenario.static_capsules()
        hx, hy = scenario.field_width_m / 2, scenario.field_height_m / 2
        left, top = self._point(np.array([-hx, hy]))
        right, bottom = self._point(np.array([hx, -hy]))
        self._field_rect = pygame.Rect(left, top, right - left, bottom - top)
        self._background = self._draw_background()
        self._canvas = pygame.Surface(self.size)
        self._window: pygame.Surface | None = None
        self._clock: pygame.time.Clock | None = None
        if render_mode == "human":
            pygame.display.init()
            self._window = pygame.display.set_mode(self.size)
            pygame.display.set_caption(f"target tracking: {scenario.name}")
            self._clock = pygame.time.Clock()

    # -- public ------------------------------------------------------------------------------

    def world_to_screen(self, xy: NDArray[np.float64]) -> NDArray[np.float64]:
        """Pixel coordinates ``(..., 2)`` of world points ``(..., 2)``; screen y points down."""
        xy = np.asarray(xy, dtype=np.float64)
        scale = self.pixels_per_metre
        margin = self.render_config.margin_px
        column = margin + (xy[..., 0] + self.scenario.field_width_m / 2) * scale
        row = margin + (self.scenario.field_height_m / 2 - xy[..., 1]) * scale
        return np.stack([column, row], axis=-1)

    def render(self, snapshot: dict[str, Any]) -> NDArray[np.uint8] | None:
        """Draw one snapshot: an ``(H, W, 3)`` uint8 frame for rgb_array, ``None`` for human."""
        pygame = self._pygame
        canvas = self._canvas
        canvas.blit(self._background, (0, 0))
        self._draw_obstacles(canvas, snapshot)
        self._draw_perception(canvas, snapshot)
        self._draw_target(canvas, np.asarray(snapshot["target_xy"]))
        self._draw_robots(
            canvas, np.asarray(snapshot["robot_pose"]), np.asarray(snapshot["contacts"])
        )
        self._draw_estimates(canvas, snapshot)
        text = self._font.render(f"t = {float(snapshot['time_s']):.2f} s", True, TEXT_COLOUR)
        canvas.blit(text, (8, max(2, (self.render_config.margin_px - text.get_height()) // 2)))
        if self.render_mode == "rgb_array":
            return np.ascontiguousarray(np.transpose(pygame.surfarray.array3d(canvas), (1, 0, 2)))
        if self._window is None or self._clock is None:
            raise RuntimeError("the renderer is closed")
        self._window.blit(canvas, (0, 0))
        pygame.event.pump()
        pygame.display.flip()
        self._clock.tick(self.render_config.fps)
        return None

    def close(self) -> None:
        """Close the window, if any. Safe to call twice."""
        if self._window is not None:
            # display.quit, not pygame.quit: other renderers in the process keep their fonts.
            self._pygame.display.quit()
            self._window = None
            self._clock = None

    # -- drawing -----------------------------------------------------------------------------

    def _px(self, metres: float) -> int:
        return int(round(metres * self.pixels_per_metre))

    def _point(self, xy: NDArray[np.float64]) -> tuple[int, int]:
        column, row = self.world_to_screen(xy)
        return int(round(column)), int(round(row))

    def _draw_background(self) -> pygame.Surface:
        """The floor, a 1 m grid and the scenario's static obstacles: drawn once."""
        pygame = self._pygame
        scenario = self.scenario
        surface = pygame.Surface(self.size)
        surface.fill(OUTSIDE_COLOUR)
        hx, hy = scenario.field_width_m / 2, scenario.field_height_m / 2
        surface.fill(FLOOR_COLOUR, self._field_rect)
        for x in np.arange(math.ceil(-hx), hx + 1e-9):
            pygame.draw.line(
                surface,
                GRID_COLOUR,
                self._point(np.array([x, -hy])),
                self._point(np.array([x, hy])),
            )
        for y in np.arange(math.ceil(-hy), hy + 1e-9):
            pygame.draw.line(
                surface,
                GRID_COLOUR,
                self._point(np.array([-hx, y])),
                self._point(np.array([hx, y])),
            )
        polygons = [o.vertices for o in scenario.obstacles if hasattr(o, "vertices")]
        self._draw_polygons(surface, polygons)
        self._draw_capsules(surface, self._static_capsules)
        return surface

    def _draw_polygons(self, surface: pygame.Surface, polygons: list[Any]) -> None:
        for vertices in polygons:
            points = [tuple(p) for p in np.rint(self.world_to_screen(np.asarray(vertices)))]
            self._pygame.draw.polygon(surface, OBSTACLE_COLOUR, points)

    def _draw_capsules(self, surface: pygame.Surface, capsules: NDArray[np.float64]) -> None:
        """Each capsule as a band between two end discs (round ends), so any angle looks right."""
        draw = self._pygame.draw
        for ax, ay, bx, by, radius in capsules:
            a = self.world_to_screen(np.array([ax, ay]))
            b = self.world_to_screen(np.array([bx, by]))
            radius_px = radius * self.pixels_per_metre
            if radius_px < 1.0:
                draw.line(surface, OBSTACLE_COLOUR, tuple(np.rint(a)), tuple(np.rint(b)), 2)
                continue
            draw.circle(surface, OBSTACLE_COLOUR, tuple(np.rint(a)), radius_px)
            length = float(np.hypot(*(b - a)))
            if length > 0.0:
                draw.circle(surface, OBSTACLE_COLOUR, tuple(np.rint(b)), radius_px)
                normal = np.array([-(b - a)[1], (b - a)[0]]) / length * radius_px
                corners = np.rint(np.array([a + normal, b + normal, b - normal, a - normal]))
                draw.polygon(surface, OBSTACLE_COLOUR, [tuple(c) for c in corners])

    def _draw_obstacles(self, surface: pygame.Surface, snapshot: dict[str, Any]) -> None:
        """What the cached background lacks: random and moving discs (or everything, if the
        snapshot's static part is not the scenario's)."""
        capsules = np.asarray(snapshot["capsules"], dtype=np.float64).reshape(-1, 5)
        static = self._static_capsules
        if len(capsules) >= len(static) and np.array_equal(capsules[: len(static)], static):
            self._draw_capsules(surface, capsules[len(static) :])
        else:
            self._draw_polygons(surface, list(snapshot.get("polygons", [])))
            self._draw_capsules(surface, capsules)

    def _draw_perception(self, surface: pygame.Surface, snapshot: dict[str, Any]) -> None:
        """Camera-range circles and lines of sight, under the bodies."""
        draw = self._pygame.draw
        pose = np.asarray(snapshot["robot_pose"], dtype=np.float64)
        visible = np.asarray(snapshot["visible"], dtype=bool)
        target = self._point(np.asarray(snapshot["target_xy"]))
        range_px = self._px(self.config.sensor.range_m)
        # Range circles stop at the field edge, keeping the margin (and the time) clear.
        surface.set_clip(self._field_rect)
        for i, (x, y, _) in enumerate(pose):
            colour = _blend(_robot_colour(i), FLOOR_COLOUR, CAMERA_RANGE_FADE)
            draw.circle(surface, colour, self._point(np.array([x, y])), range_px, 1)
        surface.set_clip(None)
        for i, (x, y, _) in enumerate(pose):
            centre = self._point(np.array([x, y]))
            if visible[i]:
                draw.line(surface, SIGHT_VISIBLE_COLOUR, centre, target, 2)
            else:
                self._draw_dashed(surface, SIGHT_BLOCKED_COLOUR, centre, target)

    def _draw_dashed(
        self, surface: pygame.Surface, colour: Colour, start: tuple[int, int], end: tuple[int, int]
    ) -> None:
        begin, finish = np.asarray(start, dtype=np.float64), np.asarray(end, dtype=np.float64)
        length = float(np.hypot(*(finish - begin)))
        if length == 0.0:
            return
        direction = (finish - begin) / length
        for offset in np.arange(0.0, length, DASH_PX + GAP_PX):
            a = begin + direction * offset
            b = begin + direction * min(offset + DASH_PX, length)
            self._pygame.draw.line(surface, colour, tuple(np.rint(a)), tuple(np.rint(b)), 1)

    def _draw_target(self, surface: pygame.Surface, target_xy: NDArray[np.float64]) -> None:
        centre = self._point(target_xy)
        radius = max(2, self._px(self.scenario.target_radius_m))
        self._pygame.draw.circle(surface, TARGET_COLOUR, centre, radius)
        self._pygame.draw.circle(surface, OUTLINE_COLOUR, centre, radius, 1)

    def _draw_robots(
        self, surface: pygame.Surface, pose: NDArray[np.float64], contacts: NDArray[np.int64]
    ) -> None:
        draw = self._pygame.draw
        radius = max(3, self._px(self.scenario.robot_radius_m))
        touching = contacts.reshape(len(pose), -1).sum(axis=1) > 0
        for i, (x, y, theta) in enumerate(pose):
            centre = self._point(np.array([x, y]))
            draw.circle(surface, _robot_colour(i), centre, radius)
            heading = self.scenario.robot_radius_m * np.array([math.cos(theta), math.sin(theta)])
            # The heading line starts off-centre so that it does not strike through the index.
            tail = self._point(np.array([x, y]) + HEADING_TAIL * heading)
            draw.line(surface, OUTLINE_COLOUR, tail, self._point(np.array([x, y]) + heading), 3)
            if touching[i]:
                draw.circle(surface, CONTACT_COLOUR, centre, radius + 2, 4)
            else:
                draw.circle(surface, OUTLINE_COLOUR, centre, radius, 2)
            label = self._label_font.render(str(i), True, (255, 255, 255))
            surface.blit(label, label.get_rect(center=centre))

    def _draw_estimates(self, surface: pygame.Surface, snapshot: dict[str, Any]) -> None:
        """Each known CTE estimate: a cross and its 2-sigma ellipse, in the robot's colour."""
        draw = self._pygame.draw
        known = np.asarray(snapshot["estimate_known"], dtype=bool)
        estimate = np.asarray(snapshot["estimate_xy"], dtype=np.float64)
        covariance = np.nan_to_num(np.asarray(snapshot["estimate_covariance"], dtype=np.float64))
        if not known.any():
            return
        variance, axes = np.linalg.eigh((covariance + np.swapaxes(covariance, 1, 2)) / 2)
        # A lost track's ellipse can outgrow the field; cap it so pixel coordinates stay small.
        cap = np.hypot(self.scenario.field_width_m, self.scenario.field_height_m)
        semi_axes = np.minimum(2.0 * np.sqrt(np.clip(variance, 0.0, None)), cap)
        angle = np.linspace(0.0, 2 * np.pi, ELLIPSE_POINTS, endpoint=False)
        unit = np.stack([np.cos(angle), np.sin(angle)], axis=1)
        # ellipse[i, k] = estimate[i] + axes[i] @ (semi_axes[i] * unit[k])
        ellipse = estimate[:, None] + np.einsum("nij,nkj->nki", axes, semi_axes[:, None] * unit)
        ellipse_px = np.rint(self.world_to_screen(ellipse))
        centre_px = np.rint(self.world_to_screen(estimate)).astype(int)
        for i in np.flatnonzero(known):
            colour = _robot_colour(int(i))
            draw.polygon(surface, colour, [tuple(p) for p in ellipse_px[i]], 1)
            cx, cy = centre_px[i]
            draw.line(
                surface, colour, (cx - ESTIMATE_CROSS_PX, cy), (cx + ESTIMATE_CROSS_PX, cy), 2
            )
            draw.line(
                surface, colour, (cx, cy - ESTIMATE_CROSS_PX), (cx, cy + ESTIMATE_CROSS_PX), 2
            )


def _robot_colour(index: int) -> Colour:
    return ROBOT_COLOURS[index % len(ROBOT_COLOURS)]


def _blend(colour: Colour, towards: Colour, amount: float) -> Colour:
    """``colour`` moved ``amount`` of the way to ``towards``."""
    r, g, b = (int(round(c + (t - c) * amount)) for c, t in zip(colour, towards, strict=True))
    return (r, g, b)

"""Two robots and a ball in a maze whose walls are drawn afresh from every reset seed."""

from __future__ import annotations

from envs.scenario import RandomMaze, RobotStart, Scenario
from envs.scenarios import register


@register("maze")
def maze(columns: int = 3, rows: int = 2) -> Scenario:
    """A ``columns`` x ``rows`` lattice of cells, a wall on every interior edge and a door in
    the edges of a random spanning tree (and one more): always solvable. The robots start in
    the left column's cells, the ball at the centre of the top-right cell."""
    width, height = 8.0, 6.0
    cw, ch = width / columns, height / rows

    def centre(column: int, row: int) -> tuple[float, float]:
        return (-width / 2 + (column + 0.5) * cw, -height / 2 + (row + 0.5) * ch)

    return Scenario(
        name="maze",
        field_width_m=width,
        field_height_m=height,
        robots=(
            RobotStart(x=centre(0, 0)[0], y=centre(0, 0)[1]),
            RobotStart(x=centre(0, rows - 1)[0], y=centre(0, rows - 1)[1] - (rows == 1) * 1.0),
        ),
        target_start=centre(columns - 1, rows - 1),
        random_maze=RandomMaze(columns=columns, rows=rows),
        time_limit_s=30.0,
    )

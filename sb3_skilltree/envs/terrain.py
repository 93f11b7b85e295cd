"""The terrain height profile of a course: a piecewise-linear function of x, evaluated with ``np.interp``.

The terrain scan of the observation reads it (:meth:`TerrainProfile.heights_at`, the hot path) and the rewards
use it; per-episode boxes move in it at every reset (:meth:`TerrainProfile.set_box`,
:meth:`TerrainProfile.set_box_heights`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from sb3_skilltree.envs.obstacles import BoxObstacle, Obstacle

try:  # np.interp's compiled core, without the Python wrapper's argument handling (~1 us per call)
    from numpy._core.multiarray import interp as _compiled_interp
except ImportError:  # pragma: no cover - other numpy layouts
    _compiled_interp = np.interp


class TerrainProfile:
    """Terrain height as a piecewise-linear function of x, evaluated with ``np.interp``.

    Box faces are vertical (two breakpoints at the same x). Heights of boxes drawn per episode are set
    with :meth:`set_box_heights`.

    :param obstacles: the course, sorted by x (see :func:`~sb3_skilltree.envs.obstacles.validate_course`)
    """

    def __init__(self, obstacles: Sequence[Obstacle]) -> None:
        xs: list[float] = [-1e6]
        heights: list[float] = [0.0]
        self._box_slots: list[int] = []  # index into heights of each box's first top breakpoint
        for obstacle in obstacles:
            if isinstance(obstacle, BoxObstacle):
                self._box_slots.append(len(heights) + 1)
                top = obstacle.max_height
                xs += [obstacle.x, obstacle.x, obstacle.end, obstacle.end]
                heights += [0.0, top, top, 0.0]
            else:
                top = obstacle.height
                xs += [obstacle.x, obstacle.end, obstacle.extent_end, obstacle.extent_end]
                heights += [0.0, top, top, 0.0]
        xs.append(1e6)
        heights.append(0.0)
        self.xs = np.asarray(xs, dtype=np.float64)
        self.heights = np.asarray(heights, dtype=np.float64)

    def set_box(self, box_index: int, x: float, end: float, height: float) -> None:
        """Move the ``box_index``-th box (in course order among boxes) to span ``[x, end]`` with top ``height``.

        The caller keeps the boxes in x order (moving every box of a course of boxes at once, as a reset does).
        """
        slot = self._box_slots[box_index]
        self.xs[slot - 1] = self.xs[slot] = x
        self.xs[slot + 1] = self.xs[slot + 2] = end
        self.heights[slot] = self.heights[slot + 1] = height

    def set_box_heights(self, box_index: int, height: float) -> None:
        """Set the top of the ``box_index``-th box (in course order among boxes) to ``height``."""
        slot = self._box_slots[box_index]
        self.heights[slot] = self.heights[slot + 1] = height

    def __call__(self, x: np.ndarray | float) -> np.ndarray:
        """Terrain height (m) at ``x``."""
        return np.asarray(np.interp(x, self.xs, self.heights))

    def heights_at(self, x: np.ndarray) -> np.ndarray:
        """Terrain heights at a float64 array of points (the env's hot path: no argument conversion)."""
        return _compiled_interp(x, self.xs, self.heights)

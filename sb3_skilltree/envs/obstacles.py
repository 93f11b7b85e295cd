"""Obstacle specs for the HalfCheetah courses: boxes and slopes, their limits and the validation of a course.

A course is data: an ordered list of :class:`BoxObstacle` and :class:`SlopeObstacle` laid along the
x axis, measured from the torso's starting position (``x = 0``); the flat run-up before an obstacle is simply its
``x``. Everything the engine needs is derived from the specs:

* the MJCF ``<geom>`` elements of the course (:func:`~sb3_skilltree.envs.model.obstacle_geoms`);
* the terrain height profile, a piecewise-linear function of x (:class:`~sb3_skilltree.envs.terrain.TerrainProfile`),
  which the terrain scan reads and the rewards use.

Courses of boxes laid out anew at every reset (:class:`~sb3_skilltree.envs.layout.ShuffledBoxes`) live in
:mod:`sb3_skilltree.envs.layout`.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

from sb3_skilltree.common.checks import check_number

#: The cheetah's nose reaches ~0.75 m ahead of the torso centre at reset (reset noise moves it <= 0.1 m):
#: no obstacle may start closer than this to the start.
START_CLEARANCE = 1.0
#: Highest obstacle top allowed, in metres. The resting torso sits at ~0.57 m and the hips at ~0.5 m:
#: anything above 1 m is a wall, not a jumping task.
MAX_HEIGHT = 1.0


@dataclass(frozen=True)
class BoxObstacle:
    """A rectangular box in the cheetah's path.

    :param x: distance (m) from the start (torso centre at reset) to the box's near face, >= ``START_CLEARANCE``
    :param height: height of the box's top (m) in (0, ``MAX_HEIGHT``]; ``None`` draws it per episode from
        ``height_range`` with the env's seeded ``np_random``
    :param length: length of the box along x (m), > 0
    :param height_range: ``(low, high)`` range used when ``height`` is ``None``, 0 < low <= high <= ``MAX_HEIGHT``
    """

    x: float
    height: float | None = 0.25
    length: float = 1.0
    height_range: tuple[float, float] = (0.1, 0.35)

    def __post_init__(self) -> None:
        check_number("box x", self.x, START_CLEARANCE, math.inf, low_open=False, high_open=True)
        check_number("box length", self.length, 0.0, 100.0, low_open=True, high_open=False)
        if self.height is not None:
            check_number("box height", self.height, 0.0, MAX_HEIGHT, low_open=True, high_open=False)
        if len(self.height_range) != 2:
            raise ValueError(f"box height_range must be a (low, high) pair, got {self.height_range!r}")
        low, high = self.height_range
        check_number("box height_range low", low, 0.0, MAX_HEIGHT, low_open=True, high_open=False)
        check_number("box height_range high", high, low, MAX_HEIGHT, low_open=False, high_open=False)

    @property
    def end(self) -> float:
        """x of the far edge: clearing the obstacle means the whole torso passed it."""
        return self.x + self.length

    @property
    def max_height(self) -> float:
        """Tallest this box can be (the geom is sized for it and slid down for shorter episodes)."""
        return self.height if self.height is not None else self.height_range[1]


@dataclass(frozen=True)
class SlopeObstacle:
    """A ramp rising at ``angle`` degrees, then a flat plateau at the ramp's top height, then a drop.

    :param x: distance (m) from the start to the foot of the ramp, >= ``START_CLEARANCE``
        (``x = START_CLEARANCE`` is the paper's "no run-up" case)
    :param angle: ramp angle in degrees, in the open interval (0, 45)
    :param length: horizontal length of the ramp (m), > 0; the plateau height is ``length * tan(angle)``,
        which must not exceed ``MAX_HEIGHT``
    :param top_length: length of the plateau after the ramp (m), > 0
    """

    x: float
    angle: float = 10.0
    length: float = 4.0
    top_length: float = 100.0

    def __post_init__(self) -> None:
        check_number("slope x", self.x, START_CLEARANCE, math.inf, low_open=False, high_open=True)
        check_number("slope angle (degrees)", self.angle, 0.0, 45.0, low_open=True, high_open=True)
        check_number("slope length", self.length, 0.0, 100.0, low_open=True, high_open=False)
        check_number("slope top_length", self.top_length, 0.0, 1000.0, low_open=True, high_open=False)
        if self.height > MAX_HEIGHT:
            raise ValueError(
                f"slope height length * tan(angle) = {self.height:.3f} m exceeds {MAX_HEIGHT} m: "
                f"shorten the ramp (length={self.length}) or lower the angle ({self.angle} degrees)"
            )

    @property
    def height(self) -> float:
        """Height of the plateau (m)."""
        return self.length * math.tan(math.radians(self.angle))

    @property
    def max_height(self) -> float:
        return self.height

    @property
    def end(self) -> float:
        """x of the top of the ramp: the slope is cleared once the whole torso is on the plateau."""
        return self.x + self.length

    @property
    def extent_end(self) -> float:
        """x where the plateau ends."""
        return self.x + self.length + self.top_length


Obstacle = BoxObstacle | SlopeObstacle


def _extent_end(obstacle: Obstacle) -> float:
    return obstacle.extent_end if isinstance(obstacle, SlopeObstacle) else obstacle.end


def validate_course(obstacles: Sequence[Obstacle]) -> tuple[Obstacle, ...]:
    """Check a course and return its obstacles sorted by x.

    :param obstacles: the obstacle specs
    :raises TypeError: an element is not an obstacle spec
    :raises ValueError: two obstacles overlap
    """
    for i, obstacle in enumerate(obstacles):
        if not isinstance(obstacle, BoxObstacle | SlopeObstacle):
            raise TypeError(f"obstacles[{i}] must be a BoxObstacle or SlopeObstacle, got {type(obstacle).__name__}")
    ordered = tuple(sorted(obstacles, key=lambda o: o.x))
    for before, after in itertools.pairwise(ordered):
        if after.x < _extent_end(before):
            raise ValueError(
                f"obstacles overlap: {type(before).__name__} spanning [{before.x}, {_extent_end(before)}] m and "
                f"{type(after).__name__} starting at x={after.x} m; obstacles must not overlap"
            )
    return ordered

"""The registered courses: thin factories that turn the paper's course knobs into obstacle specs.

Every factory accepts all :class:`~sb3_skilltree.envs.course.CheetahCourseEnv` keyword arguments
(``reward_mode``, ``terminate_when_flipped``, ``terrain_scan``, ``render_mode``, every HalfCheetah-v5 kwarg).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from sb3_skilltree.common.checks import check_int, check_number
from sb3_skilltree.envs.course import CheetahCourseEnv
from sb3_skilltree.envs.obstacles import MAX_HEIGHT, START_CLEARANCE, BoxObstacle, SlopeObstacle

#: How far (m) the walking course's finish line is: ``is_success`` on CheetahWalk means reaching it upright.
WALK_FINISH_X = 25.0


def cheetah_walk(finish_x: float | None = WALK_FINISH_X, **kwargs: Any) -> CheetahCourseEnv:
    """Flat ground (paper Fig 2a): the walking skill. With ``terrain_scan=0`` it is HalfCheetah-v5 exactly.

    :param finish_x: distance (m) to run upright for ``is_success``
    :param kwargs: :class:`CheetahCourseEnv` arguments
    """
    return CheetahCourseEnv(obstacles=(), finish_x=finish_x, **kwargs)


def cheetah_box(
    box_height: float | None = 0.25,
    box_x: float = 3.0,
    box_length: float = 1.5,
    box_height_range: tuple[float, float] = (0.1, 0.35),
    **kwargs: Any,
) -> CheetahCourseEnv:
    """One box in the path (paper Fig 2b): the jumping skill.

    :param box_height: height of the box (m), in (0, 1]; the default is ~45 % of the resting hip height.
        ``None`` draws it per episode from ``box_height_range`` (a jump skill for boxes of any height)
    :param box_x: distance (m) from the start to the box's near face, >= 1.0 (the cheetah's nose is at ~0.75 m)
    :param box_length: length of the box (m), > 0; the default 1.5 m fits the cheetah standing on it
    :param box_height_range: ``(low, high)`` for drawn heights, 0 < low <= high <= 1
    :param kwargs: :class:`CheetahCourseEnv` arguments
    """
    if box_height is not None:
        check_number("box_height", box_height, 0.0, MAX_HEIGHT, low_open=True, high_open=False)
    check_number("box_x", box_x, START_CLEARANCE, math.inf)
    check_number("box_length", box_length, 0.0, 100.0, low_open=True, high_open=False)
    obstacle = BoxObstacle(box_x, box_height, box_length, tuple(box_height_range))  # type: ignore[arg-type]
    return CheetahCourseEnv(obstacles=(obstacle,), **kwargs)


def cheetah_slope(
    slope_angle: float = 10.0, run_up: float = 0.0, slope_length: float = 4.0, slope_top_length: float = 100.0, **kwargs: Any
) -> CheetahCourseEnv:
    """A ramp up to a plateau (paper Fig 2c, case 1 with ``run_up=0``; Fig 5, case 2 with a run-up).

    :param slope_angle: ramp angle in degrees, in (0, 45)
    :param run_up: flat ground (m) between the start clearance (1 m ahead of the torso, just past the nose) and the ramp, >= 0
    :param slope_length: horizontal length of the ramp (m); its top is ``slope_length * tan(slope_angle)`` <= 1 m high
    :param slope_top_length: length of the plateau (m)
    :param kwargs: :class:`CheetahCourseEnv` arguments
    """
    check_number("slope_angle", slope_angle, 0.0, 45.0, low_open=True, high_open=True)
    check_number("run_up", run_up, 0.0, math.inf)
    check_number("slope_length", slope_length, 0.0, 100.0, low_open=True, high_open=False)
    obstacle = SlopeObstacle(START_CLEARANCE + run_up, slope_angle, slope_length, slope_top_length)
    return CheetahCourseEnv(obstacles=(obstacle,), **kwargs)


def cheetah_steps(
    step_heights: Sequence[float] | None = None,
    step_spacing: float = 3.0,
    num_steps: int | None = None,
    step_length: float = 1.0,
    step_start: float = 3.0,
    step_height_range: tuple[float, float] = (0.1, 0.35),
    **kwargs: Any,
) -> CheetahCourseEnv:
    """Several boxes of different heights with flat ground between them (paper Fig 2d).

    :param step_heights: the boxes' heights (m, each in (0, 1]), or ``None`` to draw each box's height per
        episode from ``step_height_range`` with the env's seeded ``np_random``
    :param step_spacing: flat ground (m) between consecutive boxes, > 0
    :param num_steps: number of boxes when ``step_heights`` is ``None`` (default 3), an integer >= 1; must match
        ``len(step_heights)`` when both are given
    :param step_length: length of each box (m), > 0
    :param step_start: distance (m) from the start to the first box, >= 1.0
    :param step_height_range: ``(low, high)`` for drawn heights, 0 < low <= high <= 1
    :param kwargs: :class:`CheetahCourseEnv` arguments
    """
    check_number("step_spacing", step_spacing, 0.0, math.inf, low_open=True)
    check_number("step_length", step_length, 0.0, 100.0, low_open=True, high_open=False)
    check_number("step_start", step_start, START_CLEARANCE, math.inf)
    heights = _step_heights(step_heights, num_steps)
    obstacles = [
        BoxObstacle(step_start + i * (step_length + step_spacing), height, step_length, tuple(step_height_range))  # type: ignore[arg-type]
        for i, height in enumerate(heights)
    ]
    return CheetahCourseEnv(obstacles=obstacles, **kwargs)


def _step_heights(step_heights: Sequence[float] | None, num_steps: int | None) -> list[float | None]:
    """The boxes' heights (``None``: drawn per episode), checked against ``num_steps``.

    :param step_heights: the heights (m), or ``None``
    :param num_steps: the number of boxes, or ``None`` (``len(step_heights)``, else 3)
    :raises TypeError: ``num_steps`` is not an integer, ``step_heights`` is not a sequence or holds a non-number
    :raises ValueError: no heights, a height out of (0, 1], or ``num_steps`` < 1 or not ``len(step_heights)``
    """
    count = None if num_steps is None else check_int("num_steps", num_steps)
    if step_heights is None:
        return [None] * (3 if count is None else count)
    if isinstance(step_heights, str) or not isinstance(step_heights, Sequence):
        raise TypeError(f"step_heights must be a list of heights in metres or None, got {step_heights!r}")
    if len(step_heights) == 0:
        raise ValueError(f"step_heights must be a non-empty list of heights in metres or None, got {step_heights!r}")
    if count is not None and count != len(step_heights):
        raise ValueError(f"num_steps={num_steps!r} does not match len(step_heights)={len(step_heights)}")
    for i, height in enumerate(step_heights):
        check_number(f"step_heights[{i}]", height, 0.0, MAX_HEIGHT, low_open=True, high_open=False)
    return list(step_heights)

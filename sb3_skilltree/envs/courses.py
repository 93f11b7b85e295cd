"""The registered courses: thin factories that turn the paper's course knobs into obstacle specs.

Every factory accepts all :class:`~sb3_skilltree.envs.course.CheetahCourseEnv` keyword arguments
(``reward_mode``, ``terminate_when_flipped``, ``terrain_scan``, ``render_mode``, every HalfCheetah-v5 kwarg).
"""

from __future__ import annotations

import difflib
import functools
import inspect
import math
from collections.abc import Collection, Mapping, Sequence
from typing import Any

from gymnasium.envs.mujoco.mujoco_env import MujocoEnv

from sb3_skilltree.common.checks import check_int, check_number, check_range
from sb3_skilltree.envs.course import CheetahCourseEnv
from sb3_skilltree.envs.layout import BoxKind, ShuffledBoxes
from sb3_skilltree.envs.obstacles import MAX_HEIGHT, START_CLEARANCE, BoxObstacle, SlopeObstacle

#: How far (m) the walking course's finish line is: ``is_success`` on CheetahWalk means reaching it upright.
WALK_FINISH_X = 25.0
#: CheetahSteps-v1's step limit: the env truncates after it, and it is the registration's ``max_episode_steps``.
STEPS_V1_MAX_STEPS = 180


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


def cheetah_steps_v1(
    num_low: int = 2,
    num_tall: int = 2,
    low_height_range: tuple[float, float] = (0.05, 0.15),
    tall_height_range: tuple[float, float] = (0.50, 0.65),
    low_length: float = 1.0,
    tall_length: float = 0.8,
    gap_range: tuple[float, float] = (3.0, 5.0),
    first_box: float | tuple[float, float] = (6.0, 10.0),
    finish_distance: float = 3.0,
    max_steps: int = STEPS_V1_MAX_STEPS,
    terminate_on_success: bool = True,
    terminate_when_flipped: bool = True,
    **kwargs: Any,
) -> CheetahCourseEnv:
    """Low and tall boxes in a new random order and spacing every episode, then a finish line: a course that needs a jump.

    ``SkillTree/CheetahSteps-v1``. At every reset, with the env's seeded ``np_random`` only, the ``num_low`` low
    and ``num_tall`` tall boxes are put in a uniformly random order, each box gets a height drawn from its
    kind's range, and the flat ground between consecutive boxes is drawn from ``gap_range`` (with the defaults
    the finish line is 21.6--31.6 m from the start, 26.6 m on average). A low box is one a runner crosses in
    stride; a tall one needs a jump (or a slow scramble).

    **Success** (``info["is_success"]``): the torso's centre crosses the finish line, ``finish_distance`` past the
    last box's far face, upright (torso pitch within ``flip_angle``, 90 degrees by default), having cleared
    every box while not flipped (a box is cleared once the rear of the torso, ``x_position - 0.5``, passed its
    far face), within ``max_steps`` steps. Success ends the episode (``terminate_on_success``), so does a
    flip (``terminate_when_flipped``); after ``max_steps`` steps the episode is truncated.

    Why these numbers (measured on held-out layouts with ``benchmarks/hand_over_gates.py``, docs/results.md): the
    shipped walker ``walk_v1`` covers 48--53 m in 150 steps on flat ground, twice what the jumpers do (19--28 m).
    It crosses 0.05--0.15 m boxes in stride (4 of them: success 0.90) but slows on 0.10--0.25 m ones, and clears
    about 1 % of the 0.50--0.65 m tall boxes, 0.8 m long (at 0.5 m long a walker scrambled over 37 % of them). The
    6--10 m run-in and the short gaps leave flat ground where the walker's speed counts: the jumper alone
    finishes in a median of ~205 steps, the walker handing over to it before each tall box in ~170, so the
    180-step limit makes choosing the skill worth it: handing over to the jumper before each tall box adds 0.42 to
    the jumper's success alone (0.24 with the first box 3 m out and 160 steps).

    Reset ``info`` (and :attr:`CheetahCourseEnv.episode_layout`) gives the episode's layout in course order:
    ``obstacle_x``, ``obstacle_lengths``, ``obstacle_heights``, ``obstacle_kinds`` (``"low"``/``"tall"``) and
    ``finish_x``; step ``info`` adds ``low_cleared`` and ``tall_cleared`` to the engine's metrics.

    :param num_low: number of low boxes, an integer >= 0 (``num_low + num_tall`` >= 1)
    :param num_tall: number of tall boxes, an integer >= 0
    :param low_height_range: ``(low, high)`` heights (m) of the low boxes, 0 < low <= high <= 1,
        with high below ``tall_height_range``'s low
    :param tall_height_range: ``(low, high)`` heights (m) of the tall boxes, 0 < low <= high <= 1
    :param low_length: length (m) of each low box, in (0, 100]
    :param tall_length: length (m) of each tall box, in (0, 100]
    :param gap_range: ``(low, high)`` flat ground (m) between consecutive boxes, 0 < low <= high
    :param first_box: distance (m) from the start to the first box's near face, >= 1.0: a number, or a
        ``(low, high)`` range drawn per episode
    :param finish_distance: distance (m) from the last box's far face to the finish line, >= 0
    :param max_steps: the step limit, an integer >= 1. The registration's ``TimeLimit`` is 180 steps: for a
        longer limit through ``gymnasium.make``, pass ``max_episode_steps`` too (or ``max_episode_steps=-1``)
    :param terminate_on_success: end the episode on success
    :param terminate_when_flipped: end the episode when the cheetah flips
    :param kwargs: the other :class:`CheetahCourseEnv` arguments (``reward_mode``, ``terrain_scan``,
        ``render_mode``, HalfCheetah-v5's, ...); ``obstacles``, ``layout`` and ``finish_x`` are set by this course
    :raises ValueError: an unknown keyword argument, or a value out of range (naming it)
    :raises TypeError: a value of the wrong type (naming it)
    """
    own = [name for name in inspect.signature(cheetah_steps_v1).parameters if name != "kwargs"]
    check_course_kwargs("SkillTree/CheetahSteps-v1", kwargs, reserved=("obstacles", "layout", "finish_x"), own=own)
    counts = check_int("num_low", num_low, low=0), check_int("num_tall", num_tall, low=0)
    if sum(counts) == 0:
        raise ValueError("num_low + num_tall must be >= 1: the course needs at least one box, got num_low=0, num_tall=0")
    low_range = check_range("low_height_range", low_height_range, 0.0, MAX_HEIGHT)
    tall_range = check_range("tall_height_range", tall_height_range, 0.0, MAX_HEIGHT)
    if low_range[1] >= tall_range[0]:
        raise ValueError(
            f"low_height_range must stay below tall_height_range: its high {low_range[1]} reaches the tall low "
            f"{tall_range[0]}; got low_height_range={low_height_range!r}, tall_height_range={tall_height_range!r}"
        )
    check_number("low_length", low_length, 0.0, 100.0, low_open=True, high_open=False)
    check_number("tall_length", tall_length, 0.0, 100.0, low_open=True, high_open=False)
    check_range("gap_range", gap_range, 0.0, math.inf, high_open=True)
    if isinstance(first_box, Sequence):
        check_range("first_box", first_box, START_CLEARANCE, math.inf, low_open=False, high_open=True)
    else:
        check_number("first_box", first_box, START_CLEARANCE, math.inf)
    check_number("finish_distance", finish_distance, 0.0, math.inf)
    check_int("max_steps", max_steps, low=1)
    layout = ShuffledBoxes(
        kinds=(BoxKind("low", counts[0], low_range, low_length), BoxKind("tall", counts[1], tall_range, tall_length)),
        gap_range=tuple(gap_range),  # type: ignore[arg-type]
        first_box=first_box if not isinstance(first_box, Sequence) else tuple(first_box),  # type: ignore[arg-type]
        finish_distance=finish_distance,
    )
    return CheetahCourseEnv(
        layout=layout,
        max_steps=max_steps,
        terminate_on_success=terminate_on_success,
        terminate_when_flipped=terminate_when_flipped,
        **kwargs,
    )


@functools.cache
def course_kwarg_names() -> frozenset[str]:
    """Every keyword argument :class:`CheetahCourseEnv` accepts: its own and the ``MujocoEnv`` ones it passes on."""
    own = inspect.signature(CheetahCourseEnv.__init__).parameters
    mujoco_env = inspect.signature(MujocoEnv.__init__).parameters
    names = [name for name, parameter in {**mujoco_env, **own}.items() if parameter.kind is parameter.POSITIONAL_OR_KEYWORD]
    return frozenset(names) - {"self", "model_path", "observation_space"}


def check_course_kwargs(
    owner: str, kwargs: Mapping[str, Any], reserved: Collection[str] = (), own: Collection[str] = ()
) -> None:
    """Raise ``ValueError`` naming the first keyword argument that is not a :class:`CheetahCourseEnv` argument.

    :param owner: who received the arguments (a factory's name), for the message
    :param kwargs: the keyword arguments to pass on to :class:`CheetahCourseEnv`
    :param reserved: engine arguments the owner sets itself (also refused)
    :param own: the owner's own argument names, offered (with the engine's) as corrections of a misspelt name
    :raises ValueError: an unknown or reserved argument
    """
    allowed = course_kwarg_names() - set(reserved)
    for name in kwargs:
        if name in reserved:
            raise ValueError(f"{owner} sets {name!r} itself: it is not an argument of this course")
        if name not in allowed:
            close = difflib.get_close_matches(name, sorted(allowed | set(own)), n=3)
            hint = f"; did you mean {' or '.join(map(repr, close))}?" if close else ""
            raise ValueError(f"{owner} got an unknown keyword argument {name!r}{hint}")

"""Checks of :class:`~sb3_skilltree.envs.course.CheetahCourseEnv`'s arguments, run before MuJoCo sees any of them.

Each raises naming the argument: ``TypeError`` for a wrong type, ``ValueError`` for a value out of its range (the
package's policy, :mod:`sb3_skilltree.common.checks`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from sb3_skilltree.common.checks import check_choice, check_int, check_number
from sb3_skilltree.envs.layout import ShuffledBoxes
from sb3_skilltree.envs.obstacles import Obstacle
from sb3_skilltree.envs.rewards import check_reward_mode

#: What the engine does when MuJoCo reports an unstable simulation: end the episode, or raise ``RuntimeError``.
UNSTABLE_MODES = ("terminate", "raise")


def check_scalar_arguments(
    *,
    reward_mode: Any,
    terrain_scan: Any,
    frame_skip: Any,
    terrain_scan_range: Any,
    flip_angle: Any,
    finish_x: Any,
    on_unstable: Any,
    forward_reward_weight: Any,
    **non_negative: Any,
) -> None:
    """Raise, naming the argument, unless every scalar argument is valid (TypeError: wrong type; ValueError: range).

    :param non_negative: the weights and scales that must be finite and >= 0, by name
    """
    check_reward_mode(reward_mode)
    check_int("terrain_scan", terrain_scan, low=0)
    check_int("frame_skip", frame_skip, low=1)
    check_number("terrain_scan_range", terrain_scan_range, 0.0, math.inf, low_open=True)
    check_number("flip_angle", flip_angle, 0.0, 180.0, low_open=True, high_open=False)
    if finish_x is not None:
        check_number("finish_x", finish_x, 0.0, math.inf, low_open=True)
    for name, value in non_negative.items():
        check_number(name, value, 0.0, math.inf)
    check_number("forward_reward_weight", forward_reward_weight, -math.inf, math.inf, low_open=True)
    check_choice("on_unstable", on_unstable, UNSTABLE_MODES)


def check_layout_argument(layout: Any, obstacles: Sequence[Obstacle], finish_x: Any) -> None:
    """Raise unless ``layout`` is ``None`` or a :class:`ShuffledBoxes` given without obstacles and ``finish_x``."""
    if layout is None:
        return
    if not isinstance(layout, ShuffledBoxes):
        raise TypeError(f"layout must be a ShuffledBoxes or None, got {type(layout).__name__}")
    if obstacles:
        raise ValueError(f"layout and obstacles are mutually exclusive: got a layout and {len(obstacles)} obstacles")
    if finish_x is not None:
        raise ValueError(
            f"finish_x must be None with a layout (it is drawn per episode, layout.finish_distance past the last box), "
            f"got finish_x={finish_x!r}"
        )

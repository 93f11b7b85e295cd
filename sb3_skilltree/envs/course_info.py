"""What the course engine tells about the cheetah on its course: the metrics of
:class:`~sb3_skilltree.envs.course.CheetahCourseEnv`'s step and reset ``info`` (the Metrics section of its docstring)."""

from __future__ import annotations

import math
import warnings
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

from sb3_skilltree.envs.layout import EpisodeCourse
from sb3_skilltree.envs.rewards import CourseReward
from sb3_skilltree.envs.terrain import TerrainProfile

#: Half the torso capsule's length: an obstacle counts as cleared once ``x_position - TORSO_HALF_LENGTH`` passed its end.
TORSO_HALF_LENGTH = 0.5
#: From the torso's centre to the front of the cheetah's head (m): ``next_obstacle_distance`` is measured from there.
NOSE_OFFSET = 0.75
#: Clearance (m) of the torso above an obstacle's top for ``reward_stand`` (the resting torso sits ~0.57 m up).
STAND_CLEARANCE = 0.3
#: Largest torso pitch (degrees) that still counts as standing stably for ``reward_stand``.
STAND_MAX_PITCH = 30.0


class CourseInfo:
    """The engine's metrics: whether the cheetah flipped, stands on an obstacle or succeeded, where the next and the
    last cleared obstacle are, and the ``info`` of a reset and of an unstable step.

    A mixin of :class:`~sb3_skilltree.envs.course.CheetahCourseEnv`, which sets the attributes and defines the method
    declared below for the type checker (``data`` is MuJoCo's, set by ``MujocoEnv``).
    """

    if TYPE_CHECKING:
        data: mujoco.MjData
        _course: EpisodeCourse
        _profile: TerrainProfile
        _reward: CourseReward
        _n_obstacles: int
        _flip_angle: float
        _torso_z0: float
        _on_unstable: str
        _bad_state_warnings: np.ndarray
        _cleared: int
        # (cleared, next near face - NOSE_OFFSET, its height, last far end + TORSO_HALF_LENGTH, its height, ahead)
        _located: tuple[int, float, float, float, float, tuple[tuple[float, float], ...]]

        def _get_obs(self) -> np.ndarray: ...

    def _is_flipped(self) -> bool:
        # step() computes the same pitch inline (it also needs the angle): keep the two in step.
        pitch = (float(self.data.qpos[2]) + math.pi) % (2 * math.pi) - math.pi
        return abs(pitch) > self._flip_angle

    def _is_success(self, flipped: bool) -> bool:
        finish_x = self._course.finish_x
        return (
            self._cleared == self._n_obstacles and not flipped and (finish_x is None or float(self.data.qpos[0]) >= finish_x)
        )

    def _add_obstacle_info(self, info: dict[str, Any], x_position: float) -> None:
        """The next and the last cleared obstacle, relative to the torso (see Metrics)."""
        cleared = self._cleared
        if self._located[0] != cleared:  # recomputed only when an obstacle is cleared (or at reset)
            course = self._course
            near, next_height = (
                (float(course.starts[cleared]) - NOSE_OFFSET, float(course.heights[cleared]))
                if cleared < self._n_obstacles
                else (math.inf, 0.0)
            )
            far, last_height = (
                (float(course.ends[cleared - 1]) + TORSO_HALF_LENGTH, float(course.heights[cleared - 1]))
                if cleared
                else (math.inf, 0.0)
            )
            starts, heights = course.starts[cleared:], course.heights[cleared:]
            ahead = tuple((float(start), float(height)) for start, height in zip(starts, heights, strict=True))
            self._located = (cleared, near, next_height, far, last_height, ahead)
        _, near, next_height, far, last_height, ahead = self._located
        x = float(x_position)
        info["next_obstacle_distance"] = near - x
        info["next_obstacle_height"] = next_height
        info["last_cleared_past"] = x - far
        info["last_cleared_height"] = last_height
        info["obstacles_ahead"] = ahead

    def _standing(self, x_position: float, pitch: float) -> bool:
        top = float(self._profile(x_position))
        torso_z = self._torso_z0 + float(self.data.qpos[1])
        return top > 0.0 and torso_z - top >= STAND_CLEARANCE and abs(pitch) < math.radians(STAND_MAX_PITCH)

    def _unstable_step(self) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        message = (
            "MuJoCo reported an unstable simulation (NaN or huge accelerations) and reset the state; "
            "the episode is terminated (on_unstable='terminate')"
        )
        if self._on_unstable == "raise":
            self._bad_state_warnings[:] = 0
            raise RuntimeError(message.replace("the episode is terminated (on_unstable='terminate')", "on_unstable='raise'"))
        warnings.warn(message, RuntimeWarning, stacklevel=2)
        self._bad_state_warnings[:] = 0
        info: dict[str, Any] = {"x_position": self.data.qpos[0], "x_velocity": 0.0}
        self._reward(0.0, 0.0, False, 0.0, 0, info)
        info.update(obstacles_cleared=self._cleared, flipped=False, is_success=False, simulation_unstable=True)
        info.update(self._course.kind_cleared)
        self._add_obstacle_info(info, float(self.data.qpos[0]))
        return self._get_obs(), 0.0, True, False, info

    def _get_reset_info(self) -> dict[str, Any]:
        info = {
            "x_position": self.data.qpos[0],
            "obstacles_cleared": 0,
            **self._course.kind_cleared,
            "flipped": self._is_flipped(),
            "is_success": self._is_success(self._is_flipped()),
            **self._course.info(),
        }
        self._add_obstacle_info(info, float(self.data.qpos[0]))
        return info

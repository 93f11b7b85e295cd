"""The one course engine: HalfCheetah-v5 with obstacles built from specs, a terrain scan and course metrics."""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from typing import Any

import mujoco
import numpy as np
from gymnasium import utils
from gymnasium.envs.mujoco.half_cheetah_v5 import HalfCheetahEnv
from gymnasium.spaces import Box

from sb3_skilltree.common.checks import check_int
from sb3_skilltree.envs.arguments import check_layout_argument, check_scalar_arguments
from sb3_skilltree.envs.course_info import NOSE_OFFSET, STAND_CLEARANCE, STAND_MAX_PITCH, TORSO_HALF_LENGTH, CourseInfo
from sb3_skilltree.envs.layout import DrawnHeights, EpisodeCourse, ShuffledBoxes, SlidingLayout, layout_obstacles
from sb3_skilltree.envs.model import FREE_CAMERA_CONFIG, camera_kwargs, compile_model, course_mjcf
from sb3_skilltree.envs.obstacles import Obstacle, validate_course
from sb3_skilltree.envs.rewards import CourseReward, RewardWeights
from sb3_skilltree.envs.terrain import TerrainProfile

__all__ = ["NOSE_OFFSET", "STAND_CLEARANCE", "STAND_MAX_PITCH", "TORSO_HALF_LENGTH", "CheetahCourseEnv"]


class CheetahCourseEnv(CourseInfo, HalfCheetahEnv):
    r"""HalfCheetah on a course of obstacles: the engine behind every ``SkillTree/*`` environment.

    ## Description

    Gymnasium's HalfCheetah-v5 (same model, dynamics, actions and base reward) running along the x axis
    over a course described by data: an ordered list of :class:`BoxObstacle` (a box to jump onto or over)
    and :class:`SlopeObstacle` (a ramp up to a plateau) specs, placed at ``x`` metres ahead of the torso's
    starting position. A flat run-up is the distance before the first obstacle. The obstacles are MJCF box
    geoms with ``conaffinity="1"`` (HalfCheetah's own default is 0), so the cheetah collides with them, and
    they are drawn in renders. A box whose ``height`` is ``None`` gets a new height at every reset, drawn
    from its ``height_range`` with the env's seeded ``np_random`` (the geom is slid, not recompiled).
    Instead of fixed obstacles, ``layout`` (a :class:`ShuffledBoxes`) lays a course of boxes out anew at every
    reset, again with ``np_random`` only: a random order of its boxes, random gaps, heights and first-box
    distance, and a finish line ``finish_distance`` past the last box (``finish_x`` then changes per episode).

    Sizes, for scale: the torso is 1.0 m long and rests ~0.57 m above the ground, the hips ~0.5 m. The
    registered courses use boxes 0.1--0.35 m tall (up to ~60 % of the hip height) and slopes rising ~0.7 m.

    ## Action Space

    ``Box(-1, 1, (6,), float32)``: the torques of HalfCheetah-v5. An action containing NaN or inf raises
    ``ValueError`` before it reaches the simulation.

    ## Observation Space

    ``Box(-inf, inf, (17 + terrain_scan,), float64)``: HalfCheetah-v5's observation (``qpos[1:]``, ``qvel``)
    followed by the terrain scan, the absolute terrain height (m) at ``terrain_scan`` points evenly spaced
    ahead of the torso, at ``x_position + terrain_scan_range * (i + 1) / terrain_scan``. Heights come from the
    course specs analytically (one ``np.interp``). Every course has the same space for the same
    ``terrain_scan``, so a skill trained on one course runs on every other. ``terrain_scan=0`` gives exactly
    HalfCheetah-v5's observation; ``exclude_current_positions_from_observation=False`` prepends ``rootx``.

    ## Rewards

    ``reward_mode`` selects one of the paper's variants (see :mod:`sb3_skilltree.envs.rewards`):
    ``"dense"`` (HalfCheetah-v5's ``forward - ctrl``, the default), ``"box_bonus"`` (+ ``stand_bonus`` per
    step standing stably on an obstacle: torso above its top by ``STAND_CLEARANCE``, pitch under
    ``STAND_MAX_PITCH``), ``"jump"`` (+ ``jump_reward_weight * max(v_z, 0)`` within ``jump_zone`` m before the
    next uncleared obstacle and over it), ``"no_torque"`` (forward reward only), ``"sparse"``
    (``clear_reward`` per obstacle cleared, nothing else) and, not the paper's, ``"task"`` (forward reward,
    ``clear_reward`` per obstacle and ``finish_bonus`` once on finishing: the course's task, for a meta-controller
    choosing skills). In every mode, ``flip_penalty`` (default 0) is subtracted on each flipped step. ``info``
    holds every component (``reward_forward``, ``reward_ctrl``, ``reward_stand``, ``reward_jump``,
    ``reward_clear``, ``reward_finish``, ``reward_flip``).

    ## Metrics (in ``info`` at every step)

    ``x_position``, ``x_velocity``; ``obstacles_cleared``: obstacles whose far end (a box's far face, a
    slope's top) the whole torso has passed *while not flipped*; ``flipped``: the torso pitch, wrapped to
    (-180, 180] degrees, exceeds ``flip_angle`` (the paper's Fig 8 failure: on its back); ``is_success``:
    every obstacle cleared, past ``finish_x`` when set, and not flipped; ``simulation_unstable``. With a
    ``layout``, also ``{name}_cleared`` for each box kind (e.g. ``low_cleared``, ``tall_cleared``). Where the
    obstacles are, for termination conditions and meta-controllers: ``next_obstacle_distance`` (m from the
    front of the head, ``NOSE_OFFSET`` ahead of the torso's centre, to the next uncleared obstacle's near face;
    negative over it, ``inf`` when none is left) and ``next_obstacle_height`` (its top, 0 when none);
    ``last_cleared_past`` (m from the torso's rear back to the far end of the last obstacle cleared, ``-inf``
    before the first) and ``last_cleared_height`` (its top, 0 before the first); ``obstacles_ahead``, the
    ``(near face x, top)`` of every uncleared obstacle in course order (m, absolute).
    Reset ``info`` also describes this episode's course (as does :attr:`episode_layout`), every tuple in course
    order (sorted by x): ``obstacle_x`` (near faces, m), ``obstacle_lengths`` (m, a slope's ramp),
    ``obstacle_heights`` (tops, m), ``obstacle_kinds`` (``"box"``/``"slope"``, or a layout's kind names) and
    ``finish_x`` (m, or ``None``).

    ## Starting State

    As HalfCheetah-v5: uniform noise of ``reset_noise_scale`` on ``qpos``, Gaussian on ``qvel``.

    ## Episode End

    Truncation after ``max_episode_steps`` of the registration (1000 for the v0 courses) by Gymnasium's
    ``TimeLimit``, and by the env itself after ``max_steps`` steps when set. Termination when flipped if
    ``terminate_when_flipped``, on success if ``terminate_on_success``, and when MuJoCo reports the
    simulation unstable (it resets the state on NaN/huge accelerations): with ``on_unstable="terminate"``
    the step ends the episode with zero reward, ``info["simulation_unstable"] = True`` and a
    ``RuntimeWarning``; with ``on_unstable="raise"`` it raises ``RuntimeError``.

    ## Arguments

    :param obstacles: the course, a sequence of obstacle specs (any order; they must not overlap)
    :param reward_mode: ``"dense"``, ``"box_bonus"``, ``"jump"``, ``"no_torque"`` or ``"sparse"``
    :param terminate_when_flipped: end the episode when the cheetah flips
    :param terrain_scan: number of terrain-height points in the observation, >= 0
    :param terrain_scan_range: distance (m) ahead of the torso covered by the scan, > 0
    :param flip_angle: pitch (degrees, in (0, 180]) past which the cheetah counts as flipped
    :param finish_x: x (m) the torso must pass for ``is_success``, in addition to clearing every obstacle
    :param terminate_on_success: end the episode on ``is_success``
    :param stand_bonus: ``reward_stand`` per step (``"box_bonus"``), >= 0
    :param jump_reward_weight: weight of ``reward_jump`` (``"jump"``), >= 0
    :param jump_zone: distance (m) before the next obstacle where upward motion is rewarded, >= 0
    :param clear_reward: ``reward_clear`` per obstacle (``"sparse"``, ``"task"``), >= 0
    :param finish_bonus: ``reward_finish`` on the step the course is first finished (``"task"``), >= 0
    :param flip_penalty: subtracted from the reward on each flipped step (any mode), >= 0
    :param on_unstable: ``"terminate"`` or ``"raise"`` when MuJoCo reports an unstable simulation
    :param xml_file: the cheetah's MJCF (absolute path, or a name in Gymnasium's asset folder); obstacles are added to it
    :param frame_skip: MuJoCo steps per env step, >= 1
    :param default_camera_config: settings of MuJoCo's free camera (used with ``camera_id=-1``); by default renders
        use the ``course_track`` camera, a side view that follows the cheetah
    :param forward_reward_weight: HalfCheetah-v5's forward weight
    :param ctrl_cost_weight: HalfCheetah-v5's control-cost weight, >= 0
    :param reset_noise_scale: HalfCheetah-v5's reset noise, >= 0
    :param exclude_current_positions_from_observation: as HalfCheetah-v5
    :param layout: a :class:`ShuffledBoxes` course laid out anew at every reset, instead of ``obstacles``
        (then ``obstacles`` must be empty and ``finish_x`` ``None``: the layout sets it per episode)
    :param max_steps: truncate the episode (``truncated=True``) after this many steps, an integer >= 1;
        ``None`` leaves the time limit to the registration's ``TimeLimit``
    :param kwargs: passed to ``MujocoEnv`` (``render_mode``, ``width``, ``height``, ``camera_name``, ...)

    ## Version History

    * v0: initial release.
    * v1 courses (``CheetahSteps-v1``): per-episode ``layout``, ``max_steps``, the layout in reset ``info``.
    """

    def __init__(
        self,
        obstacles: Sequence[Obstacle] = (),
        reward_mode: str = "dense",
        terminate_when_flipped: bool = False,
        terrain_scan: int = 10,
        terrain_scan_range: float = 2.0,
        flip_angle: float = 90.0,
        finish_x: float | None = None,
        terminate_on_success: bool = False,
        stand_bonus: float = 5.0,
        jump_reward_weight: float = 2.0,
        jump_zone: float = 1.5,
        clear_reward: float = 100.0,
        finish_bonus: float = 100.0,
        flip_penalty: float = 0.0,
        on_unstable: str = "terminate",
        xml_file: str = "half_cheetah.xml",
        frame_skip: int = 5,
        default_camera_config: dict[str, float | int] | None = None,
        forward_reward_weight: float = 1.0,
        ctrl_cost_weight: float = 0.1,
        reset_noise_scale: float = 0.1,
        exclude_current_positions_from_observation: bool = True,
        layout: ShuffledBoxes | None = None,
        max_steps: int | None = None,
        **kwargs: Any,
    ) -> None:
        # Everything is validated, and the course laid out, before MuJoCo sees it.
        self._obstacles = validate_course(obstacles)
        check_layout_argument(layout, self._obstacles, finish_x)
        self._step_limit = sys.maxsize if max_steps is None else check_int("max_steps", max_steps, low=1)
        check_scalar_arguments(
            reward_mode=reward_mode,
            terrain_scan=terrain_scan,
            frame_skip=frame_skip,
            terrain_scan_range=terrain_scan_range,
            flip_angle=flip_angle,
            finish_x=finish_x,
            on_unstable=on_unstable,
            forward_reward_weight=forward_reward_weight,
            stand_bonus=stand_bonus,
            jump_reward_weight=jump_reward_weight,
            jump_zone=jump_zone,
            clear_reward=clear_reward,
            finish_bonus=finish_bonus,
            flip_penalty=flip_penalty,
            ctrl_cost_weight=ctrl_cost_weight,
            reset_noise_scale=reset_noise_scale,
        )
        self._reward = CourseReward(
            reward_mode, RewardWeights(stand_bonus, jump_reward_weight, clear_reward, flip_penalty, finish_bonus)
        )
        self._reward_mode = reward_mode
        self._terminate_when_flipped = bool(terminate_when_flipped)
        self._terminate_on_success = bool(terminate_on_success)
        self._terrain_scan = int(terrain_scan)
        self._scan_offsets = terrain_scan_range * np.arange(1, self._terrain_scan + 1) / max(self._terrain_scan, 1)
        self._flip_angle = math.radians(flip_angle)
        self._jump_zone = jump_zone
        self._on_unstable = on_unstable
        self._layout = layout
        self._init_course_layout(finish_x)

        HalfCheetahEnv.__init__(
            self,
            xml_file=xml_file,
            frame_skip=frame_skip,
            default_camera_config=FREE_CAMERA_CONFIG if default_camera_config is None else default_camera_config,
            forward_reward_weight=forward_reward_weight,
            ctrl_cost_weight=ctrl_cost_weight,
            reset_noise_scale=reset_noise_scale,
            exclude_current_positions_from_observation=exclude_current_positions_from_observation,
            **camera_kwargs(kwargs),
        )
        utils.EzPickle.__init__(
            self,
            obstacles,
            reward_mode,
            terminate_when_flipped,
            terrain_scan,
            terrain_scan_range,
            flip_angle,
            finish_x,
            terminate_on_success,
            stand_bonus,
            jump_reward_weight,
            jump_zone,
            clear_reward,
            finish_bonus,
            flip_penalty,
            on_unstable,
            xml_file,
            frame_skip,
            default_camera_config,
            forward_reward_weight,
            ctrl_cost_weight,
            reset_noise_scale,
            exclude_current_positions_from_observation,
            layout,
            max_steps,
            **kwargs,
        )
        self._init_terrain_scan()
        self._init_simulation_handles()

    def _init_course_layout(self, finish_x: float | None) -> None:
        """The course's terrain profile and its first episode's course (a layout's nominal draw)."""
        if self._layout is not None:  # before the first reset: the layout's nominal draw
            nominal = self._layout.nominal()
            self._obstacles = layout_obstacles(self._layout, nominal)
            finish_x = nominal.finish_x
        self._profile = TerrainProfile(self._obstacles)
        self._n_obstacles = len(self._obstacles)
        self._course = EpisodeCourse.of_obstacles(self._obstacles, finish_x, self._layout)

    def _init_terrain_scan(self) -> None:
        """Extend HalfCheetah-v5's observation space by the terrain scan."""
        base_size = int(np.prod(self.observation_space.shape or (0,)))
        self.observation_space = Box(low=-np.inf, high=np.inf, shape=(base_size + self._terrain_scan,), dtype=np.float64)
        self.observation_structure["terrain_scan"] = self._terrain_scan

    def _init_simulation_handles(self) -> None:
        """Cached values and MuJoCo ids/views that step() and reset_model() read on the hot path."""
        self._dt = self.dt  # frame_skip and the timestep are fixed: cache the property off the hot path
        self._half_dt = 0.5 * self._dt
        torso = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, "torso")
        self._torso_z0 = float(self.model.body_pos[max(torso, 1)][2])
        # What reset_model() moves: a layout's boxes, or the fixed course's boxes whose height is drawn per episode.
        self._sliding_layout = None if self._layout is None else SlidingLayout(self._layout, self.model, self._profile)
        self._drawn_heights = DrawnHeights(self._obstacles if self._layout is None else (), self.model, self._profile)
        self._cleared = 0
        self._finished = False
        self._located = (-1, 0.0, 0.0, 0.0, 0.0, ())
        self._elapsed_steps = 0
        # A view of MuJoCo's counters of bad-state warnings (cleared by mj_resetData at every reset).
        bad_first, bad_last = int(mujoco.mjtWarning.mjWARN_BADQPOS), int(mujoco.mjtWarning.mjWARN_BADCTRL)
        self._bad_state_warnings = self.data.warning.number[bad_first : bad_last + 1]

    @property
    def obstacles(self) -> tuple[Obstacle, ...]:
        """The course's obstacle specs, sorted by x."""
        return self._course.obstacles

    @property
    def obstacle_heights(self) -> tuple[float, ...]:
        """This episode's obstacle tops (m), in course order."""
        return tuple(self._course.heights)

    @property
    def finish_x(self) -> float | None:
        """This episode's finish line (m), or ``None`` when success needs no finish line."""
        return self._course.finish_x

    @property
    def layout(self) -> ShuffledBoxes | None:
        """The per-episode layout spec, or ``None`` for a course of fixed obstacles."""
        return self._layout

    @property
    def episode_layout(self) -> dict[str, Any]:
        """This episode's course, as in reset ``info``: ``obstacle_x``, ``obstacle_lengths``, ``obstacle_heights``,
        ``obstacle_kinds`` (tuples in course order) and ``finish_x``."""
        return self._course.info()

    def terrain_height(self, x: np.ndarray | float) -> np.ndarray:
        """Terrain height (m) at ``x`` for the current episode's layout."""
        return self._profile(x)

    def _initialize_simulation(self) -> tuple[mujoco.MjModel, mujoco.MjData]:
        if self._layout is not None:
            return compile_model(course_mjcf(self.fullpath, (), self._layout), self.width, self.height)
        return compile_model(course_mjcf(self.fullpath, self._obstacles), self.width, self.height)

    def _get_obs(self) -> np.ndarray:
        if not self._terrain_scan:
            return super()._get_obs()
        position = self.data.qpos
        scan = self._profile.heights_at(position[0] + self._scan_offsets)
        if self._exclude_current_positions_from_observation:
            return np.concatenate((position[1:], self.data.qvel, scan))
        return np.concatenate((position, self.data.qvel, scan))

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:  # type: ignore[override]
        """Apply ``action`` for ``frame_skip`` MuJoCo steps: Gymnasium's ``step``, with the rewards, ``info`` and episode
        ends that the class docstring describes.

        :raises ValueError: the action contains NaN or inf
        """
        # This is the hot path (a HalfCheetah step is ~40 us): plain floats, cached attributes, one info dict.
        ctrl_cost = self.control_cost(action)
        if not math.isfinite(ctrl_cost) and not np.all(np.isfinite(action)):
            raise ValueError(f"action contains NaN or inf: {np.asarray(action)!r}")
        data = self.data
        qpos = data.qpos
        x_position_before = qpos[0]
        time_before = data.time
        self.do_simulation(action, self.frame_skip)
        # MuJoCo resets the state when it meets NaN/huge qpos, qvel or qacc, which rewinds data.time; a reset in
        # an episode's first step can leave data.time looking normal, so there the warning counters decide.
        if data.time < time_before + self._half_dt or (time_before < self._dt and self._bad_state_warnings.any()):
            return self._unstable_step()
        x_position_after = qpos[0]
        x_velocity = (x_position_after - x_position_before) / self._dt

        pitch = (float(qpos[2]) + math.pi) % (2 * math.pi) - math.pi
        flipped = abs(pitch) > self._flip_angle
        course = self._course
        newly_cleared = 0
        if not flipped and self._cleared < self._n_obstacles:
            rear = x_position_after - TORSO_HALF_LENGTH
            while self._cleared < self._n_obstacles and rear > course.ends[self._cleared]:
                if course.cleared_keys:
                    course.kind_cleared[course.cleared_keys[self._cleared]] += 1
                self._cleared += 1
                newly_cleared += 1
        standing = self._reward_mode == "box_bonus" and not flipped and self._standing(x_position_after, pitch)
        upward_velocity = 0.0
        if self._reward_mode == "jump" and self._cleared < self._n_obstacles:
            if x_position_after >= course.starts[self._cleared] - self._jump_zone:
                upward_velocity = float(data.qvel[1])
        info: dict[str, Any] = {"x_position": x_position_after, "x_velocity": x_velocity}
        success = self._is_success(flipped)
        finished, self._finished = success and not self._finished, self._finished or success
        reward = self._reward(
            self._forward_reward_weight * x_velocity,
            ctrl_cost,
            standing,
            upward_velocity,
            newly_cleared,
            info,
            flipped,
            finished,
        )
        info["obstacles_cleared"] = self._cleared
        info["flipped"] = flipped
        info["is_success"] = success
        info["simulation_unstable"] = False
        if course.kind_cleared:
            info.update(course.kind_cleared)
        self._add_obstacle_info(info, x_position_after)
        terminated = (self._terminate_when_flipped and flipped) or (self._terminate_on_success and success)
        observation = self._get_obs()
        if self.render_mode == "human":
            self.render()
        # Without max_steps the time limit is the TimeLimit wrapper's job, as in HalfCheetah-v5.
        self._elapsed_steps += 1
        return observation, reward, terminated, self._elapsed_steps >= self._step_limit, info

    def reset_model(self) -> np.ndarray:
        # This episode's course: the heights of a fixed course's drawn boxes, or a new draw of the layout.
        self._drawn_heights.draw(self.np_random, self._course.heights)
        if self._layout is not None:
            assert self._sliding_layout is not None
            self._course = self._sliding_layout.place(self._layout.draw(self.np_random))
        self._cleared = 0
        self._finished = False
        self._located = (-1, 0.0, 0.0, 0.0, 0.0, ())
        self._elapsed_steps = 0
        return super().reset_model()

"""The course engine's obstacle metrics in ``info`` (:mod:`sb3_skilltree.envs.course_info`)."""

import math

import gymnasium as gym
import numpy as np
import pytest

import sb3_skilltree  # noqa: F401

COURSE = "SkillTree/CheetahSteps-v1"


def test_course_info_locates_the_obstacles():
    env = gym.make(COURSE)
    _, info = env.reset(seed=3)
    starts, lengths = np.array(info["obstacle_x"]), np.array(info["obstacle_lengths"])
    heights = info["obstacle_heights"]
    assert info["next_obstacle_distance"] == pytest.approx(starts[0] - info["x_position"] - 0.75)
    assert info["next_obstacle_height"] == heights[0] and info["last_cleared_past"] == -math.inf
    course = env.unwrapped
    qpos = course.data.qpos.copy()
    qpos[0] = starts[1] + lengths[1] + 0.5 + 0.3  # the rear 0.3 m past the second box
    course.set_state(qpos, np.zeros_like(course.data.qvel))
    course._cleared = 1
    _, _, _, _, step = env.step(np.zeros(6, dtype=np.float32))
    assert step["obstacles_cleared"] == 2 and step["last_cleared_height"] == heights[1]
    assert step["last_cleared_past"] == pytest.approx(step["x_position"] - 0.5 - starts[1] - lengths[1])
    assert step["next_obstacle_distance"] == pytest.approx(starts[2] - step["x_position"] - 0.75)
    assert step["next_obstacle_height"] == heights[2]
    assert step["obstacles_ahead"] == tuple(zip(starts[2:].tolist(), heights[2:], strict=True))
    assert info["obstacles_ahead"] == tuple(zip(starts.tolist(), heights, strict=True))

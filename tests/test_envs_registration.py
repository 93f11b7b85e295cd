import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.env_checker import check_env

import sb3_skilltree  # noqa: F401
from sb3_skilltree.envs import COURSE_IDS, CheetahCourseEnv


def test_all_courses_registered():
    assert set(COURSE_IDS) == {
        "SkillTree/CheetahWalk-v0",
        "SkillTree/CheetahBox-v0",
        "SkillTree/CheetahSlope-v0",
        "SkillTree/CheetahSlopeRunUp-v0",
        "SkillTree/CheetahSteps-v0",
        "SkillTree/CheetahSteps-v1",
    }
    for env_id in COURSE_IDS:
        assert gym.spec(env_id).max_episode_steps == (180 if env_id == "SkillTree/CheetahSteps-v1" else 1000)


@pytest.mark.parametrize("env_id", COURSE_IDS)
def test_check_env_without_warnings(env_id):
    env = gym.make(env_id)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env, warn=True)
    env.close()


@pytest.mark.parametrize("env_id", COURSE_IDS)
def test_same_observation_space_everywhere(env_id):
    env = gym.make(env_id)
    assert isinstance(env.unwrapped, CheetahCourseEnv)
    assert env.observation_space == gym.make("SkillTree/CheetahWalk-v0").observation_space
    assert env.observation_space.shape == (17 + 10,)
    assert env.action_space == gym.make("HalfCheetah-v5").action_space


@pytest.mark.parametrize("env_id", COURSE_IDS)
def test_info_metrics_every_step(env_id):
    env = gym.make(env_id)
    _, info = env.reset(seed=1)
    for key in ("x_position", "obstacles_cleared", "flipped", "is_success", "obstacle_heights"):
        assert key in info
    _, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert isinstance(reward, float) and isinstance(terminated, bool) and isinstance(truncated, bool)
    for key in (
        "x_position",
        "x_velocity",
        "reward_forward",
        "reward_ctrl",
        "reward_stand",
        "reward_jump",
        "reward_clear",
        "reward_finish",
        "reward_flip",
        "obstacles_cleared",
        "flipped",
        "is_success",
        "simulation_unstable",
    ):
        assert key in info, key


def test_flip_termination_defaults():
    assert gym.make("SkillTree/CheetahWalk-v0").unwrapped._terminate_when_flipped is False
    for env_id in COURSE_IDS[1:]:
        assert gym.make(env_id).unwrapped._terminate_when_flipped is True


def test_courses_pickle_and_rebuild():
    env = gym.make("SkillTree/CheetahSteps-v0", step_heights=[0.2, 0.3], reward_mode="sparse").unwrapped
    clone = pickle.loads(pickle.dumps(env))
    assert clone.obstacles == env.obstacles
    obs_a, _ = env.reset(seed=3)
    obs_b, _ = clone.reset(seed=3)
    np.testing.assert_array_equal(obs_a, obs_b)

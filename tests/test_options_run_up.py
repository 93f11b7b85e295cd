import gymnasium as gym
import numpy as np
import pytest
import torch as th

from sb3_skilltree import load_skill
from sb3_skilltree.common.paths import pretrained_skill
from sb3_skilltree.options.run_up import NOSE_OFFSET, RunUp, RunUpConfig, before_hand_over, past_hand_back

TALL = {"box_height": None, "box_height_range": (0.5, 0.6), "box_length": 0.5, "box_x": 6.0, "terminate_when_flipped": True}


@pytest.fixture(scope="module")
def walk():
    th.set_num_threads(1)
    return load_skill(pretrained_skill("walk"))


def test_episode_starts_at_the_drawn_distance_before_the_box(walk):
    config = RunUpConfig(distance=(0.5, 1.5), min_height=0.4, hand_back_past=1.0, max_steps=200)
    env = RunUp(gym.make("SkillTree/CheetahBox-v0", **TALL), walk, config)
    obs, info = env.reset(seed=3)
    box = env.unwrapped.obstacles[0]
    assert info["run_up_steps"] > 10 and 0.5 <= info["hand_over_distance"] <= 1.5
    nose = info["x_position"] + NOSE_OFFSET
    assert box.x - info["hand_over_distance"] <= nose < box.x - info["hand_over_distance"] + 0.5  # one step at most
    assert info["x_velocity"] > 1.0  # at running speed, as the walker hands over
    assert obs.shape == env.observation_space.shape


def test_same_seed_same_start_and_other_seeds_differ(walk):
    env = RunUp(gym.make("SkillTree/CheetahBox-v0", **TALL), walk, RunUpConfig(min_height=0.4))
    first, info = env.reset(seed=7)
    again, info_again = env.reset(seed=7)
    np.testing.assert_array_equal(first, again)
    assert info["hand_over_distance"] == info_again["hand_over_distance"]
    _, other = env.reset(seed=8)
    assert other["hand_over_distance"] != info["hand_over_distance"]


def test_truncates_after_max_steps_and_on_hand_back(walk):
    env = RunUp(gym.make("SkillTree/CheetahBox-v0", **TALL), walk, RunUpConfig(min_height=0.4, max_steps=5))
    env.reset(seed=0)
    for _ in range(4):
        *_, terminated, truncated, _ = env.step(np.zeros(6, dtype=np.float32))
        assert not truncated
    *_, truncated, info = env.step(np.zeros(6, dtype=np.float32))
    assert truncated and not info["handed_back"]
    # On flat-topped low boxes the walker itself runs past: the hand-back truncates once the rear is 1 m past the box.
    low = {**TALL, "box_height_range": (0.1, 0.1)}
    env = RunUp(gym.make("SkillTree/CheetahBox-v0", **low), walk, RunUpConfig(hand_back_past=1.0, max_steps=500))
    obs, _ = env.reset(seed=1)
    for _ in range(500):
        obs, _, terminated, truncated, info = env.step(walk.predict(obs, deterministic=True)[0])
        if terminated or truncated:
            break
    assert truncated and info["handed_back"] and info["x_position"] - 0.5 > env.unwrapped.obstacles[0].end + 1.0


def test_bad_configs_and_envs(walk):
    for kwargs, error, match in [
        ({"distance": (2.0, 1.0)}, ValueError, "low <= high"),
        ({"distance": 1.0}, TypeError, "distance must be a pair"),
        ({"distance": (-1.0, 1.0)}, ValueError, r"distance\[0\] must be in"),
        ({"min_height": -0.1}, ValueError, "min_height must be in"),
        ({"hand_back_past": 0.0}, ValueError, "hand_back_past must be in"),
        ({"max_steps": 0}, ValueError, "max_steps must be an integer >= 1"),
        ({"max_steps": 2.5}, TypeError, "max_steps must be an integer"),
    ]:
        with pytest.raises(error, match=match):
            RunUpConfig(**kwargs)
    with pytest.raises(ValueError, match="unknown key 'speed'"):
        RunUpConfig.from_mapping({"speed": 1})
    with pytest.raises(TypeError, match="needs a course env"):
        RunUp(gym.make("Pendulum-v1"), walk)
    with pytest.raises(TypeError, match="skill must be a Skill"):
        RunUp(gym.make("SkillTree/CheetahBox-v0"), "walk")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="acts on observations of shape"):
        RunUp(gym.make("SkillTree/CheetahBox-v0", terrain_scan=3), walk)
    env = RunUp(gym.make("SkillTree/CheetahBox-v0"), walk, RunUpConfig(min_height=0.9))
    with pytest.raises(ValueError, match=r"no obstacle at least 0\.9 m tall"):
        env.reset(seed=0)


def test_hand_over_window_edges():
    # The nose is NOSE_OFFSET ahead of the torso centre; the rear TORSO_HALF_LENGTH behind it.
    assert before_hand_over(3.0 - NOSE_OFFSET - 1.01, obstacle_x=3.0, distance=1.0)
    assert not before_hand_over(3.0 - NOSE_OFFSET - 1.0, obstacle_x=3.0, distance=1.0)
    assert not past_hand_back(4.0 + 0.5 + 1.5, obstacle_end=4.0, hand_back_past=1.5)
    assert past_hand_back(4.0 + 0.5 + 1.51, obstacle_end=4.0, hand_back_past=1.5)

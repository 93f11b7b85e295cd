import math

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import sb3_skilltree  # noqa: F401
from sb3_skilltree.envs import BoxObstacle, CheetahCourseEnv, SlopeObstacle, TerrainProfile
from sb3_skilltree.envs.obstacles import START_CLEARANCE, validate_course

NAN = float("nan")


@pytest.mark.parametrize(
    ("env_id", "kwargs", "match"),
    [
        ("SkillTree/CheetahBox-v0", {"box_height": -0.1}, r"box_height must be in \(0.0, 1.0\]"),
        ("SkillTree/CheetahBox-v0", {"box_height": NAN}, "box_height"),
        ("SkillTree/CheetahBox-v0", {"box_height": 0.0}, "box_height"),
        ("SkillTree/CheetahBox-v0", {"box_height": 3.0}, "box_height"),
        ("SkillTree/CheetahBox-v0", {"box_x": 0.5}, r"box_x must be in \[1.0, inf\)"),
        ("SkillTree/CheetahBox-v0", {"box_x": -2.0}, "box_x"),
        ("SkillTree/CheetahBox-v0", {"box_length": 0.0}, "box_length"),
        ("SkillTree/CheetahBox-v0", {"box_height": None, "box_height_range": (0.2, 1.5)}, "height_range high"),
        ("SkillTree/CheetahSlope-v0", {"slope_angle": 0.0}, r"slope_angle must be in \(0.0, 45.0\)"),
        ("SkillTree/CheetahSlope-v0", {"slope_angle": 45.0}, "slope_angle"),
        ("SkillTree/CheetahSlope-v0", {"slope_angle": -10.0}, "slope_angle"),
        ("SkillTree/CheetahSlope-v0", {"slope_angle": NAN}, "slope_angle"),
        ("SkillTree/CheetahSlope-v0", {"slope_angle": 40.0, "slope_length": 4.0}, "slope height"),
        ("SkillTree/CheetahSlopeRunUp-v0", {"run_up": -1.0}, "run_up"),
        ("SkillTree/CheetahSteps-v0", {"step_heights": [0.2, -0.1]}, r"step_heights\[1\]"),
        ("SkillTree/CheetahSteps-v0", {"step_heights": [NAN]}, r"step_heights\[0\]"),
        ("SkillTree/CheetahSteps-v0", {"step_heights": []}, "step_heights"),
        ("SkillTree/CheetahSteps-v0", {"step_heights": [0.2], "num_steps": 2}, "num_steps"),
        ("SkillTree/CheetahSteps-v0", {"num_steps": 0}, "num_steps must be an integer >= 1, got 0"),
        ("SkillTree/CheetahSteps-v0", {"step_heights": [0.2], "num_steps": 0}, "num_steps"),
        ("SkillTree/CheetahSteps-v0", {"step_spacing": 0.0}, "step_spacing"),
        ("SkillTree/CheetahSteps-v0", {"step_height_range": (0.3, 0.1)}, "height_range high"),
        ("SkillTree/CheetahSteps-v0", {"step_height_range": (-0.3, 0.1)}, "height_range low"),
        ("SkillTree/CheetahWalk-v0", {"reward_mode": "fast"}, "unknown reward_mode 'fast'; allowed: 'dense'"),
        ("SkillTree/CheetahWalk-v0", {"terrain_scan": -1}, "terrain_scan must be an integer >= 0"),
        ("SkillTree/CheetahWalk-v0", {"terrain_scan_range": 0.0}, "terrain_scan_range"),
        ("SkillTree/CheetahWalk-v0", {"flip_angle": 200.0}, "flip_angle"),
        ("SkillTree/CheetahWalk-v0", {"ctrl_cost_weight": -1.0}, "ctrl_cost_weight"),
        ("SkillTree/CheetahWalk-v0", {"reset_noise_scale": NAN}, "reset_noise_scale"),
        ("SkillTree/CheetahWalk-v0", {"frame_skip": 0}, "frame_skip"),
        ("SkillTree/CheetahWalk-v0", {"on_unstable": "ignore"}, "on_unstable"),
        ("SkillTree/CheetahWalk-v0", {"stand_bonus": -5.0}, "stand_bonus"),
        ("SkillTree/CheetahWalk-v0", {"flip_penalty": -1.0}, "flip_penalty"),
        ("SkillTree/CheetahSteps-v1", {"finish_bonus": -1.0}, "finish_bonus must be in"),
    ],
)
def test_bad_course_kwargs_raise_at_make(env_id, kwargs, match):
    with pytest.raises(ValueError, match=match):
        gym.make(env_id, **kwargs)


@pytest.mark.parametrize(
    ("env_id", "kwargs", "match"),
    [
        ("SkillTree/CheetahBox-v0", {"box_height": "high"}, "box_height must be a number"),
        ("SkillTree/CheetahWalk-v0", {"terrain_scan": 2.5}, "terrain_scan must be an integer >= 0, got float"),
        ("SkillTree/CheetahWalk-v0", {"terrain_scan": True}, "terrain_scan must be an integer"),
        ("SkillTree/CheetahWalk-v0", {"frame_skip": 5.0}, "frame_skip must be an integer >= 1"),
        ("SkillTree/CheetahWalk-v0", {"flip_angle": "90"}, "flip_angle must be a number"),
        ("SkillTree/CheetahBox-v0", {"finish_bonus": "100"}, "finish_bonus must be a number"),
        ("SkillTree/CheetahSteps-v0", {"num_steps": 2.0}, "num_steps must be an integer >= 1"),
        ("SkillTree/CheetahSteps-v0", {"num_steps": 1.0, "step_heights": [0.2]}, "num_steps must be an integer"),
        ("SkillTree/CheetahSteps-v0", {"step_heights": "0.2"}, "step_heights must be a list"),
        ("SkillTree/CheetahSteps-v0", {"step_heights": [0.2, "0.3"]}, r"step_heights\[1\] must be a number"),
    ],
)
def test_values_of_the_wrong_type_raise_type_error_at_make(env_id, kwargs, match):
    with pytest.raises(TypeError, match=match):
        gym.make(env_id, **kwargs)


def test_non_numeric_obstacles_raise_type_error():
    with pytest.raises(TypeError, match=r"obstacles\[0\] must be a BoxObstacle or SlopeObstacle"):
        CheetahCourseEnv(obstacles=[{"x": 3.0}])


def test_overlapping_obstacles_raise():
    with pytest.raises(ValueError, match="obstacles overlap"):
        CheetahCourseEnv(obstacles=[BoxObstacle(3.0, 0.2, 2.0), BoxObstacle(4.0, 0.2, 1.0)])
    with pytest.raises(ValueError, match="obstacles overlap"):
        CheetahCourseEnv(obstacles=[SlopeObstacle(2.0, 10.0, 2.0, 10.0), BoxObstacle(8.0, 0.2)])
    with pytest.raises(ValueError, match="step_spacing"):
        gym.make("SkillTree/CheetahSteps-v0", step_spacing=-0.5)
    # touching is fine
    validate_course([BoxObstacle(3.0, 0.2, 1.0), BoxObstacle(4.0, 0.3, 1.0)])


def test_box_behind_start_raises_in_spec():
    with pytest.raises(ValueError, match=r"box x must be in \[1.0, inf\)"):
        BoxObstacle(x=0.2)
    with pytest.raises(ValueError, match="slope x"):
        SlopeObstacle(x=-1.0)


def test_terrain_profile_is_the_course():
    course = validate_course([SlopeObstacle(6.0, 45.0 - 1e-9, 0.5, 2.0), BoxObstacle(2.0, 0.3, 1.0)])
    profile = TerrainProfile(course)
    np.testing.assert_allclose(profile(np.array([0.0, 2.5, 3.5, 6.25, 7.0, 9.0])), [0, 0.3, 0, 0.25, 0.5, 0], atol=1e-8)


@st.composite
def courses(draw):
    obstacles = []
    x = START_CLEARANCE + draw(st.floats(0.0, 3.0))
    for _ in range(draw(st.integers(0, 4))):
        if draw(st.booleans()):
            height = draw(st.one_of(st.none(), st.floats(0.01, 1.0)))
            low = draw(st.floats(0.01, 0.5))
            box = BoxObstacle(x, height, draw(st.floats(0.05, 3.0)), (low, draw(st.floats(low, 1.0))))
            obstacles.append(box)
            x = box.end
        else:
            angle = draw(st.floats(0.5, 44.5))
            max_length = 1.0 / math.tan(math.radians(angle))
            slope = SlopeObstacle(
                x, angle, draw(st.floats(0.05, max(0.05, min(6.0, max_length * 0.999)))), draw(st.floats(0.1, 5.0))
            )
            obstacles.append(slope)
            x = slope.extent_end
        x += draw(st.floats(0.0, 3.0))
    return obstacles


@settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    obstacles=courses(),
    terrain_scan=st.integers(0, 12),
    reward_mode=st.sampled_from(["dense", "box_bonus", "jump", "no_torque", "sparse"]),
    seed=st.integers(0, 2**16),
)
def test_random_valid_courses_run(obstacles, terrain_scan, reward_mode, seed):
    env = CheetahCourseEnv(obstacles=obstacles, terrain_scan=terrain_scan, reward_mode=reward_mode)
    env.action_space.seed(seed)
    obs, _ = env.reset(seed=seed)
    assert env.observation_space.contains(obs)
    for _ in range(200):
        obs, reward, terminated, _, info = env.step(env.action_space.sample())
        assert np.all(np.isfinite(obs)) and math.isfinite(reward)
        assert 0 <= info["obstacles_cleared"] <= len(obstacles)
        if terminated:
            obs, _ = env.reset()
    env.close()

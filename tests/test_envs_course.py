import math
import warnings

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import sb3_skilltree  # noqa: F401
from sb3_skilltree.envs import BoxObstacle, CheetahCourseEnv, SlopeObstacle
from sb3_skilltree.envs.course import TORSO_HALF_LENGTH
from tests.course_helpers import ZERO, place


def test_launched_cheetah_does_not_pass_through_a_box():
    env = gym.make("SkillTree/CheetahBox-v0", box_height=1.0, box_x=2.0, box_length=1.0).unwrapped
    env.reset(seed=0)
    place(env, 0.0, vx=12.0)
    xs = [env.step(ZERO)[4]["x_position"] for _ in range(60)]
    # The nose (~0.75 m ahead of the torso centre) stops at the box face at x=2.
    assert max(xs) < 2.0 - 0.5
    assert xs[-1] < 2.0
    # The same launch on flat ground carries it well past where the box was.
    flat = gym.make("SkillTree/CheetahWalk-v0").unwrapped
    flat.reset(seed=0)
    place(flat, 0.0, vx=12.0)
    assert max(flat.step(ZERO)[4]["x_position"] for _ in range(60)) > 3.0


def test_cheetah_rests_on_top_of_a_box():
    env = gym.make("SkillTree/CheetahBox-v0", box_height=0.4, box_x=2.0, box_length=3.0).unwrapped
    env.reset(seed=0)
    place(env, 3.5, z=0.45)  # dropped from just above the box
    for _ in range(40):
        info = env.step(ZERO)[4]
    torso_z = env.data.xpos[1][2]
    assert torso_z > 0.4 + 0.3  # standing on the box top, not sunk through it
    assert info["obstacles_cleared"] == 0


def test_cleared_success_and_flip_from_set_states():
    env = gym.make("SkillTree/CheetahSteps-v0", step_heights=[0.2, 0.3], step_start=2.0, step_spacing=2.0).unwrapped
    env.reset(seed=0)
    ends = [o.end for o in env.obstacles]
    place(env, ends[0] + TORSO_HALF_LENGTH + 0.3)
    _, _, terminated, _, info = env.step(ZERO)
    assert (info["obstacles_cleared"], info["is_success"], info["flipped"], terminated) == (1, False, False, False)
    place(env, ends[1] + TORSO_HALF_LENGTH + 0.3)
    _, _, terminated, _, info = env.step(ZERO)
    assert (info["obstacles_cleared"], info["is_success"]) == (2, True)
    assert not terminated  # terminate_on_success is off by default
    place(env, ends[1] + 2.0, z=0.1, pitch=math.pi)
    _, _, terminated, _, info = env.step(ZERO)
    assert info["flipped"] and terminated and not info["is_success"]


def test_obstacles_are_not_cleared_while_flipped():
    env = gym.make("SkillTree/CheetahBox-v0", terminate_when_flipped=False).unwrapped
    env.reset(seed=0)
    place(env, env.obstacles[0].end + 2.0, pitch=math.pi)
    info = env.step(ZERO)[4]
    assert info["flipped"] and info["obstacles_cleared"] == 0 and not info["is_success"]
    place(env, env.obstacles[0].end + 2.0)
    info = env.step(ZERO)[4]
    assert not info["flipped"] and info["obstacles_cleared"] == 1 and info["is_success"]


def test_flip_angle_is_wrapped_and_configurable():
    env = gym.make("SkillTree/CheetahWalk-v0", flip_angle=60.0).unwrapped
    env.reset(seed=0)
    place(env, 0.0, z=0.3, pitch=math.radians(70))
    assert env.step(ZERO)[4]["flipped"]
    place(env, 0.0, z=0.3, pitch=2 * math.pi)  # a full turn is upright again
    assert not env.step(ZERO)[4]["flipped"]


def test_walk_success_at_finish_line():
    env = gym.make("SkillTree/CheetahWalk-v0", finish_x=5.0, terminate_on_success=True).unwrapped
    env.reset(seed=0)
    assert not env.step(ZERO)[4]["is_success"]
    place(env, 5.5)
    _, _, terminated, _, info = env.step(ZERO)
    assert info["is_success"] and terminated


def test_terrain_scan_matches_course_geometry():
    env = gym.make("SkillTree/CheetahSlope-v0", slope_angle=20.0, slope_length=2.0, terrain_scan=8, terrain_scan_range=4.0)
    course = env.unwrapped
    env.reset(seed=0)
    place(course, 0.0)
    obs = course._get_obs()
    xs = course.data.qpos[0] + 4.0 * np.arange(1, 9) / 8
    slope = course.obstacles[0]
    expected = np.clip((xs - slope.x) * math.tan(math.radians(20.0)), 0.0, slope.height)
    np.testing.assert_allclose(obs[17:], expected, atol=1e-9)
    # The MuJoCo geometry agrees with the analytic profile: cast rays straight down (cheetah moved away).
    place(course, -50.0)
    for x, h in zip(xs, expected, strict=True):
        geomid = np.zeros(1, dtype=np.int32)
        dist = mujoco.mj_ray(
            course.model, course.data, np.array([x, 0.0, 5.0]), np.array([0.0, 0.0, -1.0]), None, 1, 1, geomid
        )
        assert abs((5.0 - dist) - h) < 1e-6


def test_drawn_step_heights_move_the_geoms():
    env = gym.make("SkillTree/CheetahSteps-v0", num_steps=4).unwrapped
    seen = set()
    for seed in range(3):
        _, info = env.reset(seed=seed)
        place(env, -50.0)
        heights = info["obstacle_heights"]
        assert len(heights) == 4 and all(0.1 <= h <= 0.35 for h in heights)
        seen.add(heights)
        for obstacle, height in zip(env.obstacles, heights, strict=True):
            x = obstacle.x + obstacle.length / 2
            dist = mujoco.mj_ray(
                env.model, env.data, np.array([x, 0.0, 5.0]), np.array([0.0, 0.0, -1.0]), None, 1, 1, np.zeros(1, np.int32)
            )
            assert abs((5.0 - dist) - height) < 1e-6
            assert abs(env.terrain_height(x) - height) < 1e-12
    assert len(seen) == 3


def test_box_course_can_draw_its_height():
    env = gym.make("SkillTree/CheetahBox-v0", box_height=None, box_height_range=(0.15, 0.3))
    heights = {env.reset(seed=seed)[1]["obstacle_heights"][0] for seed in range(5)}
    assert len(heights) == 5 and all(0.15 <= h <= 0.3 for h in heights)


def test_seeded_runs_are_identical():
    def rollout(seed):
        env = gym.make("SkillTree/CheetahSteps-v0")
        env.action_space.seed(seed)
        obs, info = env.reset(seed=seed)
        trace = [obs, info["obstacle_heights"]]
        for _ in range(100):
            obs, reward, *_ = env.step(env.action_space.sample())
            trace += [obs, reward]
        return trace

    a, b, c = rollout(7), rollout(7), rollout(8)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    assert a[1] != c[1]


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_action_raises(bad):
    env = gym.make("SkillTree/CheetahBox-v0").unwrapped
    env.reset(seed=0)
    qpos = env.data.qpos.copy()
    action = ZERO.copy()
    action[2] = bad
    with pytest.raises(ValueError, match="NaN or inf"):
        env.step(action)
    np.testing.assert_array_equal(env.data.qpos, qpos)  # the simulation was not touched


def test_unstable_simulation_terminates_with_a_flag():
    env = gym.make("SkillTree/CheetahWalk-v0").unwrapped
    env.reset(seed=0)
    qvel = env.data.qvel.copy()
    qvel[:] = 1e12
    env.set_state(env.data.qpos.copy(), qvel)
    with pytest.warns(RuntimeWarning, match="unstable"):
        obs, reward, terminated, _, info = env.step(ZERO)
    assert terminated and info["simulation_unstable"] and reward == 0.0
    assert np.all(np.isfinite(obs))
    env.reset(seed=1)
    assert not env.step(ZERO)[4]["simulation_unstable"]


def test_unstable_simulation_can_raise():
    env = gym.make("SkillTree/CheetahWalk-v0", on_unstable="raise").unwrapped
    env.reset(seed=0)
    qvel = env.data.qvel.copy()
    qvel[:] = 1e12
    env.set_state(env.data.qpos.copy(), qvel)
    with pytest.raises(RuntimeError, match="unstable"):
        env.step(ZERO)


def test_reward_modes():
    action = np.full(6, 0.5, dtype=np.float32)
    # no_torque: forward term only
    env = gym.make("SkillTree/CheetahBox-v0", reward_mode="no_torque").unwrapped
    env.reset(seed=0)
    _, reward, _, _, info = env.step(action)
    assert reward == info["reward_forward"] and info["reward_ctrl"] < 0
    # sparse: clear_reward exactly on the clearing step, zero otherwise
    env = gym.make("SkillTree/CheetahBox-v0", reward_mode="sparse", clear_reward=7.0).unwrapped
    env.reset(seed=0)
    assert env.step(action)[1] == 0.0
    place(env, env.obstacles[0].end + 1.0)
    _, reward, _, _, info = env.step(ZERO)
    assert reward == 7.0 and info["reward_clear"] == 7.0
    assert env.step(ZERO)[1] == 0.0
    # task: forward progress, clear_reward per obstacle, finish_bonus once on finishing (no control cost)
    env = gym.make("SkillTree/CheetahBox-v0", reward_mode="task", clear_reward=7.0, finish_bonus=3.0).unwrapped
    env.reset(seed=0)
    _, reward, _, _, info = env.step(action)
    assert reward == info["reward_forward"] and info["reward_finish"] == 0.0
    place(env, env.obstacles[0].end + 1.0)
    _, reward, _, _, info = env.step(ZERO)  # no finish line: clearing the box is the finish
    assert info["is_success"] and (info["reward_clear"], info["reward_finish"]) == (7.0, 3.0)
    assert reward == pytest.approx(info["reward_forward"] + 10.0)
    _, reward, _, _, info = env.step(ZERO)
    assert info["is_success"] and info["reward_finish"] == 0.0 and reward == info["reward_forward"]  # once only
    env.reset(seed=1)
    place(env, env.obstacles[0].end + 1.0)
    assert env.step(ZERO)[4]["reward_finish"] == 3.0  # again in the next episode
    # box_bonus: standing on the box pays stand_bonus on top of the dense reward
    env = gym.make(
        "SkillTree/CheetahBox-v0", reward_mode="box_bonus", stand_bonus=9.0, box_height=0.3, box_length=3.0
    ).unwrapped
    env.reset(seed=0)
    place(env, env.obstacles[0].x + 1.5, z=0.35)
    _, reward, _, _, info = env.step(ZERO)
    assert info["reward_stand"] == 9.0
    assert reward == pytest.approx(info["reward_forward"] + info["reward_ctrl"] + 9.0)
    place(env, 0.0)
    assert env.step(ZERO)[4]["reward_stand"] == 0.0
    # jump: upward motion near the obstacle is rewarded, far from it it is not
    env = gym.make("SkillTree/CheetahBox-v0", reward_mode="jump", jump_reward_weight=3.0, jump_zone=1.0, box_x=5.0).unwrapped
    env.reset(seed=0)
    qpos, qvel = env.init_qpos.copy(), env.init_qvel.copy()
    qvel[1] = 2.0
    env.set_state(qpos, qvel)
    assert env.step(ZERO)[4]["reward_jump"] == 0.0
    qpos[0] = 4.5
    env.set_state(qpos, qvel)
    _, reward, _, _, info = env.step(ZERO)
    assert info["reward_jump"] > 0.0
    assert reward == pytest.approx(info["reward_forward"] + info["reward_ctrl"] + info["reward_jump"])


def test_flip_penalty_in_every_mode():
    for mode in ("dense", "sparse", "jump"):
        env = gym.make("SkillTree/CheetahBox-v0", reward_mode=mode, flip_penalty=20.0, terminate_when_flipped=False).unwrapped
        env.reset(seed=0)
        upright = env.step(ZERO)[4]
        assert upright["reward_flip"] == 0.0
        place(env, 0.0, z=0.2, pitch=math.pi)
        _, reward, _, _, info = env.step(ZERO)
        assert info["flipped"] and info["reward_flip"] == -20.0
        without = reward + 20.0
        assert without == pytest.approx(
            {
                "dense": info["reward_forward"] + info["reward_ctrl"],
                "sparse": 0.0,
                "jump": info["reward_forward"] + info["reward_ctrl"] + info["reward_jump"],
            }[mode]
        )


def test_dense_mode_on_a_course_is_half_cheetah_reward():
    env = gym.make("SkillTree/CheetahSteps-v0").unwrapped
    env.reset(seed=0)
    _, reward, _, _, info = env.step(np.full(6, 0.3, dtype=np.float32))
    assert reward == info["reward_forward"] + info["reward_ctrl"]


def test_custom_course_engine_direct():
    env = CheetahCourseEnv(obstacles=[SlopeObstacle(x=8.0, angle=5.0), BoxObstacle(x=3.0, height=0.2)], terrain_scan=3)
    assert [type(o).__name__ for o in env.obstacles] == ["BoxObstacle", "SlopeObstacle"]
    obs, _ = env.reset(seed=0)
    assert obs.shape == (20,)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for _ in range(20):
            obs, *_ = env.step(env.action_space.sample())
    assert np.all(np.isfinite(obs))

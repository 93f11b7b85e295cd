"""SkillTree/CheetahSteps-v1 and the engine's per-episode ShuffledBoxes layout."""

import math
import pickle

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import sb3_skilltree  # noqa: F401
from sb3_skilltree.envs import BoxKind, CheetahCourseEnv, ShuffledBoxes
from sb3_skilltree.envs.course import TORSO_HALF_LENGTH
from sb3_skilltree.envs.obstacles import BoxObstacle
from tests.course_helpers import ZERO, place

ENV_ID = "SkillTree/CheetahSteps-v1"
LAYOUT_KEYS = ("obstacle_x", "obstacle_lengths", "obstacle_heights", "obstacle_kinds", "finish_x")
NAN = float("nan")


def ray_height(env: CheetahCourseEnv, x: float) -> float:
    """Height of the first surface straight below (x, 0, 5) in the MuJoCo model (the floor is at 0)."""
    dist = mujoco.mj_ray(
        env.model, env.data, np.array([x, 0.0, 5.0]), np.array([0.0, 0.0, -1.0]), None, 1, 1, np.zeros(1, np.int32)
    )
    return 5.0 - dist


def test_registration_and_defaults():
    spec = gym.spec(ENV_ID)
    assert spec.max_episode_steps == 180
    env = gym.make(ENV_ID).unwrapped
    assert isinstance(env, CheetahCourseEnv)
    assert env._step_limit == 180 and env._terminate_on_success and env._terminate_when_flipped
    layout = env.layout
    assert isinstance(layout, ShuffledBoxes)
    assert layout.kinds == (BoxKind("low", 2, (0.05, 0.15), 1.0), BoxKind("tall", 2, (0.50, 0.65), 0.8))
    assert (layout.gap_range, layout.first_box, layout.finish_distance) == ((3.0, 5.0), (6.0, 10.0), 3.0)


def test_reset_info_and_property_describe_the_layout():
    env = gym.make(ENV_ID)
    _, info = env.reset(seed=3)
    course = env.unwrapped
    assert {key: info[key] for key in LAYOUT_KEYS} == course.episode_layout
    assert info["finish_x"] == course.finish_x
    assert info["obstacle_heights"] == course.obstacle_heights
    assert (info["low_cleared"], info["tall_cleared"], info["obstacles_cleared"]) == (0, 0, 0)
    assert sorted(info["obstacle_kinds"]) == ["low", "low", "tall", "tall"]
    # The obstacle specs follow the episode (course order, height drawn per episode).
    assert [o.x for o in course.obstacles] == list(info["obstacle_x"])
    assert all(isinstance(o, BoxObstacle) and o.height is None for o in course.obstacles)
    step_info = env.step(ZERO)[4]
    for key in ("x_position", "obstacles_cleared", "flipped", "is_success", "low_cleared", "tall_cleared"):
        assert key in step_info


def test_v0_reset_info_has_the_layout_keys_too():
    _, info = gym.make("SkillTree/CheetahSlope-v0").reset(seed=0)
    assert (info["obstacle_x"], info["obstacle_lengths"], info["obstacle_kinds"], info["finish_x"]) == (
        (1.0,),
        (4.0,),
        ("slope",),
        None,
    )
    assert "low_cleared" not in gym.make("SkillTree/CheetahSteps-v0").reset(seed=0)[1]


def rollout(seed: int, steps: int = 60) -> list:
    env = gym.make(ENV_ID, terminate_when_flipped=False)
    rng = np.random.default_rng(seed)
    obs, info = env.reset(seed=seed)
    trace = [obs, *(info[key] for key in LAYOUT_KEYS)]
    for _ in range(steps):
        obs, reward, *_ = env.step(rng.uniform(-1, 1, 6).astype(np.float32))
        trace += [obs, reward]
    return trace


def test_same_seed_same_layout_and_trajectory():
    a, b = rollout(11), rollout(11)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


def test_different_seeds_different_layouts():
    env = gym.make(ENV_ID)
    layouts = [env.reset(seed=seed)[1] for seed in range(30)]
    assert len({info["obstacle_kinds"] for info in layouts}) >= 4  # of the 6 orders
    assert len({info["obstacle_x"] for info in layouts}) == 30
    assert len({info["obstacle_heights"] for info in layouts}) == 30
    # unseeded resets go on drawing new layouts
    assert env.reset()[1]["obstacle_x"] != env.reset()[1]["obstacle_x"]


def test_drawn_layouts_respect_their_ranges():
    env = gym.make(ENV_ID, first_box=(2.0, 4.0)).unwrapped
    orders = set()
    for seed in range(200):
        _, info = env.reset(seed=seed)
        xs, lengths, heights, kinds = (np.array(info[key]) for key in LAYOUT_KEYS[:4])
        orders.add(tuple(kinds))
        assert sorted(kinds) == ["low", "low", "tall", "tall"]
        low, tall = kinds == "low", kinds == "tall"
        assert np.all((0.05 <= heights[low]) & (heights[low] <= 0.15))
        assert np.all((0.50 <= heights[tall]) & (heights[tall] <= 0.65))
        np.testing.assert_array_equal(lengths[low], 1.0)
        np.testing.assert_array_equal(lengths[tall], 0.8)
        gaps = xs[1:] - (xs[:-1] + lengths[:-1])
        assert np.all((3.0 - 1e-12 <= gaps) & (gaps <= 5.0 + 1e-12))
        assert 2.0 <= xs[0] <= 4.0
        assert info["finish_x"] == pytest.approx(xs[-1] + lengths[-1] + 3.0, abs=1e-12)
        assert list(env._course.ends) == pytest.approx(list(xs + lengths), abs=1e-12)
    assert len(orders) == 6


def test_geoms_are_where_the_terrain_profile_says():
    env = gym.make(ENV_ID).unwrapped
    for seed in range(4):
        _, info = env.reset(seed=seed)
        place(env, -50.0)  # the cheetah out of the rays' way
        for x, length, height in zip(info["obstacle_x"], info["obstacle_lengths"], info["obstacle_heights"], strict=True):
            for probe in (x + 0.01, x + length / 2, x + length - 0.01):
                assert abs(ray_height(env, probe) - height) < 1e-6
                assert abs(env.terrain_height(probe) - height) < 1e-12
            for probe in (x - 0.01, x + length + 0.01):  # flat ground on both sides
                assert abs(ray_height(env, probe)) < 1e-6 and env.terrain_height(probe) == 0.0
        # and each box geom's extent (position + size) is a box of the layout
        extents = set()
        for j in range(4):
            geom = mujoco.mj_name2id(env.model, mujoco.mjtObj.mjOBJ_GEOM, f"obstacle_{j}")
            center, size = env.data.geom_xpos[geom], env.model.geom_size[geom]
            extents.add((round(center[0] - size[0], 9), round(2 * size[0], 9), round(center[2] + size[2], 9)))
        expected = zip(info["obstacle_x"], info["obstacle_lengths"], info["obstacle_heights"], strict=True)
        assert extents == {(round(x, 9), round(length, 9), round(height, 9)) for x, length, height in expected}


def test_slid_boxes_collide():
    """The boxes are slid at reset: a launched cheetah stops at every box, far from where it was compiled.

    (MuJoCo bounds a body's geoms in boxes computed at compile time; without the engine's refit of them the
    cheetah runs through slid boxes of a course body holding several.)
    """
    layout = ShuffledBoxes((BoxKind("wall", 3, (1.0, 1.0), 1.0),), gap_range=(8.0, 20.0), first_box=(2.0, 20.0))
    env = CheetahCourseEnv(layout=layout)
    for seed in range(3):
        _, info = env.reset(seed=seed)
        for x in info["obstacle_x"]:
            place(env, x - 2.0, vx=12.0)
            reached = max(env.step(ZERO)[4]["x_position"] for _ in range(60))
            assert x - 2.0 < reached < x - 0.5  # the nose (~0.75 m ahead of the torso centre) stopped at the face


def test_refit_bounding_boxes_match_a_fresh_compile():
    env = gym.make(ENV_ID).unwrapped
    _, info = env.reset(seed=9)
    fixed = CheetahCourseEnv(
        obstacles=[
            BoxObstacle(x, None, length, (height, height))
            for x, length, height in zip(info["obstacle_x"], info["obstacle_lengths"], info["obstacle_heights"], strict=True)
        ]
    )
    roots = []
    for course in (env, fixed):
        body = mujoco.mj_name2id(course.model, mujoco.mjtObj.mjOBJ_BODY, "course")
        roots.append(course.model.bvh_aabb[course.model.body_bvhadr[body]].copy())
    # the fixed course's geoms are sized exactly to their heights, the layout's for the tallest: compare the x extents
    np.testing.assert_allclose(roots[0][[0, 3]], roots[1][[0, 3]], atol=1e-9)


def test_clearing_counts_and_success_on_a_scripted_layout():
    env = gym.make(ENV_ID, terminate_on_success=True).unwrapped
    _, info = env.reset(seed=5)
    ends = [x + length for x, length in zip(info["obstacle_x"], info["obstacle_lengths"], strict=True)]
    low = tall = 0
    for i, (end, kind) in enumerate(zip(ends, info["obstacle_kinds"], strict=True)):
        place(env, end + TORSO_HALF_LENGTH + 0.3)
        _, _, terminated, truncated, step = env.step(ZERO)
        low, tall = low + (kind == "low"), tall + (kind == "tall")
        assert (step["obstacles_cleared"], step["low_cleared"], step["tall_cleared"]) == (i + 1, low, tall)
        assert not step["is_success"] and not terminated and not truncated
    assert info["finish_x"] > ends[-1] + TORSO_HALF_LENGTH + 0.5  # every box cleared, finish line not reached
    place(env, info["finish_x"] + 0.1)
    _, _, terminated, _, step = env.step(ZERO)
    assert step["is_success"] and terminated
    # a new episode starts from zero
    _, info = env.reset(seed=6)
    assert (info["obstacles_cleared"], info["low_cleared"], info["tall_cleared"]) == (0, 0, 0)
    assert env.step(ZERO)[4]["low_cleared"] == 0


def test_finish_line_needs_every_box_and_upright():
    env = gym.make(ENV_ID, terminate_when_flipped=False).unwrapped
    _, info = env.reset(seed=2)
    place(env, info["finish_x"] + 0.5, z=0.1, pitch=math.pi)  # flipped past the finish: nothing cleared
    step = env.step(ZERO)[4]
    assert step["flipped"] and step["obstacles_cleared"] == 0 and not step["is_success"]
    place(env, info["finish_x"] + 0.5)
    step = env.step(ZERO)[4]
    assert step["obstacles_cleared"] == 4 and step["is_success"]


def test_success_does_not_terminate_when_asked_not_to():
    env = gym.make(ENV_ID, terminate_on_success=False).unwrapped
    _, info = env.reset(seed=0)
    place(env, info["finish_x"] + 1.0)
    _, _, terminated, _, step = env.step(ZERO)
    assert step["is_success"] and not terminated


def test_truncation_at_the_step_limit():
    env = gym.make(ENV_ID)
    env.reset(seed=0)
    flags = [env.step(ZERO)[2:4] for _ in range(180)]  # standing still: never terminated
    assert flags[-1] == (False, True) and not any(truncated for _, truncated in flags[:-1])
    # max_steps is the env's own limit, inside the registration's TimeLimit
    env = gym.make(ENV_ID, max_steps=7)
    for seed in (0, 1):  # and it restarts at every reset
        env.reset(seed=seed)
        flags = [env.step(ZERO)[3] for _ in range(7)]
        assert flags == [False] * 6 + [True]
    direct = CheetahCourseEnv(layout=ShuffledBoxes((BoxKind("low", 1, (0.1, 0.2)),)), max_steps=3)
    direct.reset(seed=0)
    assert [direct.step(ZERO)[3] for _ in range(3)] == [False, False, True]


def test_pickle_and_rebuild():
    env = gym.make(ENV_ID, num_tall=3, gap_range=(2.0, 2.5)).unwrapped
    clone = pickle.loads(pickle.dumps(env))
    assert clone.layout == env.layout and clone._step_limit == 180
    obs_a, info_a = env.reset(seed=3)
    obs_b, info_b = clone.reset(seed=3)
    np.testing.assert_array_equal(obs_a, obs_b)
    assert info_a["obstacle_x"] == info_b["obstacle_x"]


def test_knobs_reach_the_layout():
    env = gym.make(
        ENV_ID,
        num_low=1,
        num_tall=0,
        low_height_range=(0.2, 0.2),
        low_length=2.0,
        first_box=5.0,
        finish_distance=1.5,
        terrain_scan=4,
        reward_mode="sparse",
    )
    _, info = env.reset(seed=0)
    assert (info["obstacle_x"], info["obstacle_lengths"], info["obstacle_heights"]) == ((5.0,), (2.0,), (0.2,))
    assert info["obstacle_kinds"] == ("low",) and info["finish_x"] == 8.5
    assert env.observation_space.shape == (21,)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"low_height_range": (0.3, 0.1)}, r"low_height_range must have low <= high"),
        ({"low_height_range": (0.0, 0.1)}, r"low_height_range low must be in \(0.0, 1.0\]"),
        ({"tall_height_range": (0.5, 1.2)}, r"tall_height_range high must be in \(0.0, 1.0\]"),
        ({"tall_height_range": (NAN, 0.6)}, "tall_height_range low"),
        ({"low_height_range": (0.1, 0.5)}, "low_height_range must stay below tall_height_range"),
        ({"low_height_range": (0.1, 0.55)}, "low_height_range must stay below tall_height_range"),
        ({"low_height_range": (0.1, 0.2, 0.3)}, "low_height_range must be a"),
        ({"low_length": 0.0}, "low_length"),
        ({"tall_length": -0.5}, "tall_length"),
        ({"gap_range": (0.0, 2.0)}, r"gap_range low must be in \(0.0, inf\)"),
        ({"gap_range": (-1.0, 2.0)}, "gap_range low"),
        ({"gap_range": (3.0, 2.0)}, "gap_range must have low <= high"),
        ({"num_low": -1}, "num_low must be an integer >= 0"),
        ({"num_tall": -2}, "num_tall"),
        ({"num_low": 0, "num_tall": 0}, "at least one box"),
        ({"first_box": 0.5}, r"first_box must be in \[1.0, inf\)"),
        ({"first_box": (0.5, 3.0)}, "first_box low"),
        ({"finish_distance": -1.0}, r"finish_distance must be in \[0.0, inf\)"),
        ({"max_steps": 0}, "max_steps must be an integer >= 1"),
        ({"terrain_scan": -1}, "terrain_scan"),
        ({"reward_mode": "fast"}, "reward_mode"),
        ({"gap_rnage": (3.0, 4.0)}, r"unknown keyword argument 'gap_rnage'; did you mean 'gap_range'"),
        ({"box_height": 0.3}, "unknown keyword argument 'box_height'"),
        ({"obstacles": ()}, "sets 'obstacles' itself"),
        ({"finish_x": 10.0}, "sets 'finish_x' itself"),
        ({"layout": None}, "sets 'layout' itself"),
    ],
)
def test_bad_kwargs_raise_value_error_at_make(kwargs, match):
    with pytest.raises(ValueError, match=match):
        gym.make(ENV_ID, **kwargs)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"num_low": 1.0}, "num_low must be an integer"),
        ({"num_tall": True}, "num_tall must be an integer"),
        ({"max_steps": 100.0}, "max_steps must be an integer"),
        ({"gap_range": 3.0}, "gap_range must be a"),
        ({"low_height_range": "0.1"}, "low_height_range must be a"),
        ({"tall_height_range": (0.5, "0.6")}, "tall_height_range high must be a number"),
        ({"first_box": "3"}, "first_box must be a"),
    ],
)
def test_wrong_types_raise_type_error_at_make(kwargs, match):
    with pytest.raises(TypeError, match=match):
        gym.make(ENV_ID, **kwargs)


def test_rendering_and_mujoco_kwargs_are_accepted():
    env = gym.make(ENV_ID, render_mode="rgb_array", width=64, height=48, camera_id=-1, max_geom=500)
    assert env.unwrapped.width == 64


def test_layout_spec_validation():
    low = BoxKind("low", 1, (0.1, 0.2))
    with pytest.raises(ValueError, match="distinct"):
        ShuffledBoxes((low, BoxKind("low", 1, (0.5, 0.6))))
    with pytest.raises(ValueError, match="at least one box"):
        ShuffledBoxes((BoxKind("low", 0, (0.1, 0.2)),))
    with pytest.raises(TypeError, match=r"kinds\[0\] must be a BoxKind"):
        ShuffledBoxes(({"name": "low"},))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="identifier"):
        BoxKind("low box", 1, (0.1, 0.2))
    with pytest.raises(ValueError, match="'tall' count"):
        BoxKind("tall", -1, (0.5, 0.6))
    with pytest.raises(ValueError, match="'tall' height_range high"):
        BoxKind("tall", 1, (0.5, 1.5))
    assert ShuffledBoxes([low]).kinds == (low,)  # a list is kept as a tuple
    # the engine: a layout replaces obstacles and finish_x
    layout = ShuffledBoxes((low,))
    with pytest.raises(ValueError, match="mutually exclusive"):
        CheetahCourseEnv(obstacles=[BoxObstacle(3.0)], layout=layout)
    with pytest.raises(ValueError, match="finish_x must be None with a layout"):
        CheetahCourseEnv(layout=layout, finish_x=10.0)
    with pytest.raises(TypeError, match="layout must be a ShuffledBoxes"):
        CheetahCourseEnv(layout=[low])  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="max_steps"):
        CheetahCourseEnv(max_steps=0)


def test_boxes_never_overlap_and_stay_sorted():
    layout = ShuffledBoxes(
        (BoxKind("a", 3, (0.1, 0.2), 0.3), BoxKind("b", 2, (0.3, 0.9), 2.5)), gap_range=(0.01, 0.02), first_box=1.0
    )
    rng = np.random.default_rng(0)
    for _ in range(100):
        draw = layout.draw(rng)
        assert np.all(draw.starts[1:] > draw.ends[:-1])
        assert sorted(draw.order.tolist()) == list(range(5))
    assert layout.nominal().order.tolist() == list(range(5))  # before any reset: boxes in index order

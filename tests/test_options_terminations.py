"""Termination conditions as data: the registry, the course conditions, skill files, and every path where a tree acts."""

import math

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3 import DDPG, DQN
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.vec_env import DummyVecEnv

from sb3_skilltree.common.paths import pretrained_skill
from sb3_skilltree.evaluation import evaluate
from sb3_skilltree.options import (
    OptionsWrapper,
    Skill,
    Termination,
    load_skill,
    make_termination,
    observe_callback,
    register_termination,
    save_skill,
)
from sb3_skilltree.options.run_up import RunUp, RunUpConfig
from sb3_skilltree.options.terminations import TERMINATIONS, AfterSteps, ObstacleWithin, OptionContext, PastObstacle
from tests.course_helpers import needs_gl

PENDULUM = "Pendulum-v1"
COURSE = "SkillTree/CheetahSteps-v1"


# --- the registry --------------------------------------------------------------------------------------------------


def test_conditions_from_data_and_back():
    assert make_termination("past_obstacle") == PastObstacle()
    assert make_termination({"name": "after_steps", "steps": 3}) == AfterSteps(3)
    condition = make_termination({"name": "obstacle_within", "distance": 3.5, "min_height": 0.4})
    assert condition.to_dict() == {"name": "obstacle_within", "distance": 3.5, "min_height": 0.4}
    assert make_termination(condition.to_dict()) == condition and make_termination(condition) is condition
    assert type(make_termination({"name": "after_steps", "steps": np.int64(2)}).to_dict()["steps"]) is int  # JSON-able


@pytest.mark.parametrize(
    ("spec", "error", "match"),
    [
        ("landed", ValueError, r"unknown termination 'landed'; registered: \['after_steps', 'obstacle_within'"),
        ({"distance": 1.0}, ValueError, "unknown termination None"),
        ({"name": "obstacle_within", "distance": 1.0, "height": 0.4}, ValueError, "has no parameter 'height'"),
        ({"name": "obstacle_within"}, ValueError, "termination 'obstacle_within' needs parameter 'distance'"),
        ({"name": "obstacle_within", "distance": -1.0}, ValueError, "obstacle_within distance must be in"),
        ({"name": "past_obstacle", "min_height": "tall"}, TypeError, "past_obstacle min_height must be"),
        ({"name": "after_steps", "steps": 1.5}, TypeError, "after_steps steps must be an integer"),
        (3, TypeError, "a termination is a name or a mapping"),
    ],
)
def test_bad_conditions_are_named(spec, error, match):
    with pytest.raises(error, match=match):
        make_termination(spec)


def test_register_a_condition():
    from dataclasses import dataclass
    from typing import ClassVar

    @dataclass(frozen=True)
    class Upright(Termination):
        name: ClassVar[str] = "test_upright"
        angle: float = 0.5

        def __call__(self, observation, info, context):
            return abs(float(observation[1])) < self.angle

    try:
        assert register_termination(Upright) is Upright and make_termination("test_upright") == Upright()
        assert register_termination(Upright) is Upright  # registering the same class again is harmless

        @dataclass(frozen=True)
        class Other(Termination):
            name: ClassVar[str] = "test_upright"

        with pytest.raises(ValueError, match="'test_upright' is already registered by"):
            register_termination(Other)
        with pytest.raises(TypeError, match="dataclass subclassing Termination"):
            register_termination(int)  # type: ignore[arg-type]
    finally:
        TERMINATIONS.pop("test_upright", None)


# --- the course conditions -----------------------------------------------------------------------------------------


def _info(next_distance=math.inf, next_height=0.0, past=-math.inf, last_height=0.0, cleared=0):
    return {
        "next_obstacle_distance": next_distance,
        "next_obstacle_height": next_height,
        "last_cleared_past": past,
        "last_cleared_height": last_height,
        "obstacles_cleared": cleared,
    }


def test_obstacle_within_looks_past_low_boxes():
    within = ObstacleWithin(3.5, min_height=0.4)
    context = OptionContext(1, {})
    ahead = ((10.0, 0.1), (13.0, 0.6))  # a low box, then a tall one
    assert not within(None, {"x_position": 8.0, "obstacles_ahead": ahead}, context)  # the head 4.25 m before the tall one
    assert within(None, {"x_position": 8.8, "obstacles_ahead": ahead}, context)  # 3.45 m: the low box does not hide it
    assert within(None, {"x_position": 13.5, "obstacles_ahead": ahead[1:]}, context)  # over it
    assert ObstacleWithin(3.5)(None, {"x_position": 6.0, "obstacles_ahead": ahead}, context)  # any height: the low box
    assert not within(None, {"x_position": 8.8, "obstacles_ahead": ahead[:1]}, context)  # no tall one left
    assert not within(None, {"x_position": 8.8, "obstacles_ahead": ()}, context)
    with pytest.raises(ValueError, match=r"reads info\['obstacles_ahead'\], which this env's step info lacks"):
        within(None, {"x_position": 1.0}, context)


def test_past_obstacle_ends_after_the_box_it_was_given():
    past = PastObstacle(1.5, min_height=0.4)
    before_box = OptionContext(5, _info(2.0, 0.6, past=4.0, last_height=0.1, cleared=1))  # started 2 m before a tall box
    assert not past(None, _info(-0.5, 0.6, past=4.5, last_height=0.1, cleared=1), before_box)  # over it
    assert not past(None, _info(4.0, 0.1, past=1.0, last_height=0.6, cleared=2), before_box)  # past it, 1 m only
    assert past(None, _info(3.5, 0.1, past=1.6, last_height=0.6, cleared=2), before_box)
    # Started 0.5 m past a tall box: it ends 1.5 m past that one; started 3 m past it: only after the next tall one
    just_past = OptionContext(3, _info(past=0.5, last_height=0.6, cleared=2))
    assert past(None, _info(past=1.5, last_height=0.6, cleared=2), just_past)
    far = OptionContext(3, _info(past=3.0, last_height=0.6, cleared=2))
    assert not past(None, _info(past=3.5, last_height=0.6, cleared=2), far)
    assert past(None, _info(past=1.5, last_height=0.55, cleared=3), far)
    assert not past(None, _info(past=2.0, last_height=0.1, cleared=3), far)  # a low box does not count


# --- skills and their files ----------------------------------------------------------------------------------------


def _leaf(seed, env_id=PENDULUM, termination=None, max_steps=50):
    model = DDPG("MlpPolicy", env_id, policy_kwargs=dict(net_arch=[8]), seed=seed, device="cpu")
    return Skill(model, f"leaf{seed}", max_steps, termination)


def test_a_condition_is_stored_by_name(tmp_path):
    skill = _leaf(0, termination={"name": "obstacle_within", "distance": 2.0})
    assert skill.termination == ObstacleWithin(2.0)
    save_skill(skill, tmp_path / "a.skill.pt")
    loaded = load_skill(tmp_path / "a.skill.pt")
    assert loaded.termination == ObstacleWithin(2.0)  # restored from data, no code passed
    # load_skill's terminations replace the stored one, by skill name; a name that is no skill of the file is refused
    assert load_skill(tmp_path / "a.skill.pt", terminations={"leaf0": "past_obstacle"}).termination == PastObstacle()
    with pytest.raises(ValueError, match=r"terminations name 'walk', no skill of .*a.skill.pt; its skills: \['leaf0'\]"):
        load_skill(tmp_path / "a.skill.pt", terminations={"walk": "past_obstacle"})
    with pytest.raises(ValueError, match="unknown termination 'landed'"):
        load_skill(tmp_path / "a.skill.pt", terminations={"leaf0": "landed"})


def test_a_stored_condition_that_is_not_registered_is_refused(tmp_path, monkeypatch):
    save_skill(_leaf(0, termination=AfterSteps(4)), tmp_path / "a.skill.pt")
    monkeypatch.delitem(TERMINATIONS, "after_steps")
    with pytest.raises(ValueError, match=r"Skill 'leaf0': its stored termination .*after_steps.* cannot be restored"):
        load_skill(tmp_path / "a.skill.pt")


# --- every path where a tree acts honours its children's conditions ------------------------------------------------


def _tree(children, env_id=PENDULUM, option_steps=10):
    """An untrained DQN over ``children`` that always picks the first, with its picks counted in ``tree.picks``."""
    options = OptionsWrapper(gym.make(env_id), children, option_steps=option_steps)
    dqn = DQN("MlpPolicy", options, policy_kwargs=dict(net_arch=[8]), seed=0, device="cpu")
    with th.no_grad():
        dqn.q_net.q_net[-1].bias.copy_(th.tensor([100.0] + [-100.0] * (len(children) - 1)))
    tree = Skill.from_options(dqn, options, "tree", max_steps=1000)
    tree.picks = []  # type: ignore[attr-defined]
    original = dqn.policy.predict

    def counting_predict(*args, **kwargs):
        out = original(*args, **kwargs)
        tree.picks.extend(np.atleast_1d(out[0]).tolist())  # type: ignore[attr-defined]
        return out

    dqn.policy.predict = counting_predict  # type: ignore[method-assign]
    return tree


def test_options_wrapper_ends_an_option_on_its_condition():
    env = OptionsWrapper(gym.make(PENDULUM), [_leaf(0, termination=AfterSteps(3)), _leaf(1)], option_steps=10)
    env.reset(seed=0)
    assert [env.step(0)[4]["option_steps"] for _ in range(3)] == [3, 3, 3]
    assert env.step(1)[4]["option_steps"] == 10


def test_a_tree_inside_an_options_wrapper():
    tree = _tree([_leaf(0, termination=AfterSteps(2)), _leaf(1)])
    upper = OptionsWrapper(gym.make(PENDULUM), [tree], option_steps=20)
    upper.reset(seed=0)
    assert upper.step(0)[4]["option_steps"] == 20 and len(tree.picks) == 10  # the child ended every 2 steps


def test_evaluate_shows_the_tree_each_step():
    tree = _tree([_leaf(0, COURSE, AfterSteps(2)), _leaf(1, COURSE)], env_id=COURSE)
    env = gym.make(COURSE, max_steps=20, max_episode_steps=20, terminate_when_flipped=False)

    def predict(obs):
        return tree.predict(obs)[0]

    [stats] = evaluate(env, predict, 1, seed=0, on_episode_start=tree.reset, observe=tree.observe)
    assert stats.length == 20 and len(tree.picks) == 10
    tree.picks.clear()
    evaluate(env, predict, 1, seed=0, on_episode_start=tree.reset)  # a runner that does not call observe
    assert len(tree.picks) == 2  # only option_steps ends the child


def test_evaluate_policy_on_several_envs_with_observe_callback():
    tree = _tree([_leaf(0, termination=AfterSteps(2)), _leaf(1)])
    vec = DummyVecEnv([lambda: gym.make(PENDULUM)] * 2)
    evaluate_policy(tree, vec, n_eval_episodes=2, callback=observe_callback(tree), warn=False)  # type: ignore[arg-type]
    assert len(tree.picks) == 2 * 200 // 2  # 200-step episodes, a pick every 2 steps in each env


def test_nested_trees_and_a_loaded_tree_honour_conditions(tmp_path):
    low = _tree([_leaf(0, termination=AfterSteps(2)), _leaf(1)])
    top = _tree([low, _leaf(2)], option_steps=50)
    save_skill(top, tmp_path / "top.skill.pt")
    for tree, counted in ((top, low), (load_skill(tmp_path / "top.skill.pt"), None)):
        env = gym.make(PENDULUM)
        obs, _ = env.reset(seed=0)
        tree.reset()
        children = []
        for _ in range(8):
            obs, _, _, _, info = env.step(tree.predict(obs)[0])
            tree.observe(obs, info)
            children.append(int(tree.children[0]._state.child[0]))
        assert children == [0, -1] * 4  # the leaf ends after 2 steps, the low tree picks again at the next predict
        if counted is not None:
            assert len(counted.picks) == 4 and len(top.picks) == 1


def _course_tree():
    """An untrained DQN over the shipped jump_v1 (ending after 2 steps) and walk_v1, always picking the jumper."""
    walk, jump = load_skill(pretrained_skill("walk_v1")), load_skill(pretrained_skill("jump_v1"))
    jump.termination = AfterSteps(2)
    return _tree([jump, walk], env_id=COURSE)


def test_the_demos_evaluation_and_a_node_evaluation_observe():
    from sb3_skilltree import demo
    from sb3_skilltree.experiments.training import evaluate_actor
    from sb3_skilltree.tree.nodes import NodeSpec
    from sb3_skilltree.tree.train_node import evaluate_skill

    tree = _course_tree()
    assert demo.evaluate_actor is evaluate_actor  # how the demo (and an experiment's evaluation) runs every controller
    for choices in (False, True):  # the tree alone, or counted by place as the demo's tree is
        tree.picks.clear()
        [stats], counted = evaluate_actor(tree, gym.make(COURSE), 1, choices=choices)
        assert len(tree.picks) == math.ceil(stats.length / 2) and (counted is not None) == choices
    tree.picks.clear()
    evaluate_skill(tree, NodeSpec("tree", "dqn", COURSE, 1, env_kwargs={"max_steps": 12}), 1)
    assert len(tree.picks) == 6


def test_a_run_up_observes_a_tree():
    tree = _course_tree()
    _, info = RunUp(gym.make(COURSE), tree, RunUpConfig(distance=(1.0, 1.0))).reset(seed=20_000)
    assert len(tree.picks) == math.ceil(info["run_up_steps"] / 2)


@needs_gl
def test_record_video_observes(tmp_path):
    pytest.importorskip("imageio_ffmpeg")
    from sb3_skilltree.video import record_video

    tree = _course_tree()
    recording = record_video(tree, COURSE, tmp_path / "v.mp4", seed=20_000, max_steps=8, width=64, height=48, gif=False)
    assert len(recording.labels) == 9 and len(tree.picks) == 4

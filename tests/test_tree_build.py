"""tree.build: a node spec becomes the same model kwargs and env wrappers wherever it is trained."""

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import DDPG, DQN
from stable_baselines3.common.monitor import Monitor

from sb3_skilltree import NAF, OptionsWrapper, SMDPReplayBuffer, load_skill
from sb3_skilltree.common.paths import hyperparams_file, pretrained_skill
from sb3_skilltree.hyperparams import HyperparameterError
from sb3_skilltree.tree.build import LowLevelStepCounter, load_pretrained, node_setup, node_training, smdp_options
from sb3_skilltree.tree.spec import NodeSpec
from sb3_skilltree.wrappers import ScaleReward


def test_zoo_entry_then_overrides():
    node = NodeSpec(
        "walk", "ddpg", "SkillTree/CheetahWalk-v0", 100, hyperparams=str(hyperparams_file("ddpg")), overrides={"tau": 0.01}
    )
    setup = node_setup(node, n_actions=6)
    assert setup.algorithm is DDPG and setup.policy == "MlpPolicy" and setup.wrappers == []
    assert setup.kwargs["tau"] == 0.01 and setup.kwargs["learning_starts"] == 5000
    assert setup.kwargs["policy_kwargs"] == {"net_arch": [256, 256]}
    # Each call gets its own copies: SB3 writes into policy_kwargs.
    setup.kwargs["policy_kwargs"]["n_critics"] = 1
    assert "n_critics" not in node_setup(node, n_actions=6).kwargs["policy_kwargs"]


def test_no_hyperparameter_file_means_the_algorithm_defaults():
    setup = node_setup(NodeSpec("x", "naf", "SkillTree/CheetahWalk-v0", 100), n_actions=6)
    assert setup.algorithm is NAF and setup.kwargs == {} and setup.wrap(env := gym.make("SkillTree/CheetahWalk-v0")) is env


def test_env_wrapper_of_the_zoo_entry_goes_outside_monitor():
    node = NodeSpec("cheetah", "naf", "HalfCheetah-v5", 100, hyperparams=str(hyperparams_file("naf")))
    setup = node_setup(node, n_actions=6)
    wrapped = setup.wrap(Monitor(gym.make("HalfCheetah-v5")))
    assert isinstance(wrapped, ScaleReward) and isinstance(wrapped.env, Monitor)
    wrapped.reset(seed=0)
    _, reward, *_ = wrapped.step(np.zeros(6, dtype=np.float32))
    monitor = wrapped.env
    assert reward == pytest.approx(0.1 * monitor.rewards[-1])  # the learner sees 0.1x, the monitor the task's reward


def test_bad_hyperparameter_file_names_the_key(tmp_path):
    path = tmp_path / "bad.yml"
    path.write_text("default:\n  learning_ratez: 1\n")
    with pytest.raises(HyperparameterError, match="does not accept 'learning_ratez'"):
        node_setup(NodeSpec("x", "ddpg", "SkillTree/CheetahWalk-v0", 10, hyperparams=str(path)), n_actions=6)


def test_smdp_options_use_the_dqn_gamma():
    counter = LowLevelStepCounter(gym.make("SkillTree/CheetahSteps-v0"))
    skills = [load_skill(pretrained_skill("walk")), load_skill(pretrained_skill("jump"))]
    options, kwargs = smdp_options(counter, skills, 5, {"gamma": 0.95, "batch_size": 8})
    assert options.gamma == 0.95 and options.option_steps == 5 and options.skill_names == ["walk", "jump"]
    assert kwargs == {
        "gamma": 0.95,
        "batch_size": 8,
        "replay_buffer_class": SMDPReplayBuffer,
        "replay_buffer_kwargs": {"gamma": 0.95},
    }
    model = DQN("MlpPolicy", options, learning_starts=2, **kwargs)
    model.learn(3)
    assert model.num_timesteps <= counter.steps <= 5 * model.num_timesteps  # the counter sees every low-level step


def test_overrides_may_set_the_zoo_noise_keys():
    node = NodeSpec(
        "jump", "ddpg", "SkillTree/CheetahBox-v0", 100, hyperparams=str(hyperparams_file("ddpg")), overrides={"noise_std": 0.3}
    )
    noise = node_setup(node, n_actions=6).kwargs["action_noise"]
    np.testing.assert_allclose(noise._sigma, 0.3 * np.ones(6))
    bad = NodeSpec("x", "ddpg", "SkillTree/CheetahBox-v0", 100, overrides={"noise_type": "pink"})
    with pytest.raises(HyperparameterError, match="noise_type 'pink'"):
        node_setup(bad, n_actions=6)


def test_node_training_leaf_trains_on_its_env_and_a_meta_on_options():
    leaf = NodeSpec("walk", "ddpg", "SkillTree/CheetahWalk-v0", 10, hyperparams=str(hyperparams_file("ddpg")))
    env = gym.make("SkillTree/CheetahWalk-v0")
    setup, trained_on = node_training(leaf, env, [])
    assert trained_on is env and setup.kwargs == node_setup(leaf, n_actions=6).kwargs | {
        "action_noise": setup.kwargs["action_noise"]
    }
    meta = NodeSpec(
        "top",
        "dqn",
        "SkillTree/CheetahSteps-v0",
        10,
        hyperparams=str(hyperparams_file("dqn")),
        children=("walk",),
        option_steps=4,
    )
    skills = [load_skill(pretrained_skill("walk"))]
    setup, options = node_training(meta, gym.make("SkillTree/CheetahSteps-v0"), skills)
    assert isinstance(options, OptionsWrapper) and options.option_steps == 4 and options.skill_names == ["walk"]
    assert setup.algorithm is DQN and setup.kwargs["replay_buffer_class"] is SMDPReplayBuffer
    assert setup.kwargs["replay_buffer_kwargs"] == {"gamma": setup.kwargs["gamma"]}


def test_load_pretrained_applies_the_node_over_the_file():
    from sb3_skilltree.options.terminations import PastObstacle

    path = str(pretrained_skill("jump_v1"))
    assert load_skill(path).max_steps == 10 and load_skill(path).termination is None  # the file's
    node = NodeSpec(
        "jump",
        "ddpg",
        "SkillTree/CheetahSteps-v1",
        0,
        pretrained=path,
        max_steps=200,
        termination={"name": "past_obstacle", "distance": 1.5, "min_height": 0.4},
    )
    skill = load_pretrained(node)
    assert skill.max_steps == 200 and skill.termination == PastObstacle(distance=1.5, min_height=0.4)
    assert load_pretrained(NodeSpec("plain", "ddpg", "SkillTree/CheetahSteps-v1", 0, pretrained=path)).termination is None
    with pytest.raises(ValueError, match="node 'walk' is not pretrained"):
        load_pretrained(NodeSpec("walk", "ddpg", "SkillTree/CheetahWalk-v0", 100))

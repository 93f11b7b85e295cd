"""Skill trees: a trained meta-controller over an OptionsWrapper is a Skill for the level above, to any depth."""

import copy

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3 import DDPG, DQN
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor

from sb3_skilltree.options import OptionsWrapper, Skill, SMDPReplayBuffer

ENV_ID = "Pendulum-v1"


def leaf(seed, max_steps=4, termination=None):
    model = DDPG("MlpPolicy", ENV_ID, policy_kwargs=dict(net_arch=[16]), seed=seed, device="cpu")
    return Skill(model, f"leaf{seed}", max_steps, termination)


def meta_dqn(env, steps, seed=0):
    model = DQN(
        "MlpPolicy",
        env,
        policy_kwargs=dict(net_arch=[16]),
        learning_starts=16,
        batch_size=16,
        buffer_size=500,
        train_freq=1,
        target_update_interval=20,
        gamma=env.gamma,
        replay_buffer_class=SMDPReplayBuffer,
        replay_buffer_kwargs=dict(gamma=env.gamma),
        seed=seed,
        device="cpu",
    )
    if steps:
        model.learn(steps)
    return model


@pytest.fixture(scope="module")
def two_levels():
    leaves = [leaf(0), leaf(1)]
    lower = OptionsWrapper(gym.make(ENV_ID), leaves, option_steps=3, gamma=0.95, include_last_skill=True)
    low_dqn = meta_dqn(lower, 120)
    return leaves, lower, low_dqn


def test_meta_skill_follows_its_model(two_levels):
    leaves, lower, low_dqn = two_levels
    meta = Skill.from_options(low_dqn, Monitor(lower), "walker", max_steps=12)  # wrappers around it are looked through
    assert meta.option_steps == 3 and meta.include_last_skill and meta.children == tuple(leaves)
    env = gym.make(ENV_ID)
    obs, _ = env.reset(seed=0)
    meta.reset()
    last = None
    picks = []
    for _ in range(4):  # four picks: 3 steps each (leaf max_steps = 4, capped by option_steps = 3)
        one_hot = np.zeros(2, dtype=np.float32) if last is None else np.eye(2, dtype=np.float32)[last]
        choice = int(low_dqn.predict(np.concatenate([obs, one_hot]), deterministic=True)[0])
        picks.append(choice)
        for _ in range(3):
            expected = leaves[choice].predict(obs)[0]
            action, _ = meta.predict(obs)
            np.testing.assert_array_equal(action, expected)
            assert meta.active_child is leaves[choice]
            obs, *_ = env.step(action)
            meta.should_terminate(obs, {})
        last = choice
    meta.reset()
    assert meta.active_child is None


def test_child_termination_makes_the_meta_skill_pick_again():
    stopper = leaf(5, max_steps=50, termination=lambda obs, info: True)  # ends after every step
    lower = OptionsWrapper(gym.make(ENV_ID), [stopper, leaf(6, max_steps=50)], option_steps=10)
    low_dqn = meta_dqn(lower, 0)
    with th.no_grad():
        low_dqn.q_net.q_net[-1].bias.copy_(th.tensor([100.0, -100.0]))  # always picks the stopper
    picks = []
    original = low_dqn.policy.predict

    def counting_predict(*args, **kwargs):
        out = original(*args, **kwargs)
        picks.extend(int(choice) for choice in np.atleast_1d(out[0]))  # the meta-skill predicts a batch of envs
        return out

    low_dqn.policy.predict = counting_predict  # type: ignore[method-assign]
    meta = Skill.from_options(low_dqn, lower, "meta", max_steps=20)
    env = gym.make(ENV_ID)

    def run(steps):
        picks.clear()
        obs, _ = env.reset(seed=1)
        meta.reset()
        for _ in range(steps):
            action, _ = meta.predict(obs)
            obs, _, _, _, info = env.step(action)
            meta.should_terminate(obs, info)
        return list(picks)

    assert run(10) == [0] * 10  # the child ends after each step, so the meta-skill picks before each step
    stopper.termination = None
    assert run(10) == [0]  # now the child runs its option_steps = 10
    assert run(11) == [0, 0]


def test_two_level_tree_end_to_end(two_levels):
    leaves, lower, low_dqn = two_levels
    before = [copy.deepcopy(s.policy.state_dict()) for s in [*leaves, Skill(low_dqn, "probe", 1)]]
    meta = Skill.from_options(low_dqn, lower, "walker", max_steps=9)
    third = leaf(2, max_steps=9)
    upper = OptionsWrapper(gym.make(ENV_ID), [meta, third], option_steps=9, gamma=0.95)
    high_dqn = meta_dqn(upper, 60, seed=1)
    assert high_dqn._n_updates > 0
    # Run episodes with the trained top level: every meta-step is 9 low-level steps of one of the two skills.
    obs, _ = upper.reset(seed=2)
    seen = set()
    low_steps = 0
    for _ in range(2):
        done = False
        while not done:
            action, _ = high_dqn.predict(obs, deterministic=True)
            obs, _, terminated, truncated, info = upper.step(action)
            seen.add(info["skill"])
            n = info["option_steps"]
            assert n == (2 if truncated else 9)  # Pendulum's 200-step limit = 22 * 9 + 2 cuts the last option short
            assert info["option_discount"] == pytest.approx(0.95**n)
            low_steps += n
            done = terminated or truncated
        obs, _ = upper.reset()
    assert low_steps == 2 * 200
    assert seen <= {"walker", "leaf2"}
    # Nothing below the top level was trained.
    after = [s.policy.state_dict() for s in [*leaves, Skill(low_dqn, "probe", 1)]]
    for old, new in zip(before, after, strict=True):
        assert all(th.equal(old[k], new[k]) for k in old)


def test_three_levels_and_evaluate_policy(two_levels):
    leaves, lower, low_dqn = two_levels
    level1 = Skill.from_options(low_dqn, lower, "walker", max_steps=6)
    middle = OptionsWrapper(gym.make(ENV_ID), [level1, leaves[0]], option_steps=6)
    level2 = Skill.from_options(meta_dqn(middle, 0), middle, "runner", max_steps=12)
    top = OptionsWrapper(gym.make(ENV_ID), [level2, leaves[1]], option_steps=12)
    top.reset(seed=0)
    _, _, _, _, info = top.step(0)
    assert info["skill"] == "runner" and info["option_steps"] == 12
    assert [s.name for s in level2.iter_tree()] == ["runner", "walker", "leaf0", "leaf1", "leaf0"]
    # A meta-skill is also an SB3-style model on the raw env (stateful, reset on episode start).
    mean, _ = evaluate_policy(level2, make_vec_env(ENV_ID, n_envs=1, seed=0), n_eval_episodes=1)
    assert np.isfinite(mean)


def test_from_options_checks_the_wrapper(two_levels):
    leaves, _, low_dqn = two_levels
    without_one_hot = OptionsWrapper(gym.make(ENV_ID), leaves, option_steps=3)
    with pytest.raises(ValueError, match="include_last_skill=False"):
        Skill.from_options(low_dqn, without_one_hot, "mismatch", 9)
    with pytest.raises(TypeError, match="needs the OptionsWrapper"):
        Skill.from_options(low_dqn, gym.make(ENV_ID), "no-wrapper", 9)  # type: ignore[arg-type]
    three = OptionsWrapper(gym.make(ENV_ID), [*leaves, leaf(3)], option_steps=3, include_last_skill=True)
    with pytest.raises(ValueError, match="observes"):
        Skill.from_options(low_dqn, three, "mismatch", 9)

import copy

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import DQN
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.vec_env import DummyVecEnv

from sb3_skilltree.common.paths import pretrained_skill
from sb3_skilltree.options import OptionsWrapper, Skill, load_skill
from sb3_skilltree.options.meta_state import NONE, MetaState

COURSE = "SkillTree/CheetahSteps-v1"


def test_meta_state_rows():
    state = MetaState()
    state.ensure(3)
    assert list(state.child) == [NONE] * 3 and list(state.steps) == [0] * 3
    state.start(np.array([0, 2]), np.array([1, 0]))
    state.steps[[0, 2]] = [4, 1]
    assert list(state.due(np.arange(3), np.array([2, 5]))) == [1]  # row 1 runs nothing; row 0 has 4 < 5 steps
    state.steps[0] = 5
    assert list(state.due(np.arange(3), np.array([2, 5]))) == [0, 1]
    state.reset(np.array([0]))
    assert (state.child[0], state.last_child[0], state.child[2], state.last_child[2]) == (NONE, NONE, 0, 0)
    state.reset()
    assert len(state.child) == 0


def _nested_tree() -> Skill:
    """Untrained DQNs over the shipped walk_v1 and jump_v1, nested two deep, with include_last_skill at the top."""
    leaves = [load_skill(pretrained_skill("walk_v1")), load_skill(pretrained_skill("jump_v1"))]
    lower = OptionsWrapper(gym.make(COURSE), leaves, option_steps=3)
    low_dqn = DQN("MlpPolicy", lower, policy_kwargs={"net_arch": [8]}, seed=1)
    low = Skill.from_options(low_dqn, lower, "low", max_steps=7)
    upper = OptionsWrapper(gym.make(COURSE), [low, leaves[0]], option_steps=7, include_last_skill=True)
    top_dqn = DQN("MlpPolicy", upper, policy_kwargs={"net_arch": [8]}, seed=2)
    return Skill.from_options(top_dqn, upper, "top", max_steps=100)


def test_a_tree_on_a_batch_acts_as_one_tree_per_env():
    """Lockstep: the batched tree and one copy per env see the same observations; they choose the same skills."""
    tree = _nested_tree()
    n = 3
    vec = DummyVecEnv([lambda: gym.make(COURSE)] * n)
    vec.seed(20_000)
    obs = vec.reset()
    singles = [copy.deepcopy(tree) for _ in range(n)]
    for single in singles:
        single.reset()
    starts = np.ones(n, dtype=bool)
    episodes = 0
    for _ in range(300):
        actions, _ = tree.predict(obs, episode_start=starts)
        for i, single in enumerate(singles):
            expected, _ = single.predict(obs[i], episode_start=starts[i : i + 1])
            np.testing.assert_allclose(actions[i], expected, atol=1e-4)  # batched float32 matmuls round differently
            assert tree._state.child[i] == single._state.child[0]  # the same skill chosen, at every level
            if tree._state.child[i] == 0:
                assert tree.children[0]._state.child[i] == single.children[0]._state.child[0]
        obs, _, dones, _ = vec.step(actions)
        starts = dones
        episodes += int(dones.sum())
    assert episodes >= n  # auto-resets happened: episode_start reset those envs' rows only


def test_evaluate_policy_with_several_envs():
    tree = _nested_tree()
    vec = DummyVecEnv([lambda: gym.make(COURSE)] * 2)
    vec.seed(20_000)
    returns, lengths = evaluate_policy(tree, vec, n_eval_episodes=4, deterministic=True, return_episode_rewards=True)
    assert len(returns) == 4 and all(length > 0 for length in lengths)
    single = gym.make(COURSE)
    alone, _ = evaluate_policy(tree, single, n_eval_episodes=1, deterministic=True, return_episode_rewards=True)
    assert np.isfinite(alone).all()


def test_a_batch_of_one_is_the_single_env_path():
    tree = _nested_tree()
    env = gym.make(COURSE)
    obs, _ = env.reset(seed=3)
    twin = copy.deepcopy(tree)
    for _ in range(40):
        single, _ = tree.predict(obs)
        batch, _ = twin.predict(obs[None])
        np.testing.assert_array_equal(batch[0], single)
        obs, *_ = env.step(single)


@pytest.mark.parametrize("bad", [np.zeros((2, 5)), np.zeros(5)])
def test_observations_of_another_shape_are_refused(bad):
    tree = _nested_tree()
    with pytest.raises(ValueError):
        tree.predict(bad)

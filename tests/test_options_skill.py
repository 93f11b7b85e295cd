import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3 import DDPG, DQN, SAC, TD3
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecNormalize

from sb3_skilltree.options import Skill


def make(algo, env_id="Pendulum-v1", seed=0, **kwargs):
    return algo("MlpPolicy", env_id, policy_kwargs=dict(net_arch=[16]), seed=seed, device="cpu", **kwargs)


@pytest.mark.parametrize("algo", [DDPG, TD3, SAC])
def test_frozen_and_acts_like_predict_deterministic(algo):
    model = make(algo)
    model.policy.set_training_mode(True)
    skill = Skill(model, "skill", 10)
    assert skill.algorithm == algo.__name__ and skill.policy is model.policy
    assert not model.policy.training
    assert all(not p.requires_grad for p in model.policy.parameters())
    assert skill.observation_space == model.observation_space and skill.action_space == model.action_space
    obs = np.stack([model.observation_space.sample() for _ in range(5)])
    expected, _ = model.predict(obs, deterministic=True)
    actions, state = skill.predict(obs)
    assert state is None
    np.testing.assert_array_equal(actions, expected)
    single, _ = skill.predict(obs[0])
    assert single.shape == model.action_space.shape
    np.testing.assert_array_equal(single, model.predict(obs[0], deterministic=True)[0])
    np.testing.assert_allclose(single, expected[0], rtol=1e-5, atol=1e-6)  # batch-of-1 vs batch-of-5 rounding
    # Acting builds no autograd graph and changes no parameter.
    before = {k: v.clone() for k, v in model.policy.state_dict().items()}
    skill.predict(obs)
    assert all(th.equal(before[k], v) for k, v in model.policy.state_dict().items())


def test_policy_accepted_and_algorithm_inferred():
    model = make(TD3)
    assert Skill(model.policy, "p", 3).algorithm == "TD3"
    assert Skill(make(SAC).policy, "p", 3).algorithm == "SAC"
    assert Skill(make(DQN, "CartPole-v1").policy, "p", 3).algorithm == "DQN"
    assert Skill(model.policy, "p", 3, algorithm="DDPG").algorithm == "DDPG"


def test_vec_normalize_statistics_travel_with_the_skill():
    venv = VecNormalize(make_vec_env("Pendulum-v1", n_envs=1, seed=0), clip_obs=0.5)
    model = DDPG("MlpPolicy", venv, policy_kwargs=dict(net_arch=[16]), learning_starts=50, seed=0, device="cpu")
    model.learn(150)
    assert not np.allclose(venv.obs_rms.mean, 0.0)
    skill = Skill.from_vec_normalize(model, venv, "normalised", 10)
    assert skill.normalization is not None and skill.normalization.clip_obs == 0.5
    raw = np.array([[1.0, 0.0, 7.0], [-0.3, 0.9, -2.0]], dtype=np.float32)
    expected, _ = model.predict(venv.normalize_obs(raw), deterministic=True)
    np.testing.assert_allclose(skill.predict(raw)[0], expected, rtol=1e-6)
    # The statistics are a snapshot: training further does not move the skill's.
    mean = skill.normalization.mean.copy()
    venv.obs_rms.update(np.full((4, 3), 100.0))
    np.testing.assert_array_equal(skill.normalization.mean, mean)
    # The same statistics given as a plain mapping act the same.
    as_dict = Skill(model, "dict", 10, normalization=dict(mean=mean, var=skill.normalization.var, clip_obs=0.5, epsilon=1e-8))
    np.testing.assert_array_equal(as_dict.predict(raw)[0], skill.predict(raw)[0])
    venv.norm_obs = False
    assert Skill.from_vec_normalize(model, venv, "plain", 10).normalization is None


def test_termination_predicate():
    calls = []

    def far(obs, info):
        calls.append(info)
        return info["x"] > 1

    skill = Skill(make(DDPG), "t", 5, far)
    assert not skill.should_terminate(np.zeros(3), {"x": 0})
    assert skill.should_terminate(np.zeros(3), {"x": 2})
    assert calls == [{"x": 0}, {"x": 2}]
    assert not Skill(make(DDPG), "never", 5).should_terminate(np.zeros(3), {})


def test_bad_arguments():
    model = make(DDPG)
    with pytest.raises(TypeError, match="SB3 algorithm or policy"):
        Skill(object(), "x", 3)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="max_steps must be an integer >= 1, got 0"):
        Skill(model, "x", 0)
    with pytest.raises(TypeError, match="max_steps must be an integer >= 1, got float"):
        Skill(model, "x", 2.0)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="non-empty string"):
        Skill(model, "", 3)
    with pytest.raises(TypeError, match="callable"):
        Skill(model, "x", 3, termination=3)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"Skill 'x': unknown termination 'stop'; registered: .*after_steps"):
        Skill(model, "x", 3, termination="stop")
    with pytest.raises(ValueError, match="Skill 'x': termination 'after_steps' has no parameter 'step'"):
        Skill(model, "x", 3, termination={"name": "after_steps", "step": 3})
    with pytest.raises(ValueError, match="after_steps steps must be an integer >= 1, got 0"):
        Skill(model, "x", 3, termination={"name": "after_steps", "steps": 0})
    with pytest.raises(ValueError, match="Skill 'x': termination 'obstacle_within' needs parameter 'distance'"):
        Skill(model, "x", 3, termination="obstacle_within")  # its distance has no default
    with pytest.raises(ValueError, match=r"shape \(2,\).*shape \(3,\)"):
        Skill(model, "x", 3, normalization=dict(mean=np.zeros(2), var=np.ones(2)))
    with pytest.raises(ValueError, match="keys mean, var"):
        Skill(model, "x", 3, normalization=dict(mean=np.zeros(3)))
    with pytest.raises(ValueError, match="only apply to a skill with children"):
        Skill(model, "x", 3, option_steps=4)


def test_meta_skill_validation():
    leaves = [make(DDPG, seed=i) for i in range(2)]
    meta_env = gym.make("Pendulum-v1")  # stands in for an OptionsWrapper: right observations, wrong actions
    with pytest.raises(ValueError, match="needs option_steps"):
        Skill(make(DQN, "CartPole-v1"), "m", 10, children=leaves)
    with pytest.raises(ValueError, match="at least one child"):
        Skill(make(DQN, "CartPole-v1"), "m", 10, children=[], option_steps=5)
    with pytest.raises(ValueError, match=r"its model observes Box.*\(4,\).*give Box.*\(3,\)"):
        Skill(make(DQN, "CartPole-v1"), "m", 10, children=leaves, option_steps=5)
    td3 = make(TD3, meta_env)
    with pytest.raises(ValueError, match=r"action space is Box.*needs Discrete\(2\)"):
        Skill(td3, "m", 10, children=leaves, option_steps=5)
    other = make(DDPG, "MountainCarContinuous-v0")
    with pytest.raises(ValueError, match="child 'DDPG_1' has spaces"):
        Skill(td3, "m", 10, children=[leaves[0], other], option_steps=5)


def test_discrete_meta_skill_predicts_children():
    class TwoChoice(gym.Env):
        observation_space = gym.make("Pendulum-v1").observation_space
        action_space = spaces.Discrete(2)

    leaves = [make(DDPG, seed=i) for i in range(2)]
    meta_model = DQN("MlpPolicy", TwoChoice(), policy_kwargs=dict(net_arch=[8]), device="cpu", seed=0)
    meta = Skill(meta_model, "meta", 6, children=leaves, option_steps=2)
    assert meta.is_meta and [c.name for c in meta.children or ()] == ["DDPG_0", "DDPG_1"]
    assert meta.observation_space == leaves[0].observation_space and meta.action_space == leaves[0].action_space
    obs = np.array([0.5, -0.5, 0.1], dtype=np.float32)
    choice = int(meta_model.predict(obs, deterministic=True)[0])
    expected = leaves[choice].predict(obs, deterministic=True)[0]
    np.testing.assert_array_equal(meta.predict(obs)[0], expected)
    assert meta.active_child is meta.children[choice]
    batched, _ = meta.predict(obs[None])
    assert batched.shape == (1, 1)
    pair, _ = meta.predict(np.stack([obs, obs]), episode_start=np.array([True, True]))  # two envs, each its own state
    np.testing.assert_array_equal(pair, np.stack([expected, expected]))
    meta.reset()
    assert meta.active_child is None

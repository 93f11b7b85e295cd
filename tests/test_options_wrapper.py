import copy
import warnings

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3 import DDPG, DQN, TD3
from stable_baselines3.common.env_checker import check_env

import sb3_skilltree  # noqa: F401  (registers SkillTree/*)
from sb3_skilltree.options import OptionsWrapper, Skill, SMDPReplayBuffer


def tiny():
    return dict(net_arch=[16])  # a fresh dict: DDPG adds keys to the one it is given


class CounterEnv(gym.Env):
    """Observation = steps taken so far; the k-th step (1-based) pays reward k; terminates after ``horizon`` steps."""

    def __init__(self, horizon: int = 1000):
        self.observation_space = spaces.Box(0.0, 1000.0, shape=(1,), dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self.horizon = horizon
        self.count = 0
        self.actions: list[np.ndarray] = []

    def _obs(self):
        return np.array([self.count], dtype=np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.count = 0
        return self._obs(), {"count": 0}

    def step(self, action):
        self.actions.append(np.array(action))
        self.count += 1
        info = {"count": self.count, "obstacles_cleared": self.count // 2, "flipped": False, "is_success": self.count >= 5}
        return self._obs(), float(self.count), self.count >= self.horizon, False, info


def ddpg(env, seed=0):
    return DDPG("MlpPolicy", env, policy_kwargs=tiny(), seed=seed, device="cpu")


@pytest.fixture(scope="module")
def pendulum_models():
    env = gym.make("Pendulum-v1")
    return [ddpg(env, seed) for seed in range(3)]


def expected_return(rewards, gamma):
    return sum(gamma**k * r for k, r in enumerate(rewards))


def test_spaces_and_plain_models(pendulum_models):
    env = OptionsWrapper(gym.make("Pendulum-v1"), pendulum_models[:2], option_steps=4)
    assert env.action_space == spaces.Discrete(2)
    assert env.observation_space == gym.make("Pendulum-v1").observation_space
    assert env.skill_names == ["DDPG_0", "DDPG_1"]
    assert all(skill.max_steps == 4 for skill in env.skills)


@pytest.mark.parametrize("include_last_skill", [False, True])
def test_check_env_without_warnings(pendulum_models, include_last_skill):
    env = OptionsWrapper(gym.make("Pendulum-v1"), pendulum_models, option_steps=3, include_last_skill=include_last_skill)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env, warn=True)


def test_discounted_return_and_info():
    gamma = 0.9
    base = CounterEnv()
    model = ddpg(base)
    env = OptionsWrapper(base, [Skill(model, "a", max_steps=3), Skill(model, "b", max_steps=7)], option_steps=5, gamma=gamma)
    obs, _ = env.reset(seed=0)
    assert obs[0] == 0
    # Skill "a": 3 steps (its own max_steps < option_steps), rewards 1, 2, 3.
    obs, reward, terminated, truncated, info = env.step(0)
    assert isinstance(reward, float) and terminated is False and truncated is False
    assert reward == pytest.approx(expected_return([1, 2, 3], gamma))
    assert info["option_steps"] == 3 and info["option_discount"] == pytest.approx(gamma**3)
    assert info["skill"] == "a" and info["skill_index"] == 0 and info["option_reward_sum"] == 6.0
    assert obs[0] == 3
    # Skill "b": capped by option_steps = 5, rewards 4..8; low-level info of the last step passes through.
    obs, reward, _, _, info = env.step(np.int64(1))
    assert reward == pytest.approx(expected_return([4, 5, 6, 7, 8], gamma))
    assert info["option_steps"] == 5 and info["option_discount"] == pytest.approx(gamma**5)
    assert info["count"] == 8 and info["obstacles_cleared"] == 4 and info["is_success"] is True and info["flipped"] is False
    # The skill acted on each low-level observation with its deterministic policy.
    expected = model.predict(np.array([7.0], dtype=np.float32), deterministic=True)[0]
    np.testing.assert_allclose(base.actions[-1], expected)


def test_episode_end_and_termination_stop_the_option():
    base = CounterEnv(horizon=4)
    model = ddpg(base)
    seen = []

    def stop_at_two(obs, info):
        seen.append((float(obs[0]), info["count"]))
        return obs[0] >= 2

    env = OptionsWrapper(base, [Skill(model, "stop", 10, termination=stop_at_two), Skill(model, "long", 10)], option_steps=10)
    env.reset(seed=0)
    _, reward, terminated, _, info = env.step(0)
    assert info["option_steps"] == 2 and seen == [(1.0, 1), (2.0, 2)] and not terminated
    _, reward, terminated, _, info = env.step(1)  # runs 2 more steps, then the episode ends
    assert terminated and info["option_steps"] == 2 and reward == pytest.approx(3 + 0.99 * 4)


def test_include_last_skill_one_hot():
    base = CounterEnv()
    model = ddpg(base)
    env = OptionsWrapper(base, [Skill(model, f"s{i}", 1) for i in range(3)], include_last_skill=True)
    assert env.observation_space.shape == (4,)
    np.testing.assert_array_equal(env.observation_space.low, [0, 0, 0, 0])
    np.testing.assert_array_equal(env.observation_space.high, [1000, 1, 1, 1])
    obs, _ = env.reset(seed=0)
    np.testing.assert_array_equal(obs, [0, 0, 0, 0])
    obs, *_ = env.step(2)
    np.testing.assert_array_equal(obs, [1, 0, 0, 1])
    assert obs.dtype == np.float32 and env.observation_space.contains(obs)
    obs, *_ = env.step(0)
    np.testing.assert_array_equal(obs, [2, 1, 0, 0])
    obs, _ = env.reset()
    np.testing.assert_array_equal(obs, [0, 0, 0, 0])


class CountingSkill(Skill):
    resets = 0

    def reset(self) -> None:
        self.resets += 1
        super().reset()


def test_wrapper_resets_skill_at_each_start():
    base = CounterEnv()
    skill = CountingSkill(ddpg(base), "counted", 2)
    env = OptionsWrapper(base, [skill])
    before = skill.resets
    env.reset(seed=0)
    for _ in range(3):
        env.step(0)
    assert skill.resets - before == 3


def test_bad_inputs(pendulum_models):
    pendulum = gym.make("Pendulum-v1")
    with pytest.raises(ValueError, match="at least one skill"):
        OptionsWrapper(pendulum, [])
    with pytest.raises(ValueError, match="option_steps must be an integer >= 1, got 0"):
        OptionsWrapper(pendulum, pendulum_models, option_steps=0)
    with pytest.raises(TypeError, match="option_steps"):
        OptionsWrapper(pendulum, pendulum_models, option_steps=2.5)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="gamma"):
        OptionsWrapper(pendulum, pendulum_models, gamma=1.5)
    with pytest.raises(TypeError, match="list of Skills"):
        OptionsWrapper(pendulum, pendulum_models[0])  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="unique"):
        OptionsWrapper(pendulum, [Skill(pendulum_models[0], "x", 3), Skill(pendulum_models[1], "x", 3)])
    # Discrete-action env: both sides are named.
    with pytest.raises(TypeError, match=r"Box action space, got Discrete\(2\).*acts in Box"):
        OptionsWrapper(gym.make("CartPole-v1"), pendulum_models)
    # Observation / action mismatch: the message names the skill's space and the env's.
    counter_model = ddpg(CounterEnv())
    with pytest.raises(ValueError, match=r"'DDPG_1' observes Box.*\(1,\).*env's observation space is Box.*\(3,\)"):
        OptionsWrapper(pendulum, [pendulum_models[0], counter_model])
    other_actions = gym.wrappers.RescaleAction(gym.make("Pendulum-v1"), np.float32(-1.0), np.float32(1.0))
    with pytest.raises(ValueError, match=r"acts in Box\(-2.0, 2.0.*env's action space is Box\(-1.0, 1.0"):
        OptionsWrapper(other_actions, pendulum_models)
    env = OptionsWrapper(pendulum, pendulum_models)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(0)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="out of range"):
        env.step(3)
    with pytest.raises(ValueError, match="one integer"):
        env.step(np.array([0.5]))


def snapshot(skills):
    return [copy.deepcopy(skill.policy.state_dict()) for skill in skills]


def test_dqn_trains_as_is_and_skills_stay_frozen():
    env = gym.make("Pendulum-v1")
    skills = [Skill(ddpg(env, 0), "ddpg", 5), Skill(TD3("MlpPolicy", env, policy_kwargs=tiny(), seed=1), "td3", 5)]
    before = snapshot(skills)
    wrapper = OptionsWrapper(gym.make("Pendulum-v1"), skills, option_steps=5)
    for replay_buffer_class in (None, SMDPReplayBuffer):
        model = DQN(
            "MlpPolicy",
            wrapper,
            policy_kwargs=tiny(),
            learning_starts=20,
            buffer_size=1000,
            batch_size=16,
            replay_buffer_class=replay_buffer_class,
            seed=0,
        )
        q_before = copy.deepcopy(model.q_net.state_dict())
        model.learn(120)
        assert model._n_updates > 0
        assert any(not th.equal(q_before[k], v) for k, v in model.q_net.state_dict().items())  # the meta-controller learned
    for skill, old in zip(skills, before, strict=True):
        new = skill.policy.state_dict()
        assert new.keys() == old.keys()
        assert all(th.equal(old[k], new[k]) for k in old)
        assert not skill.policy.training
        assert all(not p.requires_grad for p in skill.policy.parameters())


def test_on_skilltree_course():
    course = gym.make("SkillTree/CheetahSteps-v0")
    skills = [Skill(ddpg(course, seed), f"leaf{seed}", 10) for seed in range(2)]
    env = OptionsWrapper(gym.make("SkillTree/CheetahSteps-v0"), skills, option_steps=10, include_last_skill=True)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env, warn=True)
    _, start_info = env.reset(seed=3)
    x_start = start_info.get("x_position")
    for action in (0, 1, 1):
        obs, reward, terminated, truncated, info = env.step(action)
        assert env.observation_space.contains(obs) and isinstance(reward, float)
        for key in ("obstacles_cleared", "flipped", "is_success", "x_position", "x_velocity", "reward_forward"):
            assert key in info
        assert info["option_steps"] == 10 and info["skill"] == f"leaf{action}"
        if terminated or truncated:
            break
    assert x_start is None or info["x_position"] != x_start

import math

import gymnasium as gym
import numpy as np
import pytest
import yaml
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor

from sb3_skilltree.common.paths import hyperparams_file
from sb3_skilltree.hyperparams import read_zoo_file
from sb3_skilltree.wrappers import ScaleReward


def _rollout(env: gym.Env, seed: int, n_steps: int) -> tuple[list[np.ndarray], list]:
    # n_steps stays within one episode (Pendulum truncates at 200), so every observation is a step's
    obs, _ = env.reset(seed=seed)
    env.action_space.seed(seed)
    observations, rewards = [obs], []
    for _ in range(n_steps):
        obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
        assert not (terminated or truncated)
        observations.append(obs)
        rewards.append(reward)  # as the env returned it: the scaled type is checked below
    return observations, rewards


def test_rewards_are_scaled_and_nothing_else_changes():
    plain_obs, plain_rewards = _rollout(gym.make("Pendulum-v1"), seed=3, n_steps=50)
    scaled_obs, scaled_rewards = _rollout(ScaleReward(gym.make("Pendulum-v1"), scale=0.1), seed=3, n_steps=50)
    np.testing.assert_allclose(scaled_rewards, 0.1 * np.asarray(plain_rewards), rtol=1e-12)
    np.testing.assert_array_equal(np.stack(scaled_obs), np.stack(plain_obs))
    assert all(isinstance(reward, float) for reward in scaled_rewards)


def test_numpy_scalars_are_accepted():
    assert ScaleReward(gym.make("Pendulum-v1"), scale=np.float32(0.5)).scale == 0.5
    assert ScaleReward(gym.make("Pendulum-v1"), scale=np.int64(2)).scale == 2.0


class _ZeroAction:
    def predict(self, observation, state=None, episode_start=None, deterministic=False):
        return np.zeros((len(observation), 1), dtype=np.float32), None


def test_monitor_inside_keeps_the_reported_returns_unscaled():
    # make_vec_env puts wrapper_class outside Monitor, as rl-zoo3 does with env_wrapper.
    scaled_env = make_vec_env("Pendulum-v1", n_envs=1, seed=0, wrapper_class=ScaleReward, wrapper_kwargs={"scale": 0.01})
    scaled_env.reset()
    seen = []
    for _ in range(200):  # one Pendulum episode
        _, reward, _, infos = scaled_env.step(np.zeros((1, 1), dtype=np.float32))
        seen.append(float(reward[0]))
    assert infos[0]["episode"]["l"] == 200
    assert math.isclose(infos[0]["episode"]["r"], 100 * sum(seen), rel_tol=1e-4)

    # evaluate_policy reads Monitor's episode returns: the same as on the unwrapped env from the same seed.
    returns = []
    for wrapper_kwargs in ({"scale": 0.01}, None):
        env = make_vec_env("Pendulum-v1", n_envs=1, seed=5, wrapper_class=ScaleReward if wrapper_kwargs else None,
                           wrapper_kwargs=wrapper_kwargs)  # fmt: skip
        episode_returns, _ = evaluate_policy(_ZeroAction(), env, n_eval_episodes=1, return_episode_rewards=True)
        returns.append(episode_returns[0])
    assert returns[0] == pytest.approx(returns[1], rel=1e-5) and returns[0] < -1.0


@pytest.mark.parametrize("scale", [0, -0.5, math.nan, math.inf])
def test_scale_must_be_finite_and_positive(scale):
    with pytest.raises(ValueError, match=r"scale must be in \(0.0, inf\)"):
        ScaleReward(gym.make("Pendulum-v1"), scale=scale)


@pytest.mark.parametrize("scale", ["0.1", True, None])
def test_scale_must_be_a_number(scale):
    with pytest.raises(TypeError, match="scale must be a number"):
        ScaleReward(gym.make("Pendulum-v1"), scale=scale)


def test_rl_zoo3_env_wrapper_entry_builds_it():
    utils = pytest.importorskip("rl_zoo3.utils")
    spec = yaml.safe_load("env_wrapper:\n  - sb3_skilltree.wrappers.ScaleReward:\n      scale: 0.1\n")
    wrap = utils.get_wrapper_class(spec)
    env = wrap(Monitor(gym.make("Pendulum-v1")))
    assert isinstance(env, ScaleReward) and env.scale == 0.1
    assert isinstance(env.env, Monitor)


def test_every_env_wrapper_of_the_naf_zoo_file_builds():
    utils = pytest.importorskip("rl_zoo3.utils")
    table = read_zoo_file(hyperparams_file("naf"))
    wrapped = {env_id: entry for env_id, entry in table.items() if "env_wrapper" in entry}
    assert "HalfCheetah-v5" in wrapped
    for env_id, entry in wrapped.items():
        env = utils.get_wrapper_class(entry)(Monitor(gym.make(env_id)))
        assert isinstance(env, ScaleReward) and isinstance(env.env, Monitor), env_id

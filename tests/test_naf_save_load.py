"""Save/load suite for NAF (sb3-contrib ``test_save_load.py`` style)."""

import io
import pathlib
from copy import deepcopy

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.utils import get_device

from sb3_skilltree.naf import NAF
from sb3_skilltree.naf.policies import MultiInputPolicy, NAFPolicy


# Every entry buys the whole suite: (policy kwargs, NAF kwargs)
MODEL_LIST = [
    pytest.param(dict(net_arch=[16]), {}, id="shared"),
    pytest.param(dict(net_arch=[16], share_trunk=False), {"exploration_noise": "P"}, id="separate-P"),
    pytest.param(dict(net_arch=[16, 16], batch_norm=True), {"loss_type": "huber"}, id="batchnorm"),
    pytest.param(dict(net_arch=[16], n_critics=2, batch_norm=True), {}, id="twin-batchnorm"),
    pytest.param(dict(net_arch=[16], batch_norm="renorm"), {"use_target_network": False}, id="renorm-joint"),
    pytest.param(
        dict(net_arch=[16, 16], batch_norm=True, layer_norm=True), {"use_target_network": False}, id="layernorm-joint"
    ),
    pytest.param(
        dict(net_arch=[16], mu_squash="clip"), {"mu_regularization": 1.0, "mu_regularization_threshold": 0.9}, id="clip"
    ),
]


def make_model(policy_kwargs: dict, kwargs: dict, env: gym.Env | str = "Pendulum-v1", steps: int = 300) -> NAF:
    model = NAF("MlpPolicy", env, learning_starts=100, batch_size=32, policy_kwargs=policy_kwargs, seed=0, **kwargs)
    model.learn(total_timesteps=steps)
    return model


def observations(n: int = 10) -> np.ndarray:
    rng = np.random.default_rng(1)
    theta = rng.uniform(-np.pi, np.pi, n)
    return np.stack((np.cos(theta), np.sin(theta), rng.uniform(-8, 8, n)), axis=1).astype(np.float32)


@pytest.mark.parametrize("policy_kwargs, kwargs", MODEL_LIST)
def test_save_load(tmp_path: pathlib.Path, policy_kwargs: dict, kwargs: dict) -> None:
    model = make_model(policy_kwargs, kwargs)
    obs = observations()
    actions, _ = model.predict(obs, deterministic=True)
    params = deepcopy(model.policy.state_dict())

    # get_parameters / set_parameters: random values in, the same values out
    random_params = {k: th.rand_like(v) if v.is_floating_point() else v for k, v in params.items()}
    model.policy.load_state_dict(random_params)
    new_actions, _ = model.predict(obs, deterministic=True)
    assert not np.allclose(actions, new_actions, atol=1e-4)
    model.set_parameters({"policy": params}, exact_match=False)
    np.testing.assert_allclose(actions, model.predict(obs, deterministic=True)[0], atol=1e-6)
    full = model.get_parameters()
    assert set(full) == {"policy", "policy.optimizer"}
    with pytest.raises(ValueError):
        model.set_parameters({"policy": params}, exact_match=True)  # optimizer missing
    model.set_parameters(full, exact_match=True)

    model.save(tmp_path / "naf")
    del model
    loaded = NAF.load(tmp_path / "naf", env=gym.make("Pendulum-v1"))
    np.testing.assert_allclose(actions, loaded.predict(obs, deterministic=True)[0], atol=1e-6)
    for key, value in params.items():
        th.testing.assert_close(loaded.policy.state_dict()[key], value)
    assert loaded.exploration_noise == kwargs.get("exploration_noise")
    assert loaded.loss_type == kwargs.get("loss_type", "mse")
    assert loaded.use_target_network == kwargs.get("use_target_network", True)
    assert loaded.policy.share_trunk == policy_kwargs.get("share_trunk", True)
    assert loaded.naf_net.mu_squash == loaded.naf_net_target.mu_squash == policy_kwargs.get("mu_squash", "tanh")
    # the aliases and the Polyak parameter lists point at the loaded networks
    assert loaded.naf_net is loaded.policy.naf_net
    assert loaded._target_params[0] is next(loaded.naf_net_target.parameters())
    # training goes on after loading
    loaded.learn(total_timesteps=200, reset_num_timesteps=False)
    assert loaded.num_timesteps == 500

    # without an env, for prediction only
    env_less = NAF.load(tmp_path / "naf")
    assert env_less.env is None
    env_less.predict(obs, deterministic=True)

    # from an in-memory buffer
    buffer = io.BytesIO()
    env_less.save(buffer)
    buffer.seek(0)
    np.testing.assert_allclose(
        env_less.predict(obs, deterministic=True)[0], NAF.load(buffer).predict(obs, deterministic=True)[0], atol=1e-6
    )


@pytest.mark.parametrize("batch_norm", [True, "renorm"])
def test_target_network_and_batch_norm_stats_survive_save_load(tmp_path: pathlib.Path, batch_norm: bool | str) -> None:
    model = make_model(dict(net_arch=[16], batch_norm=batch_norm), {})
    target_state = deepcopy(model.naf_net_target.state_dict())
    assert any("running_mean" in k for k in target_state) and any("running_var" in k for k in target_state)
    model.save(tmp_path / "naf_bn")
    loaded = NAF.load(tmp_path / "naf_bn")
    for key, value in target_state.items():
        th.testing.assert_close(loaded.naf_net_target.state_dict()[key], value)


@pytest.mark.parametrize("policy_kwargs, kwargs", MODEL_LIST)
def test_replay_buffer_save_load(tmp_path: pathlib.Path, policy_kwargs: dict, kwargs: dict) -> None:
    model = make_model(policy_kwargs, kwargs, steps=200)
    assert model.replay_buffer is not None
    model.save_replay_buffer(tmp_path / "buffer.pkl")
    saved = deepcopy(model.replay_buffer)

    model.replay_buffer = None
    model.load_replay_buffer(tmp_path / "buffer.pkl")
    assert model.replay_buffer is not None and model.replay_buffer.pos == saved.pos == 200
    for name in ("observations", "next_observations", "actions", "rewards", "dones", "timeouts"):
        np.testing.assert_array_equal(getattr(model.replay_buffer, name), getattr(saved, name))
    assert model.replay_buffer.device == get_device("auto") or model.replay_buffer.device == model.device
    # and it trains from the loaded buffer
    model.learn(total_timesteps=50, reset_num_timesteps=False)
    assert model.replay_buffer.pos == 250


def test_set_env(tmp_path: pathlib.Path) -> None:
    model = make_model(dict(net_arch=[16]), {}, steps=200)
    # same spaces, a new env
    new_env = make_vec_env("Pendulum-v1", n_envs=1, seed=1)
    model.set_env(new_env)
    model.learn(total_timesteps=100, reset_num_timesteps=False)
    assert model.get_env() is new_env
    # other spaces are refused
    with pytest.raises(ValueError):
        model.set_env(gym.make("MountainCarContinuous-v0"))
    # load with a new env
    model.save(tmp_path / "naf")
    loaded = NAF.load(tmp_path / "naf", env=make_vec_env("Pendulum-v1", n_envs=3, seed=2))
    assert loaded.n_envs == 3
    loaded.learn(total_timesteps=60, reset_num_timesteps=False)
    with pytest.raises(ValueError):
        NAF.load(tmp_path / "naf", env=gym.make("MountainCarContinuous-v0"))


@pytest.mark.parametrize("policy_kwargs, kwargs", MODEL_LIST)
def test_policy_save_load(tmp_path: pathlib.Path, policy_kwargs: dict, kwargs: dict) -> None:
    model = make_model(policy_kwargs, kwargs, steps=150)
    obs = observations()
    actions, _ = model.predict(obs, deterministic=True)
    model.policy.save(tmp_path / "policy.pth")
    policy = NAFPolicy.load(tmp_path / "policy.pth")
    assert isinstance(policy, NAFPolicy)
    np.testing.assert_allclose(actions, policy.predict(obs, deterministic=True)[0], atol=1e-6)
    assert policy.batch_norm == policy_kwargs.get("batch_norm", False)
    assert policy.layer_norm == policy_kwargs.get("layer_norm", False)
    assert policy.mu_squash == policy.naf_net.mu_squash == policy_kwargs.get("mu_squash", "tanh")
    for key, value in model.policy.state_dict().items():
        th.testing.assert_close(policy.state_dict()[key], value)


def test_multi_input_policy_save_load(tmp_path: pathlib.Path) -> None:
    from stable_baselines3.common.envs import SimpleMultiObsEnv

    env = SimpleMultiObsEnv(random_start=False, discrete_actions=False)
    policy_kwargs = dict(net_arch=[8], mu_squash="clip")
    model = NAF("MultiInputPolicy", env, learning_starts=10, batch_size=4, buffer_size=100, policy_kwargs=policy_kwargs)
    model.learn(total_timesteps=20)
    obs = env.reset()[0]
    action, _ = model.predict(obs, deterministic=True)
    model.save(tmp_path / "naf_dict")
    np.testing.assert_allclose(action, NAF.load(tmp_path / "naf_dict").predict(obs, deterministic=True)[0], atol=1e-6)
    model.policy.save(tmp_path / "policy_dict.pth")
    policy = MultiInputPolicy.load(tmp_path / "policy_dict.pth")
    np.testing.assert_allclose(action, policy.predict(obs, deterministic=True)[0], atol=1e-6)
    assert policy.mu_squash == "clip"

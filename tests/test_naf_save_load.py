"""Save/load suite for NAF (sb3-contrib ``test_save_load.py`` style)."""

import io
import pathlib
from copy import deepcopy

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.save_util import load_from_zip_file, save_to_zip_file
from stable_baselines3.common.utils import get_device

from sb3_skilltree.naf import NAF
from sb3_skilltree.naf.policies import MultiInputPolicy, NAFPolicy


# Every entry buys the whole suite: (policy kwargs, NAF kwargs)
MODEL_LIST = [
    pytest.param(dict(net_arch=[16]), {}, id="shared"),
    pytest.param(dict(net_arch=[16], share_trunk=False), {"exploration_noise": "P"}, id="separate-P"),
    pytest.param(dict(net_arch=[16, 16], batch_norm=True), {"loss_type": "huber"}, id="batchnorm"),
    pytest.param(dict(net_arch=[16], n_critics=2, batch_norm=True), {}, id="twin-batchnorm"),
    pytest.param(dict(net_arch=[16], batch_norm=True, batch_norm_input=False), {}, id="hidden-batchnorm"),
    pytest.param(dict(net_arch=[16]), {"n_steps": 3, "gradient_steps": 2, "max_grad_norm": 1.0}, id="nstep-clipped"),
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
    assert loaded.policy.share_trunk == policy_kwargs.get("share_trunk", True)
    assert loaded.policy.batch_norm == loaded.naf_net_target.batch_norm == policy_kwargs.get("batch_norm", False)
    assert (
        loaded.policy.batch_norm_input == loaded.naf_net_target.batch_norm_input == policy_kwargs.get("batch_norm_input", True)
    )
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


def test_target_network_and_batch_norm_stats_survive_save_load(tmp_path: pathlib.Path) -> None:
    model = make_model(dict(net_arch=[16], batch_norm=True), {})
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
    assert policy.n_critics == policy_kwargs.get("n_critics", 1) == len(policy.online_nets())
    for key, value in model.policy.state_dict().items():
        th.testing.assert_close(policy.state_dict()[key], value)


def test_multi_input_policy_save_load(tmp_path: pathlib.Path) -> None:
    from stable_baselines3.common.envs import SimpleMultiObsEnv

    env = SimpleMultiObsEnv(random_start=False, discrete_actions=False)
    policy_kwargs = dict(net_arch=[8], share_trunk=False)
    model = NAF("MultiInputPolicy", env, learning_starts=10, batch_size=4, buffer_size=100, policy_kwargs=policy_kwargs)
    model.learn(total_timesteps=20)
    obs = env.reset()[0]
    action, _ = model.predict(obs, deterministic=True)
    model.save(tmp_path / "naf_dict")
    np.testing.assert_allclose(action, NAF.load(tmp_path / "naf_dict").predict(obs, deterministic=True)[0], atol=1e-6)
    model.policy.save(tmp_path / "policy_dict.pth")
    policy = MultiInputPolicy.load(tmp_path / "policy_dict.pth")
    np.testing.assert_allclose(action, policy.predict(obs, deterministic=True)[0], atol=1e-6)
    assert not policy.share_trunk


def _save_as_before_the_removal(model: NAF, path: pathlib.Path, policy_kwargs: dict, attributes: dict) -> None:
    """Save ``model`` as a file from before 0.1.0 would hold it: removed options in its policy kwargs and attributes."""
    model.save(path)
    data, params, pytorch_variables = load_from_zip_file(path)
    assert data is not None
    data["policy_kwargs"] = {**data["policy_kwargs"], **policy_kwargs}
    data.update(attributes)
    save_to_zip_file(path, data=data, params=params, pytorch_variables=pytorch_variables)


OLD_DEFAULTS = {"use_target_network": True, "mu_regularization": 0.0, "mu_regularization_threshold": 0.0}


def test_file_saved_before_the_removal_with_neutral_values_still_loads(tmp_path: pathlib.Path) -> None:
    model = make_model(dict(net_arch=[16], batch_norm=True), {}, steps=150)
    obs = observations()
    actions, _ = model.predict(obs, deterministic=True)
    _save_as_before_the_removal(model, tmp_path / "old.zip", {"mu_squash": "tanh", "layer_norm": False}, OLD_DEFAULTS)
    loaded = NAF.load(tmp_path / "old.zip", env=gym.make("Pendulum-v1"))
    np.testing.assert_allclose(actions, loaded.predict(obs, deterministic=True)[0], atol=1e-6)
    assert loaded.policy_kwargs == {"net_arch": [16], "batch_norm": True}
    assert not any(hasattr(loaded, name) for name in OLD_DEFAULTS)
    loaded.learn(total_timesteps=50, reset_num_timesteps=False)


@pytest.mark.parametrize(
    "policy_kwargs, attributes, name",
    [
        ({"mu_squash": "clip"}, OLD_DEFAULTS, "mu_squash"),
        ({"layer_norm": True}, OLD_DEFAULTS, "layer_norm"),
        ({"batch_norm": "renorm"}, OLD_DEFAULTS, "batch_norm"),
        ({}, {**OLD_DEFAULTS, "use_target_network": False}, "use_target_network"),
        ({}, {**OLD_DEFAULTS, "mu_regularization": 1e-3}, "mu_regularization"),
        ({}, {**OLD_DEFAULTS, "mu_regularization_threshold": 0.96}, "mu_regularization_threshold"),
    ],
)
def test_file_saved_with_a_removed_option_fails_to_load_naming_it(
    tmp_path: pathlib.Path, policy_kwargs: dict, attributes: dict, name: str
) -> None:
    model = make_model(dict(net_arch=[16]), {}, steps=120)
    _save_as_before_the_removal(model, tmp_path / "old.zip", policy_kwargs, attributes)
    for env in (None, gym.make("Pendulum-v1")):
        with pytest.raises(TypeError, match=rf"{name}=.* was removed in 0\.1\.0; see docs/changelog\.md"):
            NAF.load(tmp_path / "old.zip", env=env)

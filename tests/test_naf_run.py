"""Smoke runs of every NAF option (sb3-contrib ``test_run.py`` style) and the bad-input errors."""

import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3 import DDPG
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.envs import SimpleMultiObsEnv
from stable_baselines3.common.logger import configure
from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise
from stable_baselines3.common.type_aliases import ReplayBufferSamples
from stable_baselines3.common.utils import LinearSchedule
from stable_baselines3.common.vec_env import VecNormalize
from stable_baselines3.td3.policies import TD3Policy

from sb3_skilltree.naf import NAF, MlpPolicy, MultiInputPolicy


TINY = dict(net_arch=[16])
FAST = dict(learning_starts=100, batch_size=32, policy_kwargs=TINY, seed=0)


class DictPointEnv(gym.Env):
    """A small Dict-observation env with a continuous action: move a point towards a goal."""

    def __init__(self) -> None:
        self.observation_space = spaces.Dict(
            {"position": spaces.Box(-2.0, 2.0, (2,), np.float32), "goal": spaces.Box(-1.0, 1.0, (2,), np.float32)}
        )
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self._position = np.zeros(2, np.float32)
        self._goal = np.zeros(2, np.float32)
        self._steps = 0

    def _obs(self) -> dict[str, np.ndarray]:
        return {"position": self._position.copy(), "goal": self._goal.copy()}

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[dict[str, np.ndarray], dict]:
        super().reset(seed=seed)
        self._position = np.zeros(2, np.float32)
        self._goal = self.np_random.uniform(-1, 1, 2).astype(np.float32)
        self._steps = 0
        return self._obs(), {}

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, bool, dict]:
        self._position = np.clip(self._position + 0.1 * np.asarray(action, np.float32), -2, 2)
        self._steps += 1
        reward = -float(np.linalg.norm(self._position - self._goal))
        return self._obs(), reward, False, self._steps >= 20, {}


class NaNRewardWrapper(gym.Wrapper):
    """Rewards become NaN, as a broken reward function would make them."""

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        obs, _, terminated, truncated, info = self.env.step(action)
        return obs, math.nan, terminated, truncated, info


@pytest.mark.parametrize(
    "kwargs",
    [
        {},
        {"action_noise": "normal"},
        {"action_noise": "ou"},
        {"exploration_noise": "P", "exploration_noise_scale": 0.3},
        {"exploration_noise": "P", "action_noise": "normal"},
        {"exploration_noise": "P", "exploration_noise_scale": 0.0},
        {"loss_type": "huber"},
        {"loss_type": "mse", "max_grad_norm": 1.0},
        {"exploration_noise": "P", "policy_kwargs": dict(net_arch=[16], n_critics=2, batch_norm=True)},
        {"gradient_steps": 2, "policy_kwargs": dict(net_arch=[16], n_critics=2, share_trunk=False)},
        {"learning_rate": LinearSchedule(1e-3, 1e-5, 1.0)},
        {"learning_rate": lambda progress: 1e-3 * progress},
        {"train_freq": (1, "episode"), "gradient_steps": -1},
        {"train_freq": 4, "gradient_steps": 4},
        {"n_steps": 3},
        {"optimize_memory_usage": True, "replay_buffer_kwargs": {"handle_timeout_termination": False}},
    ],
    ids=lambda kw: "-".join(f"{k}={v}" for k, v in kw.items()) or "defaults",
)
def test_run_options(kwargs: dict) -> None:
    kwargs = dict(kwargs)
    if kwargs.get("action_noise") == "normal":
        kwargs["action_noise"] = NormalActionNoise(np.zeros(1), 0.1 * np.ones(1))
    elif kwargs.get("action_noise") == "ou":
        kwargs["action_noise"] = OrnsteinUhlenbeckActionNoise(np.zeros(1), 0.1 * np.ones(1))
    model = NAF("MlpPolicy", "Pendulum-v1", **{**FAST, **kwargs})
    model.learn(total_timesteps=300)
    assert model.num_timesteps >= 300  # whole episodes with train_freq=(1, "episode")
    assert model._n_updates > 0
    assert all(th.isfinite(p).all() for p in model.policy.parameters())


@pytest.mark.parametrize("share_trunk", [True, False])
@pytest.mark.parametrize("batch_norm", [True, False])
def test_run_network_variants(share_trunk: bool, batch_norm: bool) -> None:
    policy_kwargs = dict(net_arch=[16, 16], share_trunk=share_trunk, batch_norm=batch_norm)
    model = NAF(MlpPolicy, "Pendulum-v1", **{**FAST, "policy_kwargs": policy_kwargs})
    model.learn(total_timesteps=300)
    n_bn = sum(isinstance(m, th.nn.BatchNorm1d) for m in model.naf_net.modules())
    n_mlps = 1 if share_trunk else 3
    # batch norm on the input and on both hidden layers
    assert n_bn == n_mlps * batch_norm * 3
    assert len(model.batch_norm_stats) == len(model.batch_norm_stats_target) == 2 * n_bn
    assert all(th.isfinite(p).all() for p in model.policy.parameters())


def test_run_vec_env_multiple_envs() -> None:
    env = make_vec_env("Pendulum-v1", n_envs=2, seed=0)
    model = NAF("MlpPolicy", env, exploration_noise="P", action_noise=NormalActionNoise(np.zeros(1), 0.1 * np.ones(1)), **FAST)
    model.learn(total_timesteps=300)
    assert model.n_envs == 2
    assert model.replay_buffer is not None and model.replay_buffer.pos == 150


def test_run_vec_normalize() -> None:
    env = VecNormalize(make_vec_env("Pendulum-v1", n_envs=1, seed=0))
    NAF("MlpPolicy", env, **FAST).learn(total_timesteps=200)


@pytest.mark.parametrize("exploration_noise", [None, "P"])
def test_run_dict_observations(exploration_noise: str | None) -> None:
    model = NAF("MultiInputPolicy", DictPointEnv(), exploration_noise=exploration_noise, **FAST)
    model.learn(total_timesteps=200)
    assert isinstance(model.policy, MultiInputPolicy)
    obs, _ = DictPointEnv().reset(seed=0)
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (2,)


def test_run_simple_multi_obs_env() -> None:
    # Image + vector observations (CombinedExtractor with a CNN): kept very short, the CNN is slow on CPU
    env = SimpleMultiObsEnv(random_start=False, discrete_actions=False)
    model = NAF("MultiInputPolicy", env, learning_starts=20, batch_size=8, buffer_size=200, policy_kwargs=TINY, seed=0)
    model.learn(total_timesteps=40)
    assert model._n_updates > 0


def test_run_callback_and_progress_bar() -> None:
    class CountCalls(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.calls = 0

        def _on_step(self) -> bool:
            self.calls += 1
            return self.calls < 150  # stop training early

    callback = CountCalls()
    model = NAF("MlpPolicy", "Pendulum-v1", **FAST)
    model.learn(total_timesteps=300, callback=callback, progress_bar=True)
    assert callback.calls == 150
    assert model.num_timesteps == 150


def test_tensorboard_log(tmp_path: Path) -> None:
    pytest.importorskip("tensorboard", reason="tensorboard is not installed")
    model = NAF("MlpPolicy", "Pendulum-v1", tensorboard_log=str(tmp_path), **FAST)
    model.learn(total_timesteps=300, log_interval=1)
    run_dirs = list(tmp_path.glob("NAF_*"))
    assert len(run_dirs) == 1 and any(f.name.startswith("events.out.tfevents") for f in run_dirs[0].iterdir())
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    events = EventAccumulator(str(run_dirs[0]))
    events.Reload()
    tags = set(events.Tags()["scalars"])
    assert {"train/loss", "train/value_mean", "train/advantage_mean", "train/log_det_P"} <= tags


def test_logged_train_keys(tmp_path: Path) -> None:
    # The keys TensorBoard gets, through a CSV logger so that their values can be read back
    model = NAF("MlpPolicy", "Pendulum-v1", **FAST)
    model.set_logger(configure(str(tmp_path), ["csv"]))
    model.learn(total_timesteps=400, log_interval=1)
    model.logger.close()
    lines = (tmp_path / "progress.csv").read_text().splitlines()
    header, last = lines[0].split(","), lines[-1].split(",")
    keys = ("train/loss", "train/value_mean", "train/advantage_mean", "train/log_det_P", "train/mu_saturated")
    for key in (*keys, "train/learning_rate"):
        assert key in header
        value = float(last[header.index(key)])
        assert math.isfinite(value)
    assert float(last[header.index("train/advantage_mean")]) <= 0
    assert 0.0 <= float(last[header.index("train/mu_saturated")]) <= 1.0


def test_logged_statistics_are_the_means_over_the_calls_minibatches(tmp_path: Path) -> None:
    model = NAF("MlpPolicy", "Pendulum-v1", **FAST)
    model.learn(total_timesteps=200)
    outputs = []
    evaluate = model.naf_net.evaluate

    def recording(*args, **kwargs):
        outputs.append(evaluate(*args, **kwargs))
        return outputs[-1]

    model.naf_net.evaluate = recording  # type: ignore[method-assign]
    model.set_logger(configure(str(tmp_path), ["csv"]))
    n_updates = model._n_updates
    model.train(gradient_steps=5, batch_size=32)
    model.logger.dump(0)
    lines = (tmp_path / "progress.csv").read_text().splitlines()
    header, last = lines[0].split(","), [float(value) for value in lines[-1].split(",")]
    assert len(outputs) == 5 and model._n_updates == n_updates + 5
    expected = {
        "train/value_mean": np.mean([o.values.mean().item() for o in outputs]),
        "train/advantage_mean": np.mean([o.advantages.mean().item() for o in outputs]),
        "train/log_det_P": np.mean([o.log_det.mean().item() for o in outputs]),
    }
    for key, value in expected.items():
        assert last[header.index(key)] == pytest.approx(value, rel=1e-5, abs=1e-6)


def test_train_with_no_updates_does_nothing() -> None:
    model = NAF("MlpPolicy", "Pendulum-v1", **FAST)
    model.learn(total_timesteps=200)
    n_updates, weights = model._n_updates, [p.clone() for p in model.policy.parameters()]
    model.train(gradient_steps=0, batch_size=32)
    assert model._n_updates == n_updates
    assert all(th.equal(a, b) for a, b in zip(weights, model.policy.parameters(), strict=True))


def test_mu_saturated_reports_a_greedy_action_at_the_bounds(tmp_path: Path) -> None:
    model = NAF("MlpPolicy", "Pendulum-v1", **FAST)
    model.learn(total_timesteps=200)
    with th.no_grad():
        model.naf_net.mu_net.weight.zero_()
        model.naf_net.mu_net.bias.fill_(8.0)  # mu(x) = tanh(8) for every state: deep in tanh's tail
    model.set_logger(configure(str(tmp_path), ["csv"]))
    model.train(gradient_steps=1, batch_size=32)
    model.logger.dump(0)
    lines = (tmp_path / "progress.csv").read_text().splitlines()
    assert float(lines[-1].split(",")[lines[0].split(",").index("train/mu_saturated")]) == 1.0


def test_predict_deterministic_is_greedy_mu() -> None:
    model = NAF("MlpPolicy", "Pendulum-v1", **FAST)
    model.learn(total_timesteps=200)
    obs = np.array([[1.0, 0.0, 0.5], [0.0, 1.0, -0.5]], dtype=np.float32)
    actions, _ = model.predict(obs, deterministic=True)
    with th.no_grad():
        mu = model.naf_net(th.as_tensor(obs)).numpy()
    np.testing.assert_allclose(actions, model.policy.unscale_action(mu), rtol=1e-5)
    assert np.all(np.abs(actions) <= 2.0)


# --- bad input ---------------------------------------------------------------------------------------------------


def test_wrong_types_raise_type_error() -> None:
    with pytest.raises(TypeError, match="batch_size"):
        NAF("MlpPolicy", "Pendulum-v1", batch_size=32.5)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match=r"learning_rate \(a number or a schedule\) must be a number"):
        NAF("MlpPolicy", "Pendulum-v1", learning_rate="3e-4")  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="tau must be a number"):
        NAF("MlpPolicy", "Pendulum-v1", tau="0.005")  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="gradient_steps must be an integer"):
        NAF("MlpPolicy", "Pendulum-v1", gradient_steps=True)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="NAFPolicy"):
        NAF(TD3Policy, "Pendulum-v1")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="Unknown NAF policy"):
        NAF("CnnPolicy", "Pendulum-v1")


def test_loading_another_algorithm_file_is_a_clear_error(tmp_path: Path) -> None:
    DDPG("MlpPolicy", "Pendulum-v1", policy_kwargs=dict(net_arch=[16])).save(tmp_path / "ddpg")
    with pytest.raises(TypeError, match="saved by another algorithm"):
        NAF.load(tmp_path / "ddpg")
    with pytest.raises(TypeError, match="saved by another algorithm"):
        NAF.load(tmp_path / "ddpg", env=gym.make("Pendulum-v1"))


@pytest.mark.parametrize("gradient_steps", [1, 5])
def test_nan_loss_stops_training_naming_the_update_step(gradient_steps: int) -> None:
    env = NaNRewardWrapper(gym.make("Pendulum-v1"))
    model = NAF("MlpPolicy", env, learning_starts=10, batch_size=8, gradient_steps=gradient_steps, policy_kwargs=TINY, seed=0)
    with pytest.raises(RuntimeError, match=r"non-finite loss .* at update step 1 "):
        model.learn(total_timesteps=100)
    assert model.num_timesteps == 11  # stopped at the first train() call
    # the optimizer step was skipped: the weights are still finite
    assert all(th.isfinite(p).all() for p in model.policy.parameters())


ZOO_FILE = Path(__file__).resolve().parents[1] / "zoo_hyperparams" / "naf.yml"


@pytest.mark.parametrize(
    "env_id",
    [
        "Pendulum-v1",
        "HalfCheetah-v5",
        "SkillTree/CheetahWalk-v0",
        "SkillTree/CheetahBox-v0",
        "SkillTree/CheetahSlope-v0",
        "SkillTree/CheetahSlopeRunUp-v0",
        "SkillTree/CheetahSteps-v0",
    ],
)
def test_zoo_hyperparameters_fit_the_constructor(env_id: str) -> None:
    from sb3_skilltree.hyperparams import algorithm_kwargs, wrap_env

    kwargs, zoo = algorithm_kwargs(NAF, env_id, ZOO_FILE, n_actions=6)
    assert zoo["policy"] == "MlpPolicy" and zoo["n_timesteps"] > 0
    assert isinstance(kwargs["policy_kwargs"]["net_arch"], list)
    env = "Pendulum-v1" if env_id == "Pendulum-v1" else ShapeEnv6()
    if env_id == "Pendulum-v1":
        kwargs["action_noise"] = NormalActionNoise(np.zeros(1), 0.1 * np.ones(1))
    kwargs["buffer_size"] = 1000  # only the construction is checked here
    NAF(zoo["policy"], wrap_env(env, zoo.get("env_wrapper", [])), **kwargs)


class ShapeEnv6(gym.Env):
    """HalfCheetah's spaces (obs 17, action 6) without MuJoCo."""

    observation_space = spaces.Box(-np.inf, np.inf, (17,), np.float64)
    action_space = spaces.Box(-1.0, 1.0, (6,), np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        return np.zeros(17), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        return np.zeros(17), 0.0, False, False, {}


def _record_bellman_targets(model: NAF) -> list[th.Tensor]:
    """Wrap ``model._regression_loss`` so that every Bellman target it is given is appended to the returned list."""
    targets: list[th.Tensor] = []
    regression_loss = model._regression_loss

    def spy(q_values: th.Tensor, target_q_values: th.Tensor) -> th.Tensor:
        targets.append(target_q_values)
        return regression_loss(q_values, target_q_values)

    model._regression_loss = spy  # type: ignore[method-assign]
    return targets


def _fix_minibatch(model: NAF, batch_size: int = 32) -> ReplayBufferSamples:
    """Draw one minibatch and make ``model.replay_buffer.sample`` return it from now on, so the next ``train()`` uses it."""
    th.manual_seed(123)
    batch = model.replay_buffer.sample(batch_size)  # type: ignore[union-attr]
    model.replay_buffer.sample = lambda *args, **kwargs: batch  # type: ignore[method-assign, union-attr]
    return batch


def test_twin_networks_regress_on_the_smallest_target_value_and_all_follow_polyak() -> None:
    model = NAF("MlpPolicy", "Pendulum-v1", **{**FAST, "policy_kwargs": dict(net_arch=[16], n_critics=2), "tau": 0.5})
    model.learn(total_timesteps=150)
    twin, twin_target = model.policy.online_nets()[1], model.policy.target_nets()[1]
    # Make the twin's target value differ from the first network's, so that the minimum is not trivial
    with th.no_grad():
        twin_target.value_net.bias.add_(3.0)
        model.naf_net_target.value_net.bias.sub_(1.0)
    targets = _record_bellman_targets(model)
    sample = model.replay_buffer.sample
    batch = _fix_minibatch(model)
    before = [p.clone() for p in twin_target.parameters()]
    with th.no_grad():
        first = model.naf_net_target.value(batch.next_observations)
        second = twin_target.value(batch.next_observations)
        expected = batch.rewards + (1 - batch.dones) * model.gamma * th.minimum(first, second)
    model.train(gradient_steps=1, batch_size=32)
    model.replay_buffer.sample = sample  # type: ignore[method-assign]
    assert len(targets) == 2  # one regression per network, on the same target
    assert th.allclose(targets[0], expected) and th.equal(targets[0], targets[1])
    assert not th.allclose(first, second)
    # The twin's target moved towards the online twin by tau
    with th.no_grad():
        for old, new, online in zip(before, twin_target.parameters(), twin.parameters(), strict=True):
            assert th.allclose(new, old + 0.5 * (online - old), atol=1e-6)


def test_bad_batch_norm_is_a_clear_error_from_the_constructor() -> None:
    for bad in ("batch_renorm", 1, None):
        with pytest.raises(TypeError, match="batch_norm must be a bool"):
            NAF("MlpPolicy", "Pendulum-v1", policy_kwargs=dict(batch_norm=bad))


@pytest.mark.parametrize(
    "policy_kwargs, name",
    [
        (dict(layer_norm=True), "layer_norm"),
        (dict(layer_norm=False), "layer_norm"),
        (dict(mu_squash="clip"), "mu_squash"),
        (dict(mu_squash="tanh"), "mu_squash"),
        (dict(batch_norm="renorm"), "batch_norm"),
    ],
)
def test_removed_policy_kwargs_are_refused_naming_them(policy_kwargs: dict, name: str) -> None:
    with pytest.raises(TypeError, match=rf"{name}=.* was removed in 0\.1\.0; see docs/changelog\.md"):
        NAF("MlpPolicy", "Pendulum-v1", policy_kwargs=policy_kwargs)


@pytest.mark.parametrize("name, value", [("use_target_network", False), ("mu_regularization", 1e-3)])
def test_removed_arguments_are_unknown_to_the_constructor(name: str, value: object) -> None:
    with pytest.raises(TypeError, match=name):
        NAF("MlpPolicy", "Pendulum-v1", **{name: value})  # type: ignore[arg-type]

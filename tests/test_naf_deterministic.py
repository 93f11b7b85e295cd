"""Same seed, same run; batch normalisation statistics move in training only."""

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise

from sb3_skilltree.naf import NAF


N_STEPS = 300


def run(kwargs: dict, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    model = NAF(
        "MlpPolicy", "Pendulum-v1", learning_starts=100, batch_size=32, seed=seed, policy_kwargs=dict(net_arch=[16]), **kwargs
    )
    model.learn(total_timesteps=N_STEPS)
    buffer = model.replay_buffer
    assert buffer is not None
    obs = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 2.0]], dtype=np.float32)
    greedy, _ = model.predict(obs, deterministic=True)
    return buffer.actions[:N_STEPS].copy(), buffer.rewards[:N_STEPS].copy(), greedy


@pytest.mark.parametrize("noise", [None, "normal", "ou", "P"])
def test_same_seed_same_actions_and_rewards(noise: str | None) -> None:
    def kwargs() -> dict:
        if noise == "normal":
            return {"action_noise": NormalActionNoise(np.zeros(1), 0.2 * np.ones(1))}
        if noise == "ou":
            return {"action_noise": OrnsteinUhlenbeckActionNoise(np.zeros(1), 0.2 * np.ones(1))}
        if noise == "P":
            return {"exploration_noise": "P", "exploration_noise_scale": 0.2}
        return {}

    actions_1, rewards_1, greedy_1 = run(kwargs(), seed=3)
    actions_2, rewards_2, greedy_2 = run(kwargs(), seed=3)
    np.testing.assert_array_equal(actions_1, actions_2)
    np.testing.assert_array_equal(rewards_1, rewards_2)
    np.testing.assert_array_equal(greedy_1, greedy_2)
    # and another seed gives another run
    actions_3, _, _ = run(kwargs(), seed=4)
    assert not np.array_equal(actions_1, actions_3)


def running_stats(module: th.nn.Module) -> list[th.Tensor]:
    return [buf.clone() for name, buf in module.named_buffers() if "running_" in name]


def test_batch_norm_stats_change_in_train_not_in_predict() -> None:
    model = NAF(
        "MlpPolicy",
        "Pendulum-v1",
        learning_starts=50,
        batch_size=32,
        seed=0,
        policy_kwargs=dict(net_arch=[16], batch_norm=True),
    )
    model.learn(total_timesteps=100)
    obs = np.random.default_rng(0).uniform(-1, 1, (16, 3)).astype(np.float32)

    # predict(): eval mode, running statistics untouched, and the greedy action does not depend on the batch
    before = running_stats(model.naf_net)
    actions, _ = model.predict(obs, deterministic=True)
    assert not model.naf_net.training
    single, _ = model.predict(obs[:1], deterministic=True)
    np.testing.assert_allclose(actions[:1], single, rtol=1e-5, atol=1e-6)
    for a, b in zip(before, running_stats(model.naf_net), strict=True):
        assert th.equal(a, b)

    # NAF-P exploration also runs in eval mode
    model.exploration_noise = "P"
    model._last_obs = obs[:1]
    model._sample_action(learning_starts=0)
    for a, b in zip(before, running_stats(model.naf_net), strict=True):
        assert th.equal(a, b)

    # train(): the running statistics move, and the target copies them (tau = 1 for the statistics)
    model.train(gradient_steps=5, batch_size=32)
    after = running_stats(model.naf_net)
    assert any(not th.equal(a, b) for a, b in zip(before, after, strict=True))
    for a, b in zip(after, running_stats(model.naf_net_target), strict=True):
        assert th.equal(a, b)
    assert model.naf_net.training and not model.naf_net_target.training
    model.predict(obs, deterministic=True)
    assert not model.naf_net.training

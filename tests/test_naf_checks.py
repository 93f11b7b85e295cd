"""NAF's argument checks (:mod:`sb3_skilltree.naf.checks`), as its constructor raises them."""

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

from sb3_skilltree.naf import NAF


class UnboundedActionEnv(gym.Env):
    """Pendulum-like spaces but an unbounded action Box."""

    observation_space = spaces.Box(-1.0, 1.0, (3,), np.float32)
    action_space = spaces.Box(-np.inf, np.inf, (1,), np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        return np.zeros(3, np.float32), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        return np.zeros(3, np.float32), 0.0, False, False, {}


def test_discrete_action_space_is_rejected() -> None:
    with pytest.raises(TypeError, match="Box action spaces"):
        NAF("MlpPolicy", "CartPole-v1")


def test_unbounded_action_space_is_rejected() -> None:
    with pytest.raises(ValueError, match="bounded Box"):
        NAF("MlpPolicy", UnboundedActionEnv())


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"tau": 0.0}, "tau"),
        ({"tau": 1.5}, "tau"),
        ({"tau": -0.1}, "tau"),
        ({"batch_size": 0}, "batch_size"),
        ({"batch_size": -32}, "batch_size"),
        ({"gamma": 1.2}, "gamma"),
        ({"buffer_size": 0}, "buffer_size"),
        ({"learning_starts": -1}, "learning_starts"),
        ({"gradient_steps": -2}, "gradient_steps"),
        ({"n_steps": 0}, "n_steps"),
        ({"exploration_noise_scale": -0.1}, "exploration_noise_scale"),
        ({"exploration_noise_scale": math.inf}, "exploration_noise_scale"),
        ({"exploration_noise": "Q"}, "exploration_noise"),
        ({"loss_type": "l1"}, "loss_type"),
        ({"max_grad_norm": 0.0}, "max_grad_norm"),
        ({"max_grad_norm": math.nan}, "max_grad_norm"),
        ({"gamma": math.nan}, "gamma"),
        ({"learning_rate": -1e-3}, "learning_rate"),
    ],
)
def test_invalid_hyperparameters_raise_value_error(kwargs: dict, name: str) -> None:
    with pytest.raises(ValueError, match=f"^{name}( \\(.*\\))? must be"):
        NAF("MlpPolicy", "Pendulum-v1", **kwargs)


def test_integral_floats_are_accepted_as_ints() -> None:
    # rl-zoo3 files write ``buffer_size: !!float 1e6``
    model = NAF("MlpPolicy", "Pendulum-v1", buffer_size=1e4, batch_size=32.0, learning_starts=100.0)  # type: ignore[arg-type]
    assert model.buffer_size == 10_000 and isinstance(model.buffer_size, int)
    assert model.batch_size == 32 and isinstance(model.batch_size, int)

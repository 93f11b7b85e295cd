"""The one algorithm registry: names to classes, and the algorithm of a bare policy."""

import gymnasium as gym
import pytest
from stable_baselines3 import DDPG, DQN, SAC, TD3

from sb3_skilltree.common.algorithms import ALGORITHMS, algorithm_class, infer_algorithm
from sb3_skilltree.naf import NAF


def test_registry_holds_the_five_algorithms_by_upper_case_name():
    assert ALGORITHMS == {"TD3": TD3, "DDPG": DDPG, "SAC": SAC, "DQN": DQN, "NAF": NAF}


@pytest.mark.parametrize("name", ["DDPG", "ddpg", "Ddpg"])
def test_algorithm_class_ignores_case(name):
    assert algorithm_class(name) is DDPG


def test_algorithm_class_refuses_unknown_names_naming_the_known_ones():
    with pytest.raises(ValueError, match=r"Unknown algorithm 'PPO'; supported: \['DDPG', 'DQN', 'NAF', 'SAC', 'TD3'\]"):
        algorithm_class("PPO")
    with pytest.raises(TypeError, match="algorithm must be a string"):
        algorithm_class(None)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("algorithm", "env_id", "expected"),
    [(SAC, "Pendulum-v1", "SAC"), (NAF, "Pendulum-v1", "NAF"), (DQN, "CartPole-v1", "DQN"), (DDPG, "Pendulum-v1", "TD3")],
)
def test_infer_algorithm_from_a_bare_policy(algorithm, env_id, expected):
    # DDPG's policies are TD3's: a bare one is inferred as TD3, the first in the registry's order
    model = algorithm("MlpPolicy", gym.make(env_id), learning_starts=0, device="cpu")
    assert infer_algorithm(model.policy) == expected

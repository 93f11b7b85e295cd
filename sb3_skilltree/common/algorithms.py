"""The one registry of the algorithms this package trains, loads and freezes into skills."""

from __future__ import annotations

from stable_baselines3 import DDPG, DQN, SAC, TD3
from stable_baselines3.common.base_class import BaseAlgorithm

from sb3_skilltree.naf import NAF

#: Algorithms by upper-case name, in the order a bare policy's algorithm is inferred.
ALGORITHMS: dict[str, type[BaseAlgorithm]] = {"TD3": TD3, "DDPG": DDPG, "SAC": SAC, "DQN": DQN, "NAF": NAF}


def algorithm_class(name: str) -> type[BaseAlgorithm]:
    """The algorithm class called ``name`` (case-insensitive: ``"ddpg"`` or ``"DDPG"``).

    :param name: an algorithm's name
    :raises ValueError: an unknown name, naming the known ones
    """
    if not isinstance(name, str) or name.upper() not in ALGORITHMS:
        raise ValueError(f"unknown algorithm {name!r}; known: {sorted(ALGORITHMS)}")
    return ALGORITHMS[name.upper()]

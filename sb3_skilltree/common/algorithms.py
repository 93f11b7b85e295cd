"""The algorithms the package trains, by name: the one registry."""

from __future__ import annotations

from stable_baselines3 import DDPG, DQN, SAC, TD3
from stable_baselines3.common.base_class import BaseAlgorithm

from sb3_skilltree.naf import NAF

#: Algorithm classes by upper-case name.
ALGORITHMS: dict[str, type[BaseAlgorithm]] = {"DDPG": DDPG, "TD3": TD3, "SAC": SAC, "NAF": NAF, "DQN": DQN}


def algorithm_class(name: str) -> type[BaseAlgorithm]:
    """The algorithm class called ``name``, in any case (``"ddpg"``, ``"NAF"``...).

    :param name: the algorithm's name
    :raises ValueError: unknown name (naming the known ones)
    """
    try:
        return ALGORITHMS[name.upper()]
    except (KeyError, AttributeError):
        raise ValueError(f"unknown algorithm {name!r}; known: {sorted(ALGORITHMS)}") from None

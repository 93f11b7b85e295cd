"""The algorithms this package trains and rebuilds skills with: the one registry, by upper-case name.

The one module of :mod:`sb3_skilltree.common` above :mod:`sb3_skilltree.naf` (it holds ``NAF``); the rest of
``common`` sits below everything (see ``docs/architecture.md``).
"""

from __future__ import annotations

from stable_baselines3 import DDPG, DQN, SAC, TD3
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.policies import BasePolicy

from sb3_skilltree.naf import NAF

#: The algorithms by upper-case name. The order matters to :func:`infer_algorithm`: DDPG's policies are TD3's,
#: so a bare TD3/DDPG policy is inferred as TD3.
ALGORITHMS: dict[str, type[BaseAlgorithm]] = {
    "TD3": TD3,
    "DDPG": DDPG,
    "SAC": SAC,
    "DQN": DQN,
    "NAF": NAF,
}


def algorithm_class(name: str) -> type[BaseAlgorithm]:
    """
    :param name: An algorithm's name, any case (``"ddpg"``, ``"TD3"``, ...)
    :return: Its class
    :raises TypeError: ``name`` is not a string
    :raises ValueError: an unknown name (naming the known ones)
    """
    if not isinstance(name, str):
        raise TypeError(f"algorithm must be a string, one of {sorted(ALGORITHMS)}, got {type(name).__name__} ({name!r})")
    try:
        return ALGORITHMS[name.upper()]
    except KeyError:
        raise ValueError(f"Unknown algorithm {name!r}; supported: {sorted(ALGORITHMS)}") from None


def infer_algorithm(policy: BasePolicy) -> str:
    """
    :param policy: An SB3 policy
    :return: The first algorithm of :data:`ALGORITHMS` whose ``policy_aliases`` hold its class (else the class name)
    """
    for name, algorithm in ALGORITHMS.items():
        if any(cls is type(policy) for cls in algorithm.policy_aliases.values()):
            return name
    return type(policy).__name__

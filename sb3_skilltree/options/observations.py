"""The meta-controller's observation with ``include_last_skill``: the env's, then a one-hot of the skill that ran last."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces


def extended_observation_space(space: spaces.Space, n_skills: int) -> spaces.Box:
    """
    :param space: The environment's observation space (a 1-D ``Box``)
    :param n_skills: Number of skills
    :return: The space of the observation followed by a one-hot of the last skill
    :raises TypeError: if the space is not a 1-D Box
    """
    if not isinstance(space, spaces.Box) or len(space.shape) != 1:
        raise TypeError(f"include_last_skill needs a 1-D Box observation space, got {space}")
    low = np.concatenate([space.low, np.zeros(n_skills, dtype=space.dtype)])
    high = np.concatenate([space.high, np.ones(n_skills, dtype=space.dtype)])
    return spaces.Box(low=low, high=high, dtype=space.dtype)  # type: ignore[arg-type]


def one_hot_rows(n_skills: int, dtype: Any) -> np.ndarray:
    """
    :param n_skills: Number of skills
    :param dtype: Observation dtype
    :return: ``n_skills + 1`` rows: the one-hots of each skill, then all zeros (no skill has run yet)
    """
    return np.concatenate([np.eye(n_skills, dtype=dtype), np.zeros((1, n_skills), dtype=dtype)])

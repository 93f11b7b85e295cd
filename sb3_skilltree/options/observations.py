"""The meta-controller's observation: the env's, then ``observation_extras`` read from the step's ``info``, then (with
``include_last_skill``) a one-hot of the skill that ran last."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from gymnasium import spaces

#: Bound on each info extra in the meta observation (a distance with no obstacle left is ``inf``).
EXTRA_CLIP = 100.0


def extended_observation_space(space: spaces.Space, n_skills: int, n_extras: int = 0) -> spaces.Box:
    """
    :param space: The environment's observation space (a 1-D ``Box``)
    :param n_skills: Number of skills (0: no one-hot of the last skill)
    :param n_extras: Number of info extras
    :return: The space of the observation followed by the extras (within ``+-EXTRA_CLIP``) and the one-hot
    :raises TypeError: if the space is not a 1-D Box
    """
    if not isinstance(space, spaces.Box) or len(space.shape) != 1:
        raise TypeError(f"include_last_skill and observation_extras need a 1-D Box observation space, got {space}")
    low = np.concatenate([space.low, np.full(n_extras, -EXTRA_CLIP), np.zeros(n_skills)]).astype(space.dtype)
    high = np.concatenate([space.high, np.full(n_extras, EXTRA_CLIP), np.ones(n_skills)]).astype(space.dtype)
    return spaces.Box(low=low, high=high, dtype=space.dtype)  # type: ignore[arg-type]


def meta_observation_space(
    space: spaces.Space, n_skills: int, include_last_skill: bool, extras: Sequence[str]
) -> spaces.Space:
    """
    :param space: The environment's observation space
    :param n_skills: Number of skills
    :param include_last_skill: Whether a one-hot of the last skill is appended
    :param extras: The info keys appended
    :return: The meta-controller's observation space (``space`` itself when nothing is appended)
    """
    if not (include_last_skill or extras):
        return space
    return extended_observation_space(space, n_skills if include_last_skill else 0, len(extras))


def one_hot_rows(n_skills: int, dtype: Any) -> np.ndarray:
    """
    :param n_skills: Number of skills
    :param dtype: Observation dtype
    :return: ``n_skills + 1`` rows: the one-hots of each skill, then all zeros (no skill has run yet)
    """
    return np.concatenate([np.eye(n_skills, dtype=dtype), np.zeros((1, n_skills), dtype=dtype)])


def check_extras(extras: Any) -> tuple[str, ...]:
    """
    :param extras: ``observation_extras`` as given
    :return: them as a tuple of info keys
    :raises TypeError: not a sequence of strings
    :raises ValueError: an empty or repeated key
    """
    if isinstance(extras, str) or not isinstance(extras, Sequence) or not all(isinstance(key, str) for key in extras):
        raise TypeError(f"observation_extras must be a list of info keys (strings), got {extras!r}")
    if any(not key for key in extras) or len(set(extras)) != len(extras):
        raise ValueError(f"observation_extras must be distinct non-empty info keys, got {list(extras)}")
    return tuple(extras)


def info_extras(info: Mapping[str, Any], keys: Sequence[str], dtype: Any) -> np.ndarray:
    """
    :param info: a step's (or a reset's) info
    :param keys: the info keys to read, each a number
    :param dtype: Observation dtype
    :return: their values, clipped to ``+-EXTRA_CLIP``
    :raises ValueError: a key the info lacks, naming it
    """
    missing = [key for key in keys if key not in info]
    if missing:
        raise ValueError(f"observation extra {missing[0]!r} is not in the env's info; the info has {sorted(info)}")
    return np.clip(np.array([float(info[key]) for key in keys]), -EXTRA_CLIP, EXTRA_CLIP).astype(dtype)

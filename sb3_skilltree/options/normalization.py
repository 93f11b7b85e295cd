"""Observation statistics a skill was trained with (VecNormalize's), carried in the skill and applied to its input."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecNormalize


@dataclass(frozen=True, eq=False)
class ObsNormalization:
    """
    Observation statistics a model was trained with (VecNormalize's ``obs_rms``), applied to its input as
    ``clip((obs - mean) / sqrt(var + epsilon), -clip_obs, clip_obs)`` cast to float32, like
    ``VecNormalize.normalize_obs``.

    :param mean: Running mean of the observations
    :param var: Running variance of the observations
    :param clip_obs: Bound on the normalised observation
    :param epsilon: Added to the variance to avoid dividing by zero
    """

    mean: np.ndarray
    var: np.ndarray
    clip_obs: float = 10.0
    epsilon: float = 1e-8

    def __post_init__(self) -> None:
        mean = np.asarray(self.mean, dtype=np.float64)
        var = np.asarray(self.var, dtype=np.float64)
        if mean.shape != var.shape:
            raise ValueError(f"Normalisation mean has shape {mean.shape} but var has shape {var.shape}")
        if not (np.all(np.isfinite(mean)) and np.all(np.isfinite(var)) and np.all(var >= 0)):
            raise ValueError("Normalisation mean/var must be finite and var >= 0")
        if not self.clip_obs > 0 or not self.epsilon >= 0:
            raise ValueError(f"Need clip_obs > 0 and epsilon >= 0, got {self.clip_obs} and {self.epsilon}")
        object.__setattr__(self, "mean", mean)
        object.__setattr__(self, "var", var)
        # Cached once: the per-step cost is one subtract, one multiply and one clip.
        object.__setattr__(self, "_inv_std", 1.0 / np.sqrt(var + self.epsilon))

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """
        :param obs: Raw observation (single or batched)
        :return: The normalised observation, float32
        """
        inv_std: np.ndarray = self._inv_std  # type: ignore[attr-defined]
        return np.clip((obs - self.mean) * inv_std, -self.clip_obs, self.clip_obs).astype(np.float32)

    @classmethod
    def from_vec_normalize(cls, vec_normalize: VecNormalize) -> ObsNormalization | None:
        """
        :param vec_normalize: The ``VecNormalize`` the model was trained under
        :return: Its observation statistics, or None when it does not normalise observations
        :raises TypeError: for dict observations, which skills do not support
        """
        if not isinstance(vec_normalize, VecNormalize):
            raise TypeError(f"Expected a VecNormalize, got {type(vec_normalize).__name__}")
        if not vec_normalize.norm_obs:
            return None
        if isinstance(vec_normalize.obs_rms, dict):
            raise TypeError("Skills support VecNormalize statistics of Box observations only, not dict observations")
        rms = vec_normalize.obs_rms
        return cls(rms.mean.copy(), rms.var.copy(), float(vec_normalize.clip_obs), float(vec_normalize.epsilon))

    def to_dict(self) -> dict[str, Any]:
        """:return: A JSON-able dict (``mean``, ``var`` as lists, ``clip_obs``, ``epsilon``)"""
        return {"mean": self.mean.tolist(), "var": self.var.tolist(), "clip_obs": self.clip_obs, "epsilon": self.epsilon}


def as_normalization(value: ObsNormalization | Mapping[str, Any] | None) -> ObsNormalization | None:
    """
    :param value: An ``ObsNormalization``, a mapping with keys ``mean``, ``var`` and optionally ``clip_obs``,
        ``epsilon``, or None
    :return: The corresponding ``ObsNormalization`` (or None)
    """
    if value is None or isinstance(value, ObsNormalization):
        return value
    if isinstance(value, Mapping):
        unknown = set(value) - {"mean", "var", "clip_obs", "epsilon"}
        if unknown or not {"mean", "var"} <= set(value):
            raise ValueError(f"normalization needs keys mean, var (and optionally clip_obs, epsilon), got {sorted(value)}")
        return ObsNormalization(**value)
    raise TypeError(f"normalization must be an ObsNormalization, a mapping or None, got {type(value).__name__}")

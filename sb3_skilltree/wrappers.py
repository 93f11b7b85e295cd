"""Gymnasium wrappers for training, usable from rl-zoo3 YAML through ``env_wrapper``."""

from __future__ import annotations

import math
import numbers
from typing import Any, SupportsFloat

import gymnasium as gym


class ScaleReward(gym.RewardWrapper):
    """
    Multiply every reward by a constant ``scale`` (reward scaling, as in rllab's DDPG ``scale_reward``).

    It changes what the learner sees, not the task: wrap it *outside* ``Monitor`` (as SB3's ``make_vec_env``
    and rl-zoo3 do with ``wrapper_class`` / ``env_wrapper``) so that the logged episode returns, and the
    returns ``evaluate_policy`` reports, stay unscaled. In rl-zoo3 YAML::

        env_wrapper:
          - sb3_skilltree.wrappers.ScaleReward:
              scale: 0.1

    :param env: Environment to wrap
    :param scale: Factor applied to each reward (finite and > 0, so the task's optimum is unchanged)
    """

    def __init__(self, env: gym.Env, scale: float = 1.0):
        if isinstance(scale, bool) or not isinstance(scale, numbers.Real):
            raise TypeError(f"`scale` must be a number, got {type(scale).__name__}")
        if not (math.isfinite(float(scale)) and scale > 0):
            raise ValueError(f"`scale` must be finite and > 0, got {scale}")
        super().__init__(env)
        self.scale: float = float(scale)

    def reward(self, reward: SupportsFloat) -> Any:
        """
        :param reward: The wrapped env's reward
        :return: ``scale * reward``
        """
        return self.scale * float(reward)

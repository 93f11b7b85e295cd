"""Gymnasium wrappers for training, usable from rl-zoo3 YAML through ``env_wrapper``."""

from __future__ import annotations

import math
from typing import Any, SupportsFloat

import gymnasium as gym

from sb3_skilltree.common.checks import check_number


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
    :raises TypeError: ``scale`` is not a number
    :raises ValueError: ``scale`` is not finite and > 0
    """

    def __init__(self, env: gym.Env, scale: float = 1.0):
        scale = check_number("scale", scale, 0.0, math.inf, low_open=True)
        super().__init__(env)
        self.scale: float = scale

    def reward(self, reward: SupportsFloat) -> Any:
        """
        :param reward: The wrapped env's reward
        :return: ``scale * reward``
        """
        return self.scale * float(reward)

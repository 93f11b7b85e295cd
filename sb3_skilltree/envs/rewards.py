"""Reward modes of the HalfCheetah courses: the paper's jump-reward variants (section 4.2).

Every mode reports the same components in ``info`` (zero where the mode does not use one), so that
Monitor/VecEnv code sees a fixed set of keys:

``reward_forward``  ``forward_reward_weight * dx/dt`` (HalfCheetah-v5's term)
``reward_ctrl``     ``-ctrl_cost_weight * ||action||^2`` (HalfCheetah-v5's term)
``reward_stand``    ``stand_bonus`` on each step the cheetah stands stably on top of an obstacle
``reward_jump``     ``jump_reward_weight * max(v_z, 0)`` while the torso is near the next obstacle
``reward_clear``    ``clear_reward`` for each obstacle cleared on this step
``reward_finish``   ``finish_bonus`` on the step the course is finished (``is_success`` first holds)
``reward_flip``     ``-flip_penalty`` on each step the cheetah is flipped (every mode; 0 by default)

The modes:

``"dense"``      forward progress minus control cost: exactly HalfCheetah-v5's reward (the default)
``"box_bonus"``  dense + ``reward_stand`` (paper variant 1: large reward for standing stable on the box)
``"jump"``       dense + ``reward_jump`` (paper variant 2: reward upward motion near the obstacle)
``"no_torque"``  ``reward_forward`` alone (paper variant 3: the joint-torque penalty removed)
``"sparse"``     ``reward_clear`` alone (paper variant 4: reward only for clearing obstacles)
``"task"``       ``reward_forward + reward_clear + reward_finish``: the course's task (for a meta-controller)
"""

from __future__ import annotations

from dataclasses import dataclass

REWARD_MODES = ("dense", "box_bonus", "jump", "no_torque", "sparse", "task")

# Which components each mode sums: (forward, ctrl, stand, jump, clear, finish).
_MODE_MASKS = {
    "dense": (1.0, 1.0, 0.0, 0.0, 0.0, 0.0),
    "box_bonus": (1.0, 1.0, 1.0, 0.0, 0.0, 0.0),
    "jump": (1.0, 1.0, 0.0, 1.0, 0.0, 0.0),
    "no_torque": (1.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    "sparse": (0.0, 0.0, 0.0, 0.0, 1.0, 0.0),
    "task": (1.0, 0.0, 0.0, 0.0, 1.0, 1.0),
}


def check_reward_mode(reward_mode: str) -> None:
    """Raise ``ValueError`` naming the allowed modes unless ``reward_mode`` is one of them."""
    if reward_mode not in _MODE_MASKS:
        raise ValueError(f"unknown reward_mode {reward_mode!r}; allowed: {', '.join(map(repr, REWARD_MODES))}")


@dataclass(frozen=True)
class RewardWeights:
    """Scales of the shaping terms (the HalfCheetah-v5 weights stay in the env's own kwargs).

    :param stand_bonus: reward per step standing stably on an obstacle (``"box_bonus"``)
    :param jump_reward_weight: weight of the upward torso velocity near an obstacle (``"jump"``)
    :param clear_reward: reward for each obstacle cleared (``"sparse"``, ``"task"``)
    :param finish_bonus: reward on the step the course is finished (``"task"``)
    :param flip_penalty: subtracted on each step the cheetah is flipped, in every mode (HalfCheetah has no
        alive bonus, so with ``terminate_when_flipped`` alone an early flip costs a weak agent nothing)
    """

    stand_bonus: float = 5.0
    jump_reward_weight: float = 2.0
    clear_reward: float = 100.0
    flip_penalty: float = 0.0
    finish_bonus: float = 100.0


class CourseReward:
    """Composes a mode's reward from the per-step quantities the env measures.

    :param reward_mode: one of :data:`REWARD_MODES`
    :param weights: scales of the shaping terms
    """

    def __init__(self, reward_mode: str, weights: RewardWeights) -> None:
        check_reward_mode(reward_mode)
        self.reward_mode = reward_mode
        self.weights = weights
        self._mask = _MODE_MASKS[reward_mode]

    def __call__(
        self,
        reward_forward: float,
        ctrl_cost: float,
        standing: bool,
        upward_velocity: float,
        newly_cleared: int,
        info: dict[str, object],
        flipped: bool = False,
        finished: bool = False,
    ) -> float:
        """The reward; its components are written into ``info``.

        :param reward_forward: ``forward_reward_weight * x_velocity``
        :param ctrl_cost: ``ctrl_cost_weight * ||action||^2`` (positive)
        :param standing: whether the cheetah stands stably on top of an obstacle
        :param upward_velocity: torso z velocity when near the next obstacle, else 0
        :param newly_cleared: obstacles cleared on this step
        :param info: the step's info dict, receiving ``reward_forward``, ``reward_ctrl``, ``reward_stand``,
            ``reward_jump``, ``reward_clear``, ``reward_finish`` and ``reward_flip``
        :param flipped: whether the cheetah is flipped (for ``reward_flip``)
        :param finished: whether the course is finished on this step (for ``reward_finish``)
        """
        weights = self.weights
        reward_stand = weights.stand_bonus if standing else 0.0
        reward_jump = weights.jump_reward_weight * upward_velocity if upward_velocity > 0.0 else 0.0
        reward_clear = weights.clear_reward * newly_cleared
        info["reward_forward"] = reward_forward
        info["reward_ctrl"] = -ctrl_cost
        info["reward_stand"] = reward_stand
        info["reward_jump"] = reward_jump
        info["reward_clear"] = reward_clear
        reward_finish = weights.finish_bonus if finished else 0.0
        info["reward_finish"] = reward_finish
        reward_flip = -weights.flip_penalty if flipped else 0.0
        info["reward_flip"] = reward_flip
        m_forward, m_ctrl, m_stand, m_jump, m_clear, m_finish = self._mask
        # Sum in HalfCheetah-v5's order (forward - ctrl first) so "dense" is bit-identical to it.
        reward = (
            m_forward * reward_forward
            - m_ctrl * ctrl_cost
            + m_stand * reward_stand
            + m_jump * reward_jump
            + m_clear * reward_clear
            + m_finish * reward_finish
            + reward_flip
        )
        return float(reward)

"""Course settings shared by the experiments' definitions (:mod:`sb3_skilltree.experiments.configs`,
:mod:`sb3_skilltree.experiments.box`)."""

from __future__ import annotations

from typing import Any

#: Reward variants the paper tried for the jumping skill (section 5.2): dense forward reward, a bonus for
#: standing on the box, a reward for jumping, no torque penalty, sparse rewards for getting onto the box.
JUMP_REWARD_MODES = ("dense", "box_bonus", "jump", "no_torque", "sparse")
#: The course settings the shipped skills and flat baselines trained with (a flip ends the episode, -20 per flip).
TRAIN_KWARGS: dict[str, Any] = {"terminate_when_flipped": True, "flip_penalty": 20.0}
#: Short runs: start learning after 2k random steps instead of the zoo files' 5k-10k.
SHORT_RUN: dict[str, Any] = {"learning_starts": 2000}

#: What NAF's walker trains with besides its course's NAF entry (HalfCheetah-v5's): a run fine-tuning it keeps the
#: network (so that the weights fit), the updates per step and the learner's reward scale.
NAF_WALKER: dict[str, Any] = {
    "policy_kwargs": {"net_arch": [400, 300], "batch_norm": True},
    "gradient_steps": 2,
    "env_wrapper": [{"sb3_skilltree.wrappers.ScaleReward": {"scale": 0.1}}],
}

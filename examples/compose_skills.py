"""Compose the shipped walk and jump skills with a DQN meta-controller (h-DQN with SMDP-exact targets).

python examples/compose_skills.py --meta-steps 4000
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np
from stable_baselines3 import DQN

import sb3_skilltree  # noqa: F401  (registers the SkillTree/* courses)
from sb3_skilltree import OptionsWrapper, Skill, SMDPReplayBuffer, load_skill
from sb3_skilltree.common.paths import pretrained_skill
from sb3_skilltree.evaluation import evaluate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--meta-steps", type=int, default=4_000, help="DQN training steps (one step = one skill run)")
    parser.add_argument("--episodes", type=int, default=3, help="evaluation episodes")
    args = parser.parse_args()

    skills = [load_skill(pretrained_skill("walk")), load_skill(pretrained_skill("jump"))]
    course = gym.make("SkillTree/CheetahSteps-v0", terminate_when_flipped=True, flip_penalty=20.0)
    # Each DQN action runs one skill for up to 10 low-level steps; the buffer discounts by gamma^N.
    options = OptionsWrapper(course, skills, option_steps=10, gamma=0.99)
    meta = DQN(
        "MlpPolicy",
        options,
        gamma=0.99,
        learning_starts=min(200, args.meta_steps - 1),
        replay_buffer_class=SMDPReplayBuffer,
        replay_buffer_kwargs={"gamma": 0.99},
        seed=0,
    )
    meta.learn(args.meta_steps)

    # The trained meta-controller is itself a skill: one low-level controller that a higher tree can pick.
    tree = Skill.from_options(meta, options, "steps_tree", max_steps=1000)

    def act(obs: np.ndarray) -> np.ndarray:
        return tree.predict(obs, deterministic=True)[0]

    stats = evaluate(gym.make("SkillTree/CheetahSteps-v0"), act, args.episodes, 0, on_episode_start=tree.reset)
    cleared = np.mean([s.obstacles_cleared for s in stats])
    print(f"tree over {[s.name for s in skills]}: {cleared:.2f} of 3 steps cleared over {args.episodes} episodes")


if __name__ == "__main__":
    main()

"""Train NAF on a course, freeze it into a skill file and act with it: the library API in a few lines.

python examples/naf_skill.py --steps 20000
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np
from stable_baselines3.common.noise import NormalActionNoise

import sb3_skilltree  # noqa: F401  (registers the SkillTree/* courses)
from sb3_skilltree import NAF, Skill, load_skill, save_skill
from sb3_skilltree.evaluation import evaluate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=20_000, help="training steps")
    parser.add_argument("--learning-starts", type=int, default=2_000, help="random steps before the first update")
    parser.add_argument("--episodes", type=int, default=3, help="evaluation episodes")
    parser.add_argument("--out", default="walk_naf.skill.pt", help="the skill file")
    args = parser.parse_args()

    env = gym.make("SkillTree/CheetahWalk-v0", terminate_when_flipped=True, flip_penalty=20.0)
    noise = NormalActionNoise(np.zeros(6), 0.1 * np.ones(6))
    model = NAF("MlpPolicy", env, learning_starts=args.learning_starts, action_noise=noise, seed=0)
    model.learn(args.steps)

    # A skill file is weights + JSON: loading it never runs code (unlike an SB3 .zip).
    save_skill(Skill(model, "walk_naf", max_steps=10), args.out, course="SkillTree/CheetahWalk-v0", steps=args.steps)
    skill = load_skill(args.out)

    def act(obs: np.ndarray) -> np.ndarray:
        return skill.predict(obs, deterministic=True)[0]

    stats = evaluate(gym.make("SkillTree/CheetahWalk-v0"), act, args.episodes, 0)
    print(f"{args.out}: mean return {np.mean([s.episode_return for s in stats]):.1f} over {args.episodes} episodes")


if __name__ == "__main__":
    main()

"""The paper's open slope question with the policy held fixed: one walker, the slope with and without a run-up.

The paper found training on the slope much better with a run-up (its Fig 6) and asked whether that comes from
momentum on the slope or from the easy flat part adding reward. With the same frozen skill on both courses, a
difference on the ramp itself can only come from how the cheetah arrives there. Per course: total return, the
reward per step and the return while the torso is on the ramp (foot to top), and how often the top is reached::

    python benchmarks/slope_run_up.py sb3_skilltree/pretrained/walk.skill.pt --episodes 20
"""

from __future__ import annotations

import argparse
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch as th

import sb3_skilltree  # noqa: F401  (registers SkillTree/*)
from sb3_skilltree.evaluation import bootstrap_ci, evaluate
from sb3_skilltree.experiments.training import course_section
from sb3_skilltree.options import load_skill

COURSES = ("SkillTree/CheetahSlope-v0", "SkillTree/CheetahSlopeRunUp-v0")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("skill", type=Path, help="a skill file (.skill.pt)")
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--seed", type=int, default=10_000, help="first evaluation seed")
    args = parser.parse_args()
    th.set_num_threads(1)
    skill = load_skill(args.skill)
    print(f"skill {skill.name!r}, {args.episodes} episodes per course, seeds {args.seed}..; mean [95 % bootstrap CI]")
    print("| course | return | reward / step on the ramp | return on the ramp | steps on the ramp | top reached |")
    print("|---|---|---|---|---|---|")
    for course in COURSES:
        env = gym.make(course)
        stats = evaluate(env, lambda obs: skill.predict(obs)[0], args.episodes, args.seed, skill.reset, course_section(env))
        columns = [
            [s.episode_return for s in stats],
            [s.section_reward_per_step for s in stats],
            [s.section_return for s in stats],
            [float(s.section_steps) for s in stats],
            [float(s.obstacles_cleared) for s in stats],
        ]
        cells = [f"{np.mean(c):.2f} [{low:.2f}, {high:.2f}]" for c in columns for low, high in [bootstrap_ci(c)]]
        print(f"| {course} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()

"""Where a controller spends its steps on SkillTree/CheetahSteps-v1: steps and speed by part of the course.

    python benchmarks/time_by_region.py                                   # hand-over rule, flat_ddpg_v1, tree_v1
    python benchmarks/time_by_region.py --controllers rule jump_v1 --episodes 100 --seed 20000

Each step is put in the part of the course the cheetah is in when it starts (the hand-over rule's distances):

- ``run-in``: the nose more than 3.5 m before the first obstacle;
- ``tall box``: from the nose 3.5 m before a tall box to the torso's rear 1.5 m past it (where the rule runs the jumper);
- ``after tall``: the rear 1.5-4 m past a tall box (where the walker gets back up to speed);
- ``low box``: the nose 1 m before a low box to the rear 1 m past it;
- ``flat``: the rest.

Printed per controller: the mean steps per episode in each part, the metres covered there and the speed (m/s), and
how the episodes end (success, out of time, flipped; how far short of the finish line the episodes out of time
stopped, and the part of the course where the flipped ones flipped). Whole episodes on the layouts of reset seeds
``--seed`` on.
"""

from __future__ import annotations

import argparse
from collections import Counter, defaultdict
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from hand_over_gates import Controller, HandOver, alone

import sb3_skilltree  # noqa: F401  (registers SkillTree/*)
from sb3_skilltree.options import Skill
from sb3_skilltree.options.run_up import NOSE_OFFSET, TORSO_HALF_LENGTH, before_hand_over, past_hand_back
from sb3_skilltree.video import resolve_skill

PARTS = ("run-in", "tall box", "after tall", "low box", "flat")


def part_of(course: Any, min_height: float, distance: float, hand_back_past: float) -> str:
    """The part of the course the torso is in (see the module docstring)."""
    x = float(course.data.qpos[0])
    obstacles = list(zip(course.obstacles, course.obstacle_heights, strict=True))
    if before_hand_over(x, min(obstacle.x for obstacle, _ in obstacles), distance):
        return "run-in"
    tall = [obstacle for obstacle, height in obstacles if height >= min_height]
    if any(not before_hand_over(x, o.x, distance) and not past_hand_back(x, o.end, hand_back_past) for o in tall):
        return "tall box"
    if any(past_hand_back(x, o.end, hand_back_past) and not past_hand_back(x, o.end, 4.0) for o in tall):
        return "after tall"
    low = [obstacle for obstacle, height in obstacles if height < min_height]
    if any(x + NOSE_OFFSET > o.x - 1.0 and x - TORSO_HALF_LENGTH < o.end + 1.0 for o in low):
        return "low box"
    return "flat"


def measure(env: gym.Env, controller: Controller, seeds: range, args: argparse.Namespace) -> dict[str, Any]:
    """Steps and metres per part over the episodes, and how they ended."""
    act, reset, observe = controller
    steps, ends, flipped_in = Counter[str](), Counter[str](), Counter[str]()
    metres: defaultdict[str, float] = defaultdict(float)
    short: list[float] = []  # metres still to the finish line when an episode ran out of time
    for seed in seeds:
        obs, info = env.reset(seed=seed)
        reset()
        observe(obs, info)
        course = env.unwrapped
        done = False
        while not done:
            part = part_of(course, args.min_height, args.distance, args.hand_back_past)
            x = float(course.data.qpos[0])  # type: ignore[attr-defined]
            obs, _, terminated, truncated, info = env.step(act(obs, course))
            observe(obs, info)
            steps[part] += 1
            metres[part] += float(course.data.qpos[0]) - x  # type: ignore[attr-defined]
            done = terminated or truncated
        end = "success" if info["is_success"] else "flipped" if info["flipped"] else "out of time"
        ends[end] += 1
        if end == "flipped":
            flipped_in[part] += 1  # the part its last step started in
        if end == "out of time":
            short.append(float(course.finish_x) - float(course.data.qpos[0]))  # type: ignore[attr-defined]
    step_seconds = float(env.unwrapped.dt)  # type: ignore[attr-defined]
    return {
        "steps": steps,
        "metres": metres,
        "ends": ends,
        "short": short,
        "flipped_in": flipped_in,
        "episodes": len(seeds),
        "step_seconds": step_seconds,
    }


def format_ends(name: str, figures: dict[str, Any]) -> str:
    """How the episodes ended, with how far short of the finish line the ones out of time stopped."""
    ends = figures["ends"]
    line = f"{name}: " + ", ".join(f"{ends[end]} {end}" for end in ("success", "out of time", "flipped"))
    if figures["short"]:
        low, mid, high = np.percentile(figures["short"], [25, 50, 75])
        line += f" (out of time {mid:.1f} m short of the finish, quartiles {low:.1f}-{high:.1f})"
    if figures["flipped_in"]:
        line += "; flipped in: " + ", ".join(
            f"{part} {figures['flipped_in'][part]}" for part in PARTS if figures["flipped_in"][part]
        )
    return line


def format_rows(name: str, figures: dict[str, Any]) -> list[str]:
    """Markdown rows: one per part of the course."""
    episodes = figures["episodes"]
    rows = []
    for part in PARTS:
        steps, metres = figures["steps"][part], figures["metres"][part]
        speed = metres / (steps * figures["step_seconds"]) if steps else float("nan")
        rows.append(f"| {name} | {part} | {steps / episodes:.1f} | {metres / episodes:.2f} | {speed:.2f} |")
    return rows


def controller_of(name: str, walk: Skill, jump: Skill, args: argparse.Namespace) -> Controller:
    """``rule`` (the hand-over rule over ``--walk`` and ``--jump``), or a shipped skill's name or a skill file alone."""
    if name == "rule":
        rule = HandOver(walk, jump, args.min_height, args.distance, args.hand_back_past)
        return rule.act, rule.reset, lambda obs, info: None
    return alone(resolve_skill(name))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--controllers", nargs="+", default=["rule", "flat_ddpg_v1", "tree_v1"])
    parser.add_argument("--walk", default="walk_v1", help="the rule's walker: a shipped skill's name or a skill file")
    parser.add_argument("--jump", default="jump_v1", help="the rule's jumper: a shipped skill's name or a skill file")
    parser.add_argument("--episodes", type=int, default=50, help="layouts")
    parser.add_argument("--seed", type=int, default=10_000, help="first layout's reset seed (the demo's: 10000)")
    parser.add_argument("--min-height", type=float, default=0.4, help="a box at least this tall (m) is a tall box")
    parser.add_argument("--distance", type=float, default=3.5, help="the rule's hand-over distance before a tall box (m)")
    parser.add_argument("--hand-back-past", type=float, default=1.5, help="the rule's hand-back distance past it (m)")
    args = parser.parse_args()
    if args.episodes < 1:
        parser.error(f"--episodes must be >= 1, got {args.episodes}")

    th.set_num_threads(1)
    walk, jump = resolve_skill(args.walk), resolve_skill(args.jump)
    env = gym.make("SkillTree/CheetahSteps-v1")
    seeds = range(args.seed, args.seed + args.episodes)
    print(f"SkillTree/CheetahSteps-v1, layouts {seeds.start}-{seeds.stop - 1}")
    print("| controller | part | steps per episode | metres per episode | speed (m/s) |\n|---|---|---|---|---|")
    endings = []
    for name in args.controllers:
        figures = measure(env, controller_of(name, walk, jump, args), seeds, args)
        print("\n".join(format_rows(name, figures)), flush=True)
        endings.append(format_ends(name, figures))
    print("\n".join(endings))


if __name__ == "__main__":
    main()

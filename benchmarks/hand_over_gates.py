"""The gates of a course that needs a jump: the walker alone, the jumper alone, and the walker handing over to the
jumper before each tall box and taking back after it (the hand-over a meta-controller will use).

    python benchmarks/hand_over_gates.py                      # the shipped walk_v1 and jump_v1 (trees/steps_v1.yml)
    python benchmarks/hand_over_gates.py --walk runs/trees/steps_v1/walk-<hash>.skill.pt --jump jump_v1
    python benchmarks/hand_over_gates.py --tree runs/trees/steps_v1_tree/tree-<hash>.skill.pt  # and a tree alone

Whole episodes on held-out layouts (seeds from ``--seed``, never used in training), each figure with its 95 %
bootstrap interval: the share of tall and of low boxes cleared (over all boxes of all episodes), the success rate
(finish line crossed upright within the step limit), the flip rate and, over successful episodes, the steps to the
finish. Then the gates of the course-and-jumper issue, each marked PASS or FAIL.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th

import sb3_skilltree  # noqa: F401  (registers SkillTree/*)
from sb3_skilltree.common.bootstrap import bootstrap_ci
from sb3_skilltree.options import Skill
from sb3_skilltree.options.run_up import before_hand_over, past_hand_back
from sb3_skilltree.video import resolve_skill

#: A controller: (observation, the course) -> action, a reset called at each episode's start, and what it is shown
#: after each step (``Skill.observe``: a tree's termination conditions read it).
Controller = tuple[Callable[[np.ndarray, Any], np.ndarray], Callable[[], None], Callable[[Any, dict[str, Any]], None]]


@dataclass
class Episode:
    """What one episode of a controller gave."""

    tall: int = 0
    tall_cleared: int = 0
    low: int = 0
    low_cleared: int = 0
    success: bool = False
    flipped: bool = False
    steps: int = 0


def alone(skill: Skill) -> Controller:
    """The skill (or a tree) acting on every step."""

    def act(obs: np.ndarray, course: Any) -> np.ndarray:
        return skill.predict(obs, deterministic=True)[0]

    return act, skill.reset, skill.observe


class HandOver:
    """The walker runs; the jumper takes over when the nose is ``distance`` m before the next tall box and hands back
    once the torso's rear is ``hand_back_past`` m past it (as ``RunUp`` trains it).

    :param walk: the walker
    :param jump: the jumper
    :param min_height: a box at least this tall (m) is handed over for
    :param distance: the hand-over distance (m)
    :param hand_back_past: the hand-back distance past the box's far end (m)
    """

    def __init__(self, walk: Skill, jump: Skill, min_height: float, distance: float, hand_back_past: float) -> None:
        self.walk, self.jump = walk, jump
        self.min_height, self.distance, self.hand_back_past = min_height, distance, hand_back_past

    def reset(self) -> None:
        self.walk.reset()
        self.jump.reset()

    def act(self, obs: np.ndarray, course: Any) -> np.ndarray:
        x = float(course.data.qpos[0])
        active = any(
            height >= self.min_height
            and not before_hand_over(x, obstacle.x, self.distance)
            and not past_hand_back(x, obstacle.end, self.hand_back_past)
            for obstacle, height in zip(course.obstacles, course.obstacle_heights, strict=True)
        )
        return (self.jump if active else self.walk).predict(obs, deterministic=True)[0]


def run_episode(env: gym.Env, controller: Controller, seed: int, min_height: float) -> Episode:
    """One whole episode of ``controller`` on the layout of ``seed``."""
    act, reset, observe = controller
    obs, info = env.reset(seed=seed)
    reset()
    observe(obs, info)
    course = env.unwrapped
    heights = list(course.obstacle_heights)  # type: ignore[attr-defined]
    episode = Episode(tall=sum(h >= min_height for h in heights), low=sum(h < min_height for h in heights))
    done = False
    while not done:
        obs, _, terminated, truncated, info = env.step(act(obs, course))
        observe(obs, info)
        episode.steps += 1
        done = terminated or truncated
    cleared = heights[: int(info["obstacles_cleared"])]
    episode.tall_cleared = sum(h >= min_height for h in cleared)
    episode.low_cleared = sum(h < min_height for h in cleared)
    episode.success, episode.flipped = bool(info["is_success"]), bool(info["flipped"])
    return episode


def summary(episodes: list[Episode]) -> dict[str, tuple[float, float, float]]:
    """Mean and 95 % bootstrap interval of each figure (box shares resampled by episode)."""

    def ci(values: list[float]) -> tuple[float, float, float]:
        if not values:
            return (float("nan"), float("nan"), float("nan"))
        return (float(np.mean(values)), *bootstrap_ci(values))

    def share(cleared: str, total: str) -> tuple[float, float, float]:
        # A ratio of sums, resampled by episode: the mean of per-episode counts over the mean of totals.
        counts = np.array([[getattr(e, cleared), getattr(e, total)] for e in episodes], dtype=float)
        rng = np.random.default_rng(0)
        index = rng.integers(0, len(counts), size=(2000, len(counts)))
        totals = counts[index, 1].sum(axis=1)
        ratios = counts[index, 0].sum(axis=1) / np.where(totals > 0, totals, np.nan)
        low, high = np.nanquantile(ratios, [0.025, 0.975])
        return (float(counts[:, 0].sum() / max(counts[:, 1].sum(), 1)), float(low), float(high))

    return {
        "tall boxes cleared": share("tall_cleared", "tall"),
        "low boxes cleared": share("low_cleared", "low"),
        "success": ci([float(e.success) for e in episodes]),
        "flips": ci([float(e.flipped) for e in episodes]),
        "steps to finish": ci([float(e.steps) for e in episodes if e.success]),
    }


def format_table(rows: dict[str, dict[str, tuple[float, float, float]]], episodes: int) -> str:
    """A markdown table: one row per controller, ``mean [low, high]`` per figure."""
    columns = list(next(iter(rows.values())))
    lines = [f"| controller ({episodes} layouts) | " + " | ".join(columns) + " |", "|---" * (len(columns) + 1) + "|"]
    for name, figures in rows.items():
        cells = [f"{mean:.2f} [{low:.2f}, {high:.2f}]" for mean, low, high in figures.values()]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def gates(rows: dict[str, dict[str, tuple[float, float, float]]]) -> list[tuple[str, bool]]:
    """The issue's gates on the measured figures."""
    walk, jump, rule = rows["walk alone"], rows["jump alone"], rows["hand-over rule"]
    best_single = max(walk["success"][0], jump["success"][0])
    jumper_worse = (
        jump["success"][0] < rule["success"][0]
        or jump["low boxes cleared"][0] < rule["low boxes cleared"][0]
        or jump["steps to finish"][0] > rule["steps to finish"][0]
    )
    return [
        (
            f"walk alone clears <= 30 % of tall boxes ({walk['tall boxes cleared'][0]:.2f})",
            walk["tall boxes cleared"][0] <= 0.30,
        ),
        (
            f"hand-over clears >= 70 % of tall boxes ({rule['tall boxes cleared'][0]:.2f}) with <= 15 % flips "
            f"({rule['flips'][0]:.2f})",
            rule["tall boxes cleared"][0] >= 0.70 and rule["flips"][0] <= 0.15,
        ),
        (
            f"hand-over success beats the best single skill's by >= 0.25 ({rule['success'][0]:.2f} vs {best_single:.2f})",
            rule["success"][0] - best_single >= 0.25,
        ),
        ("the jumper alone is worse somewhere (success, low boxes or time)", bool(jumper_worse)),
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--walk", default="walk_v1", help="the walker: a shipped skill's name or a skill file")
    parser.add_argument("--jump", default="jump_v1", help="the jumper: a shipped skill's name or a skill file")
    parser.add_argument("--course", default="SkillTree/CheetahSteps-v1")
    parser.add_argument("--env-kwargs", type=json.loads, default={}, help="JSON dict for gymnasium.make")
    parser.add_argument("--episodes", type=int, default=100, help="held-out layouts")
    parser.add_argument("--seed", type=int, default=20_000, help="first layout seed (training never used 20000+)")
    parser.add_argument("--min-height", type=float, default=0.4, help="a box at least this tall (m) is a tall box")
    parser.add_argument("--distance", type=float, default=3.5, help="hand-over distance before a tall box (m)")
    parser.add_argument("--hand-back-past", type=float, default=1.5, help="hand-back distance past a tall box (m)")
    parser.add_argument("--tree", nargs="*", default=[], help="also evaluate these trees (skill files) alone")
    parser.add_argument("--json", type=Path, default=None, help="also write the figures here")
    args = parser.parse_args()

    th.set_num_threads(1)
    walk, jump = resolve_skill(args.walk), resolve_skill(args.jump)
    env = gym.make(args.course, **args.env_kwargs)
    rule = HandOver(walk, jump, args.min_height, args.distance, args.hand_back_past)
    controllers: dict[str, Controller] = {
        "walk alone": alone(walk),
        "jump alone": alone(jump),
        "hand-over rule": (rule.act, rule.reset, lambda obs, info: None),
    }
    for path in args.tree:
        controllers[f"tree {Path(path).name}"] = alone(resolve_skill(path))
    rows = {}
    for name, controller in controllers.items():
        episodes = [run_episode(env, controller, args.seed + i, args.min_height) for i in range(args.episodes)]
        rows[name] = summary(episodes)
    print(f"{args.course} {args.env_kwargs}, layouts {args.seed}-{args.seed + args.episodes - 1}")
    print(format_table(rows, args.episodes))
    for text, passed in gates(rows):
        print(f"{'PASS' if passed else 'FAIL'}  {text}")
    if args.json is not None:
        args.json.write_text(json.dumps({"rows": rows, "gates": gates(rows), "args": vars(args)}, indent=2, default=str))


if __name__ == "__main__":
    main()

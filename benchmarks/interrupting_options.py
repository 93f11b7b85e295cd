"""Interrupting options (Sutton, Precup and Singh 1999, section 7) on a shipped tree: does it measure better?

A tree normally lets its running option go on until the option's termination condition fires or its step budget is
spent. Interrupted, it asks its meta-controller at every low-level step (once the option has run ``--min-steps``)
which child it would pick now (its observation then names the running option as the last skill, as it would at
the option's end), and switches when that is another child. The tree's DQN was trained only at its decision
points, so this is the question of whether its Q-values hold between them. Every controller plays the same seeded
layouts (``EVAL_SEED``, ``EVAL_SEED + 1``, ...); the success margin against the tree as it is is paired by layout.

Example::

    python benchmarks/interrupting_options.py --tree tree_v1 --min-steps 10 40 --episodes 100
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np
import torch as th

from sb3_skilltree.common.paths import pretrained_skill
from sb3_skilltree.evaluation import format_summary_table, summarize
from sb3_skilltree.experiments.paired import paired_difference
from sb3_skilltree.experiments.training import evaluate_actor
from sb3_skilltree.options import Skill, load_skill


class InterruptingTree(Skill):
    """A meta-skill that also ends its running option where its model now prefers another child.

    Set ``min_steps`` (low-level steps an option runs before it may be interrupted) after turning a loaded tree
    into one: ``tree.__class__ = InterruptingTree``.
    """

    min_steps: int = 1

    def _due(self, obs: np.ndarray, rows: np.ndarray) -> np.ndarray:
        due = super()._due(obs, rows)
        running = np.setdiff1d(rows, due)
        running = running[self._state.steps[running] >= self.min_steps]
        if len(running) == 0:
            return due
        preferred = self._choices(obs[np.searchsorted(rows, running)], running, deterministic=True)
        return np.union1d(due, running[preferred != self._state.child[running]])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tree", default="tree_v1", help="a shipped tree's name or a skill file")
    parser.add_argument("--env", default="SkillTree/CheetahSteps-v1", help="the course")
    parser.add_argument("--min-steps", type=int, nargs="+", default=[10, 40], help="steps before an option may end")
    parser.add_argument("--episodes", type=int, default=100, help="layouts per controller")
    args = parser.parse_args()
    if any(k < 1 for k in args.min_steps):
        parser.error(f"--min-steps must be integers >= 1, got {args.min_steps}")
    th.set_num_threads(1)
    path = args.tree if args.tree.endswith(".skill.pt") else pretrained_skill(args.tree)
    env = gym.make(args.env)
    rows, successes = {}, {}
    for min_steps in [None, *args.min_steps]:
        tree = load_skill(path)
        if not tree.is_meta:
            parser.error(f"--tree {args.tree}: not a tree (a meta-skill)")
        label = "as it is" if min_steps is None else f"interrupting after {min_steps} steps"
        if min_steps is not None:
            tree.__class__ = InterruptingTree
            tree.min_steps = min_steps  # type: ignore[attr-defined]
        stats, _ = evaluate_actor(tree, env, args.episodes)
        rows[label], successes[label] = summarize(stats), np.array([[float(e.success) for e in stats]])
    print(format_summary_table(rows, args.episodes))
    base = successes.pop("as it is")
    for label, scores in successes.items():
        point, low, high = paired_difference(scores, base)
        print(f"success {label} minus as it is, paired by layout: {point:+.2f} [{low:+.2f}, {high:+.2f}]")


if __name__ == "__main__":
    main()

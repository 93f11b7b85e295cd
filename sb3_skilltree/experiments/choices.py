"""Which skill a tree runs where: low-level steps per child, binned by where the cheetah is relative to the boxes.

A tree's evaluation episodes are watched step by step (:class:`ChoiceMap` wraps the tree's ``observe``, which every
runner calls after each step, while the child that acted is still the active one). Each step falls in one place:

- ``low box``: the cheetah is at a low box (its nose at most 0.5 m before the near face, its rear not past the far
  end), wherever the next tall box is;
- else by the distance from the nose to the next tall box's near face (negative above it): ``0-1 m``, ``1-2.5 m``,
  ``2.5-5 m``, ``> 5 m``;
- ``past the tall boxes``: the rear is past the last tall box's far end.

"Tall" is :data:`~sb3_skilltree.evaluation.TALL_BOX_HEIGHT` or more, as in the evaluation figures.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from sb3_skilltree.envs.course import NOSE_OFFSET, TORSO_HALF_LENGTH
from sb3_skilltree.evaluation import TALL_BOX_HEIGHT
from sb3_skilltree.options import Skill

#: Upper edges (m) of the distance bins to the next tall box; the last bin is open.
DISTANCE_EDGES = (1.0, 2.5, 5.0)
PLACES = ("0-1 m", "1-2.5 m", "2.5-5 m", "> 5 m", "low box", "past the tall boxes")
#: How far before a low box's near face the nose counts as at the box (m).
LOW_BOX_MARGIN = 0.5


def place_of(x: float, obstacles: list[tuple[float, float, float]]) -> int:
    """The index in :data:`PLACES` of a torso at ``x``.

    :param x: torso x (m)
    :param obstacles: ``(near face x, far end x, height)`` of the layout's obstacles, in course order
    """
    nose, rear = x + NOSE_OFFSET, x - TORSO_HALF_LENGTH
    for start, end, height in obstacles:
        if height < TALL_BOX_HEIGHT and nose >= start - LOW_BOX_MARGIN and rear <= end:
            return PLACES.index("low box")
    for start, end, height in obstacles:
        if height >= TALL_BOX_HEIGHT and rear <= end:
            return int(np.searchsorted(DISTANCE_EDGES, start - nose, side="right"))
    return PLACES.index("past the tall boxes")


class ChoiceMap:
    """Counts the low-level steps each child of ``tree`` runs in each place of :data:`PLACES`.

    Pass :meth:`start` where the tree's ``reset`` would go and :meth:`observe` where its ``observe`` would (they call
    them), e.g. as ``evaluate``'s ``on_episode_start`` and ``observe``.

    :param env: the course the tree runs on (its obstacles and heights are read at each reset)
    :param tree: a meta-skill
    :raises ValueError: ``tree`` has no children
    """

    def __init__(self, env: gym.Env, tree: Skill) -> None:
        if not tree.children:
            raise ValueError(f"ChoiceMap needs a tree (a skill with children), got the leaf skill {tree.name!r}")
        self.env, self.tree = env, tree
        self.children = list(tree.children)
        self.counts = np.zeros((len(PLACES), len(self.children)), dtype=np.int64)
        self._obstacles: list[tuple[float, float, float]] | None = None

    def start(self) -> None:
        """Before each episode (``evaluate``'s ``on_episode_start``): reset the tree; the next observation is a reset's."""
        self.tree.reset()
        self._obstacles = None

    def observe(self, obs: Any, info: dict[str, Any]) -> None:
        """Count the step that led to ``info`` for the child that took it, then show the tree the step.

        :param obs: the observation (passed on)
        :param info: the reset's info (the layout is read then) or a step's (``x_position``)
        """
        if self._obstacles is None:
            course = self.env.unwrapped
            self._obstacles = [
                (float(o.x), float(o.end), float(h))
                for o, h in zip(course.obstacles, course.obstacle_heights, strict=True)  # type: ignore[attr-defined]
            ]
        elif self.tree.active_child is not None:
            child = next(i for i, c in enumerate(self.children) if c is self.tree.active_child)
            self.counts[place_of(float(info["x_position"]), self._obstacles), child] += 1
        self.tree.observe(obs, info)

    def as_dict(self) -> dict[str, dict[str, int]]:
        """``{place: {child name: steps}}``."""
        return {
            place: {child.name: int(n) for child, n in zip(self.children, row, strict=True)}
            for place, row in zip(PLACES, self.counts, strict=True)
        }

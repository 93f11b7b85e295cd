"""Evaluate low-level controllers (flat agents, skills, whole trees) on the courses, with confidence intervals.

Every controller is judged on the same footing: deterministic actions on the low-level course env, episode
return as the sum of the course's own rewards, and the course metrics of the last step.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from sb3_skilltree.common.bootstrap import bootstrap_ci, ratio_of_sums_ci
from sb3_skilltree.common.checks import check_int

__all__ = [
    "FIGURES",
    "TALL_BOX_HEIGHT",
    "EpisodeStats",
    "bootstrap_ci",
    "evaluate",
    "format_summary_table",
    "mean_figures",
    "rollout",
    "summarize",
]

Predict = Callable[[np.ndarray], np.ndarray]
#: Shown each step's observation and info after it (``Skill.observe``: a tree's termination conditions read them).
Observe = Callable[[Any, dict[str, Any]], None]
#: Boxes at least this tall (m) count as tall in the figures (Steps-v1: tall 0.50-0.65 m, low 0.05-0.15 m), the
#: ``min_height`` of the v1 skills' termination conditions.
TALL_BOX_HEIGHT = 0.4


@dataclass
class EpisodeStats:
    """One evaluation episode.

    :param episode_return: sum of the env's rewards
    :param obstacles_cleared: ``info["obstacles_cleared"]`` at the last step
    :param success: ``info["is_success"]`` at the last step
    :param flipped: whether the cheetah was flipped at any step
    :param length: number of steps
    :param section_return: return earned on the steps that ended with the torso in
        ``[section_start, section_end]`` (0 when no section was given)
    :param section_steps: number of those steps
    :param x_positions: torso x at every step (when recorded)
    :param frames: rendered frames (when recorded)
    :param tall_boxes: obstacles of the layout at least :data:`TALL_BOX_HEIGHT` tall (0 on courses without heights)
    :param tall_boxes_cleared: how many of them were cleared (obstacles are cleared in course order)
    :param low_boxes: the layout's lower obstacles
    :param low_boxes_cleared: how many of them were cleared
    :param distance: torso x at the end minus at the reset (m)
    """

    episode_return: float
    obstacles_cleared: int
    success: bool
    flipped: bool
    length: int
    section_return: float = 0.0
    section_steps: int = 0
    x_positions: list[float] = field(default_factory=list)
    frames: list[np.ndarray] = field(default_factory=list)
    tall_boxes: int = 0
    tall_boxes_cleared: int = 0
    low_boxes: int = 0
    low_boxes_cleared: int = 0
    distance: float = 0.0

    @property
    def section_reward_per_step(self) -> float:
        """Mean reward per step on the section (0 when the episode never reached it)."""
        return self.section_return / self.section_steps if self.section_steps else 0.0


def rollout(
    env: gym.Env,
    predict: Predict,
    seed: int,
    record_x: bool = False,
    frame_every: int = 0,
    on_step: Callable[[dict[str, Any]], None] | None = None,
    section_start: float | None = None,
    section_end: float | None = None,
    observe: Observe | None = None,
) -> EpisodeStats:
    """Run one episode with ``predict`` choosing every low-level action.

    :param env: a course env (``info`` with ``obstacles_cleared``, ``is_success``, ``flipped``)
    :param predict: observation -> action
    :param seed: reset seed
    :param record_x: keep the torso x of every step
    :param frame_every: keep ``env.render()`` every this many steps (0: no frames; needs ``render_mode="rgb_array"``)
    :param on_step: called with each step's info (e.g. to record which skill acted)
    :param section_start: torso x (m) from which rewards also count towards ``section_return`` (e.g. a ramp's foot)
    :param section_end: torso x (m) up to which they count (e.g. the ramp's top; None: no upper end)
    :param observe: called with the reset's and each step's observation and info, before the next ``predict`` (a
        tree's ``Skill.observe``)
    """
    obs, info = env.reset(seed=seed)
    if observe is not None:
        observe(obs, info)
    start_x = float(info.get("x_position", 0.0))
    total, length, flipped = 0.0, 0, False
    section_total, section_steps = 0.0, 0
    xs: list[float] = []
    frames: list[np.ndarray] = []
    done = False
    while not done:
        obs, reward, terminated, truncated, info = env.step(predict(obs))
        total += float(reward)
        flipped |= bool(info.get("flipped", False))
        x = float(info["x_position"])
        if section_start is not None and x >= section_start and (section_end is None or x <= section_end):
            section_total += float(reward)
            section_steps += 1
        if record_x:
            xs.append(float(info["x_position"]))
        if frame_every and length % frame_every == 0:
            frames.append(np.asarray(env.render()))
        if on_step is not None:
            on_step(info)
        if observe is not None:  # after on_step, which may ask which skill acted
            observe(obs, info)
        length += 1
        done = terminated or truncated
    cleared = int(info.get("obstacles_cleared", 0))
    heights = [float(h) for h in getattr(env.unwrapped, "obstacle_heights", ())]
    tall = [h >= TALL_BOX_HEIGHT for h in heights]
    return EpisodeStats(
        tall_boxes=sum(tall),
        tall_boxes_cleared=sum(tall[:cleared]),
        low_boxes=len(tall) - sum(tall),
        low_boxes_cleared=cleared - sum(tall[:cleared]) if heights else 0,
        distance=float(info.get("x_position", start_x)) - start_x,
        episode_return=total,
        obstacles_cleared=cleared,
        success=bool(info.get("is_success", False)),
        flipped=flipped,
        length=length,
        section_return=section_total,
        section_steps=section_steps,
        x_positions=xs,
        frames=frames,
    )


def evaluate(
    env: gym.Env,
    predict: Predict,
    episodes: int,
    seed: int = 10_000,
    on_episode_start: Callable[[], None] | None = None,
    section: tuple[float, float] | None = None,
    observe: Observe | None = None,
) -> list[EpisodeStats]:
    """``episodes`` rollouts on seeds ``seed, seed + 1, ...`` (the same layouts for every controller).

    :param env: a course env
    :param predict: observation -> action
    :param episodes: number of episodes, an integer >= 1
    :param seed: first reset seed
    :param on_episode_start: called before each episode (e.g. ``skill.reset`` for a tree)
    :param section: ``(section_start, section_end)`` for :func:`rollout`'s section return
    :param observe: shown each step's observation and info (see :func:`rollout`)
    :raises TypeError: ``episodes`` is not an integer
    :raises ValueError: ``episodes`` < 1
    """
    episodes = check_int("episodes", episodes)
    start, end = section if section is not None else (None, None)
    stats = []
    for i in range(episodes):
        if on_episode_start is not None:
            on_episode_start()
        stats.append(rollout(env, predict, seed + i, section_start=start, section_end=end, observe=observe))
    return stats


def mean_figures(stats: Sequence[EpisodeStats]) -> dict[str, float]:
    """The plain means of an evaluation (no intervals): what a skill file's ``evaluation`` and SB3's logger keep.

    :param stats: evaluation episodes
    :return: ``mean_return``, ``std_return``, ``success_rate``, ``flip_rate`` and ``mean_obstacles_cleared``
    """
    returns = [s.episode_return for s in stats]
    return {
        "mean_return": float(np.mean(returns)),
        "std_return": float(np.std(returns)),
        "success_rate": float(np.mean([s.success for s in stats])),
        "flip_rate": float(np.mean([s.flipped for s in stats])),
        "mean_obstacles_cleared": float(np.mean([s.obstacles_cleared for s in stats])),
    }


def _ratio_of_sums(
    numerators: Sequence[float], denominators: Sequence[float], scale: float = 1.0
) -> tuple[float, float, float]:
    """``scale * sum(numerators) / sum(denominators)`` with its 95 % bootstrap interval over the episodes
    (:func:`~sb3_skilltree.common.bootstrap.ratio_of_sums_ci`); NaN when the denominators sum to 0."""
    if not sum(denominators) > 0:
        return (float("nan"),) * 3
    low, high = ratio_of_sums_ci(numerators, denominators)
    return scale * float(sum(numerators) / sum(denominators)), scale * low, scale * high


#: The figures of :func:`summarize`, in table order.
FIGURES = ("success", "tall boxes cleared", "low boxes cleared", "flips", "flips per 100 m", "steps to finish", "return")


def summarize(stats: Sequence[EpisodeStats]) -> dict[str, tuple[float, float, float]]:
    """Each of :data:`FIGURES` as ``(value, ci_low, ci_high)``, 95 % bootstrap intervals over the episodes.

    ``success``, ``flips`` (flipped episodes) and ``return`` are means; the box figures are the shares of all the
    episodes' tall and low boxes cleared (NaN on courses without them); ``flips per 100 m`` is flipped episodes per
    100 m covered; ``steps to finish`` the mean length of the successful episodes (NaN without any).

    :param stats: evaluation episodes
    :return: ``{figure: (value, ci_low, ci_high)}``
    """

    def mean(values: list[float]) -> tuple[float, float, float]:
        return (float(np.mean(values)), *bootstrap_ci(values)) if values else (float("nan"),) * 3

    return {
        "success": mean([float(s.success) for s in stats]),
        "tall boxes cleared": _ratio_of_sums([s.tall_boxes_cleared for s in stats], [s.tall_boxes for s in stats]),
        "low boxes cleared": _ratio_of_sums([s.low_boxes_cleared for s in stats], [s.low_boxes for s in stats]),
        "flips": mean([float(s.flipped) for s in stats]),
        "flips per 100 m": _ratio_of_sums([s.flipped for s in stats], [max(0.0, s.distance) for s in stats], 100.0),
        "steps to finish": mean([float(s.length) for s in stats if s.success]),
        "return": mean([s.episode_return for s in stats]),
    }


def format_summary_table(rows: dict[str, dict[str, tuple[float, float, float]]], episodes: int) -> str:
    """A markdown table: one row per controller, ``value [95 % CI]`` per figure of :func:`summarize` (``-`` for NaN).

    :param rows: ``{controller name: summarize(...)}``
    :param episodes: episodes per controller (for the header)
    """
    lines = [f"| controller ({episodes} layouts) | " + " | ".join(FIGURES) + " |", "|---|" + "---|" * len(FIGURES)]
    for name, summary in rows.items():
        cells = []
        for figure in FIGURES:
            value, low, high = summary[figure]
            digits = 1 if figure in ("steps to finish", "return") else 2
            cells.append("-" if np.isnan(value) else f"{value:.{digits}f} [{low:.{digits}f}, {high:.{digits}f}]")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)

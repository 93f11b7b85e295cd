"""Episodes that start where a hand-over would: another skill runs up to an obstacle, then the learner takes over.

A jumper trained from standstill meets a box at a speed a walker never has. :class:`RunUp` makes its episodes
start from the states the meta-controller will hand it: at every reset a frozen skill (the walker) runs the
course until the cheetah is a drawn distance before the next obstacle at least ``min_height`` tall, and only then
does the wrapped env return its first observation. The episode is truncated (not terminated: the value
bootstraps, as after a hand-back) once the torso is ``hand_back_past`` metres past that obstacle, or after
``max_steps`` steps of the learner. The run-up's steps are real env steps: a step counter under the wrapper counts
them in the budget.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

from sb3_skilltree.common.checks import check_int, check_number
from sb3_skilltree.envs.course import NOSE_OFFSET, TORSO_HALF_LENGTH
from sb3_skilltree.options.skill import Skill

#: How many times a reset may restart because the run-up itself flipped or ended before reaching the obstacle.
MAX_RUN_UP_TRIES = 20


def before_hand_over(x: float, obstacle_x: float, distance: float) -> bool:
    """Whether the nose of a torso at ``x`` is still more than ``distance`` m before an obstacle's near face."""
    return x + NOSE_OFFSET < obstacle_x - distance


def past_hand_back(x: float, obstacle_end: float, hand_back_past: float) -> bool:
    """Whether the rear of a torso at ``x`` is more than ``hand_back_past`` m past an obstacle's far end."""
    return x - TORSO_HALF_LENGTH > obstacle_end + hand_back_past


@dataclass(frozen=True)
class RunUpConfig:
    """Where the hand-over happens, as data (a tree spec's ``start_from`` block).

    :param distance: ``(low, high)``: the nose is drawn uniformly this many metres before the obstacle when the learner
        takes over, 0 <= low <= high
    :param min_height: the obstacle handed over for is the first one at least this tall (m), >= 0
    :param hand_back_past: truncate once the torso's rear is this far (m) past that obstacle's far end, > 0
    :param max_steps: truncate after this many steps of the learner, >= 1
    """

    distance: tuple[float, float] = (0.5, 2.5)
    min_height: float = 0.0
    hand_back_past: float = 2.0
    max_steps: int = 100

    def __post_init__(self) -> None:
        if isinstance(self.distance, str) or not isinstance(self.distance, tuple | list) or len(self.distance) != 2:
            raise TypeError(f"distance must be a pair (low, high) of metres, got {self.distance!r}")
        low = check_number("distance[0]", self.distance[0], 0.0, math.inf)
        high = check_number("distance[1]", self.distance[1], 0.0, math.inf)
        if low > high:
            raise ValueError(f"distance must have low <= high, got {self.distance!r}")
        object.__setattr__(self, "distance", (low, high))
        object.__setattr__(self, "min_height", check_number("min_height", self.min_height, 0.0, math.inf))
        object.__setattr__(
            self, "hand_back_past", check_number("hand_back_past", self.hand_back_past, 0.0, math.inf, low_open=True)
        )
        object.__setattr__(self, "max_steps", check_int("max_steps", self.max_steps))

    @classmethod
    def from_mapping(cls, raw: Mapping[str, Any]) -> RunUpConfig:
        """Build from a spec's mapping (``distance``, ``min_height``, ``hand_back_past``, ``max_steps``).

        :raises ValueError: an unknown key, naming the allowed ones
        """
        allowed = set(cls.__dataclass_fields__)
        unknown = sorted(set(raw) - allowed)
        if unknown:
            raise ValueError(f"unknown key {unknown[0]!r}; allowed: {sorted(allowed)}")
        values: dict[str, Any] = {key: tuple(value) if key == "distance" else value for key, value in raw.items()}
        return cls(**values)

    def to_dict(self) -> dict[str, Any]:
        """The JSON-able form (for spec hashes and skill metadata)."""
        return {**asdict(self), "distance": list(self.distance)}


class RunUp(gym.Wrapper):
    """Start every episode from ``skill``'s run-up to the next obstacle at least ``config.min_height`` tall.

    The course must be a :class:`~sb3_skilltree.envs.CheetahCourseEnv` with such an obstacle ahead. ``info`` of
    the first observation gives ``run_up_steps`` and ``hand_over_distance``; a step that hands back sets
    ``info["handed_back"] = True``.

    :param env: the course (through any wrappers that keep ``unwrapped`` a course)
    :param skill: the frozen skill that runs up (e.g. the walker)
    :param config: where the hand-over and the hand-back happen
    """

    def __init__(self, env: gym.Env, skill: Skill, config: RunUpConfig | None = None) -> None:
        super().__init__(env)
        if not isinstance(skill, Skill):
            raise TypeError(f"skill must be a Skill, got {type(skill).__name__}")
        if not hasattr(env.unwrapped, "obstacles") or not hasattr(env.unwrapped, "obstacle_heights"):
            raise TypeError(f"RunUp needs a course env with obstacles, got {type(env.unwrapped).__name__}")
        if skill.observation_space is not None and skill.observation_space.shape != env.observation_space.shape:
            raise ValueError(
                f"skill {skill.name!r} acts on observations of shape {skill.observation_space.shape}, the course gives "
                f"{env.observation_space.shape}"
            )
        self.skill = skill
        self.config = config or RunUpConfig()
        self._rng = np.random.default_rng()
        self._target_end = math.inf
        self._steps = 0

    def _target(self) -> tuple[float, float] | None:
        """(near face, far end) of the first obstacle at least ``min_height`` tall, or None."""
        course = self.env.unwrapped
        for obstacle, height in zip(course.obstacles, course.obstacle_heights, strict=True):  # type: ignore[attr-defined]
            if height >= self.config.min_height:
                return float(obstacle.x), float(obstacle.end)
        return None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        for _ in range(MAX_RUN_UP_TRIES):
            obs, info = self.env.reset(seed=seed, options=options)
            seed = None  # a retry continues the seeded streams
            target = self._target()
            if target is None:
                raise ValueError(f"no obstacle at least {self.config.min_height} m tall on this course to run up to")
            distance = float(self._rng.uniform(*self.config.distance))
            self.skill.reset()
            self.skill.observe(obs, info)
            run_up_steps, ended = 0, False
            while before_hand_over(float(info["x_position"]), target[0], distance):
                action, _ = self.skill.predict(obs, deterministic=True)
                obs, _, terminated, truncated, info = self.env.step(action)
                self.skill.observe(obs, info)
                run_up_steps += 1
                if terminated or truncated:
                    ended = True
                    break
            if not ended:
                self._target_end, self._steps = target[1], 0
                info = {**info, "run_up_steps": run_up_steps, "hand_over_distance": distance}
                return obs, info
        raise RuntimeError(f"the run-up of skill {self.skill.name!r} ended before the obstacle {MAX_RUN_UP_TRIES} times")

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._steps += 1
        handed_back = past_hand_back(float(info["x_position"]), self._target_end, self.config.hand_back_past)
        if not terminated and (handed_back or self._steps >= self.config.max_steps):
            truncated = True
            info["handed_back"] = handed_back
        return obs, reward, terminated, truncated, info

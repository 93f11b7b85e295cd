"""Course previews: a table of each course's facts and an overview PNG rendered offscreen."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from sb3_skilltree.envs.course import CheetahCourseEnv
from sb3_skilltree.envs.obstacles import BoxObstacle


def course_facts(env_id: str, seed: int = 0, **kwargs: Any) -> dict[str, Any]:
    """The obstacles of a registered course as plain data (for tables).

    :param env_id: a registered ``SkillTree/*`` ID
    :param seed: reset seed (decides the heights drawn per episode)
    :param kwargs: passed to ``gymnasium.make``
    """
    env = gym.make(env_id, **kwargs)
    try:
        _, info = env.reset(seed=seed)
        course = env.unwrapped
        if not isinstance(course, CheetahCourseEnv):
            raise TypeError(f"{env_id} is not a course (its env is {type(course).__name__})")
        obstacles = []
        layout_kinds = info["obstacle_kinds"] if course.layout is not None else [None] * len(course.obstacles)
        for obstacle, height, layout_kind in zip(course.obstacles, info["obstacle_heights"], layout_kinds, strict=True):
            kind = "box" if isinstance(obstacle, BoxObstacle) else f"slope {obstacle.angle:g} deg"
            if layout_kind is not None:  # a per-episode layout: its kind name, and the order changes per episode too
                kind = f"{layout_kind} box"
            drawn = isinstance(obstacle, BoxObstacle) and obstacle.height is None
            obstacles.append(
                {"kind": kind, "x": obstacle.x, "end": obstacle.end, "height": height, "drawn_per_episode": drawn}
            )
        return {"id": env_id, "obstacles": obstacles, "observation_size": int(np.prod(env.observation_space.shape or (0,)))}
    finally:
        env.close()


def format_course_table(facts: list[dict[str, Any]]) -> str:
    """A markdown table of :func:`course_facts` rows."""
    lines = ["| course | obstacles | kind | x (m) | end (m) | height (m) |", "|---|---|---|---|---|---|"]
    for course in facts:
        if not course["obstacles"]:
            lines.append(f"| {course['id']} | 0 | flat | - | - | - |")
        for i, obstacle in enumerate(course["obstacles"]):
            height = f"{obstacle['height']:.2f}" + (" (drawn)" if obstacle["drawn_per_episode"] else "")
            count = str(len(course["obstacles"])) if i == 0 else ""
            name = course["id"] if i == 0 else ""
            lines.append(f"| {name} | {count} | {obstacle['kind']} | {obstacle['x']:.2f} | {obstacle['end']:.2f} | {height} |")
    return "\n".join(lines)


def render_overview(env_id: str, path: str | Path, seed: int = 0, width: int = 960, height: int = 320) -> Path:
    """Render a wide side view of a course (cheetah at its start) to a PNG.

    Needs an offscreen GL backend: set ``MUJOCO_GL=egl`` or ``osmesa`` (the default here is ``egl``).

    :param env_id: a registered ``SkillTree/*`` ID
    :param path: where to write the PNG
    :param seed: reset seed
    :param width: image width (pixels)
    :param height: image height (pixels)
    """
    os.environ.setdefault("MUJOCO_GL", "egl")
    import matplotlib.pyplot as plt  # the `plots` extra

    env = gym.make(env_id, render_mode="rgb_array", width=width, height=height, camera_id=-1)  # free camera
    try:
        env.reset(seed=seed)
        course = env.unwrapped
        assert isinstance(course, CheetahCourseEnv)
        end = max([6.0] + [min(o.end + 3.0, o.x + 12.0) for o in course.obstacles])
        camera = course.mujoco_renderer._get_viewer("rgb_array").cam
        camera.lookat[:] = np.array([end / 2 - 1.0, 0.0, 0.4])
        camera.distance = 0.55 * (end + 2.0)
        camera.elevation = -6.0
        camera.azimuth = 90.0
        image = np.asarray(env.render())
    finally:
        env.close()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    plt.imsave(path, image)
    return path

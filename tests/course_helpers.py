"""Helpers the course tests share."""

import functools
import os

import gymnasium as gym
import numpy as np
import pytest

from sb3_skilltree.envs import CheetahCourseEnv

ZERO = np.zeros(6, dtype=np.float32)


def place(env: CheetahCourseEnv, x: float, z: float = 0.0, pitch: float = 0.0, vx: float = 0.0) -> None:
    """Put the torso at (x, rootz=z) with the given pitch and forward velocity."""
    qpos = env.init_qpos.copy()
    qvel = env.init_qvel.copy()
    qpos[:3] = (x, z, pitch)
    qvel[0] = vx
    env.set_state(qpos, qvel)


@functools.cache
def gl_available() -> bool:
    """Whether a course renders offscreen here (MUJOCO_GL defaults to egl)."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    try:
        env = gym.make("SkillTree/CheetahWalk-v0", render_mode="rgb_array", width=64, height=48)
        env.reset(seed=0)
        env.render()
        env.close()
    except Exception:
        return False
    return True


needs_gl = pytest.mark.skipif(not gl_available(), reason="no offscreen GL backend (set MUJOCO_GL=egl or osmesa)")

"""Helpers the course tests share."""

import numpy as np

from sb3_skilltree.envs import CheetahCourseEnv

ZERO = np.zeros(6, dtype=np.float32)


def place(env: CheetahCourseEnv, x: float, z: float = 0.0, pitch: float = 0.0, vx: float = 0.0) -> None:
    """Put the torso at (x, rootz=z) with the given pitch and forward velocity."""
    qpos = env.init_qpos.copy()
    qvel = env.init_qvel.copy()
    qpos[:3] = (x, z, pitch)
    qvel[0] = vx
    env.set_state(qpos, qvel)

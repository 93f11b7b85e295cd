"""HalfCheetah skill courses as registered Gymnasium environments (registered on ``import sb3_skilltree``)."""

import warnings

from gymnasium.envs.registration import register, registry

from sb3_skilltree.envs.course import CheetahCourseEnv
from sb3_skilltree.envs.courses import (
    STEPS_V1_MAX_STEPS,
    cheetah_box,
    cheetah_slope,
    cheetah_steps,
    cheetah_steps_v1,
    cheetah_walk,
)
from sb3_skilltree.envs.layout import BoxKind, ShuffledBoxes
from sb3_skilltree.envs.obstacles import BoxObstacle, SlopeObstacle
from sb3_skilltree.envs.rewards import REWARD_MODES
from sb3_skilltree.envs.terrain import TerrainProfile

#: ID -> (entry point, default kwargs). Obstacle courses end the episode on a flip (the paper's Fig 8 failure).
COURSES: dict[str, tuple[str, dict]] = {
    "SkillTree/CheetahWalk-v0": ("sb3_skilltree.envs.courses:cheetah_walk", {}),
    "SkillTree/CheetahBox-v0": ("sb3_skilltree.envs.courses:cheetah_box", {"terminate_when_flipped": True}),
    "SkillTree/CheetahSlope-v0": ("sb3_skilltree.envs.courses:cheetah_slope", {"terminate_when_flipped": True}),
    "SkillTree/CheetahSlopeRunUp-v0": (
        "sb3_skilltree.envs.courses:cheetah_slope",
        {"run_up": 5.0, "terminate_when_flipped": True},
    ),
    "SkillTree/CheetahSteps-v0": ("sb3_skilltree.envs.courses:cheetah_steps", {"terminate_when_flipped": True}),
    # terminate_when_flipped and terminate_on_success are the factory's defaults
    "SkillTree/CheetahSteps-v1": ("sb3_skilltree.envs.courses:cheetah_steps_v1", {}),
}
COURSE_IDS = tuple(COURSES)
#: ``max_episode_steps`` of each registration (the TimeLimit); 1000, as HalfCheetah-v5, unless listed here.
MAX_EPISODE_STEPS: dict[str, int] = {"SkillTree/CheetahSteps-v1": STEPS_V1_MAX_STEPS}

# CheetahSteps-v1 is another task, not an upgrade of v0 (the paper's course): Gymnasium would tell every v0 user
# to "consider upgrading to version v1".
warnings.filterwarnings("ignore", message=r".*SkillTree/CheetahSteps-v0 is out of date", category=DeprecationWarning)

for _env_id, (_entry_point, _kwargs) in COURSES.items():
    if _env_id not in registry:
        register(id=_env_id, entry_point=_entry_point, max_episode_steps=MAX_EPISODE_STEPS.get(_env_id, 1000), kwargs=_kwargs)

__all__ = [
    "COURSE_IDS",
    "MAX_EPISODE_STEPS",
    "REWARD_MODES",
    "BoxKind",
    "BoxObstacle",
    "CheetahCourseEnv",
    "ShuffledBoxes",
    "SlopeObstacle",
    "TerrainProfile",
    "cheetah_box",
    "cheetah_slope",
    "cheetah_steps",
    "cheetah_steps_v1",
    "cheetah_walk",
]

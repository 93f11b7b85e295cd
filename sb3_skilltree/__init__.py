"""sb3-skilltree: skill trees for hierarchical RL on MuJoCo HalfCheetah courses, as a Stable-Baselines3 plugin.

Importing the package registers the ``SkillTree/*`` Gymnasium environments.
"""

from sb3_skilltree import envs  # noqa: F401  (registers the SkillTree/* IDs on import)
from sb3_skilltree.naf import NAF
from sb3_skilltree.options import OptionsWrapper, Skill, SMDPReplayBuffer, load_skill, push_skill, save_skill
from sb3_skilltree.version import __version__

__all__ = ["NAF", "OptionsWrapper", "SMDPReplayBuffer", "Skill", "__version__", "load_skill", "push_skill", "save_skill"]

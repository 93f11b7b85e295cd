"""Options: frozen skills as the discrete actions of an SMDP meta-controller, nested to any depth."""

from sb3_skilltree.options.normalization import ObsNormalization
from sb3_skilltree.options.skill import Skill, observe_callback
from sb3_skilltree.options.skill_io import load_skill, push_skill, read_low_level_steps, read_skill_metadata, save_skill
from sb3_skilltree.options.smdp import SMDPReplayBuffer
from sb3_skilltree.options.terminations import Termination, make_termination, register_termination
from sb3_skilltree.options.wrapper import OptionsWrapper

__all__ = [
    "ObsNormalization",
    "OptionsWrapper",
    "SMDPReplayBuffer",
    "Skill",
    "Termination",
    "load_skill",
    "make_termination",
    "observe_callback",
    "push_skill",
    "read_low_level_steps",
    "read_skill_metadata",
    "register_termination",
    "save_skill",
]

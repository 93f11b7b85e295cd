import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import DQN

from sb3_skilltree.common.paths import pretrained_skill
from sb3_skilltree.envs.course import NOSE_OFFSET, TORSO_HALF_LENGTH
from sb3_skilltree.evaluation import evaluate
from sb3_skilltree.experiments.choices import PLACES, ChoiceMap, place_of
from sb3_skilltree.options import OptionsWrapper, Skill, load_skill

COURSE = "SkillTree/CheetahSteps-v1"
# A low box at 10-11 m, a tall one at 20-20.8 m, a low one at 25-26 m.
OBSTACLES = [(10.0, 11.0, 0.1), (20.0, 20.8, 0.55), (25.0, 26.0, 0.1)]


@pytest.mark.parametrize(
    ("nose", "place"),
    [
        (5.0, "> 5 m"),  # 15 m before the tall box
        (9.4, "> 5 m"),  # 0.6 m before the low box: not yet at it
        (9.6, "low box"),  # at the low box, though the tall box is 10.4 m on
        (17.4, "2.5-5 m"),
        (18.0, "1-2.5 m"),
        (19.5, "0-1 m"),
        (20.5, "0-1 m"),  # above the tall box: a negative distance
        (22.2, "past the tall boxes"),  # the rear (nose - 1.25 m) past its far end
        (25.5, "low box"),  # the low box after the last tall one is still a low box
    ],
)
def test_place_of(nose, place):
    assert PLACES[place_of(nose - NOSE_OFFSET, OBSTACLES)] == place


def test_rear_still_above_the_tall_box_is_before_it():
    x = 20.8 + TORSO_HALF_LENGTH - 0.01  # the rear 1 cm before the far end
    assert PLACES[place_of(x, OBSTACLES)] == "0-1 m"


def _tree() -> Skill:
    skills = [load_skill(pretrained_skill("walk_v1")), load_skill(pretrained_skill("jump_v1"))]
    options = OptionsWrapper(gym.make(COURSE), skills, option_steps=15)
    dqn = DQN("MlpPolicy", options, policy_kwargs={"net_arch": [8]}, seed=0)
    return Skill.from_options(dqn, options, "tree", max_steps=1000)


def test_choice_map_counts_every_step_of_the_child_that_took_it():
    tree = _tree()
    env = gym.make(COURSE)
    counts = ChoiceMap(env, tree)
    acting: list[int] = []

    def predict(obs):  # the child active once the tree has chosen is the one that takes the step
        action = tree.predict(obs, deterministic=True)[0]
        acting.append(tree.children.index(tree.active_child))
        return action

    (episode,) = evaluate(env, predict, 1, seed=20_000, on_episode_start=counts.start, observe=counts.observe)
    assert counts.counts.sum() == episode.length  # every step counted once, the reset not
    np.testing.assert_array_equal(counts.counts.sum(axis=0), np.bincount(acting, minlength=2))
    table = counts.as_dict()
    assert list(table) == list(PLACES) and set(table["> 5 m"]) == {"walk_v1", "jump_v1"}


def test_choice_map_needs_a_tree():
    with pytest.raises(ValueError, match=r"needs a tree .* leaf skill 'walk_v1'"):
        ChoiceMap(gym.make(COURSE), load_skill(pretrained_skill("walk_v1")))

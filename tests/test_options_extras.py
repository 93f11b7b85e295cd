"""observation_extras: info keys a meta-controller sees, the same in the OptionsWrapper, in a Skill and in its file."""

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import DDPG, DQN

from sb3_skilltree.evaluation import rollout
from sb3_skilltree.options import OptionsWrapper, Skill, load_skill, save_skill
from sb3_skilltree.options.observations import EXTRA_CLIP
from sb3_skilltree.tree.spec import TreeSpecError, load_tree_spec

COURSE = "SkillTree/CheetahSteps-v1"
EXTRAS = ("next_obstacle_distance", "next_obstacle_height")


def _leaf(seed):
    model = DDPG("MlpPolicy", gym.make(COURSE), policy_kwargs=dict(net_arch=[8]), seed=seed, device="cpu")
    return Skill(model, f"leaf{seed}", 3)


def _options(**kwargs):
    return OptionsWrapper(gym.make(COURSE, max_steps=40, max_episode_steps=40), [_leaf(0), _leaf(1)], option_steps=3, **kwargs)


def test_the_wrapper_appends_the_extras_before_the_one_hot():
    env = _options(observation_extras=EXTRAS, include_last_skill=True)
    assert env.observation_extras == EXTRAS and env.observation_space.shape == (27 + 2 + 2,)
    assert env.observation_space.low[27] == -EXTRA_CLIP and env.observation_space.high[28] == EXTRA_CLIP
    obs, info = env.reset(seed=0)
    np.testing.assert_allclose(obs[27:29], [info["next_obstacle_distance"], info["next_obstacle_height"]], rtol=1e-6)
    np.testing.assert_array_equal(obs[29:], [0.0, 0.0])
    obs, _, _, _, info = env.step(1)
    np.testing.assert_allclose(obs[27:29], [info["next_obstacle_distance"], info["next_obstacle_height"]], rtol=1e-6)
    np.testing.assert_array_equal(obs[29:], [0.0, 1.0])
    assert env.observation_space.contains(obs)
    only = _options(observation_extras=["last_cleared_past"])  # -inf before the first box: clipped
    assert only.observation_space.shape == (28,) and only.reset(seed=0)[0][27] == -EXTRA_CLIP


@pytest.mark.parametrize(
    ("extras", "error", "match"),
    [
        ("next_obstacle_distance", TypeError, "a list of info keys"),
        ([1], TypeError, "a list of info keys"),
        (["a", "a"], ValueError, "distinct non-empty"),
    ],
)
def test_bad_extras(extras, error, match):
    with pytest.raises(error, match=match):
        _options(observation_extras=extras)


def test_an_extra_the_info_lacks_is_named():
    env = _options(observation_extras=["time_left"])
    with pytest.raises(ValueError, match=r"observation extra 'time_left' is not in the env's info; the info has \["):
        env.reset(seed=0)


def _tree(options):
    dqn = DQN("MlpPolicy", options, policy_kwargs=dict(net_arch=[8]), seed=3, device="cpu")
    return dqn, Skill.from_options(dqn, options, "tree", max_steps=100)


def test_a_tree_sees_what_its_options_wrapper_saw(tmp_path):
    options = _options(observation_extras=EXTRAS, include_last_skill=True)
    dqn, tree = _tree(options)
    assert tree.observation_extras == EXTRAS
    # The DQN's choices through the wrapper, and the tree's on the raw course with the same seed: the same.
    obs, _ = options.reset(seed=5)
    wrapper_picks, done = [], False
    while not done:
        action = int(dqn.predict(obs, deterministic=True)[0])
        wrapper_picks.append(action)
        obs, _, terminated, truncated, _ = options.step(action)
        done = terminated or truncated
    for skill in (tree, load_skill(save_skill(tree, tmp_path / "tree.skill.pt"))):
        picks = []

        def record(_info, skill=skill, picks=picks):
            if skill._state.steps[0] == 1:  # a child's first step
                picks.append(int(skill._state.child[0]))

        skill.reset()
        rollout(
            gym.make(COURSE, max_steps=40, max_episode_steps=40),
            lambda o, skill=skill: skill.predict(o)[0],
            5,
            on_step=record,
            observe=skill.observe,
        )
        assert picks == wrapper_picks
        assert skill.observation_extras == EXTRAS


def test_a_tree_that_was_not_shown_the_reset_says_so():
    _, tree = _tree(_options(observation_extras=EXTRAS))
    obs, _ = gym.make(COURSE).reset(seed=0)
    with pytest.raises(ValueError, match=r"observes info extras \['next_obstacle_distance', .*call observe\(obs, info\)"):
        tree.predict(obs)


def test_episode_start_keeps_the_reset_info_just_observed():
    _, tree = _tree(_options(observation_extras=EXTRAS))
    env = gym.make(COURSE)
    obs, info = env.reset(seed=0)
    tree.observe(obs, info)
    tree.predict(obs, episode_start=np.array([True]))  # SB3's convention on an episode's first step
    batch = np.stack([obs, obs])
    tree.observe(batch, [info, info])
    tree.predict(batch, episode_start=np.array([True, True]))
    tree.reset()  # a reset between episodes forgets it: the next episode's reset must be observed again
    with pytest.raises(ValueError, match="call observe"):
        tree.predict(obs)


def test_a_tree_with_extras_inside_a_higher_options_wrapper():
    _, low = _tree(_options(observation_extras=EXTRAS))
    upper = OptionsWrapper(gym.make(COURSE, max_steps=40, max_episode_steps=40), [low], option_steps=6)
    upper.reset(seed=0)
    assert upper.step(0)[4]["option_steps"] == 6  # the wrapper showed the low tree the state it starts from


def test_spec_extras(tmp_path):
    (tmp_path / "hp.yml").write_text("default:\n  n_timesteps: 10\n")
    base = (
        "root: top\nnodes:\n  walk: {pretrained: walk_v1}\n  jump: {pretrained: jump_v1}\n"
        "  top: {algorithm: dqn, children: [walk, jump], course: SkillTree/CheetahSteps-v1, steps: 5, EXTRA}\n"
    )
    path = tmp_path / "tree.yml"
    path.write_text(base.replace("EXTRA", "observation_extras: [next_obstacle_distance]"))
    tree = load_tree_spec(path)
    assert tree.nodes["top"].observation_extras == ("next_obstacle_distance",)
    path.write_text(base.replace(", EXTRA", ""))
    assert load_tree_spec(path).node_hash("top") != tree.node_hash("top")
    path.write_text(base.replace("EXTRA", "observation_extras: [time_left]"))
    with pytest.raises(TreeSpecError, match="node 'top': observation extra 'time_left' is not in SkillTree/CheetahSteps-v1"):
        load_tree_spec(path)
    path.write_text(base.replace("EXTRA", "observation_extras: next_obstacle_distance"))
    with pytest.raises(TreeSpecError, match="a list of info keys"):
        load_tree_spec(path)

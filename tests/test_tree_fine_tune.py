import numpy as np
import pytest
import torch as th
from stable_baselines3 import DDPG, TD3

from sb3_skilltree.common.paths import pretrained_skill
from sb3_skilltree.options import Skill, load_skill, read_skill_metadata, save_skill
from sb3_skilltree.options.training_chain import training_chain
from sb3_skilltree.tree.fine_tune import CriticWarmup, init_actor_from_skill
from sb3_skilltree.tree.spec import load_tree_spec
from sb3_skilltree.tree.train import train_tree

SMALL = {"net_arch": [16]}


def small_ddpg(seed: int, **kwargs) -> DDPG:
    return DDPG("MlpPolicy", "Pendulum-v1", policy_kwargs=SMALL, learning_starts=10, batch_size=8, seed=seed, **kwargs)


def same(a: th.nn.Module, b: th.nn.Module) -> bool:
    first, second = a.state_dict(), b.state_dict()
    return first.keys() == second.keys() and all(th.equal(first[key], second[key]) for key in first)


@pytest.fixture
def skill_file(tmp_path):
    path = tmp_path / "source.skill.pt"
    save_skill(Skill(small_ddpg(seed=1), "source", 10), path)
    return path


def test_the_skill_actor_and_its_target_are_copied_not_the_critic(skill_file):
    model = small_ddpg(seed=2)
    critic_before = {key: value.clone() for key, value in model.policy.critic.state_dict().items()}
    init_actor_from_skill(model, skill_file, "leaf")
    source = load_skill(skill_file).policy.actor
    assert same(model.policy.actor, source) and same(model.policy.actor_target, source)
    assert all(th.equal(critic_before[key], value) for key, value in model.policy.critic.state_dict().items())


def test_a_skill_that_does_not_fit_is_refused(skill_file):
    with pytest.raises(ValueError, match=r"node 'leaf': init_from .* holds a ddpg skill, the node trains td3"):
        init_actor_from_skill(TD3("MlpPolicy", "Pendulum-v1", policy_kwargs=SMALL), skill_file, "leaf")
    with pytest.raises(ValueError, match=r"node 'leaf': the actor of .* does not fit the node's policy"):
        init_actor_from_skill(DDPG("MlpPolicy", "Pendulum-v1", policy_kwargs={"net_arch": [8]}), skill_file, "leaf")
    with pytest.raises(ValueError, match="holds a dqn skill"):
        init_actor_from_skill(small_ddpg(seed=0), pretrained_skill("tree_v1"), "leaf")


def test_critic_warmup_freezes_the_actor_until_its_step_and_resumes_by_count():
    th.set_num_threads(1)
    model = small_ddpg(seed=0)
    actor = {key: value.clone() for key, value in model.policy.actor.state_dict().items()}
    critic = {key: value.clone() for key, value in model.policy.critic.state_dict().items()}
    model.learn(30, callback=CriticWarmup(40))
    assert all(th.equal(actor[key], value) for key, value in model.policy.actor.state_dict().items())
    # The soft update keeps the target on the frozen actor (to rounding: (1 - tau) * a + tau * a).
    assert all(th.allclose(actor[key], value, atol=1e-6) for key, value in model.policy.actor_target.state_dict().items())
    assert any(not th.equal(critic[key], value) for key, value in model.policy.critic.state_dict().items())
    assert all(parameter.requires_grad for parameter in model.policy.actor.parameters())  # left trainable
    # Resumed at step 30 (as from a checkpoint), it stays frozen to step 40, then the actor learns.
    warmup = CriticWarmup(40)
    model.learn(30, callback=warmup, reset_num_timesteps=False)
    assert not warmup.frozen
    assert any(not th.equal(actor[key], value) for key, value in model.policy.actor.state_dict().items())


def test_critic_warmup_is_checked():
    with pytest.raises(ValueError, match="critic_warmup must be an integer >= 1"):
        CriticWarmup(0)


HYPERPARAMS = """
default:
  learning_starts: 10
  batch_size: 8
  buffer_size: 1000
  noise_type: normal
  noise_std: 0.1
  policy_kwargs: "dict(net_arch=[256, 256])"
"""
SPEC = """
name: tuned
root: tuned
nodes:
  walk: {pretrained: walk}
  tuned: {algorithm: ddpg, course: SkillTree/CheetahWalk-v0, steps: 30, hyperparams: leaf.yml, init_from: walk,
          critic_warmup: 20, overrides: OVERRIDES}
"""


def train(tmp_path, overrides: str, name: str) -> Skill:
    (tmp_path / "leaf.yml").write_text(HYPERPARAMS)
    (tmp_path / f"{name}.yml").write_text(SPEC.replace("OVERRIDES", overrides))
    out = tmp_path / name
    manifest = train_tree(load_tree_spec(tmp_path / f"{name}.yml"), out, progress_bar=False, log=lambda _: None)
    return load_skill(out / manifest["nodes"]["tuned"]["file"])


def test_a_leaf_fine_tunes_a_shipped_skill_from_its_actor(tmp_path):
    th.set_num_threads(1)
    walk = load_skill(pretrained_skill("walk"))
    # No update within the budget: the leaf acts exactly as the shipped walker, and its file says where it came from.
    untouched = train(tmp_path, "{learning_starts: 1000}", "untouched")
    assert same(untouched.policy.actor, walk.policy.actor)
    assert untouched.metadata["init_from"] == "walk"
    chain = training_chain(untouched)
    assert sum(chain.values()) == sum(training_chain(walk).values()) + 30
    # With updates after the warm-up the actor moves, but only a little: it started from the walker.
    tuned = train(tmp_path, "{}", "tuned")
    assert not same(tuned.policy.actor, walk.policy.actor)
    observations = np.random.default_rng(0).normal(size=(64, 27))
    gap = np.abs(tuned.predict(observations, deterministic=True)[0] - walk.predict(observations, deterministic=True)[0])
    assert gap.mean() < 0.2


def test_a_shipped_actor_that_does_not_fit_the_leaf_stops_before_training(tmp_path):
    (tmp_path / "leaf.yml").write_text(HYPERPARAMS.replace("[256, 256]", "[16]"))
    (tmp_path / "bad.yml").write_text(SPEC.replace("OVERRIDES", "{}"))
    with pytest.raises(ValueError, match=r"node 'tuned': the actor of .*walk\.skill\.pt.* does not fit"):
        train_tree(load_tree_spec(tmp_path / "bad.yml"), tmp_path / "out", progress_bar=False, log=lambda _: None)
    assert read_skill_metadata(pretrained_skill("walk"))["skill"]["name"] == "walk"

import json
import os
import zipfile

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3 import DDPG, DQN, SAC, TD3
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecNormalize

from sb3_skilltree.options import OptionsWrapper, Skill, load_skill, read_skill_metadata, save_skill
from sb3_skilltree.options import skill_io

try:
    from sb3_skilltree.naf import NAF
except ImportError:  # NAF is optional for this module; skill files support it by name
    NAF = None

ALGOS = [DDPG, TD3, SAC, DQN, pytest.param(NAF, marks=pytest.mark.skipif(NAF is None, reason="NAF not importable"))]


def make(algo, seed=0, **policy_kwargs):
    env_id = "CartPole-v1" if algo is DQN else "Pendulum-v1"
    return algo("MlpPolicy", env_id, policy_kwargs=dict(net_arch=[16], **policy_kwargs), seed=seed, device="cpu")


def observations(space, n=8, seed=0):
    space.seed(seed)
    return np.stack([space.sample() for _ in range(n)])


@pytest.mark.parametrize("algo", ALGOS)
def test_round_trip_same_actions(tmp_path, algo):
    model = make(algo, activation_fn=th.nn.Tanh)
    norm = dict(mean=np.linspace(-1, 1, model.observation_space.shape[0]), var=np.full(model.observation_space.shape, 2.0))
    skill = Skill(model, f"{algo.__name__.lower()}_skill", 7, normalization=norm)
    path = save_skill(skill, tmp_path / "s.skill.pt", training_command="python train.py --seed 3", seed=3)
    loaded = load_skill(path)
    assert loaded.name == skill.name and loaded.max_steps == 7 and loaded.algorithm == algo.__name__
    assert loaded.metadata == {"training_command": "python train.py --seed 3", "seed": 3}
    assert loaded.observation_space == skill.observation_space and loaded.action_space == skill.action_space
    assert type(loaded.policy) is type(skill.policy) and not loaded.policy.training
    assert all(not p.requires_grad for p in loaded.policy.parameters())
    assert loaded.normalization is not None
    np.testing.assert_array_equal(loaded.normalization.mean, skill.normalization.mean)
    obs = observations(model.observation_space)
    np.testing.assert_array_equal(loaded.predict(obs)[0], model.predict(skill.normalization(obs), deterministic=True)[0])
    np.testing.assert_array_equal(loaded.predict(obs[0])[0], skill.predict(obs[0])[0])
    # The metadata is plain JSON with the policy spelled out.
    node = read_skill_metadata(path)["skill"]
    assert node["algorithm"] == algo.__name__ and node["policy"] == "MlpPolicy"
    assert node["policy_kwargs"]["activation_fn"] == {"__class__": "torch.nn.modules.activation.Tanh"}
    assert node["policy_kwargs"]["net_arch"] == [16]
    assert node["observation_space"]["type"] == "Box"
    assert node["normalization"]["var"] == [2.0] * model.observation_space.shape[0]


@pytest.mark.parametrize("algo", ALGOS)
def test_only_the_acting_network_is_stored(tmp_path, algo):
    model = make(algo)
    path = save_skill(Skill(model, "s", 5), tmp_path / "s.skill.pt")
    tensors = th.load(path, weights_only=True)["tensors"]
    acting = skill_io.ACTING_MODULES[algo.__name__]
    assert {key.split(".", 1)[0] for key in tensors} == set(acting)
    assert read_skill_metadata(path)["skill"]["stored_modules"] == list(acting)
    whole = model.policy.state_dict()
    assert 0 < len(tensors) < len(whole)
    for key, tensor in tensors.items():
        assert th.equal(tensor, whole[key])


def test_a_file_with_every_module_still_loads(tmp_path, monkeypatch):
    """Files written before skills kept only their acting network hold the whole policy and no stored_modules."""
    model = make(DDPG)
    monkeypatch.setattr(skill_io, "ACTING_MODULES", {})
    path = save_skill(Skill(model, "old", 5), tmp_path / "old.skill.pt")
    monkeypatch.undo()
    assert len(th.load(path, weights_only=True)["tensors"]) == len(model.policy.state_dict())
    loaded = load_skill(path)
    assert th.equal(loaded.policy.critic_target.qf0[0].weight, model.policy.critic_target.qf0[0].weight)
    obs = observations(model.observation_space)
    np.testing.assert_array_equal(loaded.predict(obs)[0], model.predict(obs, deterministic=True)[0])


def test_a_missing_acting_tensor_is_refused(tmp_path):
    path = save_skill(Skill(make(DDPG), "cut", 5), tmp_path / "cut.skill.pt")

    def drop(payload):
        del payload["tensors"]["actor.mu.0.weight"]
        payload["checksum"] = skill_io._checksum(payload["metadata"], payload["tensors"])  # a consistent but partial file

    rewrite(path, drop)
    with pytest.raises(ValueError, match=r"weights do not fit its policy \(missing \['actor.mu.0.weight'\]"):
        load_skill(path)


def test_vec_normalized_skill_round_trip(tmp_path):
    venv = VecNormalize(make_vec_env("Pendulum-v1", n_envs=1, seed=0))
    model = TD3("MlpPolicy", venv, policy_kwargs=dict(net_arch=[16]), learning_starts=30, seed=0, device="cpu")
    model.learn(60)
    skill = Skill.from_vec_normalize(model, venv, "normed", 5)
    loaded = load_skill(save_skill(skill, tmp_path / "n.skill.pt"))
    obs = observations(model.observation_space)
    np.testing.assert_array_equal(loaded.predict(obs)[0], model.predict(venv.normalize_obs(obs), deterministic=True)[0])


def test_nested_round_trip(tmp_path):
    leaves = [Skill(make(DDPG, seed=i), f"leaf{i}", 4) for i in range(2)]
    lower = OptionsWrapper(gym.make("Pendulum-v1"), leaves, option_steps=3, include_last_skill=True)
    low = DQN("MlpPolicy", lower, policy_kwargs=dict(net_arch=[16]), device="cpu", seed=0)
    meta = Skill.from_options(low, lower, "meta", 9, metadata={"level": 1})
    loaded = load_skill(save_skill(meta, tmp_path / "tree.skill.pt", seed=0))
    assert [s.name for s in loaded.iter_tree()] == ["meta", "leaf0", "leaf1"]
    assert loaded.option_steps == 3 and loaded.include_last_skill and loaded.metadata == {"level": 1, "seed": 0}
    tree = read_skill_metadata(tmp_path / "tree.skill.pt")["skill"]
    assert [c["name"] for c in tree["children"]] == ["leaf0", "leaf1"] and tree["algorithm"] == "DQN"
    # Stateful acting agrees step by step along a trajectory.
    env = gym.make("Pendulum-v1")
    obs, _ = env.reset(seed=0)
    meta.reset()
    loaded.reset()
    for _ in range(12):
        a, _ = meta.predict(obs)
        b, _ = loaded.predict(obs)
        np.testing.assert_array_equal(a, b)
        assert loaded.active_child is not None and meta.active_child is not None
        assert loaded.active_child.name == meta.active_child.name
        obs, *_ = env.step(a)


def test_terminations_are_reattached_by_name(tmp_path):
    def stop(obs, info):
        return True

    path = save_skill(Skill(make(DDPG), "stopper", 5, stop), tmp_path / "t.skill.pt")
    assert read_skill_metadata(path)["skill"]["termination"].endswith("stop")
    with pytest.warns(UserWarning, match="terminations=.*'stopper'"):
        bare = load_skill(path)
    assert bare.termination is None
    assert load_skill(path, terminations={"stopper": stop}).termination is stop


@pytest.fixture
def saved(tmp_path):
    return save_skill(Skill(make(DDPG), "ok", 5), tmp_path / "ok.skill.pt")


def rewrite(path, change):
    payload = th.load(path, weights_only=True)
    change(payload)
    th.save(payload, path)


def test_tampered_weights_or_metadata_fail_the_checksum(saved):
    def bump(payload):
        key = sorted(payload["tensors"])[0]
        payload["tensors"][key] = payload["tensors"][key] + 1e-3

    rewrite(saved, bump)
    with pytest.raises(ValueError, match="failed its checksum"):
        load_skill(saved)


def test_tampered_metadata_fails_the_checksum(saved):
    rewrite(saved, lambda p: p.update(metadata=p["metadata"].replace('"max_steps": 5', '"max_steps": 50')))
    with pytest.raises(ValueError, match="failed its checksum"):
        load_skill(saved)


def test_truncated_file(saved):
    data = saved.read_bytes()
    saved.write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match="truncated or corrupt"):
        load_skill(saved)


class Payload:
    """Unpickling this object runs code: it writes ``marker``."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (exec, (f"open({self.marker!r}, 'w').write('pwned')",))


def test_pickle_payload_is_refused_not_run(tmp_path, saved):
    evil = th.load(saved, weights_only=True)
    evil["tensors"]["actor.mu.0.weight"] = Payload(tmp_path / "marker")
    th.save(evil, tmp_path / "evil.skill.pt")
    with pytest.raises(ValueError, match="Refused to load"):
        load_skill(tmp_path / "evil.skill.pt")
    with pytest.raises(ValueError, match="Refused to load"):
        read_skill_metadata(tmp_path / "evil.skill.pt")
    assert not (tmp_path / "marker").exists()
    # Control: the same payload does run under a plain (unsafe) torch.load, so the refusal above is what stopped it.
    th.save({"x": Payload(tmp_path / "control")}, tmp_path / "control.pt")
    th.load(tmp_path / "control.pt", weights_only=False)
    assert (tmp_path / "control").read_text() == "pwned"


def test_class_names_outside_the_allow_list_are_refused(saved):
    def swap(payload):
        doc = json.loads(payload["metadata"])
        doc["skill"]["policy_kwargs"]["activation_fn"] = {"__class__": "os.system"}
        payload["metadata"] = json.dumps(doc)
        payload["checksum"] = skill_io._checksum(payload["metadata"], payload["tensors"])  # a consistent forgery

    rewrite(saved, swap)
    with pytest.raises(ValueError, match="outside the allowed modules"):
        load_skill(saved)


def test_wrong_kinds_of_file(tmp_path, saved):
    model = make(DDPG)
    model.save(tmp_path / "model.zip")
    with pytest.raises(ValueError, match="SB3 model archive"):
        load_skill(tmp_path / "model.zip")
    th.save({"a": th.zeros(2)}, tmp_path / "weights.pt")
    with pytest.raises(ValueError, match=r"not a skill file: expected format 'sb3-skilltree-skill', found None"):
        load_skill(tmp_path / "weights.pt")
    (tmp_path / "notes.txt").write_text("hello")
    with pytest.raises(ValueError, match="not a readable skill file"):
        load_skill(tmp_path / "notes.txt")
    with zipfile.ZipFile(tmp_path / "other.zip", "w") as archive:
        archive.writestr("x", "y")
    with pytest.raises(ValueError, match="not a readable skill file"):
        load_skill(tmp_path / "other.zip")
    with pytest.raises(FileNotFoundError):
        load_skill(tmp_path / "missing.skill.pt")
    rewrite(saved, lambda p: p.update(format_version=99))
    with pytest.raises(ValueError, match=r"format version 99.*reads 1"):
        load_skill(saved)


def test_unsaveable_inputs(tmp_path):
    skill = Skill(make(DDPG), "s", 3)
    with pytest.raises(TypeError, match="JSON-able"):
        save_skill(skill, tmp_path / "s.pt", seed=np.random.default_rng(0))
    with pytest.raises(TypeError, match="needs a Skill"):
        save_skill(make(DDPG), tmp_path / "s.pt")  # type: ignore[arg-type]
    assert not os.path.exists(tmp_path / "s.pt")


def test_space_json_round_trip():
    from gymnasium import spaces

    for space in (
        spaces.Box(-np.inf, np.inf, (3,), np.float64),
        spaces.Box(np.array([0.0, -1.0], np.float32), np.array([1.0, 2.0], np.float32), dtype=np.float32),
        spaces.Discrete(4, start=1),
    ):
        data = skill_io.space_to_json(space)
        assert skill_io.space_from_json(json.loads(json.dumps(data, allow_nan=False))) == space
    with pytest.raises(TypeError, match="Box and Discrete"):
        skill_io.space_to_json(spaces.MultiBinary(3))

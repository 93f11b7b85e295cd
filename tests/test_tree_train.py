import json
import os
import signal
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch as th
import yaml
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.save_util import load_from_pkl

from sb3_skilltree.__main__ import main
from sb3_skilltree.checkpoint import read_checkpoint
from sb3_skilltree.common import paths
from sb3_skilltree.options import load_skill, read_skill_metadata, save_skill
from sb3_skilltree.options.terminations import AfterSteps, ObstacleWithin
from sb3_skilltree.options.training_chain import read_training_chain, training_chain
from sb3_skilltree.tree import train_node as node_module
from sb3_skilltree.tree.spec import load_tree_spec
from sb3_skilltree.tree.train import NodeInterrupted, train_tree

ROOT = Path(__file__).resolve().parents[1]
HYPERPARAMS = """
default:
  n_timesteps: 100
  learning_starts: 50
  batch_size: 16
  buffer_size: 1000
  noise_type: normal
  noise_std: 0.1
  policy_kwargs: "dict(net_arch=[16])"
"""
META = """
default:
  n_timesteps: 20
  learning_starts: 5
  batch_size: 8
  buffer_size: 100
  target_update_interval: 10
  policy_kwargs: "dict(net_arch=[16])"
"""
TREE = """
name: tiny
root: top
nodes:
  walk: {algorithm: ddpg, course: SkillTree/CheetahWalk-v0, steps: 80, seed: 1, hyperparams: leaf.yml, max_steps: 4}
  jump: {algorithm: td3, course: SkillTree/CheetahBox-v0, steps: 80, seed: 2, hyperparams: leaf.yml, max_steps: 4}
  mid: {algorithm: dqn, children: [walk, jump], course: SkillTree/CheetahBox-v0, steps: 12, option_steps: 3,
        hyperparams: meta.yml, max_steps: 6}
  top: {algorithm: dqn, children: [mid, walk], course: SkillTree/CheetahSteps-v0, steps: 10, option_steps: 6,
        hyperparams: meta.yml, include_last_skill: true}
"""


@pytest.fixture
def spec_path(tmp_path):
    (tmp_path / "leaf.yml").write_text(HYPERPARAMS)
    (tmp_path / "meta.yml").write_text(META)
    path = tmp_path / "tree.yml"
    path.write_text(TREE)
    return path


def test_two_level_tree_trains_bottom_up_and_reuses(spec_path, tmp_path):
    th.set_num_threads(1)
    out = tmp_path / "out"
    logs: list[str] = []
    manifest = train_tree(load_tree_spec(spec_path), out, progress_bar=False, log=logs.append)
    assert [line.split("]")[0][1:] for line in logs if "training" in line] == ["walk", "jump", "mid", "top"]
    nodes = manifest["nodes"]
    assert nodes["walk"]["low_level_steps"] == 80 and nodes["top"]["children"] == ["mid", "walk"]
    assert 0 < nodes["mid"]["low_level_steps"] <= 12 * 3 and nodes["top"]["low_level_steps"] <= 10 * 6
    assert json.loads((out / "manifest.json").read_text()) == manifest

    top = load_skill(out / nodes["top"]["file"])
    assert top.is_meta and [c.name for c in top.children] == ["mid", "walk"] and top.children[0].is_meta
    metadata = read_skill_metadata(out / nodes["top"]["file"])
    assert "train-tree" in json.dumps(metadata)
    # What the whole tree cost: every node once (walk is under mid and top), keyed as its files are
    chain = {nodes[name]["file"].removesuffix(".skill.pt"): nodes[name]["low_level_steps"] for name in nodes}
    assert read_training_chain(out / nodes["top"]["file"]) == chain == training_chain(top)
    assert read_training_chain(out / nodes["mid"]["file"]) == {k: v for k, v in chain.items() if not k.startswith("top-")}
    obs = np.zeros(27)
    for _ in range(20):  # the nested tree acts as one low-level controller
        action, _ = top.predict(obs, deterministic=True)
        assert action.shape == (6,) and np.all(np.abs(action) <= 1)

    # A second run reuses everything; changing one leaf retrains it and its ancestors only.
    logs.clear()
    train_tree(load_tree_spec(spec_path), out, progress_bar=False, log=logs.append)
    assert all("reusing" in line for line in logs) and len(logs) == 4
    spec_path.write_text(TREE.replace("steps: 80, seed: 2", "steps: 90, seed: 2"))
    logs.clear()
    train_tree(load_tree_spec(spec_path), out, progress_bar=False, log=logs.append)
    trained = [line.split("]")[0][1:] for line in logs if "training" in line]
    assert trained == ["jump", "mid", "top"]


def test_a_reused_file_without_a_chain_gets_one_from_the_spec(spec_path, tmp_path):
    th.set_num_threads(1)
    out = tmp_path / "out"
    nodes = train_tree(load_tree_spec(spec_path), out, progress_bar=False, log=lambda _: None)["nodes"]
    chain = read_training_chain(out / nodes["top"]["file"])
    for name in ("walk", "mid"):  # as files written before chains were recorded
        skill = load_skill(out / nodes[name]["file"])
        del skill.metadata["training_chain"]
        save_skill(skill, out / nodes[name]["file"])
    spec_path.write_text(TREE.replace("steps: 10, option_steps: 6", "steps: 11, option_steps: 6"))  # top only retrains
    top = train_tree(load_tree_spec(spec_path), out, progress_bar=False, log=lambda _: None)["nodes"]["top"]
    expected = {key: steps for key, steps in chain.items() if not key.startswith("top-")}
    assert read_training_chain(out / top["file"]) == {**expected, top["file"][:-9]: top["low_level_steps"]}


class SignalAt(BaseCallback):
    """Sends SIGTERM to this process at step ``at``, as ``kill`` or Ctrl-C would."""

    def __init__(self, at: int) -> None:
        super().__init__()
        self.at = at

    def _on_step(self) -> bool:
        if self.num_timesteps == self.at:
            os.kill(os.getpid(), signal.SIGTERM)
        return True


def option_lengths(buffer, gamma=0.99):
    """The low-level steps of each stored meta-transition, from its discount gamma^N."""
    discounts = buffer.discounts[: buffer.pos, 0].astype(np.float64)
    return np.rint(np.log(discounts) / np.log(gamma)).astype(int)


def test_interrupted_node_resumes_with_its_low_level_steps(spec_path, tmp_path, monkeypatch, capsys):
    out = tmp_path / "out"
    interrupt: dict[str, int] = {}
    finished: dict[str, Any] = {}
    real = node_module.learn_resumable

    def learn_resumable(make_model, total, checkpoint_dir, **kwargs):
        node = Path(checkpoint_dir).name.rsplit("-", 1)[0]
        callbacks = [kwargs.pop("callback"), *([SignalAt(interrupt[node])] if node in interrupt else [])]
        model = real(make_model, total, checkpoint_dir, callback=callbacks, **kwargs)
        finished[node] = model.replay_buffer
        return model

    monkeypatch.setattr(node_module, "learn_resumable", learn_resumable)
    argv = ["train-tree", str(spec_path), "--out", str(out), "--no-progress", "--checkpoint-freq", "20"]

    # The leaf "walk" (80 steps, one low-level step each) stops at step 40: the CLI says how to resume.
    interrupt["walk"] = 40
    assert main(argv) == 130
    err = capsys.readouterr().err
    assert "interrupted at step 40 of 80 of node 'walk'" in err and "rerun the same command to resume" in err
    assert "train-tree" in err.splitlines()[-1] and "--checkpoint-freq 20" in err.splitlines()[-1]
    walk_dir = next((out / "checkpoints").glob("walk-*"))
    state = read_checkpoint(walk_dir)
    assert state is not None and state["num_timesteps"] == 40 and state["extra"]["low_level_steps"] == 40
    assert not (out / "manifest.json").exists() or "walk" not in json.loads((out / "manifest.json").read_text())["nodes"]

    # Rerun: walk resumes at 40 (its low-level steps too), jump trains, the meta-controller "mid" stops at meta-step 6
    # (DQN collects 4 steps per rollout: its checkpoint is at 8).
    interrupt.clear()
    interrupt["mid"] = 6
    logs: list[str] = []
    with pytest.raises(NodeInterrupted) as info:
        train_tree(load_tree_spec(spec_path), out, progress_bar=False, log=logs.append, checkpoint_freq=20)
    assert info.value.node == "mid" and info.value.num_timesteps == 8 and info.value.total_timesteps == 12
    assert "resuming from step 40" in logs[0] and "interrupted at step 8 of 12" in logs[-1]
    nodes = json.loads((out / "manifest.json").read_text())["nodes"]
    assert sorted(nodes) == ["jump", "walk"] and nodes["walk"]["low_level_steps"] == 80
    assert not walk_dir.exists()  # the skill file supersedes the checkpoint
    mid_dir = next((out / "checkpoints").glob("mid-*"))
    state = read_checkpoint(mid_dir)
    assert state is not None and state["num_timesteps"] == 8
    assert state["extra"]["low_level_steps"] == option_lengths(load_from_pkl(mid_dir / "replay_buffer.pkl")).sum()

    # Rerun to the end: mid's low-level steps are those of all 12 stored meta-transitions, before and after the resume.
    interrupt.clear()
    logs.clear()
    manifest = train_tree(load_tree_spec(spec_path), out, progress_bar=False, log=logs.append)
    assert [line.split("]")[0][1:] for line in logs if "training" in line] == ["mid", "top"]
    lengths = option_lengths(finished["mid"])
    assert len(lengths) == 12 and 12 < lengths.sum() <= 36
    assert manifest["nodes"]["mid"]["low_level_steps"] == lengths.sum()
    assert manifest["nodes"]["top"]["low_level_steps"] == option_lengths(finished["top"]).sum()
    assert not (out / "checkpoints").exists()
    assert read_skill_metadata(out / manifest["nodes"]["mid"]["file"])["skill"]["metadata"]["low_level_steps"] == lengths.sum()


FINE_TUNE = """
name: tuned
roots: [copy, top]
nodes:
  walk: {algorithm: ddpg, course: SkillTree/CheetahWalk-v0, steps: 80, seed: 1, hyperparams: leaf.yml}
  # No update within its budget (learning_starts > steps): its actor is walk's, unchanged.
  copy: {algorithm: ddpg, course: SkillTree/CheetahBox-v0, steps: 30, hyperparams: leaf.yml, init_from: walk,
         overrides: {learning_starts: 1000}, termination: {name: after_steps, steps: 2}}
  shipped: {pretrained: jump, max_steps: 5, termination: {name: obstacle_within, distance: 2.0, min_height: 0.1}}
  top: {algorithm: dqn, children: [shipped, copy], course: SkillTree/CheetahSteps-v0, steps: 8, option_steps: 3,
        hyperparams: meta.yml}
"""


def test_fine_tuning_pretrained_children_evaluation_and_export(tmp_path):
    th.set_num_threads(1)
    (tmp_path / "leaf.yml").write_text(HYPERPARAMS)
    (tmp_path / "meta.yml").write_text(META)
    (tmp_path / "tree.yml").write_text(FINE_TUNE)
    out, export, logs = tmp_path / "out", tmp_path / "export", []
    manifest = train_tree(
        load_tree_spec(tmp_path / "tree.yml"), out, progress_bar=False, log=logs.append, eval_episodes=2, export=export
    )
    assert "fine-tuned from walk" in next(line for line in logs if line.startswith("[copy] training"))
    assert any(line.startswith("[shipped] pretrained skill") for line in logs)
    nodes = manifest["nodes"]
    assert sorted(nodes) == ["copy", "top", "walk"] and nodes["copy"]["init_from"] == "walk"
    walk = load_skill(out / nodes["walk"]["file"])
    copy = load_skill(out / nodes["copy"]["file"])
    walk_state, copy_state = walk.policy.actor.state_dict(), copy.policy.actor.state_dict()  # what a skill keeps
    assert walk_state.keys() == copy_state.keys()
    assert all(th.equal(walk_state[key], copy_state[key]) for key in walk_state)
    assert (out / nodes["walk"]["model"]).is_file() and "model" not in nodes["top"]
    # Every trained node is evaluated and exported under its own name; the pretrained one is not.
    assert sorted(path.name for path in export.iterdir()) == ["copy.skill.pt", "top.skill.pt", "walk.skill.pt"]
    metadata = read_skill_metadata(export / "copy.skill.pt")["skill"]["metadata"]
    assert metadata["evaluation"]["episodes"] == 2 and metadata["init_from"] == "walk"
    assert metadata["evaluation"] == nodes["copy"]["evaluation"]
    top = load_skill(export / "top.skill.pt")
    assert [child.name for child in top.children] == ["jump", "copy"]
    # The spec's termination conditions travel in the files as data
    assert [child.termination for child in top.children] == [ObstacleWithin(2.0, 0.1), AfterSteps(2)]
    assert top.children[0].max_steps == 5  # a pretrained node's max_steps is the spec's, not the file's (10)
    assert load_skill(export / "copy.skill.pt").termination == AfterSteps(2)


def test_fine_tuned_leaf_learns_from_its_source(tmp_path):
    """With updates, the fine-tuned actor moves away from its source; without init_from it starts elsewhere."""
    th.set_num_threads(1)
    (tmp_path / "leaf.yml").write_text(HYPERPARAMS)
    (tmp_path / "meta.yml").write_text(META)
    spec = FINE_TUNE.replace("learning_starts: 1000", "learning_starts: 10").replace("roots: [copy, top]", "roots: [copy]")
    (tmp_path / "tree.yml").write_text(spec)
    manifest = train_tree(load_tree_spec(tmp_path / "tree.yml"), tmp_path / "out", progress_bar=False, log=lambda _: None)
    walk = load_skill(tmp_path / "out" / manifest["nodes"]["walk"]["file"]).policy.actor.state_dict()
    tuned = load_skill(tmp_path / "out" / manifest["nodes"]["copy"]["file"]).policy.actor.state_dict()
    assert any(not th.equal(walk[key], tuned[key]) for key in walk)
    # A fine-tuned leaf starts from its source: closer to it than a fresh network of the same seed.
    (tmp_path / "tree.yml").write_text(spec.replace(" init_from: walk,", ""))
    fresh_manifest = train_tree(
        load_tree_spec(tmp_path / "tree.yml"), tmp_path / "fresh", progress_bar=False, log=lambda _: None
    )
    fresh = load_skill(tmp_path / "fresh" / fresh_manifest["nodes"]["copy"]["file"]).policy.actor.state_dict()

    def distance(a, b):
        return sum(float((a[key] - b[key]).abs().sum()) for key in a)

    assert distance(tuned, walk) < distance(fresh, walk)


def test_the_v0_chain_builds_end_to_end_at_a_tiny_budget(tmp_path):
    """trees/v0_skills.yml (the chain of the shipped files) at 60 steps a node, learning from step 20."""
    th.set_num_threads(1)
    raw = yaml.safe_load((ROOT / "trees" / "v0_skills.yml").read_text())
    for node in raw["nodes"].values():
        node["steps"] = 60 if node["steps"] > 40000 else 40  # the 40k snapshot stays shorter than the 180k run
        node["overrides"] = {**node.get("overrides", {}), "learning_starts": 20, "batch_size": 16}
    spec = tmp_path / "v0_skills.yml"  # hyperparams by name: the package's files, wherever the spec lies
    spec.write_text(yaml.safe_dump(raw))
    export = tmp_path / "pretrained"
    assert main(["train-tree", str(spec), "--out", str(tmp_path / "out"), "--no-progress", "--export", str(export)]) == 0
    shipped = sorted(f"{name}.skill.pt" for name in raw["nodes"])  # the v0 files (v1's come from trees/steps_v1.yml)
    assert set(shipped) <= {path.name for path in paths.PRETRAINED.glob("*.skill.pt")}
    assert sorted(path.name for path in export.iterdir()) == shipped
    for name in shipped:
        skill = load_skill(export / name)
        assert skill.name == name.removesuffix(".skill.pt") and skill.algorithm == "DDPG"
        assert skill.predict(np.zeros(27), deterministic=True)[0].shape == (6,)


def test_a_leaf_trains_from_the_run_up_of_another_skill(tmp_path):
    th.set_num_threads(1)
    (tmp_path / "leaf.yml").write_text(HYPERPARAMS)
    (tmp_path / "tree.yml").write_text(
        "root: jumper\nnodes:\n"
        "  walk: {pretrained: walk}\n"
        "  jumper: {algorithm: ddpg, course: SkillTree/CheetahBox-v0, steps: 40, hyperparams: leaf.yml,\n"
        "           env_kwargs: {box_height: 0.5, box_length: 0.5, box_x: 5.0, terminate_when_flipped: true},\n"
        "           start_from: {skill: walk, distance: [0.5, 1.0], min_height: 0.4, max_steps: 10}}\n"
    )
    out = tmp_path / "out"
    manifest = train_tree(load_tree_spec(tmp_path / "tree.yml"), out, progress_bar=False, log=lambda _: None, eval_episodes=1)
    jumper = manifest["nodes"]["jumper"]
    # Each 10-step episode starts after the walker's run-up of tens of steps: the budget counts both.
    assert jumper["low_level_steps"] > 40 + 4 * 20
    metadata = read_skill_metadata(out / jumper["file"])["skill"]["metadata"]
    assert metadata["start_from"] == {
        "skill": "walk",
        "distance": [0.5, 1.0],
        "min_height": 0.4,
        "hand_back_past": 2.0,
        "max_steps": 10,
    }
    assert metadata["evaluation"]["episodes"] == 1
    # The walker's training counts in the jumper's: it ran every run-up (a file without a chain: its own steps)
    walker = read_skill_metadata(paths.pretrained_skill("walk"))["skill"]["metadata"]
    assert metadata["training_chain"] == {"walk": walker["low_level_steps"], jumper["file"][:-9]: jumper["low_level_steps"]}


def test_export_only_some_nodes(spec_path, tmp_path, capsys):
    th.set_num_threads(1)
    out, export = tmp_path / "out", tmp_path / "export"
    argv = ["train-tree", str(spec_path), "--out", str(out), "--no-progress", "--export", str(export)]
    assert main([*argv, "--export-nodes", "walk", "top"]) == 0
    assert sorted(path.name for path in export.iterdir()) == ["top.skill.pt", "walk.skill.pt"]
    with pytest.raises(SystemExit):
        main([*argv, "--export-nodes", "fly"])
    assert "--export-nodes needs --export and trained nodes" in capsys.readouterr().err
    with pytest.raises(ValueError, match="'fly' is not a trained node"):
        train_tree(load_tree_spec(spec_path), out, progress_bar=False, log=lambda _: None, export=export, export_nodes=["fly"])


def test_train_tree_pins_torch_threads_and_refuses_a_bad_count(spec_path, tmp_path, capsys):
    """A seeded node repeats only at one thread count: the command sets it (default 1, as the experiments' runs)."""
    th.set_num_threads(2)
    argv = ["train-tree", str(spec_path), "--out", str(tmp_path / "out"), "--no-progress"]
    try:
        assert main(argv) == 0
        assert th.get_num_threads() == 1
        with pytest.raises(SystemExit):
            main([*argv, "--threads", "0"])
        assert "--threads must be a positive integer, got 0" in capsys.readouterr().err
    finally:
        th.set_num_threads(1)

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from sb3_skilltree.common import paths
from sb3_skilltree.experiments import get_experiment
from sb3_skilltree.options import read_skill_metadata
from sb3_skilltree.tree.build import node_setup
from sb3_skilltree.tree.spec import TreeSpecError, load_tree_spec
from sb3_skilltree.wrappers import ScaleReward

ROOT = Path(__file__).resolve().parents[1]


def write(tmp_path, text: str) -> Path:
    (tmp_path / "hp.yml").write_text("default:\n  n_timesteps: 10\n")
    path = tmp_path / "tree.yml"
    path.write_text(text)
    return path


LEAVES = """
  walk: {algorithm: ddpg, course: SkillTree/CheetahWalk-v0, steps: 100, hyperparams: hp.yml}
  jump: {algorithm: td3, course: SkillTree/CheetahBox-v0, steps: 100, env_kwargs: {box_height: null}}
"""


def test_shipped_tree_is_valid():
    tree = load_tree_spec(ROOT / "trees" / "steps.yml")
    assert [node.name for node in tree.post_order()] == ["walk", "jump", "steps"]
    assert tree.nodes["steps"].children == ("walk", "jump") and not tree.nodes["steps"].is_leaf
    assert len({tree.node_hash(name) for name in tree.nodes}) == 3


def test_two_level_tree_and_hashes(tmp_path):
    path = write(
        tmp_path,
        "root: top\nnodes:"
        + LEAVES
        + "  mid: {algorithm: dqn, children: [walk, jump], course: SkillTree/CheetahBox-v0, steps: 5}\n"
        "  top: {algorithm: dqn, children: [mid, walk], course: SkillTree/CheetahSteps-v0, steps: 5, option_steps: 3}\n",
    )
    tree = load_tree_spec(path)
    assert [node.name for node in tree.post_order()] == ["walk", "jump", "mid", "top"]
    before = tree.node_hash("top")
    # Changing a leaf changes every ancestor's hash; changing the hyperparameter file does too.
    path.write_text(path.read_text().replace("steps: 100, hyperparams", "steps: 101, hyperparams"))
    changed = load_tree_spec(path)
    assert changed.node_hash("jump") == tree.node_hash("jump") and changed.node_hash("top") != before
    walk_before = changed.node_hash("walk")
    (tmp_path / "hp.yml").write_text("default:\n  n_timesteps: 11\n")
    assert load_tree_spec(path).node_hash("walk") != walk_before


@pytest.mark.parametrize(
    ("text", "match"),
    [
        (
            "root: a\nnodes:"
            + LEAVES
            + "  a: {algorithm: dqn, children: [walk, run], course: SkillTree/CheetahSteps-v0, steps: 5}\n",
            "missing child 'run'",
        ),
        (
            "root: a\nnodes:" + LEAVES + "  a: {algorithm: dqn, children: [b], course: SkillTree/CheetahSteps-v0, steps: 5}\n"
            "  b: {algorithm: dqn, children: [a, walk], course: SkillTree/CheetahSteps-v0, steps: 5}\n",
            "cycle in the tree: a -> b -> a",
        ),
        (
            "root: walk\nnodes:" + LEAVES + "  x: {algorithm: ddpg, course: SkillTree/CheetahWalk-v0, steps: 5, lr: 1}\n",
            "unknown key 'lr'",
        ),
        (
            "root: walk\nnodes:" + LEAVES + "  x: {algorithm: ppo, course: SkillTree/CheetahWalk-v0, steps: 5}\n",
            "algorithm 'ppo'",
        ),
        (
            "root: walk\nnodes:" + LEAVES + "  x: {algorithm: ddpg, course: SkillTree/Nope-v0, steps: 5}\n",
            "not a registered env ID",
        ),
        (
            "root: walk\nnodes:" + LEAVES + "  x: {algorithm: ddpg, course: SkillTree/CheetahWalk-v0, steps: 0}\n",
            "steps must be",
        ),
        (
            "root: walk\nnodes:" + LEAVES + "  x: {algorithm: ddpg, course: SkillTree/CheetahWalk-v0}\n",
            "missing required key 'steps'",
        ),
        (
            "root: walk\nnodes:"
            + LEAVES
            + "  x: {algorithm: ddpg, course: SkillTree/CheetahWalk-v0, steps: 5, hyperparams: no.yml}\n",
            "no hyperparameter file 'no.yml'",
        ),
        ("root: nope\nnodes:" + LEAVES, "root 'nope' is not a node"),
        ("root: walk\nnodes:" + LEAVES + "extra: 1\n", "unknown top-level key 'extra'"),
        ("root: walk\nnodes: [1, 2\n", "malformed YAML"),
        (
            "root: a\nnodes:"
            + LEAVES
            + "  a: {algorithm: dqn, children: [walk], course: SkillTree/CheetahSteps-v0, steps: 5}\n"
            "  p: {algorithm: ddpg, course: Pendulum-v1, steps: 5}\n"
            "  b: {algorithm: dqn, children: [p], course: SkillTree/CheetahSteps-v0, steps: 5}\n",
            "child 'p' .* does not match its parent 'b'",
        ),
        (
            "root: a\nnodes:"
            + LEAVES
            + "  a: {algorithm: dqn, children: [walk], course: SkillTree/CheetahSteps-v0, steps: 5}\n"
            "  s: {algorithm: ddpg, course: SkillTree/CheetahWalk-v0, steps: 5, env_kwargs: {terrain_scan: 3}}\n"
            "  b: {algorithm: dqn, children: [s], course: SkillTree/CheetahSteps-v0, steps: 5}\n",
            "does not match its parent",
        ),
        (
            "root: walk\nnodes:"
            + LEAVES
            + "  x: {algorithm: ddpg, course: SkillTree/CheetahBox-v0, steps: 5, env_kwargs: {box_height: -1}}\n",
            "rejects env_kwargs",
        ),
        (
            "root: walk\nnodes:"
            + LEAVES
            + "  x: {algorithm: ddpg, course: SkillTree/CheetahWalk-v0, steps: 5, hyperparams: nope}\n",
            "no hyperparameter file 'nope'.*available",
        ),
        (
            "root: walk\nnodes:"
            + LEAVES
            + "  x: {algorithm: ddpg, course: SkillTree/CheetahWalk-v0, steps: 5, overrides: {learning_rat: 1.0}}\n",
            "ddpg does not accept override 'learning_rat'",
        ),
        (
            "root: walk\nnodes:"
            + LEAVES
            + "  x: {algorithm: ddpg, course: SkillTree/CheetahWalk-v0, steps: 5, overrides: [1]}\n",
            "overrides must be a mapping",
        ),
        (
            "root: walk\nnodes:"
            + LEAVES
            + "  x: {algorithm: ddpg, course: SkillTree/CheetahWalk-v0, steps: 5, overrides: {seed: 1}}\n",
            "does not accept override 'seed'",
        ),
        (
            "root: x\nnodes:"
            + LEAVES
            + "  x: {algorithm: ddpg, course: SkillTree/CheetahBox-v0, steps: 5, init_from: jump}\n",
            "init_from 'jump' must be a trained ddpg leaf",
        ),
        (
            "root: x\nnodes:"
            + LEAVES
            + "  x: {algorithm: ddpg, course: SkillTree/CheetahBox-v0, steps: 5, init_from: nope}\n",
            "init_from 'nope' must be a trained ddpg leaf",
        ),
        (
            "root: x\nnodes:" + LEAVES + "  x: {algorithm: ddpg, course: SkillTree/CheetahBox-v0, steps: 5, init_from: x}\n",
            "cycle in the tree: x -> x",
        ),
        (
            "root: x\nnodes:"
            + LEAVES
            + "  w: {pretrained: walk}\n  x: {algorithm: ddpg, course: SkillTree/CheetahBox-v0, steps: 5, init_from: w}\n",
            "init_from 'w' must be a trained ddpg leaf",
        ),
        ("root: w\nnodes:" + LEAVES + "  w: {pretrained: nope}\n", "no shipped skill 'nope'"),
        ("root: w\nnodes:" + LEAVES + "  w: {pretrained: walk, steps: 3}\n", "unknown key 'steps' for a pretrained node"),
        ("root: w\nnodes:" + LEAVES + "  w: {pretrained: hp.yml}\n", "pretrained 'hp.yml' is not a skill file"),
        (
            "root: a\nnodes:"
            + LEAVES
            + "  a: {algorithm: dqn, children: [walk], course: SkillTree/CheetahSteps-v0, steps: 5, init_from: walk}\n",
            "unknown key 'init_from' for a meta node",
        ),
        ("root: walk\nroots: [walk]\nnodes:" + LEAVES, "either 'root'"),
        (
            "root: x\nnodes:"
            + LEAVES
            + "  x: {algorithm: ddpg, course: SkillTree/CheetahBox-v0, steps: 5, start_from: walk}\n",
            "start_from must be a mapping naming",
        ),
        (
            "root: x\nnodes:"
            + LEAVES
            + "  x: {algorithm: ddpg, course: SkillTree/CheetahBox-v0, steps: 5, start_from: {skill: run}}\n",
            "start_from skill 'run' is not a node",
        ),
        (
            "root: x\nnodes:"
            + LEAVES
            + "  x: {algorithm: ddpg, course: SkillTree/CheetahBox-v0, steps: 5, start_from: {skill: walk, speed: 3}}\n",
            "start_from: unknown key 'speed'",
        ),
        (
            "root: x\nnodes:" + LEAVES + "  x: {algorithm: ddpg, course: SkillTree/CheetahBox-v0, steps: 5,\n"
            "     start_from: {skill: walk, distance: [2, 1]}}\n",
            "start_from: distance must have low <= high",
        ),
        (
            "root: x\nnodes:"
            + LEAVES
            + "  p: {algorithm: ddpg, course: Pendulum-v1, steps: 5}\n"
            + "  x: {algorithm: ddpg, course: SkillTree/CheetahBox-v0, steps: 5, start_from: {skill: p}}\n",
            "child 'p' .* does not match its parent 'x'",
        ),
        ("roots: []\nnodes:" + LEAVES, "non-empty list of node names"),
        (
            "root: walk\nnodes:" + LEAVES + "  x: {algorithm: ddpg, course: SkillTree/CheetahWalk-v0, steps: 1.5}\n",
            "steps must be an integer",
        ),
    ],
)
def test_bad_specs_fail_before_training(tmp_path, text, match):
    with pytest.raises(TreeSpecError, match=match):
        load_tree_spec(write(tmp_path, text))


def test_fine_tuning_overrides_pretrained_and_names(tmp_path):
    path = write(
        tmp_path,
        "roots: [tuned, top]\nnodes:"
        + LEAVES
        + "  tuned: {algorithm: ddpg, course: SkillTree/CheetahBox-v0, steps: 5, hyperparams: ddpg, init_from: walk,\n"
        "          overrides: {learning_starts: 3}}\n"
        "  shipped: {pretrained: walk, max_steps: 7}\n"
        "  top: {algorithm: dqn, children: [shipped, tuned], course: SkillTree/CheetahSteps-v0, steps: 5, hyperparams: dqn}\n",
    )
    tree = load_tree_spec(path)
    # init_from is a dependency: walk is trained before the node that fine-tunes it.
    assert [node.name for node in tree.post_order()] == ["walk", "tuned", "shipped", "top"]
    tuned, shipped = tree.nodes["tuned"], tree.nodes["shipped"]
    assert tuned.init_from == "walk" and tuned.overrides == {"learning_starts": 3}
    assert tuned.hyperparams == str(paths.hyperparams_file("ddpg"))  # by name: the package's own file
    assert shipped.is_pretrained and shipped.pretrained == str(paths.pretrained_skill("walk"))
    assert shipped.algorithm == "ddpg" and shipped.course == "SkillTree/CheetahWalk-v0" and shipped.max_steps == 7
    # The fine-tuned node's hash follows its source's.
    before = tree.node_hash("tuned")
    path.write_text(path.read_text().replace("steps: 100, hyperparams", "steps: 99, hyperparams"))
    assert load_tree_spec(path).node_hash("tuned") != before


def test_hash_ignores_keys_left_at_their_defaults(tmp_path):
    plain = load_tree_spec(write(tmp_path, "root: walk\nnodes:" + LEAVES))
    explicit = load_tree_spec(
        write(tmp_path, "root: walk\nnodes:" + LEAVES.replace("hyperparams: hp.yml}", "hyperparams: hp.yml, overrides: {}}"))
    )
    assert plain.node_hash("walk") == explicit.node_hash("walk")


def test_termination_is_data_in_the_spec_and_in_the_hash(tmp_path):
    top = "  top: {algorithm: dqn, children: [walk, jump], course: SkillTree/CheetahBox-v0, steps: 5}\n"
    base = "root: top\nnodes:" + LEAVES + top
    plain = load_tree_spec(write(tmp_path, base))
    text = base.replace("hyperparams: hp.yml}", "hyperparams: hp.yml, termination: {name: obstacle_within, distance: 2}}")
    tree = load_tree_spec(write(tmp_path, text))
    assert tree.nodes["walk"].termination == {"name": "obstacle_within", "distance": 2.0, "min_height": 0.0}
    assert plain.nodes["jump"].termination is None and plain.node_hash("jump") == tree.node_hash("jump")
    assert plain.node_hash("walk") != tree.node_hash("walk") and plain.node_hash("top") != tree.node_hash("top")
    shipped = load_tree_spec(write(tmp_path, "root: s\nnodes:\n  s: {pretrained: walk, termination: past_obstacle}\n"))
    assert shipped.nodes["s"].termination == {"name": "past_obstacle", "distance": 0.0, "min_height": 0.0}
    for bad, match in (
        ("termination: landed", "node 'walk'.*: termination: unknown termination 'landed'"),
        ("termination: {name: after_steps, step: 2}", "node 'walk'.*termination 'after_steps' has no parameter 'step'"),
        ("termination: {name: after_steps, steps: 0}", "node 'walk'.*after_steps steps must be an integer >= 1"),
    ):
        with pytest.raises(TreeSpecError, match=match):
            load_tree_spec(write(tmp_path, base.replace("hyperparams: hp.yml}", f"hyperparams: hp.yml, {bad}}}")))


def test_shipped_specs_are_valid():
    chain = load_tree_spec(ROOT / "trees" / "v0_skills.yml")
    v1 = load_tree_spec(ROOT / "trees" / "steps_v1.yml")
    shipped = {path.name.removesuffix(".skill.pt") for path in paths.PRETRAINED.glob("*.skill.pt")}
    tree = load_tree_spec(ROOT / "trees" / "steps_v1_tree.yml")
    seeds = {seed: load_tree_spec(ROOT / "trees" / f"steps_v1_s{seed}.yml") for seed in (1, 2)}
    v1_files = {"walk_v1", "jump_v1", "tree_v1"} | {f"{role}_v1_s{seed}" for role in ("walk", "jump") for seed in seeds}
    flat_v1 = "flat_ddpg_v1"  # exported from the steps_v1 experiment's ddpg_equal run, not made by a spec
    assert set(chain.nodes) | v1_files | {flat_v1} == shipped and "tree_v1" in tree.nodes  # a node per file
    experiment = get_experiment("steps_v1")
    recorded = read_skill_metadata(paths.pretrained_skill(flat_v1))["skill"]["metadata"]
    arm = experiment.arm("ddpg_equal")
    assert (recorded["course"], recorded["env_kwargs"], recorded["steps"]) == (arm.course, arm.env_kwargs, arm.steps)
    assert recorded["training_command"] == "python -m sb3_skilltree.experiments steps_v1 --arms ddpg_equal --seeds 0"
    for name in ("walk_v1", "jump_v1"):  # made by train-tree from trees/steps_v1.yml: its spec hash is the node's
        assert read_skill_metadata(paths.pretrained_skill(name))["skill"]["metadata"]["spec_hash"] == v1.node_hash(name)
        # the seed-1 and seed-2 files: the same nodes of trees/steps_v1_s<seed>.yml, renamed with the suffix
        for seed, spec in seeds.items():
            recorded = read_skill_metadata(paths.pretrained_skill(f"{name}_s{seed}"))["skill"]["metadata"]
            assert recorded["spec_hash"] == spec.node_hash(name) and recorded["seed"] == seed
    for node in chain.nodes.values():
        # The spec says what each shipped file's metadata records of the command that made it.
        recorded = read_skill_metadata(paths.pretrained_skill(node.name))["skill"]["metadata"]
        assert (node.course, node.env_kwargs, node.seed, node.steps) == (
            recorded["course"],
            recorded["env_kwargs"],
            recorded["seed"],
            recorded["steps"],
        ), node.name
        command = recorded["training_command"]
        assert node.overrides.get("learning_starts", 5000) == command["learning_starts"]
        assert (node.init_from is None) == (command["init_from"] is None), node.name
        if node.init_from is not None:  # fine-tuned from the model its init_from node's file was exported from
            source = read_skill_metadata(paths.pretrained_skill(node.init_from))["skill"]["metadata"]["source"]
            assert command["init_from"] == source, node.name
        _, policy, kwargs, _ = node_setup(node, n_actions=6)
        assert policy == "MlpPolicy" and kwargs["policy_kwargs"] == {"net_arch": command["net_arch"]}
        assert kwargs["learning_rate"] == command["learning_rate"] and kwargs["batch_size"] == 256
        assert np.allclose(kwargs["action_noise"]._sigma, command["noise_std"])


def test_every_shipped_spec_loads():
    specs = {path.name: load_tree_spec(path) for path in sorted((ROOT / "trees").glob("*.yml"))}
    assert {"steps.yml", "steps_v1.yml", "steps_v1_tree.yml", "v0_skills.yml"} <= set(specs)
    tree = specs["steps_v1_tree.yml"]  # the v1 tree's options end where the hand-over rule hands over
    assert tree.nodes["walk"].termination == {"name": "obstacle_within", "distance": 3.5, "min_height": 0.4}
    assert tree.nodes["jump"].termination == {"name": "past_obstacle", "distance": 1.5, "min_height": 0.4}
    assert tree.nodes["tree_task"].env_kwargs["reward_mode"] == "task"
    assert tree.nodes["tree_v1"].observation_extras == ("next_obstacle_distance", "next_obstacle_height")
    assert [tree.nodes[f"tree_v1_meta{seed}"].seed for seed in (1, 2)] == [1, 2]
    # the skill seeds' chains are trees/steps_v1.yml with every node on another seed
    base = specs["steps_v1.yml"]
    for seed in (1, 2):
        other = specs[f"steps_v1_s{seed}.yml"]
        assert other.roots == base.roots and other.nodes.keys() == base.nodes.keys()
        assert all(other.nodes[name] == replace(node, seed=seed) for name, node in base.nodes.items())


def test_start_from_is_a_dependency_and_in_the_hash(tmp_path):
    text = (
        "root: jumper\nnodes:"
        + LEAVES
        + "  jumper: {algorithm: ddpg, course: SkillTree/CheetahBox-v0, steps: 5, init_from: walk,\n"
        "           start_from: {skill: jump, distance: [0.5, 1.0], min_height: 0.4}}\n"
    )
    tree = load_tree_spec(write(tmp_path, text))
    assert [node.name for node in tree.post_order()] == ["walk", "jump", "jumper"]
    jumper = tree.nodes["jumper"]
    assert jumper.start_from == "jump"
    assert jumper.run_up == {"distance": [0.5, 1.0], "min_height": 0.4, "hand_back_past": 2.0, "max_steps": 100}
    before = tree.node_hash("jumper")
    changed = load_tree_spec(write(tmp_path, text.replace("steps: 100, env_kwargs", "steps: 99, env_kwargs")))
    assert changed.node_hash("jumper") != before  # the run-up skill changed
    moved = load_tree_spec(write(tmp_path, text.replace("distance: [0.5, 1.0]", "distance: [0.5, 1.5]")))
    assert moved.node_hash("jumper") != before


def test_an_env_wrapper_override_is_checked_as_in_a_zoo_file(tmp_path):
    node = "  x: {algorithm: ddpg, course: SkillTree/CheetahWalk-v0, steps: 5, hyperparams: hp.yml,\n"
    wrapper = "     overrides: {env_wrapper: [{sb3_skilltree.wrappers.ScaleReward: {scale: 0.1}}]}}\n"
    spec = load_tree_spec(write(tmp_path, "root: x\nnodes:" + LEAVES + node + wrapper))
    assert node_setup(spec.nodes["x"], 6).wrappers == [(ScaleReward, {"scale": 0.1})]
    with pytest.raises(TreeSpecError, match=r"node 'x': .*env_wrapper.*os\.system"):
        load_tree_spec(
            write(
                tmp_path,
                "root: x\nnodes:" + LEAVES + node + wrapper.replace("sb3_skilltree.wrappers.ScaleReward", "os.system"),
            )
        )

from pathlib import Path

from sb3_skilltree.tree.nodes import NodeSpec, TreeSpec, dependencies


def node(name: str, **kwargs) -> NodeSpec:
    return NodeSpec(name, kwargs.pop("algorithm", "ddpg"), "SkillTree/CheetahWalk-v0", 10, **kwargs)


def tree() -> TreeSpec:
    nodes = {
        "walk": node("walk"),
        "jump": node("jump", init_from="walk", start_from="run"),
        "run": node("run"),
        "top": node("top", algorithm="dqn", children=("walk", "jump")),
    }
    return TreeSpec(Path("tree.yml"), "t", ("top",), nodes)


def test_dependencies_are_children_init_from_and_start_from():
    nodes = tree().nodes
    assert dependencies(nodes["top"]) == ("walk", "jump")
    assert dependencies(nodes["jump"]) == ("walk", "run")
    assert dependencies(nodes["walk"]) == ()


def test_post_order_puts_every_dependency_first_once():
    spec = tree()
    assert [n.name for n in spec.post_order()] == ["walk", "run", "jump", "top"]
    assert [n.name for n in spec.post_order("jump")] == ["walk", "run", "jump"]
    assert spec.root == "top" and spec.nodes["walk"].is_leaf and not spec.nodes["top"].is_leaf


def test_hash_follows_every_dependency():
    spec = tree()
    before = spec.node_hash("top")
    changed = TreeSpec(spec.path, spec.name, spec.roots, {**spec.nodes, "run": node("run", seed=1)})
    assert changed.node_hash("walk") == spec.node_hash("walk")
    assert changed.node_hash("jump") != spec.node_hash("jump") and changed.node_hash("top") != before

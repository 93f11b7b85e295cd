"""The checks of a tree spec across its nodes, made by :func:`~sb3_skilltree.tree.spec.load_tree_spec` once every node
is parsed: the graph (roots, children, ``start_from``, ``init_from``, cycles), the spaces each child and parent act on,
every trained node's model setup and the meta-controllers' observation extras."""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path

import gymnasium as gym
import numpy as np

from sb3_skilltree.hyperparams import HyperparameterError
from sb3_skilltree.options import read_skill_metadata
from sb3_skilltree.options.skill_io import space_from_json
from sb3_skilltree.tree.build import node_setup
from sb3_skilltree.tree.nodes import NodeSpec, TreeSpecError, dependencies


def check_graph(path: Path, roots: tuple[str, ...], nodes: dict[str, NodeSpec]) -> None:
    """Every root, child and ``start_from`` skill must be a node, every ``init_from`` a trained leaf of this spec with
    the same algorithm, and the tree must have no cycle.

    :param path: what to name in error messages
    :param roots: the nodes to train
    :param nodes: the nodes by name
    :raises TreeSpecError: a missing node, a bad ``init_from`` or a cycle, naming the node
    """
    for root in roots:
        if root not in nodes:
            raise TreeSpecError(f"{path}: root {root!r} is not a node; nodes: {sorted(nodes)}")
    for node in nodes.values():
        for child in node.children:
            if child not in nodes:
                raise TreeSpecError(f"{path}: node {node.name!r} has a missing child {child!r}; nodes: {sorted(nodes)}")
        if node.start_from is not None and node.start_from not in nodes:
            raise TreeSpecError(
                f"{path}: node {node.name!r}: start_from skill {node.start_from!r} is not a node; nodes: {sorted(nodes)}"
            )
        if node.init_from is not None:
            source = nodes.get(node.init_from)
            if source is None or not source.is_leaf or source.is_pretrained or source.algorithm != node.algorithm:
                raise TreeSpecError(
                    f"{path}: node {node.name!r}: init_from {node.init_from!r} must be a trained {node.algorithm} leaf "
                    f"of this spec (a pretrained skill file keeps only the network that acts, not the model)"
                )
    state: dict[str, str] = {}

    def visit(name: str, trail: list[str]) -> None:
        if state.get(name) == "open":
            cycle = [*trail[trail.index(name) :], name]
            raise TreeSpecError(f"{path}: cycle in the tree: {' -> '.join(cycle)}")
        if state.get(name) == "done":
            return
        state[name] = "open"
        for dependency in dependencies(nodes[name]):
            visit(dependency, [*trail, name])
        state[name] = "done"

    for name in nodes:
        visit(name, [])


def _spaces(path: Path, node: NodeSpec) -> tuple[gym.Space, gym.Space]:
    """The observation and action spaces a node acts on (a pretrained node: those stored in its file)."""
    if node.is_pretrained:
        skill = read_skill_metadata(node.pretrained)["skill"]  # type: ignore[arg-type]
        return space_from_json(skill["observation_space"]), space_from_json(skill["action_space"])
    try:
        env = gym.make(node.course, **node.env_kwargs)
    except (TypeError, ValueError) as error:
        raise TreeSpecError(f"{path}: node {node.name!r}: {node.course} rejects env_kwargs: {error}") from None
    spaces = (env.observation_space, env.action_space)
    env.close()
    return spaces


def check_observation_extras(path: Path, nodes: Mapping[str, NodeSpec]) -> None:
    """Every meta-controller's ``observation_extras`` must be keys of its course's reset info.

    :param path: what to name in error messages
    :param nodes: the nodes by name
    :raises TreeSpecError: a key the info lacks, naming the node and the key
    """
    for node in nodes.values():
        if not node.observation_extras:
            continue
        env = gym.make(node.course, **node.env_kwargs)
        _, info = env.reset(seed=0)
        env.close()
        missing = [key for key in node.observation_extras if key not in info]
        if missing:
            raise TreeSpecError(
                f"{path}: node {node.name!r}: observation extra {missing[0]!r} is not in {node.course}'s info; "
                f"its info has {sorted(info)}"
            )


def check_spaces(path: Path, nodes: Mapping[str, NodeSpec]) -> dict[str, tuple[gym.Space, gym.Space]]:
    """Every child must act on its parent's course (same observation and action spaces), and every course must accept
    its ``env_kwargs``.

    :param path: what to name in error messages
    :param nodes: the nodes by name
    :return: each node's (observation, action) spaces
    :raises TreeSpecError: a mismatch, naming the child, the parent and both spaces
    """
    by_course: dict[str, tuple[gym.Space, gym.Space]] = {}
    spaces = {}
    for name, node in nodes.items():  # one env per distinct course and kwargs
        key = json.dumps([node.course, node.env_kwargs, node.pretrained], sort_keys=True, default=str)
        if key not in by_course:
            by_course[key] = _spaces(path, node)
        spaces[name] = by_course[key]
    for node in nodes.values():
        parent_obs, parent_act = spaces[node.name]
        for child_name in (*node.children, *((node.start_from,) if node.start_from else ())):
            child_obs, child_act = spaces[child_name]
            if child_obs != parent_obs or child_act != parent_act:
                raise TreeSpecError(
                    f"{path}: child {child_name!r} ({nodes[child_name].course}: observations {child_obs}, actions "
                    f"{child_act}) does not match its parent {node.name!r} ({node.course}: observations {parent_obs}, "
                    f"actions {parent_act})"
                )
    return spaces


def check_hyperparameters(
    path: Path, nodes: Mapping[str, NodeSpec], spaces: Mapping[str, tuple[gym.Space, gym.Space]]
) -> None:
    """Build every trained node's model setup (its zoo entry with its overrides) now, so that a key the algorithm does
    not accept fails before the first node trains, not when its own turn comes.

    :param path: what to name in error messages
    :param nodes: the nodes by name
    :param spaces: their (observation, action) spaces, as :func:`check_spaces` returns them
    :raises TreeSpecError: the reader's error, naming the node
    """
    for node in nodes.values():
        if node.is_pretrained:
            continue
        n_actions = int(np.prod(spaces[node.name][1].shape)) if node.is_leaf else None  # type: ignore[arg-type]
        try:
            node_setup(node, n_actions)
        except HyperparameterError as error:
            raise TreeSpecError(f"{path}: node {node.name!r}: {error}") from None

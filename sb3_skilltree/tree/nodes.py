"""The data model of a skill tree: its nodes, their dependencies and content hashes (read by :mod:`.spec`)."""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any


class TreeSpecError(ValueError):
    """A tree spec is invalid (the message names the file, the node and the problem)."""


@dataclass(frozen=True)
class NodeSpec:
    """One node of a skill tree.

    :param name: the node's name (its key under ``nodes``)
    :param algorithm: ``ddpg``/``td3``/``sac``/``naf`` for a leaf, ``dqn`` for a meta-controller
    :param course: the registered env ID it trains on (a pretrained node: the course its file names)
    :param steps: training steps (low-level env steps for a leaf, meta-steps for a meta-controller)
    :param seed: training seed
    :param env_kwargs: kwargs for ``gymnasium.make(course, ...)``
    :param hyperparams: rl-zoo3 YAML file (an absolute path after loading), or ``None`` for the algorithm defaults
    :param overrides: constructor kwargs that replace the hyperparameter file's
    :param init_from: the leaf whose trained model this leaf fine-tunes (``None``: trained from scratch)
    :param pretrained: a shipped skill file this node loads instead of training (an absolute path)
    :param start_from: the node whose skill runs up to the obstacle before this leaf takes over (``None``: no run-up)
    :param run_up: the run-up's :class:`~sb3_skilltree.options.run_up.RunUpConfig`, as a dict
    :param max_steps: how many low-level steps this node runs when a parent picks it
    :param children: child node names (meta-controllers only)
    :param option_steps: low-level steps per meta-step (meta-controllers only)
    :param include_last_skill: append a one-hot of the last skill to the meta-controller's observation
    :param termination: the registered condition that ends this node's option early when a parent runs it, as data
        (``{"name": ..., **parameters}``; ``None``: only ``max_steps`` and the parent's ``option_steps`` end it)
    :param observation_extras: info keys appended to the meta-controller's observation (meta-controllers only)
    """

    name: str
    algorithm: str
    course: str
    steps: int
    seed: int = 0
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    hyperparams: str | None = None
    overrides: dict[str, Any] = field(default_factory=dict)
    init_from: str | None = None
    pretrained: str | None = None
    start_from: str | None = None
    run_up: dict[str, Any] = field(default_factory=dict)
    max_steps: int = 10
    children: tuple[str, ...] = ()
    option_steps: int = 10
    include_last_skill: bool = False
    termination: dict[str, Any] | None = None
    observation_extras: tuple[str, ...] = ()

    @property
    def is_leaf(self) -> bool:
        """Whether the node has no children (a trained leaf or a pretrained skill)."""
        return not self.children

    @property
    def is_pretrained(self) -> bool:
        """Whether the node loads a shipped skill file instead of training."""
        return self.pretrained is not None


@dataclass(frozen=True)
class TreeSpec:
    """A validated tree: its nodes and roots, with a content hash per node.

    :param path: the spec file
    :param name: the tree's name
    :param roots: the nodes trained (with everything under them), in order
    :param nodes: every node by name
    """

    path: Path
    name: str
    roots: tuple[str, ...]
    nodes: dict[str, NodeSpec]

    @property
    def root(self) -> str:
        """The last root (the tree's top when there is one root)."""
        return self.roots[-1]

    def post_order(self, name: str | None = None) -> list[NodeSpec]:
        """Nodes under ``name`` (default: every root), each after its children and its ``init_from``, each once."""
        order: list[NodeSpec] = []
        seen: set[str] = set()

        def visit(node_name: str) -> None:
            if node_name in seen:
                return
            seen.add(node_name)
            for dependency in dependencies(self.nodes[node_name]):
                visit(dependency)
            order.append(self.nodes[node_name])

        for root in self.roots if name is None else (name,):
            visit(root)
        return order

    def node_hash(self, name: str) -> str:
        """sha256 of the node's spec, its hyperparameter (or skill) file's content and its dependencies' hashes.

        A node whose hash matches an earlier run is reused instead of retrained. Keys left at their defaults that
        older specs did not have (``overrides``, ``init_from``, ``pretrained``, ``termination``, ...) are not hashed,
        so their nodes keep their hashes.
        """
        node = self.nodes[name]
        content = asdict(node)
        content.pop("name")
        for key in ("overrides", "init_from", "pretrained", "start_from", "run_up", "termination", "observation_extras"):
            if not content[key]:
                content.pop(key)
        for key in ("hyperparams", "pretrained"):
            if content.get(key) is not None:
                content[key] = hashlib.sha256(Path(content[key]).read_bytes()).hexdigest()
        content["children"] = [self.node_hash(child) for child in node.children]
        for key in ("init_from", "start_from"):
            if getattr(node, key) is not None:
                content[key] = self.node_hash(getattr(node, key))
        return hashlib.sha256(json.dumps(content, sort_keys=True, default=str).encode()).hexdigest()


def dependencies(node: NodeSpec) -> tuple[str, ...]:
    """The nodes that must be trained before ``node``: its children, the leaf it fine-tunes from and its run-up's skill."""
    return (*node.children, *(name for name in (node.init_from, node.start_from) if name is not None))

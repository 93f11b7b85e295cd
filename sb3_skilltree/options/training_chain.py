"""What a skill cost to train, all of it: its own low-level steps and those of every node it was built from.

A skill trained by ``train-tree`` records in its metadata a ``training_chain``: ``{"<node>-<hash12>": low-level
steps}`` for itself and every node it depends on (the node it was fine-tuned from, the skill that ran its run-ups,
a meta-controller's children), each once. Two skills that share a node (a walker and a jumper fine-tuned from the
same flat walker) then add up to their union, not twice the shared node: :func:`chain_steps`.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path

from sb3_skilltree.options.skill import Skill
from sb3_skilltree.options.skill_io import read_skill_metadata

#: The metadata key of a skill's training chain.
TRAINING_CHAIN = "training_chain"


def _own_key(name: str, metadata: Mapping[str, object]) -> str:
    spec_hash = metadata.get("spec_hash")
    return f"{name}-{spec_hash[:12]}" if isinstance(spec_hash, str) else name


def _steps(name: str, key: str, value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, int | float) or value < 0 or int(value) != value:
        raise ValueError(f"skill {name!r}: {key} must be a whole number of steps >= 0, got {value!r}")
    return int(value)


def _chain_of_node(name: str, metadata: Mapping[str, object], children: Iterable[tuple[str, Mapping, list]]) -> dict[str, int]:
    recorded = metadata.get(TRAINING_CHAIN)
    if recorded is not None:
        if not isinstance(recorded, Mapping):
            raise ValueError(f"skill {name!r}: {TRAINING_CHAIN} must map node keys to step counts, got {recorded!r}")
        return {str(key): _steps(name, f"{TRAINING_CHAIN}[{key!r}]", steps) for key, steps in recorded.items()}
    # A file from before training chains were recorded: its own steps and its children's chains
    chain = {_own_key(name, metadata): _steps(name, "low_level_steps", metadata.get("low_level_steps", 0))}
    for child_name, child_metadata, grandchildren in children:
        chain.update(_chain_of_node(child_name, child_metadata, grandchildren))
    return chain


def _document_children(node: Mapping) -> list[tuple[str, Mapping, list]]:
    return [(child["name"], child.get("metadata") or {}, _document_children(child)) for child in node.get("children") or ()]


def training_chain(skill: Skill) -> dict[str, int]:
    """
    :param skill: A skill (loaded from a file, or just trained with its metadata set)
    :return: Its training chain, ``{"<node>-<hash12>": low-level steps}``; for a skill that records none, its own
        ``low_level_steps`` (0 if unknown) under its name, and its children's chains
    """

    def children(of: Skill) -> list[tuple[str, Mapping, list]]:
        return [(child.name, child.metadata, children(child)) for child in of.children or ()]

    return _chain_of_node(skill.name, skill.metadata, children(skill))


def read_training_chain(path: str | Path) -> dict[str, int]:
    """
    :param path: A skill file (or a Hub reference)
    :return: Its training chain, read from its metadata without building a network (see :func:`training_chain`)
    """
    root = read_skill_metadata(path)["skill"]
    return _chain_of_node(root["name"], root.get("metadata") or {}, _document_children(root))


def merge_chains(*chains: Mapping[str, int]) -> dict[str, int]:
    """
    :param chains: Training chains
    :return: Their union (a node in several counts once)
    """
    merged: dict[str, int] = {}
    for chain in chains:
        merged.update(chain)
    return merged


def chain_steps(*chains: Mapping[str, int]) -> int:
    """
    :param chains: Training chains (of the skills a tree is built from, say)
    :return: The low-level steps of their union: what training all of them cost
    """
    return sum(merge_chains(*chains).values())

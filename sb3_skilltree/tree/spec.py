"""Skill trees as YAML specs, validated before any training starts.

A spec names its nodes. A leaf is a skill trained on a course (optionally fine-tuned from another leaf); a
``pretrained`` node is a skill shipped with the package; an internal node is a meta-controller over its children
(any depth)::

    roots: [steps]
    nodes:
      walk: {algorithm: ddpg, course: SkillTree/CheetahWalk-v0, steps: 80000, hyperparams: ddpg}
      jump: {algorithm: ddpg, course: SkillTree/CheetahBox-v0, env_kwargs: {box_height: null}, steps: 60000,
             hyperparams: ddpg, init_from: walk, overrides: {learning_starts: 1000}}
      steps: {algorithm: dqn, children: [walk, jump], course: SkillTree/CheetahSteps-v0, steps: 4000,
              hyperparams: dqn, option_steps: 10}

Keys of a trained node:

- ``algorithm``: ``ddpg``/``td3``/``sac``/``naf`` for a leaf, ``dqn`` for a meta-controller (one with ``children``);
- ``course``, ``env_kwargs``: the registered env ID it trains on and the kwargs for ``gymnasium.make``;
- ``hyperparams``: an rl-zoo3 file by name (``ddpg`` is the package's ``zoo_hyperparams/ddpg.yml``, so the spec works
  from an installed wheel) or by a path relative to the spec (``../my_params/ddpg.yml``); the course's entry is
  used, else its ``default``; ``overrides``: constructor kwargs (or ``noise_type``/``noise_std``/``env_wrapper``)
  replacing the entry's;
- ``steps``, ``seed``: the training budget (env steps; meta-steps for a meta-controller) and seed;
- ``init_from``: another leaf of the same algorithm whose trained weights (and optimiser state) this leaf starts from;
- ``start_from``: ``{skill: walk, distance: [0.5, 2.5], min_height: 0.45, hand_back_past: 2.0, max_steps: 100}``: every
  training episode of this leaf starts where a hand-over would, after the node ``skill`` ran up to the next obstacle at
  least ``min_height`` tall (:class:`~sb3_skilltree.options.run_up.RunUp`);
- ``max_steps``: low-level steps this node runs when a parent picks it;
- ``termination``: what ends this node's option earlier when a parent runs it, a registered condition by name with
  its parameters (``{name: obstacle_within, distance: 3.5, min_height: 0.4}``,
  :mod:`sb3_skilltree.options.terminations`); stored in the node's skill file;
- ``children``, ``option_steps``, ``include_last_skill``, ``observation_extras``: a meta-controller's skills, the
  low-level steps per meta-step, whether a one-hot of the last skill is appended to its observation, and the info
  keys appended before it (``[next_obstacle_distance, next_obstacle_height]``; the course's reset info must have
  them).

A ``pretrained`` node (``walk: {pretrained: walk}``) loads ``sb3_skilltree/pretrained/walk.skill.pt`` (or a path
relative to the spec); it takes only ``max_steps``, ``termination`` and ``description`` besides.

``root`` names the node to train (its subtree); ``roots`` lists several. The file is read with ``yaml.safe_load``
(anchors and merge keys work). An unknown key, a missing child, a cycle, an unknown algorithm or course, an override
the algorithm does not accept, an ``init_from`` that is not a leaf of the same algorithm, or a child whose observation
or action space differs from its parent's course raises :class:`TreeSpecError`.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
import yaml

from sb3_skilltree.common.algorithms import algorithm_class
from sb3_skilltree.common.checks import check_int
from sb3_skilltree.common.paths import hyperparams_file, pretrained_skill
from sb3_skilltree.hyperparams import constructor_arguments
from sb3_skilltree.options import read_skill_metadata
from sb3_skilltree.options.run_up import RunUpConfig
from sb3_skilltree.options.observations import check_extras
from sb3_skilltree.options.terminations import make_termination
from sb3_skilltree.tree.checks import check_graph, check_hyperparameters, check_observation_extras, check_spaces
from sb3_skilltree.tree.nodes import NodeSpec, TreeSpec, TreeSpecError, dependencies

__all__ = [
    "NodeSpec",
    "TreeSpec",
    "TreeSpecError",
    "check_hyperparameters",
    "check_observation_extras",
    "check_spaces",
    "dependencies",
    "load_tree_spec",
    "parse_node",
]

LEAF_ALGORITHMS = ("ddpg", "td3", "sac", "naf")
META_ALGORITHMS = ("dqn",)
TOP_KEYS = frozenset({"name", "root", "roots", "nodes", "description"})
COMMON_KEYS = frozenset({"max_steps", "description", "termination"})
TRAINED_KEYS = COMMON_KEYS | {"algorithm", "course", "env_kwargs", "hyperparams", "overrides", "steps", "seed"}
LEAF_KEYS = TRAINED_KEYS | {"init_from", "start_from"}
META_KEYS = TRAINED_KEYS | {"children", "option_steps", "include_last_skill", "observation_extras"}
PRETRAINED_KEYS = COMMON_KEYS | {"pretrained"}
#: rl-zoo3 keys an override may set besides constructor arguments (the noise keys build ``action_noise``, a decaying
#: one with ``noise_std_final`` and ``noise_decay_steps``; ``env_wrapper`` wraps the training env, checked as a zoo
#: file's is).
ZOO_OVERRIDE_KEYS = frozenset({"noise_type", "noise_std", "noise_std_final", "noise_decay_steps", "env_wrapper"})
#: Constructor arguments that a spec never sets (the trainer does).
RESERVED_ARGUMENTS = frozenset({"seed", "replay_buffer_class", "replay_buffer_kwargs"})


def _int(where: str, key: str, value: Any, low: int) -> int:
    try:
        return check_int(key, value, low)
    except (TypeError, ValueError) as error:
        raise TreeSpecError(f"{where}: {error}") from None


def _file(where: str, key: str, value: Any, base_dir: Path, by_name: Any) -> str:
    """A file given by name (no folder, no suffix: the package's own) or by a path relative to ``base_dir``."""
    if not isinstance(value, str) or not value:
        raise TreeSpecError(f"{where}: {key} must be a file name or path, got {value!r}")
    if "/" not in value and "\\" not in value and "." not in value:
        try:
            return str(by_name(value))
        except FileNotFoundError as error:
            raise TreeSpecError(f"{where}: {key}: {error}") from None
    resolved = (base_dir / value).resolve()
    if not resolved.is_file():
        noun = {"hyperparams": "hyperparameter", "pretrained": "skill"}.get(key, key)
        raise TreeSpecError(f"{where}: no {noun} file {value!r} (looked at {resolved})")
    return str(resolved)


def _check_overrides(where: str, algorithm: str, overrides: Any) -> dict[str, Any]:
    if not isinstance(overrides, Mapping):
        raise TreeSpecError(f"{where}: overrides must be a mapping of constructor arguments, got {overrides!r}")
    accepted = (constructor_arguments(algorithm_class(algorithm)) - RESERVED_ARGUMENTS) | ZOO_OVERRIDE_KEYS
    for key in overrides:
        if key not in accepted:
            raise TreeSpecError(f"{where}: {algorithm} does not accept override {key!r}; allowed: {sorted(accepted)}")
    return dict(overrides)


def _start_from(where: str, raw: Any) -> tuple[str | None, dict[str, Any]]:
    """The run-up's skill node and its checked :class:`RunUpConfig` (as a dict)."""
    if raw is None:
        return None, {}
    if not isinstance(raw, Mapping) or not isinstance(raw.get("skill"), str):
        raise TreeSpecError(f"{where}: start_from must be a mapping naming the run-up's skill node (skill: walk), got {raw!r}")
    try:
        config = RunUpConfig.from_mapping({key: value for key, value in raw.items() if key != "skill"})
    except (TypeError, ValueError) as error:
        raise TreeSpecError(f"{where}: start_from: {error}") from None
    return raw["skill"], config.to_dict()


def _termination(where: str, raw: Any) -> dict[str, Any] | None:
    """The node's termination condition, checked, as data."""
    if raw is None:
        return None
    try:
        return make_termination(raw).to_dict()
    except (TypeError, ValueError) as error:
        raise TreeSpecError(f"{where}: termination: {error}") from None


def _pretrained_node(where: str, name: str, raw: Mapping[str, Any], base_dir: Path) -> NodeSpec:
    path = _file(where, "pretrained", raw["pretrained"], base_dir, pretrained_skill)
    try:
        skill = read_skill_metadata(path)["skill"]
    except (OSError, ValueError) as error:
        raise TreeSpecError(f"{where}: pretrained {raw['pretrained']!r} is not a skill file: {error}") from None
    metadata = skill.get("metadata", {})
    return NodeSpec(
        name=name,
        algorithm=str(skill["algorithm"]).lower(),
        course=str(metadata.get("course", "")),
        steps=int(metadata.get("low_level_steps", 0)),
        seed=int(metadata.get("seed", 0)),
        env_kwargs=dict(metadata.get("env_kwargs", {})),
        pretrained=path,
        max_steps=_int(where, "max_steps", raw.get("max_steps", skill.get("max_steps", 10)), 1),
        termination=_termination(where, raw.get("termination")),
    )


def parse_node(name: str, raw: Any, base_dir: Path, where: str) -> NodeSpec:
    """Validate one node's mapping (as in a spec file) and build its :class:`NodeSpec`.

    Used for tree specs and for the experiments' arms, so both are checked alike.

    :param name: the node's name
    :param raw: its mapping
    :param base_dir: the folder relative paths are resolved from
    :param where: what to name in error messages (file and node)
    :raises TreeSpecError: anything wrong with the node on its own (the graph is checked by :func:`load_tree_spec`)
    """
    if not isinstance(raw, Mapping):
        raise TreeSpecError(f"{where}: expected a mapping, got {type(raw).__name__}")
    kind, allowed = (
        ("pretrained", PRETRAINED_KEYS)
        if "pretrained" in raw
        else ("meta", META_KEYS)
        if "children" in raw
        else ("leaf", LEAF_KEYS)
    )
    for key in raw:
        if key not in allowed:
            raise TreeSpecError(f"{where}: unknown key {key!r} for a {kind} node; allowed: {sorted(allowed)}")
    if kind == "pretrained":
        return _pretrained_node(where, name, raw, base_dir)
    for key in ("algorithm", "course", "steps"):
        if key not in raw:
            raise TreeSpecError(f"{where}: missing required key {key!r}")
    algorithms = META_ALGORITHMS if kind == "meta" else LEAF_ALGORITHMS
    if raw["algorithm"] not in algorithms:
        what = "a meta-controller (it has children)" if kind == "meta" else "a leaf"
        raise TreeSpecError(f"{where}: algorithm {raw['algorithm']!r} for {what}; allowed: {list(algorithms)}")
    if raw["course"] not in gym.registry:
        raise TreeSpecError(f"{where}: course {raw['course']!r} is not a registered env ID (did you import sb3_skilltree?)")
    env_kwargs = raw.get("env_kwargs") or {}
    if not isinstance(env_kwargs, Mapping):
        raise TreeSpecError(f"{where}: env_kwargs must be a mapping, got {env_kwargs!r}")
    hyperparams = raw.get("hyperparams")
    if hyperparams is not None:
        hyperparams = _file(where, "hyperparams", hyperparams, base_dir, hyperparams_file)
    children = raw.get("children", [])
    if kind == "meta" and (not isinstance(children, list) or not children or not all(isinstance(c, str) for c in children)):
        raise TreeSpecError(f"{where}: children must be a non-empty list of node names, got {children!r}")
    init_from = raw.get("init_from")
    if init_from is not None and not isinstance(init_from, str):
        raise TreeSpecError(f"{where}: init_from must name a leaf node, got {init_from!r}")
    start_from, run_up = _start_from(where, raw.get("start_from"))
    include_last_skill = raw.get("include_last_skill", False)
    if not isinstance(include_last_skill, bool):
        raise TreeSpecError(f"{where}: include_last_skill must be true or false, got {include_last_skill!r}")
    try:
        extras = check_extras(raw.get("observation_extras", ()))
    except (TypeError, ValueError) as error:
        raise TreeSpecError(f"{where}: {error}") from None
    return NodeSpec(
        name=name,
        algorithm=raw["algorithm"],
        course=raw["course"],
        steps=_int(where, "steps", raw["steps"], 1),
        seed=_int(where, "seed", raw.get("seed", 0), 0),
        env_kwargs=dict(env_kwargs),
        hyperparams=hyperparams,
        overrides=_check_overrides(where, raw["algorithm"], raw.get("overrides") or {}),
        init_from=init_from,
        start_from=start_from,
        run_up=run_up,
        max_steps=_int(where, "max_steps", raw.get("max_steps", 10), 1),
        children=tuple(children),
        option_steps=_int(where, "option_steps", raw.get("option_steps", 10), 1),
        include_last_skill=include_last_skill,
        termination=_termination(where, raw.get("termination")),
        observation_extras=extras,
    )


def _roots(path: Path, raw: Mapping[str, Any]) -> tuple[str, ...]:
    if ("root" in raw) == ("roots" in raw):
        raise TreeSpecError(f"{path}: give either 'root' (one node) or 'roots' (a list of nodes)")
    roots = [raw["root"]] if "root" in raw else raw["roots"]
    if not isinstance(roots, list) or not roots or not all(isinstance(root, str) for root in roots):
        raise TreeSpecError(f"{path}: 'root' must name a node and 'roots' must be a non-empty list of node names")
    return tuple(roots)


def load_tree_spec(path: str | Path) -> TreeSpec:
    """Read and validate a tree spec file.

    :param path: the YAML file
    :raises TreeSpecError: anything wrong with it, before any training starts
    """
    path = Path(path).resolve()
    if not path.is_file():
        raise TreeSpecError(f"{path}: no such tree spec file")
    try:
        raw = yaml.safe_load(path.read_text())
    except yaml.YAMLError as error:
        raise TreeSpecError(f"{path}: malformed YAML: {error}") from None
    if not isinstance(raw, dict):
        raise TreeSpecError(f"{path}: expected a mapping with 'root' (or 'roots') and 'nodes'")
    for key in raw:
        if key not in TOP_KEYS:
            raise TreeSpecError(f"{path}: unknown top-level key {key!r}; allowed: {sorted(TOP_KEYS)}")
    if not isinstance(raw.get("nodes"), dict) or not raw["nodes"]:
        raise TreeSpecError(f"{path}: 'nodes' must be a non-empty mapping of node names to node specs")
    roots = _roots(path, raw)
    nodes = {
        str(name): parse_node(str(name), spec, path.parent, f"{path}: node {name!r}") for name, spec in raw["nodes"].items()
    }
    check_graph(path, roots, nodes)
    tree = TreeSpec(path=path, name=str(raw.get("name", path.stem)), roots=roots, nodes=nodes)
    check_hyperparameters(path, nodes, check_spaces(path, nodes))
    check_observation_extras(path, nodes)
    return tree

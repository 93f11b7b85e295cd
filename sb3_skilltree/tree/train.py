"""Train a skill tree bottom-up from its spec, reusing every node whose spec hash an earlier run already trained.

``python -m sb3_skilltree train-tree trees/steps.yml --out runs/trees/steps`` writes one safe skill file per
node (``<name>-<hash12>.skill.pt``) and ``manifest.json``, updated after every node, so an interrupted run
keeps its finished nodes. A node in training is checkpointed to ``checkpoints/<name>-<hash12>/`` (see
:func:`~sb3_skilltree.checkpoint.learn_resumable`): every ``checkpoint_freq`` steps, and on Ctrl-C/SIGTERM,
which stops the run with :class:`NodeInterrupted`. Rerunning resumes the node from its checkpoint; the folder
is deleted once the node's skill file is written.
"""

from __future__ import annotations

import json
import os
import shlex
import shutil
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.monitor import Monitor

from sb3_skilltree.common.algorithms import algorithm_class
from sb3_skilltree.checkpoint import TrainingInterrupted, learn_resumable, read_checkpoint
from sb3_skilltree.hyperparams import algorithm_kwargs
from sb3_skilltree.options import OptionsWrapper, Skill, SMDPReplayBuffer, load_skill, save_skill
from sb3_skilltree.tree.spec import NodeSpec, TreeSpec

MANIFEST = "manifest.json"
CHECKPOINTS = "checkpoints"


class LowLevelStepCounter(gym.Wrapper):
    """Counts the low-level env steps taken through it (the budget a tree spends)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.steps = 0

    def step(self, action: Any) -> Any:
        self.steps += 1
        return self.env.step(action)


class NodeInterrupted(TrainingInterrupted):
    """Training a tree node stopped on SIGINT/SIGTERM after a checkpoint; rerunning the same command resumes.

    :param node: the node's name
    :param num_timesteps: the step of its checkpoint
    :param total_timesteps: the node's training steps
    :param checkpoint_dir: its checkpoint folder
    :param signum: the signal
    """

    def __init__(
        self, node: str, num_timesteps: int, total_timesteps: int, checkpoint_dir: str | Path, signum: int | None = None
    ):
        self.node = node
        super().__init__(num_timesteps, total_timesteps, checkpoint_dir, signum)

    def __reduce__(self) -> tuple[Any, ...]:
        return type(self), (self.node, self.num_timesteps, self.total_timesteps, self.checkpoint_dir, self.signum)


def _write_manifest(out: Path, manifest: dict[str, Any]) -> None:
    temporary = out / (MANIFEST + ".tmp")
    temporary.write_text(json.dumps(manifest, indent=2, sort_keys=True))
    os.replace(temporary, out / MANIFEST)  # a kill mid-write must not lose the finished nodes


def _read_manifest(out: Path) -> dict[str, Any]:
    path = out / MANIFEST
    if not path.is_file():
        return {"nodes": {}}
    try:
        manifest = json.loads(path.read_text())
    except ValueError:
        return {"nodes": {}}
    return manifest if isinstance(manifest.get("nodes"), dict) else {"nodes": {}}


def _setup(node: NodeSpec, n_actions: int | None) -> tuple[type[BaseAlgorithm], str, dict[str, Any]]:
    """The node's algorithm class, policy alias and constructor kwargs (from its zoo file, if any)."""
    algorithm = algorithm_class(node.algorithm.upper())
    if node.hyperparams is None:
        return algorithm, "MlpPolicy", {}
    kwargs, zoo = algorithm_kwargs(algorithm, node.course, node.hyperparams, n_actions=n_actions)
    return algorithm, str(zoo.get("policy", "MlpPolicy")), kwargs


def _learn(
    make_model: Callable[[], BaseAlgorithm],
    node: NodeSpec,
    counter: LowLevelStepCounter,
    progress_bar: bool,
    checkpoint_dir: str | Path | None,
    checkpoint_freq: int,
) -> BaseAlgorithm:
    """Train ``node.steps`` steps, through :func:`learn_resumable` if there is a checkpoint folder."""
    if checkpoint_dir is None:
        model = make_model()
        return model.learn(node.steps, progress_bar=progress_bar)
    clock = {"before": 0.0, "start": time.time()}

    def extra_state() -> dict[str, Any]:
        return {"low_level_steps": counter.steps, "wall_seconds": round(clock["before"] + time.time() - clock["start"], 1)}

    def restore(state: dict[str, Any]) -> None:
        counter.steps = int(state.get("low_level_steps", 0))
        clock["before"] = float(state.get("wall_seconds", 0.0))

    return learn_resumable(
        make_model,
        node.steps,
        checkpoint_dir,
        checkpoint_freq=checkpoint_freq,
        progress_bar=progress_bar,
        extra_state=extra_state,
        restore_extra_state=restore,
    )


def train_node(
    node: NodeSpec,
    children: list[Skill],
    progress_bar: bool = True,
    checkpoint_dir: str | Path | None = None,
    checkpoint_freq: int = 10_000,
) -> tuple[Skill, int]:
    """Train one node: a leaf on its course, or a DQN meta-controller over ``children`` (SMDP-exact).

    :param node: the node's spec
    :param children: the trained child skills (meta-controllers only), in ``node.children`` order
    :param progress_bar: show SB3's progress bar
    :param checkpoint_dir: checkpoint and resume there (:func:`~sb3_skilltree.checkpoint.learn_resumable`, which
        saves the low-level step count too); ``None``: plain ``learn()``
    :param checkpoint_freq: training steps between checkpoints (meta-steps for a meta-controller)
    :return: the frozen skill and the low-level env steps it took (over all resumed runs)
    :raises TrainingInterrupted: on SIGINT/SIGTERM, after a checkpoint (with ``checkpoint_dir``)
    """
    counter = LowLevelStepCounter(gym.make(node.course, **node.env_kwargs))
    if node.is_leaf:
        algorithm, policy, kwargs = _setup(node, n_actions=int(counter.action_space.shape[0]))  # type: ignore[index]

        def make_leaf() -> BaseAlgorithm:
            return algorithm(policy, Monitor(counter), seed=node.seed, verbose=0, **kwargs)

        model = _learn(make_leaf, node, counter, progress_bar, checkpoint_dir, checkpoint_freq)
        return Skill(model, node.name, node.max_steps), counter.steps
    algorithm, policy, kwargs = _setup(node, n_actions=None)
    # The options' discounted rewards and the buffer's gamma^N must use the DQN's own gamma.
    gamma = float(kwargs.get("gamma", 0.99))
    options = OptionsWrapper(
        counter, children, option_steps=node.option_steps, gamma=gamma, include_last_skill=node.include_last_skill
    )
    kwargs = {**kwargs, "gamma": gamma, "replay_buffer_class": SMDPReplayBuffer, "replay_buffer_kwargs": {"gamma": gamma}}

    def make_meta() -> BaseAlgorithm:
        return algorithm(policy, Monitor(options), seed=node.seed, verbose=0, **kwargs)

    model = _learn(make_meta, node, counter, progress_bar, checkpoint_dir, checkpoint_freq)
    return Skill.from_options(model, options, node.name, node.max_steps), counter.steps


def train_tree(
    tree: TreeSpec,
    out: str | Path,
    progress_bar: bool = True,
    log: Callable[[str], None] = print,
    checkpoint_freq: int = 10_000,
) -> dict[str, Any]:
    """Train every node under the root, children first; reuse nodes already trained with the same spec hash.

    A node interrupted by Ctrl-C or SIGTERM is checkpointed and :class:`NodeInterrupted` is raised; calling
    ``train_tree`` again resumes it from ``<out>/checkpoints/<name>-<hash12>/``.

    :param tree: a validated spec (:func:`~sb3_skilltree.tree.spec.load_tree_spec`)
    :param out: output folder (skill files, ``manifest.json`` and the checkpoint of the node in training)
    :param progress_bar: show SB3's progress bars
    :param log: where progress messages go
    :param checkpoint_freq: training steps between a node's checkpoints (meta-steps for a meta-controller)
    :return: the manifest
    :raises NodeInterrupted: on SIGINT/SIGTERM, after checkpointing the node in training
    """
    if isinstance(checkpoint_freq, bool) or not isinstance(checkpoint_freq, int) or checkpoint_freq < 1:
        raise ValueError(f"checkpoint_freq must be a positive integer, got {checkpoint_freq!r}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    manifest = _read_manifest(out)
    manifest.update(tree=str(tree.path), root=tree.root, name=tree.name)
    skills: dict[str, Skill] = {}
    command = shlex.join([Path(sys.executable).name, "-m", "sb3_skilltree", "train-tree", str(tree.path)])
    for node in tree.post_order():
        node_hash = tree.node_hash(node.name)
        path = out / f"{node.name}-{node_hash[:12]}.skill.pt"
        entry = manifest["nodes"].get(node.name, {})
        if entry.get("hash") == node_hash and path.is_file():
            log(f"[{node.name}] reusing {path.name} (spec hash matches)")
            skills[node.name] = load_skill(path)
            continue
        checkpoint_dir = out / CHECKPOINTS / path.name.removesuffix(".skill.pt")
        checkpoint = read_checkpoint(checkpoint_dir)
        kind = "leaf" if node.is_leaf else f"meta-controller over {list(node.children)}"
        resume = f", resuming from step {checkpoint['num_timesteps']}" if checkpoint else ""
        log(
            f"[{node.name}] training {node.algorithm} {kind} on {node.course} for {node.steps} steps "
            f"(seed {node.seed}){resume}"
        )
        start = time.time()
        try:
            skill, low_level_steps = train_node(
                node, [skills[child] for child in node.children], progress_bar, checkpoint_dir, checkpoint_freq
            )
        except TrainingInterrupted as error:
            log(f"[{node.name}] interrupted at step {error.num_timesteps} of {node.steps}; checkpoint in {checkpoint_dir}")
            raise NodeInterrupted(node.name, error.num_timesteps, node.steps, checkpoint_dir, error.signum) from None
        final = read_checkpoint(checkpoint_dir)
        wall = float(final["extra"].get("wall_seconds", time.time() - start)) if final else time.time() - start
        save_skill(
            skill,
            path,
            training_command=command,
            seed=node.seed,
            spec_hash=node_hash,
            course=node.course,
            env_kwargs=node.env_kwargs,
            steps=node.steps,
            low_level_steps=low_level_steps,
        )
        skills[node.name] = skill
        manifest["nodes"][node.name] = {
            "hash": node_hash,
            "file": path.name,
            "algorithm": node.algorithm,
            "course": node.course,
            "steps": node.steps,
            "low_level_steps": low_level_steps,
            "seed": node.seed,
            "children": list(node.children),
            "wall_seconds": round(wall, 1),
        }
        _write_manifest(out, manifest)
        shutil.rmtree(checkpoint_dir, ignore_errors=True)  # the skill file supersedes it
        try:
            checkpoint_dir.parent.rmdir()
        except OSError:  # other nodes' checkpoints are left in it
            pass
        log(f"[{node.name}] done in {wall:.0f} s -> {path.name}")
    _write_manifest(out, manifest)
    return manifest

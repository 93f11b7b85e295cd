"""Train a skill tree bottom-up from its spec, reusing every node whose spec hash an earlier run already trained.

``python -m sb3_skilltree train-tree trees/steps.yml --out runs/trees/steps`` writes one safe skill file per
node (``<name>-<hash12>.skill.pt``), the SB3 model of every trained leaf (``<name>-<hash12>.zip``, what a node with
``init_from`` fine-tunes) and ``manifest.json``, updated after every node, so an interrupted run keeps its finished
nodes. ``--export DIR`` also copies each trained node's skill file to ``DIR/<name>.skill.pt`` (how the shipped skills
in ``sb3_skilltree/pretrained/`` are made). A node in training is checkpointed to ``checkpoints/<name>-<hash12>/``
(see :func:`~sb3_skilltree.checkpoint.learn_resumable`): every ``checkpoint_freq`` steps, and on Ctrl-C/SIGTERM,
which stops the run with :class:`NodeInterrupted`. Rerunning resumes the node from its checkpoint; the folder is
deleted once the node's skill file is written.
"""

from __future__ import annotations

import json
import os
import shlex
import shutil
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any


from sb3_skilltree.callbacks import check_tensorboard_log, record_evaluation
from sb3_skilltree.checkpoint import TrainingInterrupted, read_checkpoint
from sb3_skilltree.common.checks import check_int
from sb3_skilltree.options import Skill, load_skill, save_skill
from sb3_skilltree.options.training_chain import TRAINING_CHAIN, merge_chains, training_chain
from sb3_skilltree.tree.build import load_pretrained
from sb3_skilltree.tree.train_node import evaluate_skill, train_node
from sb3_skilltree.tree.spec import NodeSpec, TreeSpec, dependencies

MANIFEST = "manifest.json"
CHECKPOINTS = "checkpoints"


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


def _remove_checkpoint(checkpoint_dir: Path) -> None:
    shutil.rmtree(checkpoint_dir, ignore_errors=True)  # the skill file supersedes it
    try:
        checkpoint_dir.parent.rmdir()
    except OSError:  # other nodes' checkpoints are left in it
        pass


class _TreeRun:
    """The state of one ``train_tree`` call: the output folder, its manifest and the skills so far."""

    def __init__(self, tree: TreeSpec, out: Path, progress_bar: bool, log: Callable[[str], None], options: dict[str, Any]):
        self.tree, self.out, self.progress_bar, self.log, self.options = tree, out, progress_bar, log, options
        self.manifest = _read_manifest(out)
        self.manifest.update(tree=str(tree.path), root=tree.root, roots=list(tree.roots), name=tree.name)
        self.skills: dict[str, Skill] = {}
        self._files: dict[str, tuple[str, Path, Path]] = {}
        self.command = shlex.join([Path(sys.executable).name, "-m", "sb3_skilltree", "train-tree", str(tree.path)])

    def files(self, node: NodeSpec) -> tuple[str, Path, Path]:
        """The node's hash, skill file and model file (the hash reads files and recurses: computed once per run)."""
        if node.name not in self._files:
            node_hash = self.tree.node_hash(node.name)
            stem = f"{node.name}-{node_hash[:12]}"
            self._files[node.name] = (node_hash, self.out / f"{stem}.skill.pt", self.out / f"{stem}.zip")
        return self._files[node.name]

    def reusable(self, node: NodeSpec) -> bool:
        """Whether the node's files from an earlier run match its spec hash (a leaf needs its model too)."""
        node_hash, path, model_path = self.files(node)
        entry = self.manifest["nodes"].get(node.name, {})
        return entry.get("hash") == node_hash and path.is_file() and (not node.is_leaf or model_path.is_file())

    def train(self, node: NodeSpec) -> None:
        """Train one node (its dependencies are done), save its files and record it in the manifest."""
        node_hash, path, model_path = self.files(node)
        checkpoint_dir = self.out / CHECKPOINTS / path.name.removesuffix(".skill.pt")
        checkpoint = read_checkpoint(checkpoint_dir)
        kind = "leaf" if node.is_leaf else f"meta-controller over {list(node.children)}"
        tuned = f", fine-tuned from {node.init_from}" if node.init_from else ""
        resume = f", resuming from step {checkpoint['num_timesteps']}" if checkpoint else ""
        what = f"{node.algorithm} {kind} on {node.course} for {node.steps} steps (seed {node.seed}){tuned}{resume}"
        self.log(f"[{node.name}] training {what}")
        init_from = self.files(self.tree.nodes[node.init_from])[2] if node.init_from else None
        run_up_skill = self.skills[node.start_from] if node.start_from else None
        start = time.time()
        try:
            trained = train_node(
                node,
                [self.skills[child] for child in node.children],
                self.progress_bar,
                checkpoint_dir,
                self.options["checkpoint_freq"],
                init_from=init_from,
                run_up_skill=run_up_skill,
                tensorboard_log=self.options["tensorboard_log"],
            )
        except TrainingInterrupted as error:
            self.log(
                f"[{node.name}] interrupted at step {error.num_timesteps} of {node.steps}; checkpoint in {checkpoint_dir}"
            )
            raise NodeInterrupted(node.name, error.num_timesteps, node.steps, checkpoint_dir, error.signum) from None
        final = read_checkpoint(checkpoint_dir)
        wall = float(final["extra"].get("wall_seconds", time.time() - start)) if final else time.time() - start
        metadata: dict[str, Any] = {
            "training_command": self.command,
            "seed": node.seed,
            "spec_hash": node_hash,
            "course": node.course,
            "env_kwargs": node.env_kwargs,
            "steps": node.steps,
            "low_level_steps": trained.low_level_steps,
            "train_wall_seconds": round(wall, 1),
        }
        if node.init_from:
            metadata["init_from"] = node.init_from
        if node.start_from:
            metadata["start_from"] = {"skill": node.start_from, **node.run_up}
        metadata[TRAINING_CHAIN] = self.chain(node, trained.low_level_steps)
        if self.options["eval_episodes"]:
            metadata["evaluation"] = evaluate_skill(trained.skill, node, self.options["eval_episodes"], run_up_skill)
            record_evaluation(trained.model, metadata["evaluation"])
        if node.is_leaf:
            trained.model.save(model_path)
        trained.skill.metadata.update(metadata)
        save_skill(trained.skill, path)
        self.skills[node.name] = trained.skill
        self.manifest["nodes"][node.name] = {
            "hash": node_hash,
            "file": path.name,
            **({"model": model_path.name} if node.is_leaf else {}),
            "algorithm": node.algorithm,
            "course": node.course,
            "steps": node.steps,
            "low_level_steps": trained.low_level_steps,
            "seed": node.seed,
            "children": list(node.children),
            **({"init_from": node.init_from} if node.init_from else {}),
            **({"evaluation": metadata["evaluation"]} if "evaluation" in metadata else {}),
            "wall_seconds": round(wall, 1),
        }
        _write_manifest(self.out, self.manifest)
        _remove_checkpoint(checkpoint_dir)
        self.log(f"[{node.name}] done in {wall:.0f} s -> {path.name}")

    def chain(self, node: NodeSpec, low_level_steps: int) -> dict[str, int]:
        """The node's training chain: its own steps and its dependencies' chains (they are loaded or trained)."""
        own = {self.files(node)[1].name.removesuffix(".skill.pt"): low_level_steps}
        return merge_chains(*(training_chain(self.skills[name]) for name in dependencies(node)), own)

    def visit(self, node: NodeSpec) -> None:
        """Load, reuse or train one node."""
        if node.is_pretrained:
            self.log(f"[{node.name}] pretrained skill {node.pretrained}")
            self.skills[node.name] = load_pretrained(node)
        elif self.reusable(node):
            path = self.files(node)[1]
            self.log(f"[{node.name}] reusing {path.name} (spec hash matches)")
            skill = self.skills[node.name] = load_skill(path)
            if TRAINING_CHAIN not in skill.metadata:  # a file from before chains: rebuilt from the spec and manifest
                skill.metadata[TRAINING_CHAIN] = self.chain(node, self.manifest["nodes"][node.name]["low_level_steps"])
        else:
            self.train(node)

    def export(self, folder: Path, names: Sequence[str] | None = None) -> list[Path]:
        """Copy every trained node's skill file (or those of ``names``) to ``folder/<name>.skill.pt``."""
        folder.mkdir(parents=True, exist_ok=True)
        exported = []
        for node in self.tree.post_order():
            if not node.is_pretrained and (names is None or node.name in names):
                target = folder / f"{node.name}.skill.pt"
                shutil.copyfile(self.files(node)[1], target)
                self.log(f"[{node.name}] exported -> {target}")
                exported.append(target)
        return exported


def train_tree(
    tree: TreeSpec,
    out: str | Path,
    progress_bar: bool = True,
    log: Callable[[str], None] = print,
    checkpoint_freq: int = 10_000,
    eval_episodes: int = 0,
    export: str | Path | None = None,
    export_nodes: Sequence[str] | None = None,
    tensorboard_log: str | Path | None = None,
) -> dict[str, Any]:
    """Train every node under the roots, dependencies first; reuse nodes already trained with the same spec hash.

    A node interrupted by Ctrl-C or SIGTERM is checkpointed and :class:`NodeInterrupted` is raised; calling
    ``train_tree`` again resumes it from ``<out>/checkpoints/<name>-<hash12>/``.

    :param tree: a validated spec (:func:`~sb3_skilltree.tree.spec.load_tree_spec`)
    :param out: output folder (skill files, leaf models, ``manifest.json`` and the checkpoint of the node in training)
    :param progress_bar: show SB3's progress bars
    :param log: where progress messages go
    :param checkpoint_freq: training steps between a node's checkpoints (meta-steps for a meta-controller)
    :param eval_episodes: deterministic episodes on its training course after a node is trained (0: none); the
        figures go into the skill file's metadata and the manifest
    :param export: also copy each trained node's skill file to ``<export>/<name>.skill.pt``
    :param export_nodes: export only these nodes (default: every trained node)
    :param tensorboard_log: TensorBoard folder: one run per node trained (named after it), with SB3's figures, the
        course metrics, a meta-controller's skill choices and the ``eval_episodes`` figures (``eval/``)
    :raises ValueError: an ``export_nodes`` name that is not a trained node of the tree, or a ``tensorboard_log``
        that is a file
    :raises ImportError: ``tensorboard_log`` without the tensorboard package
    :return: the manifest
    :raises NodeInterrupted: on SIGINT/SIGTERM, after checkpointing the node in training
    """
    options = {
        "checkpoint_freq": check_int("checkpoint_freq", checkpoint_freq),
        "eval_episodes": check_int("eval_episodes", eval_episodes, 0),
        "tensorboard_log": check_tensorboard_log(tensorboard_log),
    }
    trained = [node.name for node in tree.post_order() if not node.is_pretrained]
    for name in export_nodes or ():
        if name not in trained:
            raise ValueError(f"export_nodes: {name!r} is not a trained node of {tree.path}; trained nodes: {trained}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    run = _TreeRun(tree, out, progress_bar, log, options)
    for node in tree.post_order():
        run.visit(node)
    _write_manifest(out, run.manifest)
    if export is not None:
        run.export(Path(export), export_nodes)
    return run.manifest

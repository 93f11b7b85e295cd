"""A finished run's flat agent as a skill file, so that it can be shipped and evaluated beside trees (the demo's
flat DDPG baseline is the ``steps_v1`` experiment's ``ddpg_equal`` run).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from sb3_skilltree.common.algorithms import ALGORITHMS
from sb3_skilltree.experiments.arms import Experiment, arm_nodes
from sb3_skilltree.experiments.runner import RESULT, run_dir
from sb3_skilltree.options import Skill, save_skill
from sb3_skilltree.options.training_chain import TRAINING_CHAIN
from sb3_skilltree.tree.build import node_setup


def export_run_skill(
    experiment: Experiment, arm_name: str, seed: int, runs_dir: str | Path, path: str | Path, max_steps: int = 1000
) -> Path:
    """Save the final model of a finished flat run as a skill named after the file, its budget and final evaluation
    in the metadata.

    :param experiment: the experiment
    :param arm_name: a flat arm that trains
    :param seed: the run's seed
    :param runs_dir: root of all runs
    :param path: the skill file to write (``<name>.skill.pt``)
    :param max_steps: the skill's option length when a tree runs it
    :return: the path written
    :raises ValueError: a meta or shipped arm, an arm whose zoo entry wraps the env (the model alone would not act as
        it trained), or a run that has not finished
    """
    arm = experiment.arm(arm_name)
    if arm.is_meta or not arm.trains:
        raise ValueError(f"arm {arm.name!r}: only a flat arm that trains can be exported (this one is a tree or shipped)")
    folder = run_dir(runs_dir, experiment, arm, seed)
    if not (folder / RESULT).is_file() or not (folder / "model.zip").is_file():
        raise ValueError(f"{folder} holds no finished run (no {RESULT} and model.zip): train it first")
    model = ALGORITHMS[arm.algorithm].load(folder / "model.zip", device="cpu")
    node, _ = arm_nodes(arm, seed, experiment.hyperparams_dir)
    wrappers = node_setup(node, n_actions=int(np.prod(model.action_space.shape))).wrappers  # type: ignore[arg-type]
    if wrappers:
        raise ValueError(
            f"arm {arm.name!r}: its zoo entry wraps the env ({wrappers}); the model alone would not act as it trained"
        )
    result = json.loads((folder / RESULT).read_text())
    path = Path(path)
    name = path.name.removesuffix(".skill.pt")
    figures = {key: value for key, value in result["final"].items() if value is not None}
    earlier = experiment.fine_tuned_from(arm)
    arms = " ".join(a.name for a in [*reversed(earlier), arm])  # the runs it starts from first
    # Its training chain (options.training_chain): each run it starts from, then its own, one entry per run
    chain = {f"{experiment.name}/{a.name}/seed{seed}": _run_steps(run_dir(runs_dir, experiment, a, seed)) for a in earlier}
    chain[name] = int(result["low_level_steps"])
    return save_skill(
        Skill(model, name, max_steps),
        path,
        training_command=f"python -m sb3_skilltree.experiments {experiment.name} --arms {arms} --seeds {seed}",
        course=arm.course,
        env_kwargs=arm.env_kwargs,
        seed=seed,
        steps=arm.steps,
        low_level_steps=int(result["low_level_steps"]),
        train_wall_seconds=result["wall_seconds"],
        evaluation={"episodes": len(result["episodes"]), **figures},
        **({TRAINING_CHAIN: chain} if earlier else {}),
    )


def _run_steps(folder: Path) -> int:
    return int(json.loads((folder / RESULT).read_text())["low_level_steps"])

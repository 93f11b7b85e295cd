"""Every check an experiment's runs can fail, made before any of them trains: seeds, counts, arms (course, algorithm,
budgets, shipped skills, ``init_from``) and the run folders' budgets."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from sb3_skilltree.checkpoint import REPLAY_BUFFER, read_checkpoint
from sb3_skilltree.common.algorithms import ALGORITHMS
from sb3_skilltree.common.checks import check_int
from sb3_skilltree.common.paths import PRETRAINED
from sb3_skilltree.experiments.arms import Arm, Experiment, arm_nodes
from sb3_skilltree.experiments.runner import RESULT, arm_seeds, run_dir
from sb3_skilltree.experiments.training import arm_setup, configured_buffer_size, run_buffer_size
from sb3_skilltree.tree.build import node_setup

#: Arm fields that only shape training: a ``shipped`` arm (evaluated as it is) must leave them empty.
SHIPPED_IGNORES = (
    "env_kwargs",
    "overrides",
    "node_kwargs",
    "skill_kwargs",
    "budget_of",
    "seeds",
    "init_from",
    "init_buffer",
    "keep_buffer",
)


def _check_seeds(experiment: Experiment, seeds: Sequence[int] | None) -> None:
    """The seeds asked for (or each arm's defaults): non-empty lists of distinct integers >= 0."""
    for asked in [seeds] if seeds is not None else [experiment.seeds, *(a.seeds for a in experiment.arms if a.seeds)]:
        if not asked:
            raise ValueError(f"seeds must be a non-empty list of non-negative ints, got {list(asked or [])}")
        for i, seed in enumerate(asked):
            check_int(f"seeds[{i}]", seed, low=0)
        if len(set(asked)) != len(asked):
            raise ValueError(f"seeds must not repeat (two processes would share a run folder), got {list(asked)}")


def _check_numbers(experiment: Experiment) -> None:
    """The evaluation counts are integers >= 1 and the arm names unique."""
    for name in ("eval_interval", "eval_episodes", "final_episodes"):
        check_int(f"experiment {experiment.name!r}: {name}", getattr(experiment, name))
    names = [arm.name for arm in experiment.arms]
    if not names or len(set(names)) != len(names):
        raise ValueError(f"experiment {experiment.name!r}: arm names must be present and unique, got {names}")


def _check_arm(experiment: Experiment, arm: Arm) -> None:
    """A registered course that accepts the arm's kwargs, a known algorithm, budgets that learn, shipped skills."""
    where = f"experiment {experiment.name!r}, arm {arm.name!r}"
    if arm.course not in gym.registry:
        skilltree = sorted(k for k in gym.registry if k.startswith("SkillTree/"))
        raise ValueError(f"{where}: {arm.course!r} is not a registered environment; SkillTree IDs: {skilltree}")
    if arm.algorithm not in ALGORITHMS:
        raise ValueError(f"{where}: unknown algorithm {arm.algorithm!r}; allowed: {sorted(ALGORITHMS)}")
    check_int(f"{where}: steps", arm.steps)
    check_int(f"{where}: option_steps", arm.option_steps)
    if not arm.trains and arm.is_meta:
        raise ValueError(f"{where}: a shipped arm evaluates one skill; it cannot also pick from skills {list(arm.skills)}")
    for name in arm.skills if arm.trains else (arm.shipped,):
        if not (PRETRAINED / f"{name}.skill.pt").is_file():
            raise ValueError(f"{where}: no shipped skill {name!r} ({PRETRAINED / f'{name}.skill.pt'} is missing)")
    ignored = [name for name in SHIPPED_IGNORES if getattr(arm, name)] if not arm.trains else []
    if ignored:
        raise ValueError(f"{where}: a shipped arm trains nothing, so its {', '.join(ignored)} would be ignored; drop them")
    for kwargs in (arm.env_kwargs, arm.eval_kwargs):
        try:
            env = gym.make(arm.course, **kwargs)
        except (TypeError, ValueError) as error:
            raise ValueError(f"{where}: bad course kwargs {kwargs}: {error}") from None
        n_actions = None if arm.is_meta else int(np.prod(env.action_space.shape))  # type: ignore[arg-type]
        env.close()
    if not arm.trains:
        return
    _, _, kwargs = arm_setup(arm, n_actions, experiment.hyperparams_dir)
    if int(kwargs.get("learning_starts", 0)) >= arm.steps:
        raise ValueError(
            f"{where}: learning_starts={kwargs['learning_starts']} >= the budget of {arm.steps} steps: it would never learn"
        )


def _spaces(arm: Arm) -> tuple[gym.Space, gym.Space]:
    env = gym.make(arm.course, **arm.env_kwargs)
    spaces = env.observation_space, env.action_space
    env.close()
    return spaces


def _check_init_from(experiment: Experiment, arm: Arm, seeds: Sequence[int] | None, runs_dir: str | Path) -> None:
    """An ``init_from`` arm starts from a flat arm of the same algorithm, spaces and network that runs its seeds (and,
    where that arm's run has finished, kept its model); its steps are its own, not another arm's ``budget_of``."""
    where = f"experiment {experiment.name!r}, arm {arm.name!r}"
    base = experiment.fine_tuned_from(arm)[0]  # raises on an unknown arm or a cycle
    if arm.is_meta or base.is_meta or not base.trains:
        raise ValueError(f"{where}: init_from {base.name!r}: both arms must train flat agents (no skills, not shipped)")
    if base.algorithm != arm.algorithm:
        raise ValueError(f"{where}: init_from {base.name!r} trains {base.algorithm}, this arm {arm.algorithm}: must match")
    theirs, ours = _spaces(base), _spaces(arm)
    if theirs != ours:
        raise ValueError(f"{where}: init_from {base.name!r}: its course's spaces {theirs} differ from this arm's {ours}")
    n_actions = int(np.prod(ours[1].shape))  # type: ignore[arg-type]
    nets = [arm_setup(a, n_actions, experiment.hyperparams_dir)[2].get("policy_kwargs") for a in (base, arm)]
    if nets[0] != nets[1]:
        raise ValueError(
            f"{where}: init_from {base.name!r}: its policy_kwargs {nets[0]} differ from this arm's {nets[1]}, so its "
            "weights do not fit; set the same policy_kwargs in this arm's overrides"
        )
    if arm.budget_of is not None:
        raise ValueError(
            f"{where}: budget_of {arm.budget_of!r} with init_from {base.name!r}: the runs it starts from would come on top "
            "of that budget; give the arm its steps instead"
        )
    missing = sorted(set(arm_seeds(experiment, arm, seeds)) - set(arm_seeds(experiment, base, seeds)))
    if missing:
        raise ValueError(f"{where}: seeds {missing} have no run of init_from {base.name!r} to start from")
    if arm.init_buffer:
        if not base.keep_buffer:
            raise ValueError(
                f"{where}: init_buffer with init_from {base.name!r}, whose runs do not keep their replay buffer: set "
                f"keep_buffer=True on {base.name!r}"
            )
        capacity, inherited = _buffer_size(arm, experiment, n_actions), _kept_transitions(base, experiment, n_actions)
        if capacity < arm.steps + inherited:
            raise ValueError(
                f"{where}: init_buffer with init_from {base.name!r}: buffer_size {capacity} is less than this arm's "
                f"{arm.steps} steps plus the {inherited} transitions it starts with, so they would not stay; raise it"
            )
        wrappers = [_wrappers(a, experiment, n_actions) for a in (base, arm)]
        if wrappers[0] != wrappers[1]:
            raise ValueError(
                f"{where}: init_buffer with init_from {base.name!r}: its env_wrapper {wrappers[0]} differs from this "
                f"arm's {wrappers[1]}, so the rewards and observations in its buffer would not be this arm's"
            )
    kept = ("model.zip", *([REPLAY_BUFFER] if arm.init_buffer else []))
    for seed in arm_seeds(experiment, arm, seeds):
        folder = run_dir(runs_dir, experiment, base, seed)
        missing_files = [name for name in kept if not (folder / name).is_file()]
        if (folder / RESULT).is_file() and missing_files:
            raise ValueError(
                f"{where}: init_from {base.name!r} seed {seed} finished without its {' and '.join(missing_files)} (not in "
                f"{folder}), so this arm cannot start from it: delete {folder} to train it again"
            )


def _buffer_size(arm: Arm, experiment: Experiment, n_actions: int) -> int:
    """The arm's configured replay buffer size (SB3's default 1M when its zoo entry and overrides set none)."""
    return configured_buffer_size(arm_setup(arm, n_actions, experiment.hyperparams_dir)[2])


def _kept_transitions(arm: Arm, experiment: Experiment, n_actions: int) -> int:
    """How many transitions an arm's finished run keeps: its steps and those it started with, up to its buffer's size."""
    started = 0
    if arm.init_buffer and arm.init_from is not None:
        started = _kept_transitions(experiment.arm(arm.init_from), experiment, n_actions)
    return run_buffer_size(arm_setup(arm, n_actions, experiment.hyperparams_dir)[2], arm.steps, started)


def _wrappers(arm: Arm, experiment: Experiment, n_actions: int) -> list[Any]:
    """The arm's zoo ``env_wrapper`` entries (what its model's env adds between the course and the replay buffer)."""
    node, _ = arm_nodes(arm, hyperparams_dir=experiment.hyperparams_dir)
    return list(node_setup(node, n_actions).wrappers)


def _check_run_folder(experiment: Experiment, arm: Arm, seed: int, runs_dir: str | Path) -> None:
    """A finished or interrupted run in the folder must have been asked for the same budget."""
    folder = run_dir(runs_dir, experiment, arm, seed)
    result = folder / RESULT
    if result.is_file():
        steps = json.loads(result.read_text()).get("steps")
    else:
        state = read_checkpoint(folder / "checkpoints")  # raises ValueError on a corrupt checkpoint.json
        steps = None if state is None else state["total_timesteps"]
        result = folder / "checkpoints" / "checkpoint.json"
    if steps is not None and steps != arm.steps:
        raise ValueError(
            f"{result} is for a budget of {steps} steps, this run asks for {arm.steps}: "
            "use another --runs-dir, the same budget, or delete the folder"
        )


def check_experiment(experiment: Experiment, seeds: Sequence[int] | None, runs_dir: str | Path) -> None:
    """Every check that can fail, before any training starts.

    :param experiment: the experiment (with the arms to run)
    :param seeds: the seeds to run (None: each arm's defaults)
    :param runs_dir: root of all runs
    :raises TypeError: a seed, an evaluation count or a budget that is not an integer, an ``init_buffer`` or
        ``keep_buffer`` that is not a bool
    :raises ValueError: no seeds, a negative or repeated one, a count or budget < 1, repeated arms, an unregistered
        course, an unknown algorithm, bad env kwargs, a missing skill file, an ``init_from`` whose runs cannot start this
        arm's (another algorithm, course spaces or network, missing seeds or models, a cycle, a ``budget_of`` beside
        it), an ``init_buffer`` without ``init_from``, from an arm that does not ``keep_buffer`` or whose run did not,
        with other ``env_wrapper`` or too small a ``buffer_size``, or a finished or interrupted run with a different
        budget
    :raises HyperparameterError: a bad zoo entry or override (naming the file, key and allowed keys)
    """
    _check_seeds(experiment, seeds)
    _check_numbers(experiment)
    for arm in experiment.arms:
        _check_arm(experiment, arm)
        for flag in ("init_buffer", "keep_buffer"):
            if not isinstance(getattr(arm, flag), bool):
                raise TypeError(
                    f"experiment {experiment.name!r}, arm {arm.name!r}: {flag} must be a bool, got {getattr(arm, flag)!r}"
                )
        if arm.init_from is not None:
            _check_init_from(experiment, arm, seeds, runs_dir)
        elif arm.init_buffer and arm.trains:
            raise ValueError(
                f"experiment {experiment.name!r}, arm {arm.name!r}: init_buffer=True needs init_from (the run whose replay "
                "buffer this arm's runs start with)"
            )
        for seed in arm_seeds(experiment, arm, seeds):
            _check_run_folder(experiment, arm, seed, runs_dir)

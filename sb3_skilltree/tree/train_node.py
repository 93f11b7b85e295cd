"""Train one node of a skill tree: a leaf on its course (fine-tuned from another leaf's model, after a run-up) or a
DQN meta-controller over its frozen children, resumably; and the evaluation stored in its skill file.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.monitor import Monitor

from sb3_skilltree.callbacks import CourseMetricsCallback
from sb3_skilltree.checkpoint import learn_resumable
from sb3_skilltree.evaluation import evaluate, mean_figures
from sb3_skilltree.options import Skill
from sb3_skilltree.options.run_up import RunUp, RunUpConfig
from sb3_skilltree.tree.build import LowLevelStepCounter, node_training
from sb3_skilltree.tree.spec import NodeSpec

#: First seed of the evaluation episodes stored in a skill file (seeds the training never used).
EVAL_SEED = 10_000


@dataclass
class TrainedNode:
    """What training one node gives.

    :param skill: the frozen skill
    :param model: the SB3 model it froze (a leaf's is saved for the nodes that fine-tune from it)
    :param low_level_steps: the low-level env steps it took, over all resumed runs
    """

    skill: Skill
    model: BaseAlgorithm
    low_level_steps: int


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
        return model.learn(node.steps, callback=CourseMetricsCallback(), progress_bar=progress_bar, tb_log_name=node.name)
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
        callback=CourseMetricsCallback(),
        progress_bar=progress_bar,
        extra_state=extra_state,
        restore_extra_state=restore,
        tb_log_name=node.name,
    )


def train_node(
    node: NodeSpec,
    children: list[Skill],
    progress_bar: bool = True,
    checkpoint_dir: str | Path | None = None,
    checkpoint_freq: int = 10_000,
    init_from: str | Path | None = None,
    run_up_skill: Skill | None = None,
    tensorboard_log: str | Path | None = None,
) -> TrainedNode:
    """Train one node: a leaf on its course, or a DQN meta-controller over ``children`` (SMDP-exact).

    :param node: the node's spec (a trained node, not a pretrained one)
    :param children: the trained child skills (meta-controllers only), in ``node.children`` order
    :param progress_bar: show SB3's progress bar
    :param checkpoint_dir: checkpoint and resume there (:func:`~sb3_skilltree.checkpoint.learn_resumable`, which
        saves the low-level step count too); ``None``: plain ``learn()``
    :param checkpoint_freq: training steps between checkpoints (meta-steps for a meta-controller)
    :param init_from: an SB3 ``.zip`` of the same algorithm whose parameters (networks and optimisers) a leaf starts
        from (``node.init_from``'s model)
    :param run_up_skill: ``node.start_from``'s skill, which runs up to the obstacle at the start of every episode
    :param tensorboard_log: TensorBoard folder (runs named after the node): SB3's figures, the course metrics and
        skill choices of :class:`~sb3_skilltree.callbacks.CourseMetricsCallback`
    :return: the frozen skill, its model and the low-level env steps it took
    :raises TrainingInterrupted: on SIGINT/SIGTERM, after a checkpoint (with ``checkpoint_dir``)
    """
    if node.is_pretrained:
        raise ValueError(f"node {node.name!r} is a pretrained skill ({node.pretrained}): there is nothing to train")
    counter = LowLevelStepCounter(gym.make(node.course, **node.env_kwargs))
    setup, env = node_training(node, with_run_up(counter, node, run_up_skill), children)

    def make_model() -> BaseAlgorithm:
        kwargs = dict(setup.kwargs)
        if tensorboard_log is not None:
            kwargs["tensorboard_log"] = str(tensorboard_log)
        model = setup.algorithm(setup.policy, setup.wrap(Monitor(env)), seed=node.seed, verbose=0, **kwargs)
        if init_from is not None:
            model.set_parameters(str(init_from), exact_match=True, device=model.device)
        return model

    model = _learn(make_model, node, counter, progress_bar, checkpoint_dir, checkpoint_freq)
    if node.is_leaf:
        skill = Skill(model, node.name, node.max_steps, node.termination)
    else:
        skill = Skill.from_options(model, env, node.name, node.max_steps, node.termination)  # type: ignore[arg-type]
    return TrainedNode(skill, model, counter.steps)


def with_run_up(env: gym.Env, node: NodeSpec, run_up_skill: Skill | None) -> gym.Env:
    """``env`` inside the node's :class:`~sb3_skilltree.options.run_up.RunUp` when it has ``start_from``.

    :param env: the node's course
    :param node: its spec
    :param run_up_skill: ``node.start_from``'s skill
    :raises ValueError: a ``start_from`` without its skill, or a skill without a ``start_from``
    """
    if (node.start_from is None) != (run_up_skill is None):
        raise ValueError(
            f"node {node.name!r}: start_from is {node.start_from!r}, run-up skill "
            f"{'None' if run_up_skill is None else repr(run_up_skill.name)}: give both or neither"
        )
    if run_up_skill is None:
        return env
    return RunUp(env, run_up_skill, RunUpConfig.from_mapping(node.run_up))


def evaluate_skill(skill: Skill, node: NodeSpec, episodes: int, run_up_skill: Skill | None = None) -> dict[str, Any]:
    """Deterministic episodes of a skill on its own training course (seeds ``EVAL_SEED, EVAL_SEED + 1, ...``), after
    the run-up when the node has one.

    :param skill: the skill (a meta-skill acts as one low-level controller)
    :param node: its spec (course and kwargs)
    :param episodes: number of episodes
    :param run_up_skill: ``node.start_from``'s skill
    :return: the figures stored in the skill file's ``evaluation`` metadata
    """
    env = with_run_up(gym.make(node.course, **node.env_kwargs), node, run_up_skill)

    def predict(obs: np.ndarray) -> np.ndarray:
        return skill.predict(obs, deterministic=True)[0]

    stats = evaluate(env, predict, episodes, EVAL_SEED, on_episode_start=skill.reset, observe=skill.observe)
    env.close()
    return {"episodes": episodes, "seed": EVAL_SEED, **mean_figures(stats)}

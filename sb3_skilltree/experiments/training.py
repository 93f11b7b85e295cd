"""One run of an experiment arm: its env, model factory, evaluations and the callbacks that record them."""

from __future__ import annotations

import copy
import csv
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.save_util import load_from_pkl
from tqdm.auto import tqdm

from sb3_skilltree.callbacks import record_evaluation
from sb3_skilltree.common.buffers import append_transitions
from sb3_skilltree.evaluation import EpisodeStats, Observe, evaluate, mean_figures
from sb3_skilltree.experiments.choices import ChoiceMap
from sb3_skilltree.experiments.arms import Arm, arm_nodes
from sb3_skilltree.options import OptionsWrapper, Skill
from sb3_skilltree.tree.build import LowLevelStepCounter, load_pretrained, node_setup, node_training

EVAL_SEED = 10_000
EVAL_FIELDS = (
    "timesteps",
    "low_level_steps",
    "episode",
    "return",
    "obstacles_cleared",
    "success",
    "flipped",
    "section_return",
    "section_steps",
    "section_reward_per_step",
    "length",
)
#: The replay buffer size of a run whose zoo entry and overrides set none (SB3's ``OffPolicyAlgorithm`` default)
DEFAULT_BUFFER_SIZE = 1_000_000


def configured_buffer_size(kwargs: dict[str, Any]) -> int:
    """
    :param kwargs: a run's algorithm kwargs
    :return: their ``buffer_size``, or SB3's default when they set none
    """
    return int(kwargs.get("buffer_size", DEFAULT_BUFFER_SIZE))


def run_buffer_size(kwargs: dict[str, Any], steps: int, inherited: int = 0) -> int:
    """The replay buffer a run allocates: the configured size, but never more than its own transitions and those it
    starts with (a smaller allocation, the same samples, and checkpoints of MBs instead of the ~450 MB a default
    1M-transition cheetah buffer pickles to).

    :param kwargs: the run's algorithm kwargs (``buffer_size`` if set)
    :param steps: the run's budget in steps
    :param inherited: transitions it starts with (an ``init_buffer`` fine-tune)
    :return: the size, which is also how many transitions the finished run keeps
    """
    return min(configured_buffer_size(kwargs), steps + inherited)


def arm_setup(
    arm: Arm, n_actions: int | None, hyperparams_dir: str | Path | None = None
) -> tuple[type[BaseAlgorithm], str, dict[str, Any]]:
    """The arm's algorithm class, policy alias and constructor kwargs: its node's (:func:`arm_nodes`, then
    :func:`~sb3_skilltree.tree.build.node_setup`), as ``train-tree`` would build them.

    :param arm: the arm
    :param n_actions: action dimension (for ``noise_type``); None for a meta-controller
    :param hyperparams_dir: folder of the zoo files (default: the package's ``zoo_hyperparams``)
    :raises ValueError: a zoo key or override the algorithm does not accept, naming the file or arm, key and allowed keys
    """
    node, _ = arm_nodes(arm, hyperparams_dir=hyperparams_dir)
    setup = node_setup(node, n_actions)
    return setup.algorithm, setup.policy, setup.kwargs


def course_section(env: gym.Env) -> tuple[float, float] | None:
    """The obstacle section of a course: from the first obstacle's near end to the last one's far end (a slope's
    ramp, a box's top, the steps); None on flat ground.

    :param env: a course env
    """
    obstacles = getattr(env.unwrapped, "obstacles", ())
    return (min(o.x for o in obstacles), max(o.end for o in obstacles)) if obstacles else None


def _count_lines(path: Path) -> int:
    if not path.is_file():
        return 0
    with open(path) as file:
        return sum(1 for _ in file)


def _keep_lines(path: Path, count: int) -> None:
    """Cut a text file back to its first ``count`` lines (atomically)."""
    if not path.is_file():
        return
    with open(path) as file:
        lines = file.readlines()[:count]
    temporary = path.with_name(path.name + ".tmp")
    temporary.write_text("".join(lines))
    os.replace(temporary, path)


class RunContext:
    """The pieces of one run: train env (with its step counter), the model factory and the evaluator.

    :param arm: the arm
    :param seed: the run's seed
    :param directory: the run's folder
    :param resume_state: the checkpoint's ``extra`` state when resuming (``monitor_lines`` cuts ``monitor.csv``
        back to the episodes the checkpoint knows), None for a fresh run
    :param hyperparams_dir: folder of the zoo files
    :param tensorboard_log: the model's TensorBoard folder (None: none)
    :param start_from: an SB3 ``.zip`` of the same algorithm and network whose parameters (networks and optimisers) a
        fresh model starts from (the ``init_from`` arm's run; a checkpoint, when resuming, replaces them)
    :param start_buffer: a pickled replay buffer whose transitions a fresh model's buffer starts with, its own added
        after them (an ``init_buffer`` arm; the buffer is made large enough for both)
    """

    def __init__(
        self,
        arm: Arm,
        seed: int,
        directory: Path,
        resume_state: dict[str, Any] | None,
        hyperparams_dir: str | None = None,
        tensorboard_log: str | None = None,
        start_from: Path | None = None,
        start_buffer: Path | None = None,
    ) -> None:
        self.arm, self.seed, self.tensorboard_log, self.start_from = arm, seed, tensorboard_log, start_from
        self.start_buffer = None if start_buffer is None else load_from_pkl(start_buffer)
        self.counter = LowLevelStepCounter(gym.make(arm.course, **arm.env_kwargs))
        self.eval_env = gym.make(arm.course, **arm.eval_kwargs)
        self.section = course_section(self.eval_env)
        node, children = arm_nodes(arm, seed, hyperparams_dir)
        skills = [load_pretrained(child) for child in children]  # with the arm's skill_kwargs (termination, max_steps)
        self.setup, train_env = node_training(node, self.counter, skills)
        self.options = train_env if isinstance(train_env, OptionsWrapper) else None
        self.kwargs = self.setup.kwargs
        inherited = 0 if self.start_buffer is None else self.start_buffer.size()
        self.kwargs["buffer_size"] = run_buffer_size(self.kwargs, arm.steps, inherited)
        self.monitor_path = directory / "monitor.csv"
        if resume_state is not None:
            # Episodes logged after the checkpoint happen again after the resume: drop them.
            _keep_lines(self.monitor_path, int(resume_state.get("monitor_lines", 0)))
        monitor = Monitor(
            train_env,
            str(self.monitor_path),
            info_keywords=("obstacles_cleared", "is_success", "flipped"),
            override_existing=resume_state is None,
        )
        # The zoo entry's env_wrapper goes outside Monitor: monitor.csv and the evaluations keep the course's reward.
        self.env = self.setup.wrap(monitor)

    def monitor_lines(self) -> int:
        """Lines written to ``monitor.csv`` so far (saved with each checkpoint)."""
        return _count_lines(self.monitor_path)

    def make_model(self) -> BaseAlgorithm:
        """A fresh model on the run's env (with ``start_from``'s parameters when given)."""
        kwargs = dict(self.kwargs)
        if self.tensorboard_log is not None:
            kwargs["tensorboard_log"] = self.tensorboard_log
        model = self.setup.algorithm(self.setup.policy, self.env, seed=self.seed, verbose=0, device="cpu", **kwargs)
        if self.start_from is not None:
            model.set_parameters(str(self.start_from), exact_match=True, device=model.device)
        if self.start_buffer is not None:
            append_transitions(model.replay_buffer, self.start_buffer)  # type: ignore[attr-defined]
            self.start_buffer = None  # copied: not held for the rest of the run
        return model

    def evaluate(
        self, model: BaseAlgorithm, episodes: int, choices: bool = False
    ) -> tuple[list[EpisodeStats], dict[str, dict[str, int]] | None]:
        """Deterministic episodes on the evaluation course (seeds ``EVAL_SEED, EVAL_SEED + 1, ...``).

        :param model: the model being trained (a meta-controller is evaluated as the whole tree, low level)
        :param episodes: number of episodes
        :param choices: also count where a meta-controller's tree runs each skill (:class:`ChoiceMap`)
        :return: the episodes, and the counts (None for a flat agent or without ``choices``)
        """
        actor: BaseAlgorithm | Skill = model
        if self.options is not None:
            # A Skill freezes what it wraps: give it a copy of the policy, the model keeps training.
            actor = Skill.from_options(copy.deepcopy(model.policy), self.options, "tree", max_steps=1_000_000)
        return evaluate_actor(actor, self.eval_env, episodes, self.section, choices)


def evaluate_actor(
    actor: BaseAlgorithm | Skill,
    env: gym.Env,
    episodes: int,
    section: tuple[float, float] | None = None,
    choices: bool = False,
) -> tuple[list[EpisodeStats], dict[str, dict[str, int]] | None]:
    """Deterministic episodes of a model or a skill (a whole tree too) on seeds ``EVAL_SEED, EVAL_SEED + 1, ...``.

    :param actor: an SB3 model or a skill
    :param env: the evaluation course
    :param episodes: number of episodes
    :param section: the course's obstacle section (:func:`course_section`)
    :param choices: also count where a tree runs each child (:class:`ChoiceMap`)
    :return: the episodes, and the counts (None unless ``actor`` is a tree and ``choices`` is set)
    """
    reset: Callable[[], None] | None = None
    observe: Observe | None = None
    counts = None
    if isinstance(actor, Skill):
        if choices and actor.children:
            counts = ChoiceMap(env, actor)
            reset, observe = counts.start, counts.observe
        else:
            reset, observe = actor.reset, actor.observe

    def predict(obs: np.ndarray) -> np.ndarray:
        return actor.predict(obs, deterministic=True)[0]

    stats = evaluate(env, predict, episodes, EVAL_SEED, on_episode_start=reset, section=section, observe=observe)
    return stats, None if counts is None else counts.as_dict()


def evaluation_rows(stats: Sequence[EpisodeStats], timesteps: int, low_level_steps: int) -> list[dict[str, Any]]:
    """One CSV row per episode.

    :param stats: the episodes
    :param timesteps: the model's training steps when they were run
    :param low_level_steps: the run's low-level steps then
    """
    return [
        {
            "timesteps": timesteps,
            "low_level_steps": low_level_steps,
            "episode": i,
            "return": s.episode_return,
            "obstacles_cleared": s.obstacles_cleared,
            "success": float(s.success),
            "flipped": float(s.flipped),
            "section_return": s.section_return,
            "section_steps": s.section_steps,
            "section_reward_per_step": s.section_reward_per_step,
            "length": s.length,
            "tall_boxes": s.tall_boxes,
            "tall_boxes_cleared": s.tall_boxes_cleared,
            "low_boxes": s.low_boxes,
            "low_boxes_cleared": s.low_boxes_cleared,
            "distance": s.distance,
        }
        for i, s in enumerate(stats)
    ]


def run_figures(rows: Sequence[dict[str, Any]]) -> dict[str, float | None]:
    """A run's figures from its final evaluation's rows: the mean of each :data:`EVAL_FIELDS` figure, plus
    ``tall_cleared`` and ``low_cleared`` (shares of all the episodes' tall and low boxes cleared; 0 without any),
    ``flips_per_100m`` (flipped episodes per 100 m covered) and ``finish_steps`` (the mean length of the successful
    episodes); these two are None when no metre was covered or no episode succeeded.

    :param rows: :func:`evaluation_rows`
    """
    figures: dict[str, float | None] = {key: float(np.mean([row[key] for row in rows])) for key in EVAL_FIELDS[3:]}
    for kind in ("tall", "low"):
        boxes = sum(row[f"{kind}_boxes"] for row in rows)
        figures[f"{kind}_cleared"] = sum(row[f"{kind}_boxes_cleared"] for row in rows) / boxes if boxes else 0.0
    distance = sum(max(0.0, row["distance"]) for row in rows)
    figures["flips_per_100m"] = 100.0 * sum(row["flipped"] for row in rows) / distance if distance > 0 else None
    finished = [row["length"] for row in rows if row["success"]]
    figures["finish_steps"] = float(np.mean(finished)) if finished else None
    return figures


def write_rows(path: Path, rows: Sequence[dict[str, Any]], mode: str = "a") -> None:
    """Append (or, with ``mode="w"``, write) evaluation rows to a CSV with the :data:`EVAL_FIELDS` header.

    :param path: the CSV file
    :param rows: the rows
    :param mode: ``"a"`` or ``"w"``
    """
    new = mode == "w" or not path.is_file()
    with open(path, mode, newline="") as file:
        writer = csv.DictWriter(file, fieldnames=EVAL_FIELDS, extrasaction="ignore")  # the box counts stay in result.json
        if new:
            writer.writeheader()
        writer.writerows(rows)


def truncate_evaluations(path: Path, after: int) -> None:
    """Drop evaluation rows written after the checkpoint a run resumes from (they will be measured again), and any
    row a kill left half-written; the file is replaced atomically.

    :param path: the CSV file
    :param after: the checkpoint's training step
    """
    if not path.is_file():
        return
    with open(path, newline="") as file:
        rows = [
            row
            for row in csv.DictReader(file)
            if all(row.get(key) not in (None, "") for key in EVAL_FIELDS) and int(row["timesteps"]) <= after
        ]
    temporary = path.with_name(path.name + ".tmp")
    write_rows(temporary, rows, mode="w")
    os.replace(temporary, path)


class EvaluationCallback(BaseCallback):
    """Evaluate every ``interval`` training steps and append the episodes to ``evaluations.csv``.

    :param context: the run
    :param interval: training steps (meta-steps for a meta-controller) between evaluations
    :param episodes: episodes per evaluation
    :param path: the CSV file
    """

    def __init__(self, context: RunContext, interval: int, episodes: int, path: Path) -> None:
        super().__init__()
        self.context, self.interval, self.episodes, self.path = context, interval, episodes, path
        self.next_eval = interval

    def _on_training_start(self) -> None:
        self.next_eval = (self.num_timesteps // self.interval + 1) * self.interval

    def _on_step(self) -> bool:
        if self.num_timesteps >= self.next_eval:
            stats, _ = self.context.evaluate(self.model, self.episodes)
            write_rows(self.path, evaluation_rows(stats, self.num_timesteps, self.context.counter.steps))
            record_evaluation(self.model, mean_figures(stats))
            self.next_eval += self.interval
        return True


class ProgressCallback(BaseCallback):
    """One tqdm bar per run (``position`` keeps parallel runs' bars on their own lines).

    :param description: the bar's label
    :param total: training steps of the run
    :param position: line of the bar
    """

    def __init__(self, description: str, total: int, position: int) -> None:
        super().__init__()
        self.description, self.total, self.position = description, total, position
        self.bar: Any = None

    def _on_training_start(self) -> None:
        self.bar = tqdm(
            total=self.total, initial=self.num_timesteps, desc=self.description, position=self.position, leave=True
        )

    def _on_step(self) -> bool:
        self.bar.update(self.num_timesteps - self.bar.n)
        return True

    def _on_training_end(self) -> None:
        self.bar.close()

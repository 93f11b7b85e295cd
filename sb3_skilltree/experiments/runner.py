"""Train an experiment's (arm, seed) runs in parallel processes, resumably, under ``runs/<experiment>/<arm>/seed<k>/``.

Each run folder holds ``monitor.csv`` (SB3 Monitor, with the course metrics), ``evaluations.csv`` (one row per
evaluation episode during training), ``checkpoints/`` while it trains (model and replay buffer, see
:func:`~sb3_skilltree.checkpoint.learn_resumable`) and, once finished, ``result.json`` (the final evaluation) and
``model.zip`` (the final model; the checkpoint is then deleted). A run with a ``result.json`` is not rerun; an
interrupted one resumes from its last checkpoint.
"""

from __future__ import annotations

import copy
import csv
import inspect
import json
import os
import shutil
import signal
import time
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from dataclasses import asdict
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.monitor import Monitor
from tqdm.auto import tqdm

from sb3_skilltree.evaluation import EpisodeStats, rollout
from sb3_skilltree.experiments.configs import Arm, Experiment
from sb3_skilltree.hyperparams import HyperparameterError, algorithm_kwargs
from sb3_skilltree.options import OptionsWrapper, Skill, SMDPReplayBuffer, load_skill, read_skill_metadata
from sb3_skilltree.options.skill_io import KNOWN_ALGORITHMS, algorithm_class
from sb3_skilltree.tree.train import LowLevelStepCounter

ZOO = Path(__file__).resolve().parents[2] / "zoo_hyperparams"
PRETRAINED = Path(__file__).resolve().parents[1] / "pretrained"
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
    "length",
)
RESULT = "result.json"


def run_dir(runs_dir: str | Path, experiment: Experiment, arm: Arm, seed: int) -> Path:
    """The folder of one run.

    :param runs_dir: root of all runs (``runs/``)
    :param experiment: the experiment
    :param arm: one of its arms
    :param seed: the run's seed
    """
    return Path(runs_dir) / experiment.name / arm.name / f"seed{seed}"


def arm_setup(
    arm: Arm, n_actions: int | None, hyperparams_dir: str | Path | None = None
) -> tuple[type[BaseAlgorithm], str, dict[str, Any]]:
    """The arm's algorithm class, policy alias and constructor kwargs (zoo file entry, then the overrides).

    :param arm: the arm
    :param n_actions: action dimension (for ``noise_type``); None for a meta-controller
    :param hyperparams_dir: folder of the zoo files (default :data:`ZOO`)
    :raises HyperparameterError: a zoo key or override the algorithm does not accept, naming file, key and allowed keys
    """
    algorithm = algorithm_class(arm.algorithm)
    path = Path(hyperparams_dir or ZOO) / f"{arm.algorithm.lower()}.yml"
    if not path.is_file():
        raise ValueError(f"arm {arm.name!r}: no hyperparameter file {path}")
    kwargs, zoo = algorithm_kwargs(algorithm, arm.course, path, n_actions=n_actions)
    accepted = set(inspect.signature(algorithm).parameters) - {"env", "policy", "_init_setup_model"}
    for key in arm.overrides:
        if key not in accepted:
            raise HyperparameterError(
                f"arm {arm.name!r}: {arm.algorithm} does not accept override {key!r}; allowed: {sorted(accepted)}"
            )
    # Copies: SB3 constructors write into policy_kwargs (DDPG sets n_critics), and arms may share override dicts.
    return algorithm, str(zoo.get("policy", "MlpPolicy")), {**kwargs, **copy.deepcopy(arm.overrides)}


def arm_seeds(arm: Arm, seeds: Sequence[int]) -> list[int]:
    """The seeds an arm runs: its own when it has them (and they are among ``seeds``), else ``seeds``.

    :param arm: the arm
    :param seeds: the seeds asked for
    """
    if arm.seeds is None:
        return list(seeds)
    return [s for s in arm.seeds if s in seeds]


def skill_training_steps(arm: Arm) -> int:
    """Low-level steps the arm's shipped skills were trained for (their files' metadata; 0 for a flat arm).

    :param arm: the arm
    """
    total = 0
    for name in arm.skills:
        total += int(read_skill_metadata(PRETRAINED / f"{name}.skill.pt")["skill"]["metadata"].get("low_level_steps", 0))
    return total


def _section_start(env: gym.Env) -> float | None:
    """The torso x where the course's first obstacle starts (None on flat ground)."""
    obstacles = getattr(env.unwrapped, "obstacles", ())
    return min(o.x for o in obstacles) if obstacles else None


def check_experiment(experiment: Experiment, seeds: Sequence[int], runs_dir: str | Path) -> None:
    """Every check that can fail, before any training starts.

    :param experiment: the experiment (with the arms to run)
    :param seeds: the seeds to run
    :param runs_dir: root of all runs
    :raises ValueError: no seeds, an unregistered course, an unknown algorithm, bad env kwargs, a missing skill
        file, or a finished run with a different budget
    :raises HyperparameterError: a bad zoo entry or override (naming the file, key and allowed keys)
    """
    if not seeds or not all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in seeds):
        raise ValueError(f"seeds must be a non-empty list of non-negative ints, got {list(seeds)}")
    for arm in experiment.arms:
        where = f"experiment {experiment.name!r}, arm {arm.name!r}"
        if arm.course not in gym.registry:
            skilltree = sorted(k for k in gym.registry if k.startswith("SkillTree/"))
            raise ValueError(f"{where}: {arm.course!r} is not a registered environment; SkillTree IDs: {skilltree}")
        if arm.algorithm not in KNOWN_ALGORITHMS:
            raise ValueError(f"{where}: unknown algorithm {arm.algorithm!r}; allowed: {sorted(KNOWN_ALGORITHMS)}")
        if arm.steps < 1:
            raise ValueError(f"{where}: steps must be >= 1, got {arm.steps}")
        for kwargs in (arm.env_kwargs, arm.eval_kwargs):
            try:
                env = gym.make(arm.course, **kwargs)
            except (TypeError, ValueError) as error:
                raise ValueError(f"{where}: bad course kwargs {kwargs}: {error}") from None
        n_actions = None if arm.is_meta else int(np.prod(env.action_space.shape))  # type: ignore[arg-type]
        env.close()
        arm_setup(arm, n_actions, experiment.hyperparams_dir)
        for name in arm.skills:
            if not (PRETRAINED / f"{name}.skill.pt").is_file():
                raise ValueError(f"{where}: no shipped skill {name!r} ({PRETRAINED / f'{name}.skill.pt'} is missing)")
        for seed in arm_seeds(arm, seeds):
            result = run_dir(runs_dir, experiment, arm, seed) / RESULT
            if result.is_file() and json.loads(result.read_text()).get("steps") != arm.steps:
                raise ValueError(
                    f"{result} was trained for {json.loads(result.read_text()).get('steps')} steps, this run asks for "
                    f"{arm.steps}: use another --runs-dir or delete the folder"
                )


class _RunContext:
    """The pieces of one run: train env (with its step counter), the model factory and the evaluator."""

    def __init__(self, arm: Arm, seed: int, directory: Path, resume: bool, hyperparams_dir: str | None = None) -> None:
        self.arm, self.seed = arm, seed
        self.counter = LowLevelStepCounter(gym.make(arm.course, **arm.env_kwargs))
        self.eval_env = gym.make(arm.course, **arm.eval_kwargs)
        self.section_start = _section_start(self.eval_env)
        info_keywords = ("obstacles_cleared", "is_success", "flipped")
        self.options: OptionsWrapper | None = None
        if arm.is_meta:
            self.algorithm, self.policy, self.kwargs = arm_setup(arm, None, hyperparams_dir)
            gamma = float(self.kwargs.get("gamma", 0.99))
            skills = [load_skill(PRETRAINED / f"{name}.skill.pt") for name in arm.skills]
            self.options = OptionsWrapper(self.counter, skills, option_steps=arm.option_steps, gamma=gamma)
            self.kwargs.update(gamma=gamma, replay_buffer_class=SMDPReplayBuffer, replay_buffer_kwargs={"gamma": gamma})
            train_env: gym.Env = self.options
        else:
            n_actions = int(np.prod(self.counter.action_space.shape))  # type: ignore[arg-type]
            self.algorithm, self.policy, self.kwargs = arm_setup(arm, n_actions, hyperparams_dir)
            train_env = self.counter
        # The buffer never holds more than the run's own transitions: a smaller allocation, same samples, and
        # checkpoints of MBs instead of the ~450 MB a default 1M-transition cheetah buffer pickles to.
        self.kwargs["buffer_size"] = min(int(self.kwargs.get("buffer_size", 1_000_000)), arm.steps)
        self.env = Monitor(
            train_env, str(directory / "monitor.csv"), info_keywords=info_keywords, override_existing=not resume
        )

    def make_model(self) -> BaseAlgorithm:
        """A fresh model on the run's env."""
        return self.algorithm(self.policy, self.env, seed=self.seed, verbose=0, device="cpu", **self.kwargs)

    def evaluate(self, model: BaseAlgorithm, episodes: int) -> list[EpisodeStats]:
        """Deterministic episodes on the evaluation course (seeds ``EVAL_SEED, EVAL_SEED + 1, ...``).

        :param model: the model being trained (a meta-controller is evaluated as the whole tree, low level)
        :param episodes: number of episodes
        """
        if self.options is None:

            def predict(obs: np.ndarray) -> np.ndarray:
                return model.predict(obs, deterministic=True)[0]

            return [rollout(self.eval_env, predict, EVAL_SEED + i, section_start=self.section_start) for i in range(episodes)]
        # A Skill freezes what it wraps: give it a copy of the policy, the model keeps training.
        tree = Skill.from_options(copy.deepcopy(model.policy), self.options, "tree", max_steps=1_000_000)
        stats = []
        for i in range(episodes):
            tree.reset()
            stats.append(
                rollout(
                    self.eval_env,
                    lambda obs: tree.predict(obs, deterministic=True)[0],
                    EVAL_SEED + i,
                    section_start=self.section_start,
                )
            )
        return stats


def _rows(stats: Sequence[EpisodeStats], timesteps: int, low_level_steps: int) -> list[dict[str, Any]]:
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
            "length": s.length,
        }
        for i, s in enumerate(stats)
    ]


def _truncate_evaluations(path: Path, after: int) -> None:
    """Drop evaluation rows written after the checkpoint a run resumes from (they will be measured again)."""
    if not path.is_file():
        return
    with open(path, newline="") as file:
        rows = [row for row in csv.DictReader(file) if int(row["timesteps"]) <= after]
    _write_rows(path, rows, mode="w")


def _write_rows(path: Path, rows: Sequence[dict[str, Any]], mode: str = "a") -> None:
    new = mode == "w" or not path.is_file()
    with open(path, mode, newline="") as file:
        writer = csv.DictWriter(file, fieldnames=EVAL_FIELDS)
        if new:
            writer.writeheader()
        writer.writerows(rows)


class EvaluationCallback(BaseCallback):
    """Evaluate every ``interval`` training steps and append the episodes to ``evaluations.csv``.

    :param context: the run
    :param interval: training steps (meta-steps for a meta-controller) between evaluations
    :param episodes: episodes per evaluation
    :param path: the CSV file
    """

    def __init__(self, context: _RunContext, interval: int, episodes: int, path: Path) -> None:
        super().__init__()
        self.context, self.interval, self.episodes, self.path = context, interval, episodes, path
        self.next_eval = interval

    def _on_training_start(self) -> None:
        self.next_eval = (self.num_timesteps // self.interval + 1) * self.interval

    def _on_step(self) -> bool:
        if self.num_timesteps >= self.next_eval:
            stats = self.context.evaluate(self.model, self.episodes)
            _write_rows(self.path, _rows(stats, self.num_timesteps, self.context.counter.steps))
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


def run_one(
    experiment: Experiment,
    arm: Arm,
    seed: int,
    runs_dir: str | Path = "runs",
    checkpoint_freq: int = 5000,
    progress_bar: bool = True,
    position: int = 0,
) -> dict[str, Any]:
    """Train and evaluate one (arm, seed), resuming from its checkpoint; a finished run is only read back.

    :param experiment: the experiment
    :param arm: the arm
    :param seed: the seed
    :param runs_dir: root of all runs
    :param checkpoint_freq: training steps between checkpoints
    :param progress_bar: show a progress bar
    :param position: line of the progress bar
    :return: the result (also in ``result.json``)
    """
    from sb3_skilltree.checkpoint import learn_resumable, read_checkpoint

    directory = run_dir(runs_dir, experiment, arm, seed)
    if (directory / RESULT).is_file():
        return json.loads((directory / RESULT).read_text())
    directory.mkdir(parents=True, exist_ok=True)
    th.set_num_threads(1)  # runs are parallel processes; small networks gain nothing from intra-op threads
    checkpoint = read_checkpoint(directory / "checkpoints")
    resumed_at = int(checkpoint["num_timesteps"]) if checkpoint else 0
    _truncate_evaluations(directory / "evaluations.csv", resumed_at)
    context = _RunContext(arm, seed, directory, checkpoint is not None, experiment.hyperparams_dir)
    wall = [float(checkpoint.get("extra", {}).get("wall_seconds", 0.0)) if checkpoint else 0.0, time.time()]

    def extra_state() -> dict[str, Any]:
        return {"low_level_steps": context.counter.steps, "wall_seconds": wall[0] + time.time() - wall[1]}

    def restore(state: dict[str, Any]) -> None:
        context.counter.steps = int(state.get("low_level_steps", 0))

    interval = max(1, experiment.eval_interval // arm.option_steps) if arm.is_meta else experiment.eval_interval
    callbacks: list[BaseCallback] = [
        EvaluationCallback(context, interval, experiment.eval_episodes, directory / "evaluations.csv")
    ]
    if progress_bar:
        callbacks.append(ProgressCallback(f"{experiment.name}/{arm.name}/seed{seed}", arm.steps, position))
    model = learn_resumable(
        context.make_model,
        arm.steps,
        directory / "checkpoints",
        checkpoint_freq=max(1, checkpoint_freq // arm.option_steps) if arm.is_meta else checkpoint_freq,
        callback=callbacks,
        extra_state=extra_state,
        restore_extra_state=restore,
    )
    final = context.evaluate(model, experiment.final_episodes)
    rows = _rows(final, model.num_timesteps, context.counter.steps)
    result = {
        "experiment": experiment.name,
        "arm": asdict(arm),
        "seed": seed,
        "steps": arm.steps,
        "low_level_steps": context.counter.steps,
        "skill_training_steps": skill_training_steps(arm),
        "wall_seconds": round(extra_state()["wall_seconds"], 1),
        "final": {key: float(np.mean([row[key] for row in rows])) for key in EVAL_FIELDS[3:]},
        "episodes": rows,
    }
    temporary = directory / (RESULT + ".tmp")
    temporary.write_text(json.dumps(result, indent=2))
    os.replace(temporary, directory / RESULT)
    # Finished: keep the final model, drop the checkpoint (its replay buffer is the bulk of a run's disk use).
    os.replace(directory / "checkpoints" / "model.zip", directory / "model.zip")
    shutil.rmtree(directory / "checkpoints")
    return result


def _job(args: tuple[Experiment, Arm, int, str, int, bool, Any]) -> dict[str, Any]:
    experiment, arm, seed, runs_dir, checkpoint_freq, progress_bar, slots = args
    position = slots.get()
    try:
        return run_one(experiment, arm, seed, runs_dir, checkpoint_freq, progress_bar, position)
    finally:
        slots.put(position)


def run_experiment(
    experiment: Experiment,
    seeds: Sequence[int] | None = None,
    runs_dir: str | Path = "runs",
    workers: int | None = None,
    checkpoint_freq: int = 5000,
    progress_bar: bool = True,
    log: Callable[[str], None] = print,
) -> list[dict[str, Any]]:
    """Run every (arm, seed) of ``experiment``, ``workers`` processes at a time (default: one per core).

    :param experiment: the experiment (its arms; see :meth:`Experiment.with_steps` for other budgets)
    :param seeds: seeds (default: the experiment's)
    :param runs_dir: root of all runs
    :param workers: parallel processes; 1 runs in this process
    :param checkpoint_freq: training steps between checkpoints
    :param progress_bar: show one progress bar per run
    :param log: where messages go
    :return: the results of every run
    """
    seeds = list(experiment.seeds if seeds is None else seeds)
    check_experiment(experiment, seeds, runs_dir)
    jobs = [(arm, seed) for arm in experiment.arms for seed in arm_seeds(arm, seeds)]
    todo = [(a, s) for a, s in jobs if not (run_dir(runs_dir, experiment, a, s) / RESULT).is_file()]
    # Longest runs first, so no core idles at the end while one long run finishes alone.
    todo.sort(key=lambda job: -job[0].steps * (job[0].option_steps if job[0].is_meta else 1))
    log(
        f"[{experiment.name}] {len(jobs)} runs, {len(jobs) - len(todo)} already done, "
        f"results under {Path(runs_dir) / experiment.name}"
    )
    workers = max(1, min(workers or os.cpu_count() or 1, len(todo) or 1))
    if workers == 1:
        for arm, seed in todo:
            run_one(experiment, arm, seed, runs_dir, checkpoint_freq, progress_bar)
    else:
        context = get_context("spawn")  # fresh interpreters: no forked torch/MuJoCo state
        slots = context.Manager().Queue()
        for slot in range(workers):
            slots.put(slot)
        with ProcessPoolExecutor(workers, mp_context=context) as pool:
            futures: list[Future] = [
                pool.submit(_job, (experiment, a, s, str(runs_dir), checkpoint_freq, progress_bar, slots)) for a, s in todo
            ]
            previous = signal.signal(signal.SIGTERM, _raise_keyboard_interrupt)
            try:
                errors = [f.exception() for f in futures]
            except KeyboardInterrupt:
                # Workers checkpoint on SIGINT/SIGTERM and stop; forward the signal and wait for them.
                for process in list(getattr(pool, "_processes", {}).values()):
                    process.terminate()
                pool.shutdown(wait=True, cancel_futures=True)
                raise
            finally:
                signal.signal(signal.SIGTERM, previous)
        failed = [(job, e) for job, e in zip(todo, errors, strict=True) if e is not None]
        if failed:
            (arm, seed), error = failed[0]
            raise RuntimeError(f"{len(failed)} run(s) failed; first: {arm.name} seed {seed}: {error}") from error
    return [json.loads((run_dir(runs_dir, experiment, a, s) / RESULT).read_text()) for a, s in jobs]


def _raise_keyboard_interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt

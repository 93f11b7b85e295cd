"""Train and evaluate one (arm, seed) run, resumably, under ``runs/<experiment>/<arm>/seed<k>/`` (the processes or Ray
tasks that run many are :mod:`~sb3_skilltree.experiments.launch`'s).

Each run folder holds ``monitor.csv`` (SB3 Monitor, with the course metrics), ``evaluations.csv`` (one row per
evaluation episode during training), ``checkpoints/`` while it trains (model and replay buffer, see
:func:`~sb3_skilltree.checkpoint.learn_resumable`) and, once finished, ``result.json`` (the final evaluation) and
``model.zip`` (the final model, which an ``init_from`` arm's runs start from; the checkpoint is then deleted, but for
its ``replay_buffer.pkl`` where the arm has ``keep_buffer``). A run with a ``result.json`` is not
rerun; an interrupted one resumes from its last checkpoint.
"""

from __future__ import annotations

import json
import os
import shutil
import time
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import gymnasium as gym
import torch as th
from stable_baselines3.common.callbacks import BaseCallback

from sb3_skilltree.callbacks import CourseMetricsCallback
from sb3_skilltree.checkpoint import REPLAY_BUFFER, learn_resumable, read_checkpoint
from sb3_skilltree.common.paths import PRETRAINED
from sb3_skilltree.experiments.arms import Arm, Experiment, shipped_training_steps, skill_training_steps
from sb3_skilltree.experiments.lease import DEFAULT_HEARTBEAT, DEFAULT_TTL, Lease, LeaseCallback
from sb3_skilltree.experiments.training import (
    EvaluationCallback,
    ProgressCallback,
    RunContext,
    course_section,
    evaluate_actor,
    evaluation_rows,
    run_figures,
    truncate_evaluations,
)
from sb3_skilltree.options import load_skill, read_low_level_steps

RESULT = "result.json"


def run_dir(runs_dir: str | Path, experiment: Experiment, arm: Arm, seed: int) -> Path:
    """The folder of one run.

    :param runs_dir: root of all runs (``runs/``)
    :param experiment: the experiment
    :param arm: one of its arms
    :param seed: the run's seed
    """
    return Path(runs_dir) / experiment.name / arm.name / f"seed{seed}"


def arm_seeds(experiment: Experiment, arm: Arm, seeds: Sequence[int] | None) -> list[int]:
    """The seeds an arm runs: ``seeds`` when given, else the arm's own default seeds, else the experiment's.

    :param experiment: the experiment
    :param arm: the arm
    :param seeds: the seeds asked for explicitly (None: the defaults)
    """
    if not arm.trains:  # a shipped skill is the same on every seed: one run
        return [0]
    if seeds is not None:
        return list(seeds)
    return list(arm.seeds if arm.seeds is not None else experiment.seeds)


class _RunClock:
    """The state a run's checkpoints carry besides the model: low-level steps, wall time and monitor lines.

    :param context: the run
    :param resume_state: the checkpoint's ``extra`` state (None for a fresh run)
    """

    def __init__(self, context: RunContext, resume_state: dict[str, Any] | None) -> None:
        self.context = context
        self._wall_before = float((resume_state or {}).get("wall_seconds", 0.0))
        self._started = time.time()

    def wall_seconds(self) -> float:
        """Training time so far, over every resume."""
        return self._wall_before + time.time() - self._started

    def extra_state(self) -> dict[str, Any]:
        """What :func:`~sb3_skilltree.checkpoint.learn_resumable` saves with each checkpoint."""
        return {
            "low_level_steps": self.context.counter.steps,
            "wall_seconds": self.wall_seconds(),
            "monitor_lines": self.context.monitor_lines(),
        }

    def restore(self, state: dict[str, Any]) -> None:
        """Resume the low-level step count of a checkpoint."""
        self.context.counter.steps = int(state.get("low_level_steps", 0))


def _callbacks(
    experiment: Experiment, arm: Arm, seed: int, context: RunContext, directory: Path, progress_bar: bool, position: int
) -> list[BaseCallback]:
    """The run's evaluation callback (every ``eval_interval`` low-level steps), its course metrics for SB3's logger
    and its progress bar."""
    per_meta_step = arm.option_steps if arm.is_meta else 1  # intervals are given in low-level steps
    evaluations = directory / "evaluations.csv"
    callbacks: list[BaseCallback] = [
        EvaluationCallback(context, max(1, experiment.eval_interval // per_meta_step), experiment.eval_episodes, evaluations),
        CourseMetricsCallback(),
    ]
    if progress_bar:
        callbacks.append(ProgressCallback(f"{experiment.name}/{arm.name}/seed{seed}", arm.steps, position))
    return callbacks


def _finish(directory: Path, result: dict[str, Any], keep_buffer: bool) -> None:
    """Write ``result.json`` atomically, keep the final model (and, with ``keep_buffer``, the replay buffer) and drop
    the checkpoint."""
    # The buffer first, as a second name of the checkpoint's file (no copy; the checkpoint stays whole until the result
    # is written): a run with its result.json has everything it keeps
    if keep_buffer:
        (directory / REPLAY_BUFFER).unlink(missing_ok=True)
        os.link(directory / "checkpoints" / REPLAY_BUFFER, directory / REPLAY_BUFFER)
    temporary = directory / (RESULT + ".tmp")
    temporary.write_text(json.dumps(result, indent=2))
    os.replace(temporary, directory / RESULT)
    # Finished: keep the final model, drop the checkpoint (its replay buffer is the bulk of a run's disk use).
    os.replace(directory / "checkpoints" / "model.zip", directory / "model.zip")
    shutil.rmtree(directory / "checkpoints")


def run_one(
    experiment: Experiment,
    arm: Arm,
    seed: int,
    runs_dir: str | Path = "runs",
    checkpoint_freq: int = 5000,
    progress_bar: bool = True,
    position: int = 0,
    tensorboard_log: str | Path | None = None,
    lease: Lease | None = None,
) -> dict[str, Any]:
    """Train and evaluate one (arm, seed), resuming from its checkpoint; a finished run is only read back.

    :param experiment: the experiment
    :param arm: the arm
    :param seed: the seed
    :param runs_dir: root of all runs
    :param checkpoint_freq: low-level steps between checkpoints
    :param progress_bar: show a progress bar
    :param position: line of the progress bar
    :param tensorboard_log: TensorBoard folder: the run logs to ``<folder>/<experiment>/<arm>_seed<seed>_1``
    :param lease: the run folder's lease, held by the caller: checked before every write (a lost lease raises
        :class:`~sb3_skilltree.experiments.lease.LeaseLost` with nothing more written), its stop file honoured
    :return: the result (also in ``result.json``)
    :raises TrainingInterrupted: on SIGINT/SIGTERM or the lease's stop request, after the checkpoint
    """
    directory = run_dir(runs_dir, experiment, arm, seed)
    if (directory / RESULT).is_file():
        return json.loads((directory / RESULT).read_text())
    checkpoint = read_checkpoint(directory / "checkpoints")
    start_from = _start_from(experiment, arm, seed, runs_dir) if checkpoint is None else None
    start_buffer = start_from.with_name(REPLAY_BUFFER) if start_from is not None and arm.init_buffer else None
    directory.mkdir(parents=True, exist_ok=True)
    if not arm.trains:
        return _evaluate_shipped(experiment, arm, directory, lease)
    th.set_num_threads(1)  # runs are parallel processes; small networks gain nothing from intra-op threads
    resume_state = dict(checkpoint.get("extra", {})) if checkpoint else None
    truncate_evaluations(directory / "evaluations.csv", int(checkpoint["num_timesteps"]) if checkpoint else 0)
    tensorboard = None if tensorboard_log is None else str(Path(tensorboard_log) / experiment.name)
    context = RunContext(arm, seed, directory, resume_state, experiment.hyperparams_dir, tensorboard, start_from, start_buffer)
    clock = _RunClock(context, resume_state)
    per_meta_step = arm.option_steps if arm.is_meta else 1  # checkpoint_freq is given in low-level steps
    callbacks = _callbacks(experiment, arm, seed, context, directory, progress_bar, position)
    model = learn_resumable(
        context.make_model,
        arm.steps,
        directory / "checkpoints",
        checkpoint_freq=max(1, checkpoint_freq // per_meta_step),
        callback=callbacks if lease is None else [LeaseCallback(lease), *callbacks],
        extra_state=clock.extra_state,
        restore_extra_state=clock.restore,
        tb_log_name=f"{arm.name}_seed{seed}",
        stop_requested=None if lease is None else lambda: lease.stop_requested,
        guard=None if lease is None else lease.check,
    )
    stats, choices = context.evaluate(model, experiment.final_episodes, choices=True)
    rows = evaluation_rows(stats, model.num_timesteps, context.counter.steps)
    result = {
        "experiment": experiment.name,
        "arm": asdict(arm),
        "seed": int(seed),
        "steps": arm.steps,
        "low_level_steps": context.counter.steps,
        "skill_training_steps": skill_training_steps(arm) + experiment.earlier_steps(arm),
        "wall_seconds": round(clock.wall_seconds(), 1),
        "final": run_figures(rows),
        "episodes": rows,
        **({} if choices is None else {"choices": choices}),
    }
    if lease is not None:
        lease.check()
    _finish(directory, result, keep_buffer=arm.keep_buffer)
    return result


def _start_from(experiment: Experiment, arm: Arm, seed: int, runs_dir: str | Path) -> Path | None:
    """The final model of the run an ``init_from`` arm's fresh run starts from (None without ``init_from``).

    :raises RuntimeError: that run has not finished (it must run first; :func:`run_experiment` orders them so)
    """
    if arm.init_from is None:
        return None
    base = run_dir(runs_dir, experiment, experiment.arm(arm.init_from), seed)
    where = f"{experiment.name}/{arm.name} seed {seed} starts from {arm.init_from} seed {seed}"
    if not (base / RESULT).is_file() or not (base / "model.zip").is_file():
        raise RuntimeError(f"{where}, which has not finished (no {RESULT} and model.zip in {base}): run that arm first")
    if arm.init_buffer and not (base / REPLAY_BUFFER).is_file():
        raise RuntimeError(
            f"{where} and its replay buffer, which that run did not keep (no {REPLAY_BUFFER} in {base}; its arm needs "
            f"keep_buffer=True): delete {base} to train it again"
        )
    return base / "model.zip"


def _evaluate_shipped(experiment: Experiment, arm: Arm, directory: Path, lease: Lease | None) -> dict[str, Any]:
    """The run of a ``shipped`` arm: its skill's final evaluation only (its training chain's steps from the file)."""
    th.set_num_threads(1)
    path = PRETRAINED / f"{arm.shipped}.skill.pt"
    env = gym.make(arm.course, **arm.eval_kwargs)
    start = time.time()
    stats, _ = evaluate_actor(load_skill(path), env, experiment.final_episodes, course_section(env))
    env.close()
    own = read_low_level_steps(path)
    rows = evaluation_rows(stats, 0, own)
    result = {
        "experiment": experiment.name,
        "arm": asdict(arm),
        "seed": 0,
        "steps": arm.steps,
        "low_level_steps": own,
        "skill_training_steps": shipped_training_steps(arm) - own,  # the nodes it was fine-tuned from or ran up with
        "wall_seconds": round(time.time() - start, 1),
        "final": run_figures(rows),
        "episodes": rows,
    }
    if lease is not None:
        lease.check()
    temporary = directory / (RESULT + ".tmp")
    temporary.write_text(json.dumps(result, indent=2))
    os.replace(temporary, directory / RESULT)
    return result


def attempt_run(
    experiment: Experiment,
    arm: Arm,
    seed: int,
    runs_dir: str | Path,
    driver: str,
    checkpoint_freq: int = 5000,
    progress_bar: bool = False,
    position: int = 0,
    tensorboard_log: str | Path | None = None,
    lease_ttl: float = DEFAULT_TTL,
    heartbeat: float = DEFAULT_HEARTBEAT,
    stop_file: str | Path | None = None,
    node: str | None = None,
) -> dict[str, Any] | None:
    """One attempt at a run under the run folder's lease: it waits while another live worker holds the run, then
    trains it (:func:`run_one`), or reads back the result that worker wrote.

    :param experiment: the experiment
    :param arm: the arm
    :param seed: the seed
    :param runs_dir: root of all runs (a folder every worker sees)
    :param driver: the driver's id, written in the lease
    :param checkpoint_freq: low-level steps between checkpoints
    :param progress_bar: show a progress bar
    :param position: line of the progress bar
    :param tensorboard_log: TensorBoard folder
    :param lease_ttl: seconds without a heartbeat after which another worker may take the run over
    :param heartbeat: seconds between the lease's heartbeats
    :param stop_file: a file whose existence asks the run to checkpoint and stop (the driver's Ctrl-C)
    :param node: where this attempt runs, for the lease's record (a Ray node id)
    :return: the result, or None if a stop was asked for before the run could start
    :raises TrainingInterrupted: stopped (stop file, SIGINT, SIGTERM) after the checkpoint
    :raises LeaseLost: another worker took the run over; nothing more was written
    """
    folder = run_dir(runs_dir, experiment, arm, seed)
    lease = Lease(folder, driver, lease_ttl, heartbeat, stop_file, node)
    stop = None if stop_file is None else Path(stop_file)
    while True:
        if (folder / RESULT).is_file():  # finished, by another worker or an earlier attempt
            return json.loads((folder / RESULT).read_text())
        if stop is not None and stop.exists():
            return None
        if lease.acquire():
            break
        time.sleep(min(1.0, heartbeat))
    try:
        if not (folder / RESULT).is_file():  # not finished meanwhile either: this attempt trains
            lease.log_taken()
        return run_one(experiment, arm, seed, runs_dir, checkpoint_freq, progress_bar, position, tensorboard_log, lease)
    finally:
        lease.release()

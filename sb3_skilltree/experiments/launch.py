"""Run every pending (arm, seed) of an experiment: in local processes (the default) or as Ray tasks on a cluster.

Either way each run is :func:`~sb3_skilltree.experiments.runner.attempt_run` under its run folder's lease
(:mod:`~sb3_skilltree.experiments.lease`), so two drivers started on the same runs folder by mistake never train
the same run at once: the second waits for the first's results.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import uuid
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from dataclasses import dataclass
from multiprocessing import get_context
from pathlib import Path
from typing import Any

from sb3_skilltree.callbacks import check_tensorboard_log
from sb3_skilltree.common.checks import check_int, check_number
from sb3_skilltree.experiments.arms import Arm, Experiment
from sb3_skilltree.experiments.lease import DEFAULT_HEARTBEAT, DEFAULT_TTL, check_lease_times
from sb3_skilltree.experiments.ray_backend import check_address, import_ray, run_on_ray
from sb3_skilltree.experiments.checks import check_experiment
from sb3_skilltree.experiments.runner import RESULT, arm_seeds, attempt_run, run_dir

#: Where an experiment can run.
BACKENDS = ("local", "ray")


def driver_id() -> str:
    """A new driver's id: host, pid and a random suffix."""
    return f"{socket.gethostname()}-{os.getpid()}-{uuid.uuid4().hex[:8]}"


@dataclass(frozen=True)
class RunJob:
    """One (arm, seed) for a worker process of :func:`run_experiment`.

    :param experiment: the experiment
    :param arm: the arm
    :param seed: the seed
    :param runs_dir: root of all runs
    :param checkpoint_freq: low-level steps between checkpoints
    :param progress_bar: show a progress bar
    :param slots: queue of free progress-bar lines (a manager proxy shared by the workers)
    :param stop: event set on an interrupt (a manager proxy): queued jobs then return at once
    :param tensorboard_log: TensorBoard folder (None: none)
    :param driver: the driver's id (for the run folders' leases)
    """

    experiment: Experiment
    arm: Arm
    seed: int
    runs_dir: str
    checkpoint_freq: int
    progress_bar: bool
    slots: Any
    stop: Any
    tensorboard_log: str | None = None
    driver: str = "local"


def _job(job: RunJob) -> dict[str, Any] | None:
    if job.stop.is_set():  # the pool hands out queued jobs even after an interrupt: skip them
        return None
    position = job.slots.get()
    try:
        return attempt_run(
            job.experiment,
            job.arm,
            job.seed,
            job.runs_dir,
            job.driver,
            job.checkpoint_freq,
            job.progress_bar,
            position,
            job.tensorboard_log,
        )
    finally:
        job.slots.put(position)


def _pending(experiment: Experiment, jobs: list[tuple[Arm, int]], runs_dir: str | Path) -> list[tuple[Arm, int]]:
    """The (arm, seed) pairs without a ``result.json``, longest runs first (no core idles while one finishes alone)."""
    todo = [(a, s) for a, s in jobs if not (run_dir(runs_dir, experiment, a, s) / RESULT).is_file()]
    todo.sort(key=lambda job: -job[0].steps * (job[0].option_steps if job[0].is_meta else 1))
    return todo


def _waves(experiment: Experiment, todo: list[tuple[Arm, int]]) -> list[list[tuple[Arm, int]]]:
    """``todo`` in waves by the length of each arm's ``init_from`` chain: a wave's runs start from earlier waves' (or
    already finished) runs, and keep ``todo``'s order."""
    depth = {arm.name: len(experiment.fine_tuned_from(arm)) for arm, _ in todo}
    return [[job for job in todo if depth[job[0].name] == level] for level in sorted(set(depth.values()))]


def run_experiment(
    experiment: Experiment,
    seeds: Sequence[int] | None = None,
    runs_dir: str | Path = "runs",
    workers: int | None = None,
    checkpoint_freq: int = 5000,
    progress_bar: bool = True,
    log: Callable[[str], None] = print,
    tensorboard_log: str | Path | None = None,
    backend: str = "local",
    address: str | None = "auto",
    cpus_per_run: float = 1.0,
    max_retries: int = 3,
    lease_ttl: float = DEFAULT_TTL,
    heartbeat: float = DEFAULT_HEARTBEAT,
) -> list[dict[str, Any]]:
    """Run every (arm, seed) of ``experiment``: ``workers`` local processes at a time (default: one per core), or as
    Ray tasks (``backend="ray"``, :mod:`~sb3_skilltree.experiments.ray_backend`).

    :param experiment: the experiment (its arms; see :meth:`Experiment.with_steps` for other budgets)
    :param seeds: seeds of every arm (default: each arm's own ``seeds``, else the experiment's)
    :param runs_dir: root of all runs
    :param workers: parallel processes; 1 runs in this process
    :param checkpoint_freq: low-level steps between checkpoints
    :param progress_bar: show one progress bar per run
    :param log: where messages go
    :param tensorboard_log: TensorBoard folder: one run per (arm, seed) under ``<folder>/<experiment>/``, with SB3's
        figures, the course metrics, a meta-controller's skill choices and each evaluation (``eval/``)
    :return: the results of every run
    :param backend: ``"local"`` or ``"ray"``
    :param address: (ray) the cluster: ``auto``, ``HOST:PORT`` of its head, or ``ray://HOST:PORT``
    :param cpus_per_run: (ray) CPUs each run reserves
    :param max_retries: (ray) how often a task whose worker died is rerun (it resumes from its checkpoint)
    :param lease_ttl: seconds without a heartbeat after which another worker may take a run over
    :param heartbeat: seconds between a running run's lease heartbeats
    :raises KeyboardInterrupt: on Ctrl-C or SIGTERM, once every running run has written its checkpoint
    :raises ValueError: ``tensorboard_log`` is a file, an unknown backend or a bad Ray option (before any run starts)
    :raises ImportError: ``tensorboard_log`` without the tensorboard package, ``backend="ray"`` without Ray
    :raises ConnectionError: (ray) no cluster at ``address``
    """
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; allowed: {', '.join(map(repr, BACKENDS))}")
    check_number("cpus_per_run", cpus_per_run, 0.0, low_open=True)
    check_int("max_retries", max_retries, low=0)
    check_lease_times(lease_ttl, heartbeat)
    check_experiment(experiment, seeds, runs_dir)
    tensorboard_log = check_tensorboard_log(tensorboard_log)
    if backend == "ray":
        import_ray()
        check_address(address)
    jobs = [(arm, seed) for arm in experiment.arms for seed in arm_seeds(experiment, arm, seeds)]
    todo = _pending(experiment, jobs, runs_dir)
    log(
        f"[{experiment.name}] {len(jobs)} runs, {len(jobs) - len(todo)} already done, under {Path(runs_dir) / experiment.name}"
    )
    driver = driver_id()
    tensorboard = None if tensorboard_log is None else str(tensorboard_log)
    for wave in _waves(experiment, todo):  # runs that start from others' (init_from) go after them
        count = max(1, min(workers or os.cpu_count() or 1, len(wave)))
        if backend == "ray":
            run_on_ray(
                experiment, wave, runs_dir, driver, address, cpus_per_run, max_retries, checkpoint_freq, progress_bar,
                tensorboard, lease_ttl, heartbeat, log,
            )  # fmt: skip
        elif count == 1:
            for arm, seed in wave:
                attempt_run(
                    experiment, arm, seed, runs_dir, driver, checkpoint_freq, progress_bar, 0, tensorboard, lease_ttl,
                    heartbeat,
                )  # fmt: skip
        else:
            _run_pool(experiment, wave, runs_dir, count, checkpoint_freq, progress_bar, tensorboard, driver)
    return [json.loads((run_dir(runs_dir, experiment, a, s) / RESULT).read_text()) for a, s in jobs]


def _stop_pool(pool: ProcessPoolExecutor, stop: Any) -> None:
    """After an interrupt: running jobs checkpoint on SIGINT/SIGTERM and stop; queued ones see ``stop`` and return."""
    stop.set()
    processes = list(getattr(pool, "_processes", {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        if process.is_alive():
            process.terminate()
    for process in processes:
        process.join(timeout=600)


def _run_pool(
    experiment: Experiment,
    todo: list[tuple[Arm, int]],
    runs_dir: str | Path,
    workers: int,
    checkpoint_freq: int,
    progress_bar: bool,
    tensorboard_log: str | None = None,
    driver: str = "local",
) -> None:
    """Run ``todo`` in ``workers`` spawned processes; on SIGINT/SIGTERM, stop them all after their checkpoints."""
    context = get_context("spawn")  # fresh interpreters: no forked torch/MuJoCo state
    with context.Manager() as manager:
        slots, stop = manager.Queue(), manager.Event()
        for slot in range(workers):
            slots.put(slot)
        pool = ProcessPoolExecutor(workers, mp_context=context)
        previous = signal.signal(signal.SIGTERM, _raise_keyboard_interrupt)
        try:
            futures: list[Future] = [
                pool.submit(
                    _job,
                    RunJob(
                        experiment, a, s, str(runs_dir), checkpoint_freq, progress_bar, slots, stop, tensorboard_log, driver
                    ),
                )
                for a, s in todo
            ]
            errors = [f.exception() for f in futures]
        except KeyboardInterrupt:
            _stop_pool(pool, stop)
            raise
        finally:
            signal.signal(signal.SIGTERM, previous)
        pool.shutdown(wait=True)
    failed = [(job, e) for job, e in zip(todo, errors, strict=True) if e is not None]
    if failed:
        (arm, seed), error = failed[0]
        raise RuntimeError(f"{len(failed)} run(s) failed; first: {arm.name} seed {seed}: {error}") from error


def _raise_keyboard_interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt

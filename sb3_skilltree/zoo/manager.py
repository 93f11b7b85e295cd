"""The rl-zoo3 ``ExperimentManager`` behind ``python -m sb3_skilltree.zoo train``: resumable runs and Optuna
sweeps shared by many workers. Imported only when rl-zoo3 (and so Optuna) is installed.

:class:`SkillTreeExperimentManager` overrides seven rl-zoo3 methods, each around a call to rl-zoo3's own:
``create_callbacks``, ``_load_pretrained_agent``, ``_maybe_normalize`` and ``learn`` for ``--resume`` (see
:mod:`sb3_skilltree.zoo`), ``_create_sampler`` and ``hyperparameters_optimization`` for sweeps, and
``_preprocess_action_noise`` for the decaying noise of :data:`sb3_skilltree.hyperparams.DECAY_KEYS`.

**Why the sweep needs more than rl-zoo3's ``--storage``.** rl-zoo3 passes the ``--storage`` string (or a
``JournalStorage`` for ``.log``) to ``optuna.create_study`` as it is, so

- there is no heartbeat: the trial of a worker that was killed stays RUNNING for ever and is never re-run;
- its ``--max-total-trials`` (``MaxTrialsCallback``) counts RUNNING trials, so a dead worker's trial uses up
  budget that nobody fills: the study ends with fewer trials than asked for; and counting only finished
  trials instead would let every worker start one more trial near the end (overshoot);
- every worker started with the same ``--seed`` seeds its sampler alike, so workers propose the same
  parameters (the random start-up trials of TPE are identical).

The narrowest hook is ``optuna.create_study``, which rl-zoo3's ``hyperparameters_optimization`` calls once:
for that call only we replace it by a function that creates the study on our storage (:func:`make_storage`:
``RDBStorage`` with ``heartbeat_interval``/``grace_period`` for any database URL, the same code path for
``sqlite:///`` and ``postgresql://``; :class:`HeartbeatJournalStorage` for ``.log`` files, since Optuna's
``JournalStorage`` has no heartbeat) and returns a :class:`GlobalBudgetStudy`. Its ``optimize`` is rl-zoo3's
call, with the budget taken over from rl-zoo3: before each trial it fails stale trials (their
``RetryHeartbeatStaleTrialCallback``, formerly ``RetryFailedTrialCallback``, queues a copy with the same
parameters, which the next ``ask`` of any worker takes first), then starts a trial only while
``COMPLETE + PRUNED + RUNNING < --max-total-trials``. When the rest of the budget is running on other
workers it waits (polling every heartbeat interval, at most 10 s) instead of exiting, so that it can take over a trial
whose worker dies; it exits once ``COMPLETE + PRUNED`` reaches the budget. Two workers that check the
count at the same instant can still start one trial too many (Optuna has no atomic "create if fewer than").
A trial interrupted by SIGINT/SIGTERM ends FAIL as in Optuna and is queued again in the same way.
Each trial records its worker (``user_attrs["worker"] = "host:pid"``); with ``--storage`` each worker's
sampler seed is derived from ``--seed``, the host and the pid.
"""

from __future__ import annotations

import os
import socket
import time
import warnings
import zlib
from collections import Counter
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from functools import partial
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import optuna
from optuna.exceptions import ExperimentalWarning, UpdateFinishedTrialError
from optuna.samplers import BaseSampler
from optuna.storages import BaseStorage, JournalStorage, RDBStorage, RetryHeartbeatStaleTrialCallback, fail_stale_trials
from optuna.storages._heartbeat import BaseHeartbeat  # Optuna's heartbeat protocol; not re-exported
from optuna.storages.journal import BaseJournalBackend, JournalFileBackend
from optuna.trial import FrozenTrial, TrialState
from rl_zoo3.exp_manager import ExperimentManager
from sqlalchemy.engine import make_url
from sqlalchemy.exc import SQLAlchemyError
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import CheckpointCallback
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

from sb3_skilltree.hyperparams import DECAY_KEYS, action_noise
from sb3_skilltree.zoo.options import ZooOptions

HEARTBEAT_KEY = "sb3_skilltree:heartbeat"
WORKER = f"{socket.gethostname()}:{os.getpid()}"
SCHEMA_ATTEMPTS = 5
StaleTrialCallback = Callable[[optuna.Study, FrozenTrial], None]


class HeartbeatJournalStorage(JournalStorage, BaseHeartbeat):
    """A ``JournalStorage`` with Optuna's heartbeat, as ``RDBStorage`` has it.

    A heartbeat is the worker's wall-clock time in a trial system attribute; a RUNNING trial is stale when
    neither it nor the trial's start is more recent than ``grace_period`` seconds. Workers on several
    machines sharing one journal file need clocks closer than that.

    :param backend: the journal backend (e.g. ``JournalFileBackend("study.log")``)
    :param heartbeat_interval: seconds between heartbeats
    :param grace_period: seconds without a heartbeat after which a trial is stale (None: twice the interval)
    :param heartbeat_stale_trial_callback: called with each trial this worker failed as stale
    """

    def __init__(
        self,
        backend: BaseJournalBackend,
        heartbeat_interval: int,
        grace_period: int | None = None,
        heartbeat_stale_trial_callback: StaleTrialCallback | None = None,
    ) -> None:
        super().__init__(backend)
        self.heartbeat_interval = heartbeat_interval
        self.grace_period = grace_period or 2 * heartbeat_interval
        self.heartbeat_stale_trial_callback = heartbeat_stale_trial_callback

    def record_heartbeat(self, trial_id: int) -> None:
        try:
            self.set_trial_system_attr(trial_id, HEARTBEAT_KEY, time.time())
        except UpdateFinishedTrialError:  # another worker already failed it as stale
            pass

    def _get_stale_trial_ids(self, study_id: int) -> list[int]:
        now = time.time()
        stale = []
        for trial in self.get_all_trials(study_id, deepcopy=False, states=(TrialState.RUNNING,)):
            # A retried trial carries its predecessor's last heartbeat: its start counts as one too.
            started = trial.datetime_start.timestamp() if trial.datetime_start is not None else now
            if now - max(trial.system_attrs.get(HEARTBEAT_KEY, 0.0), started) > self.grace_period:
                stale.append(trial._trial_id)
        return stale

    def get_heartbeat_interval(self) -> int | None:
        return self.heartbeat_interval

    def get_heartbeat_stale_trial_callback(self) -> StaleTrialCallback | None:
        return self.heartbeat_stale_trial_callback


def make_storage(
    spec: str, heartbeat_interval: int = 60, grace_period: int | None = None, max_retry: int | None = 3
) -> BaseStorage:
    """An Optuna storage with heartbeats whose stale trials are re-run with the same parameters.

    :param spec: a journal file (``*.log``) or a database URL (``sqlite:///study.db``, ``postgresql://...``)
    :param heartbeat_interval: seconds between heartbeats of a running trial
    :param grace_period: seconds without a heartbeat after which a trial is failed (None: twice the interval)
    :param max_retry: times a stale trial is re-run (None: no limit)
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ExperimentalWarning)
        retry = RetryHeartbeatStaleTrialCallback(max_retry=max_retry)
        if spec.endswith(".log"):
            Path(spec).parent.mkdir(parents=True, exist_ok=True)
            return HeartbeatJournalStorage(JournalFileBackend(spec), heartbeat_interval, grace_period, retry)
        # SQLite serialises writers: wait for the lock longer than pysqlite's 5 s while another worker writes
        engine_kwargs = {"connect_args": {"timeout": 60}} if spec.startswith("sqlite") else None
        for attempt in range(SCHEMA_ATTEMPTS):
            try:
                return RDBStorage(
                    spec,
                    engine_kwargs=engine_kwargs,
                    heartbeat_interval=heartbeat_interval,
                    grace_period=grace_period,
                    heartbeat_stale_trial_callback=retry,
                )
            except SQLAlchemyError:
                # Workers started together on a new database all create the tables; one wins ("table studies
                # already exists", "UNIQUE constraint failed: alembic_version"), the others find them on a retry.
                if attempt == SCHEMA_ATTEMPTS - 1:
                    raise
                time.sleep(0.2 * (attempt + 1))
        raise AssertionError("unreachable")


class GlobalBudgetStudy(optuna.Study):
    """A study whose ``optimize`` runs until the study holds ``max_total_trials`` COMPLETE or PRUNED trials,
    counted over all workers (see the module docstring).

    :param study_name: the study's name
    :param storage: its storage
    :param sampler: the sampler
    :param pruner: the pruner
    :param max_total_trials: the global budget (None: ``optimize``'s ``n_trials`` per worker, as in Optuna)
    :param poll_interval: seconds between looks at the study while the rest of the budget runs elsewhere
    """

    def __init__(
        self,
        study_name: str,
        storage: BaseStorage,
        sampler: BaseSampler | None = None,
        pruner: optuna.pruners.BasePruner | None = None,
        max_total_trials: int | None = None,
        poll_interval: float = 1.0,
    ) -> None:
        super().__init__(study_name=study_name, storage=storage, sampler=sampler, pruner=pruner)
        self.max_total_trials = max_total_trials
        self.poll_interval = poll_interval

    def optimize(
        self,
        func: Callable[[optuna.Trial], float | Any],
        n_trials: int | None = None,
        timeout: float | None = None,
        n_jobs: int = 1,
        catch: Iterable[type[Exception]] | type[Exception] = (),
        callbacks: Iterable[StaleTrialCallback] | None = None,
        gc_after_trial: bool = False,
        show_progress_bar: bool = False,
    ) -> None:
        interrupted: list[int] = []

        def objective(trial: optuna.Trial) -> float | Any:
            trial.set_user_attr("worker", WORKER)
            try:
                return func(trial)
            except KeyboardInterrupt:
                interrupted.append(trial.number)
                raise

        run = partial(super().optimize, objective, catch=catch, callbacks=callbacks, gc_after_trial=gc_after_trial)
        try:
            if self.max_total_trials is None:
                run(n_trials=n_trials, timeout=timeout, n_jobs=n_jobs, show_progress_bar=show_progress_bar)
            else:
                self._optimize_to_budget(run, self.max_total_trials, n_jobs if n_jobs > 0 else os.cpu_count() or 1)
        except KeyboardInterrupt:
            self._requeue(interrupted)
            raise

    def _optimize_to_budget(self, run: Callable[..., None], budget: int, n_jobs: int) -> None:
        standing_by = False
        while True:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", ExperimentalWarning)
                fail_stale_trials(self)  # dead workers' trials -> FAIL, and their retries queued
            states = Counter(trial.state for trial in self.get_trials(deepcopy=False))
            done = states[TrialState.COMPLETE] + states[TrialState.PRUNED]
            free = budget - done - states[TrialState.RUNNING]
            if done >= budget:
                return
            if free > 0:
                standing_by = False
                run(n_trials=min(n_jobs, free), n_jobs=min(n_jobs, free))
                continue
            if not standing_by:
                print(f"{done}/{budget} trials done, the rest running on other workers: standing by in case one dies")
                standing_by = True
            time.sleep(self.poll_interval)

    def _requeue(self, numbers: list[int]) -> None:
        """Queue again the trials that SIGINT/SIGTERM failed, as the heartbeat does for dead workers."""
        callback = self._storage.get_heartbeat_stale_trial_callback() if isinstance(self._storage, BaseHeartbeat) else None
        for number in numbers:
            trial = self.get_trials(deepcopy=False)[number]
            if callback is not None and trial.state == TrialState.FAIL:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", ExperimentalWarning)
                    callback(self, trial)


@contextmanager
def patched(owner: Any, name: str, value: Any) -> Iterator[None]:
    """Set ``owner.name`` to ``value`` for the duration of the block (rl-zoo3 looks these names up at call time).

    :param owner: a module or class
    :param name: the attribute
    :param value: its temporary value
    """
    original = getattr(owner, name)
    setattr(owner, name, value)
    try:
        yield
    finally:
        setattr(owner, name, original)


@contextmanager
def _studies_on(storage: BaseStorage, max_total_trials: int | None, poll_interval: float) -> Iterator[None]:
    """Make ``optuna.create_study`` create a :class:`GlobalBudgetStudy` on ``storage``, whatever storage it is given."""
    create_study = optuna.create_study

    def create_budget_study(**kwargs: Any) -> GlobalBudgetStudy:
        study = create_study(**{**kwargs, "storage": storage})
        print(f"Optuna study {study.study_name!r}")
        return GlobalBudgetStudy(study.study_name, storage, study.sampler, study.pruner, max_total_trials, poll_interval)

    with patched(optuna, "create_study", create_budget_study):
        yield


class _Continued:
    """``model`` as rl-zoo3's ``learn`` sees it: ``model.learn(n)`` is ``model.learn(n - done, reset_num_timesteps=False)``.

    rl-zoo3 resets the step count of a loaded model (SB3's default ``reset_num_timesteps=True``) and trains ``-n``
    more steps. A proxy rather than an instance attribute ``model.learn``: SB3 pickles the instance ``__dict__``
    into every checkpoint.
    """

    def __init__(self, model: BaseAlgorithm) -> None:
        self._model = model
        self._done = model.num_timesteps

    def learn(self, total_timesteps: int, **kwargs: Any) -> BaseAlgorithm:
        return self._model.learn(total_timesteps - self._done, reset_num_timesteps=False, **kwargs)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._model, name)


class SkillTreeExperimentManager(ExperimentManager):
    """rl-zoo3's ``ExperimentManager`` with ``--resume`` and multi-worker sweeps (see the module docstring)."""

    options: ClassVar[ZooOptions] = ZooOptions()

    def create_callbacks(self) -> None:
        super().create_callbacks()
        for callback in self.callbacks:  # rl-zoo3's checkpoints hold the model only
            if isinstance(callback, CheckpointCallback):
                callback.save_replay_buffer = self.save_replay_buffer
                callback.save_vecnormalize = self.normalize

    def _load_pretrained_agent(self, hyperparams: dict[str, Any], env: VecEnv) -> BaseAlgorithm:
        model = super()._load_pretrained_agent(hyperparams, env)  # loads replay_buffer.pkl beside the model
        buffer = self.options.resume.replay_buffer if self.options.resume else None
        if buffer is not None and buffer.resolve() != (Path(self.trained_agent).parent / "replay_buffer.pkl").resolve():
            print(f"Loading replay buffer {buffer}")
            model.load_replay_buffer(buffer, truncate_last_traj=self.truncate_last_trajectory)  # type: ignore[attr-defined]
        return model

    def _preprocess_action_noise(
        self, hyperparams: dict[str, Any], saved_hyperparams: dict[str, Any], env: VecEnv
    ) -> dict[str, Any]:
        decay = {key: hyperparams.pop(key) for key in DECAY_KEYS if key in hyperparams}  # this reader's keys
        noise_type, std = hyperparams.get("noise_type"), hyperparams.get("noise_std", 0.1)
        hyperparams = super()._preprocess_action_noise(hyperparams, saved_hyperparams, env)
        if decay:  # the noise train-tree and the experiments build from the same entry
            where = f"[{self.env_name}]"
            hyperparams["action_noise"] = action_noise(noise_type, std, self.n_actions, decay, where)
        return hyperparams

    def _maybe_normalize(self, env: VecEnv, eval_env: bool) -> VecEnv:
        stats = self.options.resume.vecnormalize if self.options.resume else None
        if stats is None or not self.normalize:  # rl-zoo3 loads <run>/<env>/vecnormalize.pkl if there is one
            return super()._maybe_normalize(env, eval_env)
        env = VecNormalize.load(str(stats), env)
        if eval_env:
            env.training = False
            env.norm_reward = False
        return env

    def learn(self, model: BaseAlgorithm) -> None:
        if self.options.resume is None:
            return super().learn(model)
        done = model.num_timesteps
        if done >= self.n_timesteps:
            print(f"The checkpoint has {done} steps, -n is {self.n_timesteps}: nothing left to train")
            return None
        print(f"Resuming at step {done} of {self.n_timesteps}")
        super().learn(_Continued(model))  # type: ignore[arg-type]
        return None

    def _create_sampler(self, sampler_method: str) -> BaseSampler:
        if self.storage is None:  # one worker: --seed seeds the sampler
            return super()._create_sampler(sampler_method)
        seed = self.seed
        # Workers sharing a study must not share a sampler stream, or they propose the same parameters.
        self.seed = int(
            np.random.SeedSequence([seed, zlib.crc32(socket.gethostname().encode()), os.getpid()]).generate_state(1)[0]
        )
        try:
            print(f"Sampler seed of this worker ({WORKER}): {self.seed}")
            return super()._create_sampler(sampler_method)
        finally:
            self.seed = seed

    def hyperparameters_optimization(self) -> None:
        options = self.options
        spec = self.storage or str(Path(self.log_path) / f"{self.env_name}_optuna.log")
        storage = make_storage(spec, options.heartbeat_interval, options.grace_period, options.max_retry)
        grace = options.grace_period or 2 * options.heartbeat_interval
        shown = spec if spec.endswith(".log") else make_url(spec).render_as_string(hide_password=True)
        print(f"Optuna storage: {shown} (heartbeat every {options.heartbeat_interval} s, stale after {grace} s)")
        # Ours is a budget over all workers that survives their death; rl-zoo3's counts RUNNING trials.
        budget, self.max_total_trials = self.max_total_trials, None
        try:
            with _studies_on(storage, budget, poll_interval=min(options.heartbeat_interval, 10)):
                super().hyperparameters_optimization()
        finally:
            self.max_total_trials = budget


def manager_class(options: ZooOptions) -> type[SkillTreeExperimentManager]:
    """A :class:`SkillTreeExperimentManager` subclass bound to ``options`` (one per ``train`` call).

    :param options: our ``train`` flags
    """
    return type("SkillTreeExperimentManager", (SkillTreeExperimentManager,), {"options": options})

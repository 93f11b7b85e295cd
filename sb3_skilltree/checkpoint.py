"""Interruptible, resumable ``learn()``: periodic checkpoints, and a clean stop on SIGINT/SIGTERM.

``learn_resumable(make_model, 100_000, "runs/x/checkpoints")`` trains like ``make_model().learn(100_000)``, and
writes ``model.zip``, ``replay_buffer.pkl``, ``run_state.pkl`` and, last, ``checkpoint.json`` to the folder every
``checkpoint_freq`` steps. Each file is written to a temporary name and ``os.replace``-d, ``checkpoint.json``
last, so a kill at any moment leaves a usable checkpoint. Ctrl-C or SIGTERM writes a checkpoint when the current
rollout ends (at once with ``train_freq=1``), stops SB3's loop and raises :class:`TrainingInterrupted`; calling
``learn_resumable`` again with the same arguments resumes.

Checkpoints are taken where SB3 starts a rollout: every transition collected so far is in the replay buffer and
every gradient step on it is done. After a signal, SB3 runs one more env step before it can be stopped; that
step is discarded (it is not in the checkpoint). A SIGKILL loses at most ``checkpoint_freq`` steps.

A resumed run repeats the uninterrupted one exactly (same machine and thread count): ``run_state.pkl``
(:mod:`sb3_skilltree.common.run_state`) holds the random streams (Python, NumPy, torch, the action space), the
action noise and the env stack mid-episode (every wrapper's counters, the simulator's full state), and the resume
goes on with that episode. Where the env stack cannot be captured (a ``SubprocVecEnv``, a layer that does not
pickle) or the factory builds another stack (a warning), the interrupted episode is dropped instead and the
streams are reseeded with ``seed + num_timesteps``.
"""

from __future__ import annotations

import datetime
import json
import os
import signal
import threading
from collections.abc import Callable
from pathlib import Path
from types import FrameType
from typing import Any

from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, ConvertCallback
from stable_baselines3.common.type_aliases import MaybeCallback

from sb3_skilltree.common.checks import check_int
from sb3_skilltree.common.run_state import capture_run_state, load_run_state, restore_env_state, restore_random_state

STATE = "checkpoint.json"
MODEL = "model.zip"
REPLAY_BUFFER = "replay_buffer.pkl"
RUN_STATE = "run_state.pkl"


class TrainingInterrupted(RuntimeError):
    """Training stopped on SIGINT/SIGTERM after writing a checkpoint; rerun with the same arguments to resume.

    :param num_timesteps: the step of the checkpoint (where a rerun resumes)
    :param total_timesteps: the training budget
    :param checkpoint_dir: the checkpoint folder
    :param signum: the signal that stopped training
    """

    def __init__(self, num_timesteps: int, total_timesteps: int, checkpoint_dir: str | Path, signum: int | None = None):
        self.num_timesteps = num_timesteps
        self.total_timesteps = total_timesteps
        self.checkpoint_dir = Path(checkpoint_dir)
        self.signum = signum
        name = signal.Signals(signum).name if signum is not None else "a stop request"
        super().__init__(
            f"training interrupted by {name} at step {num_timesteps} of {total_timesteps}; checkpoint in "
            f"{self.checkpoint_dir} (run again with the same arguments to resume)"
        )

    def __reduce__(self) -> tuple[Any, ...]:  # picklable across processes (ProcessPoolExecutor)
        return type(self), (self.num_timesteps, self.total_timesteps, self.checkpoint_dir, self.signum)


def read_checkpoint(checkpoint_dir: str | Path) -> dict[str, Any] | None:
    """The contents of ``checkpoint.json`` in ``checkpoint_dir``.

    :param checkpoint_dir: a folder written by :func:`learn_resumable`
    :return: ``num_timesteps``, ``total_timesteps``, ``algorithm``, ``complete``, ``extra``, ``files``, ``time``;
        ``None`` if the folder holds no checkpoint
    :raises ValueError: ``checkpoint.json`` is not one written by :func:`learn_resumable`
    """
    path = Path(checkpoint_dir) / STATE
    if not path.is_file():
        return None
    try:
        state = json.loads(path.read_text())
    except ValueError as error:
        raise ValueError(f"{path} is not valid JSON ({error}); delete {path.parent} to start over") from None
    keys = ("num_timesteps", "total_timesteps", "algorithm", "complete", "files")
    if not isinstance(state, dict) or any(key not in state for key in keys):
        raise ValueError(f"{path} is not a learn_resumable checkpoint (expected keys {list(keys)}); delete it to start over")
    state.setdefault("extra", {})
    return state


def _atomic_write(path: Path, write: Callable[[Any], Any]) -> None:
    """``write(file)`` to ``<path>.tmp``, flushed to disk, then renamed over ``path``."""
    temporary = path.with_name(path.name + ".tmp")
    try:
        with open(temporary, "wb") as file:
            write(file)
            file.flush()
            os.fsync(file.fileno())
        os.replace(temporary, path)
    finally:
        temporary.unlink(missing_ok=True)


def _fsync_dir(directory: Path) -> None:
    try:
        descriptor = os.open(directory, os.O_RDONLY)
    except OSError:  # e.g. Windows: directories cannot be opened
        return
    try:
        os.fsync(descriptor)
    except OSError:
        pass
    finally:
        os.close(descriptor)


def _save(
    model: BaseAlgorithm,
    directory: Path,
    total_timesteps: int,
    complete: bool,
    extra_state: Callable[[], dict[str, Any]] | None,
) -> dict[str, Any]:
    """Write a checkpoint: the model first, then the buffer, ``checkpoint.json`` last (the commit point)."""
    has_buffer = getattr(model, "replay_buffer", None) is not None
    state = {
        "num_timesteps": int(model.num_timesteps),
        "total_timesteps": total_timesteps,
        "algorithm": type(model).__name__,
        "complete": complete,
        "extra": dict(extra_state()) if extra_state is not None else {},
        "files": {"model": MODEL, "replay_buffer": REPLAY_BUFFER if has_buffer else None, "run_state": RUN_STATE},
        "time": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
    }
    text = json.dumps(state, indent=2)  # fails on non-JSON extra state before any file is touched
    run_state = capture_run_state(model)  # the random streams and the env mid-episode, as they are now
    directory.mkdir(parents=True, exist_ok=True)
    _atomic_write(directory / MODEL, model.save)
    if has_buffer:
        _atomic_write(directory / REPLAY_BUFFER, model.save_replay_buffer)  # type: ignore[attr-defined]
    _atomic_write(directory / RUN_STATE, lambda file: file.write(run_state))
    _atomic_write(directory / STATE, lambda file: file.write(text.encode()))
    _fsync_dir(directory)
    return state


def _load(fresh: BaseAlgorithm, directory: Path, state: dict[str, Any]) -> tuple[BaseAlgorithm, dict[str, Any] | None]:
    """Re-create the checkpoint's model on ``fresh``'s env and device, with its replay buffer and, where the
    checkpoint captured it, the env's state mid-episode.

    :return: the model, and the run state whose random streams must be put back when ``learn`` starts (None: the
        env could not be restored, the interrupted episode is dropped and the streams are reseeded)
    """
    if state["algorithm"] != type(fresh).__name__:
        raise ValueError(
            f"the checkpoint in {directory} was written by {state['algorithm']}, but model_factory builds "
            f"{type(fresh).__name__}: pass a factory that builds {state['algorithm']}, or delete {directory} to start over"
        )
    files = state["files"]
    names = [files.get("model"), files.get("replay_buffer"), files.get("run_state")]
    missing = [name for name in names if name is not None and not (directory / name).is_file()]
    if not files.get("model") or missing:
        raise FileNotFoundError(
            f"{directory / STATE} lists {missing or 'no model'}, which is missing: the folder was edited or partly "
            f"deleted; delete {directory} to start over"
        )
    model = type(fresh).load(directory / files["model"], env=fresh.get_env(), device=fresh.device)
    if model.num_timesteps != state["num_timesteps"]:
        raise ValueError(
            f"{directory}: model.zip is at step {model.num_timesteps} but checkpoint.json at step {state['num_timesteps']} "
            f"(killed while committing a checkpoint?); delete {directory} to start over"
        )
    if files.get("replay_buffer") is not None:
        model.load_replay_buffer(directory / files["replay_buffer"])  # type: ignore[attr-defined]
    if files.get("run_state") is not None:
        try:
            run_state = load_run_state((directory / files["run_state"]).read_bytes())
        except ValueError as error:
            raise ValueError(f"{directory / files['run_state']}: {error}; delete {directory} to start over") from None
        if state["complete"] or restore_env_state(model, run_state):
            return model, run_state  # the episode goes on where the checkpoint was taken
    model._last_obs = None  # type: ignore[assignment]  # reset the env: the interrupted episode is gone
    if model.seed is not None:  # fresh random streams: do not replay the first steps' exploration
        model.set_random_seed((model.seed + model.num_timesteps) % 2**32)
    return model, None


class _SignalFlag:
    """While active (main thread only), SIGINT and SIGTERM only record the signal; restores the handlers after."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self._previous: dict[int, Any] = {}

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        self.signum = signum

    def __enter__(self) -> _SignalFlag:
        if threading.current_thread() is threading.main_thread():
            for signum in (signal.SIGINT, signal.SIGTERM):
                self._previous[signum] = signal.signal(signum, self._handle)
        return self

    def __exit__(self, *exc_info: object) -> None:
        for signum, previous in self._previous.items():
            signal.signal(signum, signal.SIG_DFL if previous is None else previous)


class _CheckpointCallback(BaseCallback):
    """Checkpoint at rollout starts (every ``freq`` steps, or when a signal came), and when training ends."""

    def __init__(
        self,
        directory: Path,
        total_timesteps: int,
        freq: int,
        flag: _SignalFlag,
        extra_state: Callable[[], dict[str, Any]] | None,
        saved_at: int,
        run_state: dict[str, Any] | None = None,
        stop_requested: Callable[[], bool] | None = None,
        guard: Callable[[], None] | None = None,
    ) -> None:
        super().__init__()
        self.directory, self.total_timesteps, self.freq, self.flag = directory, total_timesteps, freq, flag
        self.extra_state, self.saved_at, self.run_state = extra_state, saved_at, run_state
        self.stop_requested, self.guard = stop_requested, guard
        self.stopping = False
        self.requested = False

    def _on_training_start(self) -> None:
        # Last of learn()'s set-up (which resets the action noise), right before the first step: the streams and the
        # noise as they were at the checkpoint
        if self.run_state is not None:
            restore_random_state(self.model, self.run_state)
            self.run_state = None

    def _save(self, complete: bool) -> None:
        if self.guard is not None:
            self.guard()
        _save(self.model, self.directory, self.total_timesteps, complete, self.extra_state)
        self.saved_at = self.model.num_timesteps

    def _on_rollout_start(self) -> None:
        steps = self.model.num_timesteps
        if self.flag.signum is None and not self.requested and self.stop_requested is not None:
            self.requested = bool(self.stop_requested())
        if self.flag.signum is not None or self.requested:
            if steps != self.saved_at:
                self._save(complete=False)
            self.stopping = True  # SB3 runs one more env step, then our _on_step stops it (that step is dropped)
        elif steps >= (self.saved_at // self.freq + 1) * self.freq:
            self._save(complete=False)

    def _on_step(self) -> bool:
        if self.guard is not None:
            self.guard()
        return not self.stopping

    def _on_training_end(self) -> None:
        if not self.stopping:  # the budget is spent, or a user callback ended training
            self._save(complete=True)


def _callback_list(callback: MaybeCallback) -> list[BaseCallback]:
    """``learn()``'s ``callback`` argument (None, a callback, a function or a list of callbacks) as a list."""
    if callback is None:
        return []
    if isinstance(callback, list):
        return list(callback)
    return [callback if isinstance(callback, BaseCallback) else ConvertCallback(callback)]


def learn_resumable(
    model_factory: Callable[[], BaseAlgorithm],
    total_timesteps: int,
    checkpoint_dir: str | Path,
    checkpoint_freq: int = 10_000,
    callback: MaybeCallback = None,
    progress_bar: bool = False,
    extra_state: Callable[[], dict[str, Any]] | None = None,
    restore_extra_state: Callable[[dict[str, Any]], None] | None = None,
    tb_log_name: str = "run",
    stop_requested: Callable[[], bool] | None = None,
    guard: Callable[[], None] | None = None,
) -> BaseAlgorithm:
    """``model_factory().learn(total_timesteps)``, checkpointed to ``checkpoint_dir`` and resumed from it.

    A complete checkpoint (training finished, or a user callback ended it) is loaded and returned untrained.

    :param model_factory: builds a fresh model with its env (called once); a checkpoint is loaded onto its env
        and device
    :param total_timesteps: the training budget (``model.num_timesteps`` at the end)
    :param checkpoint_dir: where checkpoints are written and resumed from
    :param checkpoint_freq: steps (``model.num_timesteps``) between checkpoints
    :param callback: callbacks, run as in ``learn()``
    :param progress_bar: show SB3's progress bar
    :param extra_state: returns JSON-able state to save with each checkpoint (e.g. a step counter)
    :param restore_extra_state: called with that state when a checkpoint is loaded
    :param tb_log_name: ``learn``'s TensorBoard run name (with the model's ``tensorboard_log``); a resumed run goes
        on writing to the latest run of that name
    :param stop_requested: polled where a rollout starts; True stops training as a signal would (a checkpoint, then
        :class:`TrainingInterrupted` with ``signum`` None)
    :param guard: called at every step and before every checkpoint write; an exception it raises ends training at
        once, with nothing more written (a lost lease)
    :return: the trained model
    :raises TypeError: ``total_timesteps`` or ``checkpoint_freq`` is not an integer
    :raises ValueError: ``total_timesteps`` or ``checkpoint_freq`` < 1, or a checkpoint from another algorithm or
        another ``total_timesteps``
    :raises TrainingInterrupted: on SIGINT/SIGTERM, after writing a checkpoint
    """
    total_timesteps = check_int("total_timesteps", total_timesteps)
    checkpoint_freq = check_int("checkpoint_freq", checkpoint_freq)
    directory = Path(checkpoint_dir)
    state = read_checkpoint(directory)
    if state is not None and state["total_timesteps"] != total_timesteps:
        raise ValueError(
            f"the checkpoint in {directory} is for total_timesteps={state['total_timesteps']}, got {total_timesteps}: "
            f"pass total_timesteps={state['total_timesteps']}, or delete {directory} to start over"
        )
    with _SignalFlag() as flag:
        model = model_factory()
        if not isinstance(model, BaseAlgorithm):
            raise TypeError(f"model_factory must return an SB3 algorithm, got {type(model).__name__}")
        run_state = None
        if state is not None:
            model, run_state = _load(model, directory, state)
            if restore_extra_state is not None:
                restore_extra_state(dict(state["extra"]))
            if state["complete"] or model.num_timesteps >= total_timesteps:
                return model
        if flag.signum is not None:  # a signal while building/loading: nothing new to save
            raise TrainingInterrupted(model.num_timesteps, total_timesteps, directory, flag.signum)
        checkpoints = _CheckpointCallback(
            directory,
            total_timesteps,
            checkpoint_freq,
            flag,
            extra_state,
            model.num_timesteps,
            run_state,
            stop_requested,
            guard,
        )
        model.learn(
            total_timesteps - model.num_timesteps,
            callback=CallbackList([*_callback_list(callback), checkpoints]),
            reset_num_timesteps=state is None,
            progress_bar=progress_bar,
            tb_log_name=tb_log_name,
        )
        if flag.signum is not None or checkpoints.requested:
            raise TrainingInterrupted(checkpoints.saved_at, total_timesteps, directory, flag.signum)
    return model

"""rl-zoo3 with NAF and the SkillTree courses: ``python -m sb3_skilltree.zoo train|enjoy|record_video ...``.

rl-zoo3's ``--gym-packages`` imports a package after argparse has run, so it can register environments but
not add an algorithm (``--algo`` choices are fixed by then). This shim puts :class:`~sb3_skilltree.naf.NAF`
into rl-zoo3's registry (``rl_zoo3.utils.ALGOS``) and its Optuna sampler tables first, adds
``--gym-packages sb3_skilltree`` and, for ``train``, our ``zoo_hyperparams/<algo>.yml`` as the default
``--conf-file``, then runs rl-zoo3 itself, so every rl-zoo3 flag works::

    python -m sb3_skilltree.zoo train --algo naf --env SkillTree/CheetahBox-v0 -n 20000 --seed 0
    python -m sb3_skilltree.zoo train --algo naf --env Pendulum-v1 -optimize --n-trials 20 --storage study.log

``train`` adds two things rl-zoo3 lacks, without forking it: rl-zoo3's ``train()`` builds its
``ExperimentManager`` through the name ``rl_zoo3.train.ExperimentManager``, which we point at
:class:`~sb3_skilltree.zoo_optuna.SkillTreeExperimentManager` (a subclass overriding six methods, each
delegating to rl-zoo3's) for the duration of the call.

**Interrupt and resume.** SIGTERM is turned into ``KeyboardInterrupt`` (SIGINT), which rl-zoo3 already
catches in ``learn`` to save the model (and, with ``--save-replay-buffer``, ``replay_buffer.pkl``) before
exiting. ``--save-freq`` checkpoints also carry the replay buffer (and VecNormalize statistics) when
``--save-replay-buffer`` is given; rl-zoo3's own ``CheckpointCallback`` saves the model only. ``--resume``
(ours) finds the latest checkpoint of the same ``--algo``/``--env`` under ``-f`` (the newest run folder
``<env>_<id>`` that holds one; in it the interrupt/final save or the ``rl_model_<steps>_steps.zip`` with the
most steps, preferring one whose replay buffer was written completely), passes it to rl-zoo3 as
``-i`` and loads *its* replay buffer (rl-zoo3 only looks for ``replay_buffer.pkl`` beside the model).
rl-zoo3's ``learn`` calls ``model.learn(n)``, which resets ``num_timesteps`` and trains ``n`` more steps;
when resuming we call ``model.learn(n - done, reset_num_timesteps=False)`` instead, so ``-n`` stays the
total and the step count carries on. A resumed run writes to a new run folder, as rl-zoo3 always does::

    python -m sb3_skilltree.zoo train --algo ddpg --env Pendulum-v1 --save-freq 5000 --save-replay-buffer
    python -m sb3_skilltree.zoo train --algo ddpg --env Pendulum-v1 --save-freq 5000 --save-replay-buffer --resume

**Sweeps on many workers.** With ``-optimize``, the Optuna storage gets heartbeats, so the trial of a worker
that died is failed after ``--grace-period`` seconds and re-run with the same parameters by another worker,
and rl-zoo3's ``--max-total-trials`` is a global budget of COMPLETE + PRUNED trials over all workers; see
:mod:`sb3_skilltree.zoo_optuna`. Without ``--storage`` the study goes to a journal file (rather than
rl-zoo3's in-memory default, so that a sweep survives its process), ``<log-folder>/<algo>/<env>_optuna.log``;
without ``--study-name`` Optuna names a new study on each run (the name is printed: pass it with that file
as ``--storage`` to continue the study or add workers)::

    python -m sb3_skilltree.zoo train --algo naf --env Pendulum-v1 -optimize --max-total-trials 100 \\
        --storage postgresql://user@host/db --study-name naf-pendulum   # the same command on every machine

Our flags, removed before rl-zoo3 parses the rest: ``--resume``, ``--heartbeat-interval`` (seconds,
default 60), ``--grace-period`` (seconds, default twice the interval) and ``--max-retry`` (times a trial
of a dead worker is re-run, default 3, -1: no limit).

Note: rl-zoo3 ``eval``s the ``policy_kwargs`` strings of the YAML it reads; this project's own loaders never do.
"""

from __future__ import annotations

import json
import runpy
import signal
import sys
import threading
import zipfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

ZOO_HYPERPARAMS = Path(__file__).resolve().parents[1] / "zoo_hyperparams"
COMMANDS = ("train", "enjoy", "record_video")
INSTALL_HINT = "rl-zoo3 is an optional extra: pip install 'sb3-skilltree[zoo]' (rl_zoo3, requests, pandas)"


@dataclass(frozen=True)
class Checkpoint:
    """A saved model to resume from.

    :param model: the model ``.zip``
    :param num_timesteps: the model's step count
    :param replay_buffer: its replay buffer ``.pkl`` (None: none was saved, or it was cut off mid-write)
    :param vecnormalize: its ``VecNormalize`` statistics (checkpoints only; rl-zoo3 finds the final ones itself)
    """

    model: Path
    num_timesteps: int
    replay_buffer: Path | None = None
    vecnormalize: Path | None = None


@dataclass(frozen=True)
class ZooOptions:
    """Our ``train`` flags (see the module docstring).

    :param resume: the checkpoint to continue from (``--resume``)
    :param heartbeat_interval: seconds between heartbeats of a running trial
    :param grace_period: seconds without a heartbeat after which a trial is failed (None: twice the interval)
    :param max_retry: times a trial whose worker died is re-run (None: no limit)
    """

    resume: Checkpoint | None = None
    heartbeat_interval: int = 60
    grace_period: int | None = None
    max_retry: int | None = 3


def register_naf() -> None:
    """Add NAF to rl-zoo3's algorithm registry and to its hyperparameter-search tables (idempotent)."""
    import rl_zoo3.utils

    from sb3_skilltree.naf import NAF

    rl_zoo3.utils.ALGOS["naf"] = NAF
    try:
        from rl_zoo3 import hyperparams_opt
    except ImportError:  # optuna missing: training works, -optimize does not
        return
    # NAF tunes the same knobs as TD3 (gamma, lr, batch size, train_freq/gradient_steps, tau, noise, net_arch).
    hyperparams_opt.HYPERPARAMS_SAMPLER["naf"] = hyperparams_opt.HYPERPARAMS_SAMPLER["td3"]
    hyperparams_opt.HYPERPARAMS_CONVERTER["naf"] = hyperparams_opt.HYPERPARAMS_CONVERTER["td3"]


def _has_flag(argv: Sequence[str], *names: str) -> bool:
    return any(arg == name or arg.startswith(name + "=") for arg in argv for name in names)


def _flag_value(argv: Sequence[str], *names: str) -> str | None:
    for i, arg in enumerate(argv):
        for name in names:
            if arg == name and i + 1 < len(argv):
                return argv[i + 1]
            if arg.startswith(name + "="):
                return arg.split("=", 1)[1]
    return None


def _algo(argv: Sequence[str]) -> str | None:
    return _flag_value(argv, "--algo")


def zoo_argv(command: str, argv: Sequence[str]) -> list[str]:
    """The rl-zoo3 arguments: ``argv`` plus our defaults for what it does not set.

    :param command: ``train``, ``enjoy`` or ``record_video``
    :param argv: the user's arguments after the command
    """
    args = list(argv)
    if not _has_flag(args, "--gym-packages"):
        args += ["--gym-packages", "sb3_skilltree"]
    if command == "train" and not _has_flag(args, "--conf-file", "-conf"):
        conf = ZOO_HYPERPARAMS / f"{_algo(args) or 'ppo'}.yml"
        if conf.is_file():
            args += ["--conf-file", str(conf)]
    return args


def split_options(argv: Sequence[str]) -> tuple[dict[str, int | bool | None], list[str]]:
    """Take our flags out of ``argv``.

    :param argv: the ``train`` arguments
    :return: ``{"resume": bool, "heartbeat_interval": ..., ...}`` for the flags given, and the rest for rl-zoo3
    """
    valued = {"--heartbeat-interval": "heartbeat_interval", "--grace-period": "grace_period", "--max-retry": "max_retry"}
    found: dict[str, int | bool | None] = {}
    rest: list[str] = []
    args = iter(argv)
    for arg in args:
        name, has_value, value = arg.partition("=")
        if arg == "--resume":
            found["resume"] = True
        elif name in valued:
            if not has_value:
                value = next(args, "")
            try:
                number = int(value)
            except ValueError:
                raise ValueError(f"{name} needs an integer, got {value!r}") from None
            lowest = -1 if name == "--max-retry" else 1  # --max-retry -1: no limit; seconds must be positive (Optuna)
            if number < lowest:
                raise ValueError(f"{name} must be at least {lowest}, got {number}")
            found[valued[name]] = None if number == -1 else number
        else:
            rest.append(arg)
    return found, rest


def _saved_num_timesteps(path: Path) -> int | None:
    """The ``num_timesteps`` stored in an SB3 ``.zip``; None if the file is unreadable (cut off mid-write)."""
    try:
        with zipfile.ZipFile(path) as archive:
            return int(json.loads(archive.read("data"))["num_timesteps"])
    except (OSError, zipfile.BadZipFile, KeyError, ValueError, TypeError):
        return None


def _complete_pickle(path: Path) -> Path | None:
    """``path`` if it is a pickle that was written to the end (pickles end with the STOP opcode ``.``)."""
    try:
        with path.open("rb") as file:
            file.seek(-1, 2)
            return path if file.read(1) == b"." else None
    except OSError:
        return None


def _run_checkpoints(run: Path, env_name: str) -> list[Checkpoint]:
    found = []
    final = run / f"{env_name}.zip"  # written on interrupt (SIGINT/SIGTERM) and at the end of a run
    if (steps := _saved_num_timesteps(final)) is not None:
        found.append(Checkpoint(final, steps, _complete_pickle(run / "replay_buffer.pkl")))
    for model in run.glob("rl_model_*_steps.zip"):  # CheckpointCallback, every --save-freq steps
        if (steps := _saved_num_timesteps(model)) is not None:
            tag = model.name.removeprefix("rl_model_")
            buffer = _complete_pickle(run / f"rl_model_replay_buffer_{tag[:-4]}.pkl")
            stats = run / f"rl_model_vecnormalize_{tag[:-4]}.pkl"
            found.append(Checkpoint(model, steps, buffer, stats if _complete_pickle(stats) else None))
    return found


def find_checkpoint(log_folder: str | Path, algo: str, env_id: str) -> Checkpoint:
    """The checkpoint ``--resume`` continues from (see the module docstring for the rule).

    :param log_folder: rl-zoo3's ``-f`` folder
    :param algo: the algorithm name
    :param env_id: the environment id
    :raises FileNotFoundError: when no run folder holds a readable checkpoint; the message says where it looked
    """
    env_name = env_id.replace("/", "-").split(":")[-1]  # huggingface_sb3.EnvironmentName, as rl-zoo3 names runs
    algo_folder = Path(log_folder) / algo
    runs = []
    for run in algo_folder.glob(f"{env_name}_*"):
        run_id = run.name[len(env_name) + 1 :].split("_")[0]  # <env>_<id> or <env>_<id>_<uuid>
        if run.is_dir() and run_id.isdigit():
            runs.append((int(run_id), run))
    for _, run in sorted(runs, reverse=True):
        if found := _run_checkpoints(run, env_name):
            return max(found, key=lambda checkpoint: (checkpoint.replay_buffer is not None, checkpoint.num_timesteps))
    raise FileNotFoundError(
        f"--resume: no checkpoint of {algo} on {env_id} in {algo_folder}/{env_name}_<id>/ (looked for "
        f"{env_name}.zip, saved on interrupt or at the end, and rl_model_<steps>_steps.zip from --save-freq; "
        f"run folders found: {len(runs)})"
    )


def _train_options(argv: list[str]) -> tuple[ZooOptions, list[str]]:
    found, rest = split_options(argv)
    resume = None
    if found.pop("resume", False):
        if _has_flag(rest, "-i", "--trained-agent"):
            raise ValueError("--resume picks the checkpoint itself: drop -i/--trained-agent")
        if _has_flag(rest, "-optimize", "--optimize-hyperparameters"):
            raise ValueError("--resume continues a training run; an -optimize study resumes from --storage/--study-name")
        resume = find_checkpoint(
            _flag_value(rest, "-f", "--log-folder") or "logs",
            _algo(rest) or "ppo",
            _flag_value(rest, "--env") or "CartPole-v1",
        )
        print(f"Resuming from {resume.model} ({resume.num_timesteps} steps, replay buffer: {resume.replay_buffer})")
        rest += ["-i", str(resume.model)]
    return ZooOptions(resume=resume, **found), rest  # type: ignore[arg-type]


def _train(options: ZooOptions) -> None:
    """rl-zoo3's ``train()`` with our ExperimentManager, and SIGTERM handled like SIGINT (saves, then exits)."""
    import rl_zoo3.train

    from sb3_skilltree.zoo_optuna import manager_class, patched

    main_thread = threading.current_thread() is threading.main_thread()  # signal handlers: main thread only
    previous_handler = signal.signal(signal.SIGTERM, signal.default_int_handler) if main_thread else None
    try:
        with patched(rl_zoo3.train, "ExperimentManager", manager_class(options)):
            rl_zoo3.train.train()
    finally:
        if main_thread:
            signal.signal(signal.SIGTERM, previous_handler)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``python -m sb3_skilltree.zoo``.

    :param argv: ``[command, *rl_zoo3_arguments]`` (default: ``sys.argv[1:]``)
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] not in COMMANDS:
        print(f"usage: python -m sb3_skilltree.zoo {{{','.join(COMMANDS)}}} [rl-zoo3 arguments]", file=sys.stderr)
        return 2
    command, rest = argv[0], argv[1:]
    try:
        register_naf()
        if command == "train":
            import rl_zoo3.train  # noqa: F401
        elif command == "enjoy":
            from rl_zoo3.enjoy import enjoy
    except ImportError as error:
        print(f"{INSTALL_HINT} ({error})", file=sys.stderr)
        return 2
    options = ZooOptions()
    if command == "train":
        try:
            options, rest = _train_options(rest)
        except (ValueError, FileNotFoundError) as error:
            print(error, file=sys.stderr)
            return 2
    sys.argv = [f"sb3_skilltree.zoo {command}", *zoo_argv(command, rest)]
    if command == "record_video":
        try:
            runpy.run_module("rl_zoo3.record_video", run_name="__main__")
        except ImportError as error:
            print(f"{INSTALL_HINT} ({error})", file=sys.stderr)
            return 2
    elif command == "enjoy":
        enjoy()
    else:
        try:
            _train(options)
        except KeyboardInterrupt:  # outside learn/optimize (rl-zoo3 handles those): during setup or saving
            print("Interrupted", file=sys.stderr)
            return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Our ``train`` flags for rl-zoo3 (``--resume``, the heartbeat and retry settings) and the checkpoint ``--resume``
continues from; see :mod:`sb3_skilltree.zoo` for the rules. Needs neither rl-zoo3 nor Optuna.
"""

from __future__ import annotations

import json
import zipfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path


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
    """Our ``train`` flags (see :mod:`sb3_skilltree.zoo`).

    :param resume: the checkpoint to continue from (``--resume``)
    :param heartbeat_interval: seconds between heartbeats of a running trial
    :param grace_period: seconds without a heartbeat after which a trial is failed (None: twice the interval)
    :param max_retry: times a trial whose worker died is re-run (None: no limit)
    """

    resume: Checkpoint | None = None
    heartbeat_interval: int = 60
    grace_period: int | None = None
    max_retry: int | None = 3


#: Our ``train`` flags and their help (``zoo --help`` and ``zoo train --help`` list them).
TRAIN_FLAGS: dict[str, str] = {
    "--resume": "continue the latest run of --algo on --env under -f from its newest checkpoint and replay buffer",
    "--heartbeat-interval SECONDS": "-optimize: seconds between heartbeats of a running trial (default 60)",
    "--grace-period SECONDS": "-optimize: fail a trial whose heartbeat stopped this long ago (default: twice the interval)",
    "--max-retry N": "-optimize: re-run the trial of a dead worker at most N times (default 3; -1: no limit)",
}


def train_flags_help() -> str:
    """The help section of :data:`TRAIN_FLAGS`, aligned like argparse's."""
    width = max(map(len, TRAIN_FLAGS)) + 2
    lines = ["sb3-skilltree flags for train (removed before rl-zoo3 parses the rest):"]
    lines += [f"  {flag:<{width}}{text}" for flag, text in TRAIN_FLAGS.items()]
    return "\n".join(lines)


def has_flag(argv: Sequence[str], *names: str) -> bool:
    """Whether ``argv`` gives one of the flags ``names`` (``--flag value`` or ``--flag=value``)."""
    return any(arg == name or arg.startswith(name + "=") for arg in argv for name in names)


def flag_value(argv: Sequence[str], *names: str) -> str | None:
    """The value ``argv`` gives the first of the flags ``names`` it has (None: none given)."""
    for i, arg in enumerate(argv):
        for name in names:
            if arg == name and i + 1 < len(argv):
                return argv[i + 1]
            if arg.startswith(name + "="):
                return arg.split("=", 1)[1]
    return None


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


def saved_num_timesteps(path: Path) -> int | None:
    """The ``num_timesteps`` stored in an SB3 ``.zip``; None if the file is unreadable (cut off mid-write)."""
    try:
        with zipfile.ZipFile(path) as archive:
            return int(json.loads(archive.read("data"))["num_timesteps"])
    except (OSError, zipfile.BadZipFile, KeyError, ValueError, TypeError):
        return None


def complete_pickle(path: Path) -> Path | None:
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
    if (steps := saved_num_timesteps(final)) is not None:
        found.append(Checkpoint(final, steps, complete_pickle(run / "replay_buffer.pkl")))
    for model in run.glob("rl_model_*_steps.zip"):  # CheckpointCallback, every --save-freq steps
        if (steps := saved_num_timesteps(model)) is not None:
            tag = model.name.removeprefix("rl_model_")
            buffer = complete_pickle(run / f"rl_model_replay_buffer_{tag[:-4]}.pkl")
            stats = run / f"rl_model_vecnormalize_{tag[:-4]}.pkl"
            found.append(Checkpoint(model, steps, buffer, stats if complete_pickle(stats) else None))
    return found


def find_checkpoint(log_folder: str | Path, algo: str, env_id: str) -> Checkpoint:
    """The checkpoint ``--resume`` continues from (see :mod:`sb3_skilltree.zoo` for the rule).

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


def train_options(argv: list[str]) -> tuple[ZooOptions, list[str]]:
    """Our ``train`` flags out of ``argv``; with ``--resume``, the checkpoint found and ``-i`` for rl-zoo3.

    :param argv: the ``train`` arguments
    :return: the options, and the arguments for rl-zoo3
    :raises ValueError: a bad flag, or ``--resume`` with ``-i`` or ``-optimize``
    :raises FileNotFoundError: ``--resume`` found no checkpoint
    """
    found, rest = split_options(argv)
    resume = None
    if found.pop("resume", False):
        if has_flag(rest, "-i", "--trained-agent"):
            raise ValueError("--resume picks the checkpoint itself: drop -i/--trained-agent")
        if has_flag(rest, "-optimize", "--optimize-hyperparameters"):
            raise ValueError("--resume continues a training run; an -optimize study resumes from --storage/--study-name")
        resume = find_checkpoint(
            flag_value(rest, "-f", "--log-folder") or "logs",
            flag_value(rest, "--algo") or "ppo",
            flag_value(rest, "--env") or "CartPole-v1",
        )
        print(f"Resuming from {resume.model} ({resume.num_timesteps} steps, replay buffer: {resume.replay_buffer})")
        rest += ["-i", str(resume.model)]
    return ZooOptions(resume=resume, **found), rest  # type: ignore[arg-type]

"""``python -m sb3_skilltree.zoo``: NAF put into rl-zoo3, our defaults added, then rl-zoo3 run (see
:mod:`sb3_skilltree.zoo`). rl-zoo3 and Optuna are optional extras, imported when a command runs.
"""

from __future__ import annotations

import runpy
import signal
import sys
import threading
from collections.abc import Sequence

from sb3_skilltree.common.paths import hyperparams_file
from sb3_skilltree.naf import NAF
from sb3_skilltree.version import __version__
from sb3_skilltree.zoo.options import ZooOptions, flag_value, has_flag, train_flags_help, train_options

COMMANDS = ("train", "enjoy", "record_video")
INSTALL_HINT = "rl-zoo3 is an optional extra: pip install 'sb3-skilltree[zoo]' (rl_zoo3, requests, pandas)"
USAGE = f"usage: sb3-skilltree zoo {{{','.join(COMMANDS)}}} [rl-zoo3 arguments]  (or: python -m sb3_skilltree.zoo ...)"
HELP = f"""{USAGE}

rl-zoo3 with NAF registered (--algo naf), the SkillTree courses registered and this project's
zoo_hyperparams/<algo>.yml as train's default --conf-file. Every rl-zoo3 flag works;
'<command> --help' lists them.

commands:
  train          train an agent (rl_zoo3.train), with the flags below
  enjoy          run a trained agent (rl_zoo3.enjoy)
  record_video   record a trained agent to a video (rl_zoo3.record_video; needs the video extra and offscreen GL)

{train_flags_help()}

options:
  -h, --help     show this help and exit
  --version      show the version and exit"""


def register_naf() -> None:
    """Add NAF to rl-zoo3's algorithm registry and to its hyperparameter-search tables (idempotent)."""
    import rl_zoo3.utils

    rl_zoo3.utils.ALGOS["naf"] = NAF
    try:
        from rl_zoo3 import hyperparams_opt
    except ImportError:  # optuna missing: training works, -optimize does not
        return
    # NAF tunes the same knobs as TD3 (gamma, lr, batch size, train_freq/gradient_steps, tau, noise, net_arch).
    hyperparams_opt.HYPERPARAMS_SAMPLER["naf"] = hyperparams_opt.HYPERPARAMS_SAMPLER["td3"]
    hyperparams_opt.HYPERPARAMS_CONVERTER["naf"] = hyperparams_opt.HYPERPARAMS_CONVERTER["td3"]


def zoo_argv(command: str, argv: Sequence[str]) -> list[str]:
    """The rl-zoo3 arguments: ``argv`` plus our defaults for what it does not set.

    :param command: ``train``, ``enjoy`` or ``record_video``
    :param argv: the user's arguments after the command
    """
    args = list(argv)
    # record_video has no --gym-packages; it runs in this process, where importing this package registered the courses.
    if command != "record_video" and not has_flag(args, "--gym-packages"):
        args += ["--gym-packages", "sb3_skilltree"]
    if command == "train" and not has_flag(args, "--conf-file", "-conf"):
        try:
            args += ["--conf-file", str(hyperparams_file(flag_value(args, "--algo") or "ppo"))]
        except FileNotFoundError:  # no file of ours for this algorithm: rl-zoo3's own defaults
            pass
    return args


def _train(options: ZooOptions) -> None:
    """rl-zoo3's ``train()`` with our ExperimentManager, and SIGTERM handled like SIGINT (saves, then exits)."""
    import rl_zoo3.train

    from sb3_skilltree.zoo.manager import manager_class, patched  # imports rl-zoo3 and Optuna, optional extras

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
    if argv and argv[0] in ("-h", "--help"):
        print(HELP)
        return 0
    if argv and argv[0] == "--version":
        print(f"sb3-skilltree {__version__}")
        return 0
    if not argv or argv[0] not in COMMANDS:
        given = f"unknown command {argv[0]!r}" if argv else "a command is required"
        print(f"{USAGE}\nerror: {given}; 'sb3-skilltree zoo --help' lists the commands", file=sys.stderr)
        return 2
    command, rest = argv[0], argv[1:]
    try:
        return _run(command, rest)
    except SystemExit as stop:  # rl-zoo3's argparse: --help (0) or a bad flag (2)
        return stop.code if isinstance(stop.code, int) else 1


def _run(command: str, rest: list[str]) -> int:
    """Run one rl-zoo3 ``command`` with ``rest``, its arguments."""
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
    if command == "train" and has_flag(rest, "-h", "--help"):
        print(train_flags_help() + "\n")  # then rl-zoo3's own help, below
    if command == "train":
        try:
            options, rest = train_options(rest)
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

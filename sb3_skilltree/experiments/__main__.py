"""``python -m sb3_skilltree.experiments NAME``: train every (arm, seed) of an experiment, then write its report.

Examples::

    python -m sb3_skilltree.experiments list
    python -m sb3_skilltree.experiments walk                      # default seeds and budget, one process per core
    python -m sb3_skilltree.experiments jump --arms ddpg_dense naf_dense --seeds 0 1 2 --steps 50000
    python -m sb3_skilltree.experiments steps --report-only
    python -m sb3_skilltree.experiments steps_v1 --arms tree jump_alone walk_alone   # 10 meta seeds, skills shipped
    python -m sb3_skilltree.experiments steps_v1 --export ddpg_equal 0 sb3_skilltree/pretrained/flat_ddpg_v1.skill.pt
    python -m sb3_skilltree.experiments walk --backend ray --address auto   # on a Ray cluster (docs/scaling.md)

Rerunning a command skips finished runs and resumes interrupted ones (Ctrl-C or SIGTERM checkpoint first).
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from dataclasses import replace

from sb3_skilltree.callbacks import check_tensorboard_log
from sb3_skilltree.checkpoint import TrainingInterrupted
from sb3_skilltree.common.checks import check_int, check_number
from sb3_skilltree.experiments.configs import EXPERIMENTS, get_experiment
from sb3_skilltree.experiments.export import export_run_skill
from sb3_skilltree.experiments.report import write_report
from sb3_skilltree.experiments.launch import BACKENDS, run_experiment
from sb3_skilltree.experiments.lease import check_lease_times
from sb3_skilltree.experiments.ray_backend import ClusterError, check_address, import_ray
from sb3_skilltree.experiments.checks import check_experiment
from sb3_skilltree.hyperparams import HyperparameterError
from sb3_skilltree.version import __version__


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m sb3_skilltree.experiments", description=__doc__.split("\n\n")[0])
    parser.add_argument("--version", action="version", version=f"sb3-skilltree {__version__}")
    parser.add_argument("name", help=f"experiment: {', '.join(EXPERIMENTS)}, or 'list'")
    parser.add_argument("--seeds", type=int, nargs="+", help="seeds of every arm (default: each arm's defaults, see 'list')")
    parser.add_argument("--arms", nargs="+", help="run only these arms (default: all)")
    parser.add_argument(
        "--steps", type=int, help="set every arm's budget to this many low-level steps (meta arms: steps // option_steps)"
    )
    parser.add_argument("--workers", type=int, default=None, help="parallel processes (default: one per core)")
    parser.add_argument("--runs-dir", default="runs", help="root folder of the runs (default: runs)")
    parser.add_argument("--checkpoint-freq", type=int, default=5000, help="low-level steps between checkpoints")
    parser.add_argument("--hyperparams-dir", help="folder of <algorithm>.yml zoo files (default: zoo_hyperparams/)")
    parser.add_argument("--report-only", action="store_true", help="only write the report from finished runs")
    parser.add_argument(
        "--export",
        nargs=3,
        metavar=("ARM", "SEED", "FILE"),
        help="only save a finished flat run's model as a skill file (e.g. ddpg_equal 0 flat_ddpg_v1.skill.pt)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")
    parser.add_argument("--backend", choices=BACKENDS, default="local", help="local processes (default) or Ray tasks")
    parser.add_argument("--address", default="auto", help="(ray) the cluster: auto, or HOST:PORT of its head node")
    parser.add_argument("--cpus-per-run", type=float, default=1.0, help="(ray) CPUs each run reserves (default 1)")
    parser.add_argument(
        "--max-retries", type=int, default=3, help="(ray) reruns of a task whose worker died; it resumes (default 3)"
    )
    parser.add_argument(
        "--lease-ttl", type=float, default=60.0, help="seconds without a heartbeat before another worker takes a run over"
    )
    parser.add_argument(
        "--tensorboard-log",
        help="TensorBoard folder: one run per (arm, seed) under <folder>/<experiment>/, with course metrics",
    )
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point.

    :param argv: command-line arguments (default: ``sys.argv[1:]``)
    """
    args = _parser().parse_args(argv)
    if args.name == "list":
        for experiment in EXPERIMENTS.values():
            arms = ", ".join(
                f"{a.name} ({a.steps}{f', seeds {list(a.seeds)}' if a.seeds else ''})" if a.trains else f"{a.name} (shipped)"
                for a in experiment.arms
            )
            print(f"{experiment.name}: {experiment.title}\n  seeds {list(experiment.seeds)}; arms (steps): {arms}")
        return 0
    try:
        experiment = get_experiment(args.name)
        if args.hyperparams_dir is not None:
            experiment = replace(experiment, hyperparams_dir=args.hyperparams_dir)
        if args.arms:
            experiment = replace(experiment, arms=tuple(experiment.arm(name) for name in args.arms))
        if args.steps is not None:
            experiment = experiment.with_steps(check_int("--steps", args.steps))
        if args.workers is not None:
            check_int("--workers", args.workers)
        check_int("--checkpoint-freq", args.checkpoint_freq)
        seeds = args.seeds
        check_experiment(experiment, seeds, args.runs_dir)
        check_tensorboard_log(args.tensorboard_log)
        check_number("--cpus-per-run", args.cpus_per_run, 0.0, low_open=True)
        check_int("--max-retries", args.max_retries, low=0)
        heartbeat = min(10.0, args.lease_ttl / 6)
        check_lease_times(args.lease_ttl, heartbeat)
        if args.backend == "ray" and not args.report_only:
            import_ray()
            check_address(args.address)
    except (TypeError, ValueError, ImportError, ConnectionError, HyperparameterError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    if args.export is not None:
        arm, seed, path = args.export
        try:
            if not seed.lstrip("-").isdigit():
                raise ValueError(f"--export ARM SEED FILE: SEED must be an integer, got {seed!r}")
            print(f"exported -> {export_run_skill(experiment, arm, int(seed), args.runs_dir, path)}")
        except ValueError as error:  # an unknown or unfinished arm, a seed that is not an integer
            print(f"error: {error}", file=sys.stderr)
            return 2
        return 0
    if not args.report_only:
        try:
            run_experiment(
                experiment,
                seeds,
                args.runs_dir,
                args.workers,
                args.checkpoint_freq,
                progress_bar=not args.no_progress,
                tensorboard_log=args.tensorboard_log,
                backend=args.backend,
                address=args.address,
                cpus_per_run=args.cpus_per_run,
                max_retries=args.max_retries,
                lease_ttl=args.lease_ttl,
                heartbeat=heartbeat,
            )
        except (ConnectionError, ClusterError) as error:  # found once connected: a node, or the cluster gone meanwhile
            print(f"error: {error}", file=sys.stderr)
            return 2
        except (KeyboardInterrupt, TrainingInterrupted):
            print(
                f"\ninterrupted: checkpoints are under {os.path.join(args.runs_dir, experiment.name)}; "
                "rerun the same command to resume",
                file=sys.stderr,
            )
            return 130
    print(write_report(experiment, args.runs_dir))
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Command line: ``sb3-skilltree {demo,courses,train-tree,experiments,zoo} ...`` (or ``python -m sb3_skilltree``)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from sb3_skilltree.version import __version__

#: Commands with a command line of their own, to which the rest of the arguments go unchanged.
FORWARDED = {
    "experiments": "the paper's experiments: every (arm, seed) trained and reported (sb3-skilltree experiments --help)",
    "zoo": "rl-zoo3 with NAF, the courses and our hyperparameters: train, enjoy, record_video (sb3-skilltree zoo --help)",
}


def _courses(out: Path, seed: int) -> int:
    """Print the course table and render each course to ``out``; 1 if rendering is impossible here."""
    from sb3_skilltree.envs import COURSE_IDS
    from sb3_skilltree.envs.preview import course_facts, format_course_table, render_overview

    print(format_course_table([course_facts(env_id, seed=seed) for env_id in COURSE_IDS]))
    try:
        for env_id in COURSE_IDS:
            path = render_overview(env_id, out / f"{env_id.split('/')[-1]}.png", seed=seed)
            print(f"rendered {env_id} -> {path}")
    except Exception as error:  # no offscreen GL: say how to get one instead of a traceback
        print(
            f"could not render offscreen ({type(error).__name__}: {error}); set MUJOCO_GL=egl (libegl1) "
            "or MUJOCO_GL=osmesa (libosmesa6), and install the 'plots' extra for PNG output",
            file=sys.stderr,
        )
        return 1
    return 0


def _record_video(args: argparse.Namespace) -> int:
    """``record-video``: one episode of a skill or tree to an MP4 and a GIF; 2 on bad input, 1 when it cannot record."""
    import json

    from sb3_skilltree.video import record_video, resolve_skill

    try:
        env_kwargs = json.loads(args.env_kwargs)
        if not isinstance(env_kwargs, dict):
            raise ValueError(f"--env-kwargs must be a JSON object, got {args.env_kwargs!r}")
        skill = resolve_skill(args.skill)
        out = args.out or Path("videos") / f"{skill.name}.mp4"
        width, height = args.size
        recording = record_video(skill, args.env, out, args.seed, args.steps, env_kwargs, width, height, gif=not args.no_gif)
    except (ValueError, TypeError, FileNotFoundError, IsADirectoryError, PermissionError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    except (ImportError, RuntimeError, OSError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    info = recording.info
    print(
        f"{recording.frames} frames -> {recording.mp4}"
        + (f" and {recording.gif}" if recording.gif else "")
        + f" (obstacles cleared {info.get('obstacles_cleared')}, success {info.get('is_success')}, "
        f"flipped {info.get('flipped')})"
    )
    return 0


def _push(args: argparse.Namespace) -> int:
    """``push``: a skill file to the Hub; 2 on bad input, 1 when the upload fails."""
    from sb3_skilltree.options import push_skill

    try:
        url = push_skill(args.skill, args.repo_id, token=args.token, private=args.private, commit_message=args.message)
    except (ValueError, TypeError, FileNotFoundError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    except (ImportError, OSError) as error:  # the hub extra, the network, the Hub's answer (HTTP errors are OSErrors)
        print(f"error: {error}", file=sys.stderr)
        return 1
    print(f"pushed {args.skill} -> {url}")
    return 0


def _forward(command: str, argv: list[str]) -> int:
    """Run ``command``'s own entry point on ``argv``."""
    if command == "experiments":
        from sb3_skilltree.experiments.__main__ import main as experiments_main

        return experiments_main(argv)
    from sb3_skilltree.zoo.cli import main as zoo_main

    return zoo_main(argv)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``python -m sb3_skilltree``.

    :param argv: arguments (default: ``sys.argv[1:]``)
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in FORWARDED:
        return _forward(argv[0], argv[1:])
    parser = argparse.ArgumentParser(
        prog="sb3-skilltree", description="Skill trees for HalfCheetah courses (also: python -m sb3_skilltree)."
    )
    parser.add_argument("--version", action="version", version=f"sb3-skilltree {__version__}")
    commands = parser.add_subparsers(dest="command", required=True)
    demo = commands.add_parser(
        "demo", help="the main job: the shipped skill tree on Steps-v1 vs its skills alone and flat DDPG, by layout"
    )
    demo.add_argument("--out", type=Path, default=Path("demo_out"), help="output folder")
    demo.add_argument("--episodes", type=int, default=100, help="layouts per controller (default 100)")
    demo.add_argument("--no-figure", action="store_true", help="skip the PNG")
    demo.add_argument("--no-video", action="store_true", help="skip the clip (MP4 and GIF)")
    tree = commands.add_parser("train-tree", help="train a skill tree from its YAML spec, bottom-up, reusing trained nodes")
    tree.add_argument("spec", type=Path, help="tree spec, e.g. trees/steps.yml")
    tree.add_argument("--out", type=Path, default=None, help="output folder (default: runs/trees/<spec name>)")
    tree.add_argument("--no-progress", action="store_true", help="hide progress bars")
    tree.add_argument(
        "--checkpoint-freq",
        type=int,
        default=10_000,
        help="checkpoint the node in training every N steps (meta-steps for a meta-controller); Ctrl-C or SIGTERM "
        "also checkpoints it, and rerunning the same command resumes",
    )
    tree.add_argument(
        "--eval-episodes",
        type=int,
        default=0,
        help="after training a node, run N deterministic episodes on its course and store the figures in its skill file",
    )
    tree.add_argument(
        "--export", type=Path, default=None, help="also copy each trained node's skill file to DIR/<node>.skill.pt"
    )
    tree.add_argument("--export-nodes", nargs="+", default=None, help="with --export: only these nodes")
    tree.add_argument(
        "--tensorboard-log", type=Path, default=None, help="TensorBoard folder: one run per node, with the course metrics"
    )
    tree.add_argument(
        "--threads",
        type=int,
        default=1,
        help="torch intra-op threads (default 1, as the experiments' runs: a seeded node then trains to the same weights "
        "whatever the machine's core count; another count changes the order of float sums, and so the run)",
    )
    video = commands.add_parser(
        "record-video", help="run a skill or tree for one episode and write an MP4 and a GIF (the video extra, offscreen GL)"
    )
    video.add_argument("skill", help="a skill file (.skill.pt) or a shipped skill's name (walk_v1)")
    video.add_argument("--env", required=True, help="course id, e.g. SkillTree/CheetahSteps-v1")
    video.add_argument("--out", type=Path, default=None, help="the MP4 (default: videos/<skill>.mp4); the GIF goes beside it")
    video.add_argument("--seed", type=int, default=0, help="reset seed (decides the layout)")
    video.add_argument("--steps", type=int, default=1000, help="at most this many steps")
    video.add_argument("--env-kwargs", default="{}", help="JSON kwargs for gymnasium.make, e.g. '{\"num_tall\": 3}'")
    video.add_argument("--size", type=int, nargs=2, default=(480, 360), metavar=("WIDTH", "HEIGHT"), help="frame size")
    video.add_argument("--no-gif", action="store_true", help="only the MP4")
    push = commands.add_parser("push", help="upload a skill file to the Hugging Face Hub with a model card (the hub extra)")
    push.add_argument("skill", type=Path, help="the skill file (.skill.pt)")
    push.add_argument("--repo-id", required=True, help="<namespace>/<name>; load it back with load_skill('hf://<repo-id>')")
    push.add_argument("--private", action="store_true", help="create the repository private")
    push.add_argument("--message", default=None, help="commit message")
    push.add_argument("--token", default=None, help="Hub token (default: your login or HF_TOKEN)")
    courses = commands.add_parser("courses", help="print the course table and render each course to a PNG")
    courses.add_argument("--out", type=Path, default=Path("docs/img"), help="output folder")
    courses.add_argument("--seed", type=int, default=0, help="reset seed (decides drawn step heights)")
    for name, text in FORWARDED.items():  # listed in --help; main() hands them their arguments before parsing
        commands.add_parser(name, help=text, add_help=False)
    args = parser.parse_args(argv)
    if args.command == "demo":
        from sb3_skilltree.demo import run_demo

        run_demo(args.out, args.episodes, figure=not args.no_figure, video=not args.no_video)
        return 0
    if args.command == "train-tree":
        import shlex

        from sb3_skilltree.callbacks import check_tensorboard_log
        from sb3_skilltree.tree.spec import TreeSpecError, load_tree_spec
        from sb3_skilltree.tree.train import NodeInterrupted, train_tree

        if args.checkpoint_freq < 1:
            parser.error(f"--checkpoint-freq must be a positive integer, got {args.checkpoint_freq}")
        if args.eval_episodes < 0:
            parser.error(f"--eval-episodes must be an integer >= 0, got {args.eval_episodes}")
        if args.threads < 1:
            parser.error(f"--threads must be a positive integer, got {args.threads}")
        try:
            spec = load_tree_spec(args.spec)
            check_tensorboard_log(args.tensorboard_log)
        except (TreeSpecError, ValueError, ImportError) as error:
            print(f"error: {error}", file=sys.stderr)
            return 2
        trained = [node.name for node in spec.post_order() if not node.is_pretrained]
        unknown = sorted(set(args.export_nodes or ()) - set(trained))
        if unknown or (args.export_nodes and args.export is None):
            parser.error(f"--export-nodes needs --export and trained nodes of the spec ({trained}); got {args.export_nodes}")
        out = args.out or Path("runs") / "trees" / spec.name
        import torch

        torch.set_num_threads(args.threads)
        try:
            manifest = train_tree(
                spec,
                out,
                progress_bar=not args.no_progress,
                checkpoint_freq=args.checkpoint_freq,
                eval_episodes=args.eval_episodes,
                export=args.export,
                export_nodes=args.export_nodes,
                tensorboard_log=args.tensorboard_log,
            )
        except NodeInterrupted as error:
            command = shlex.join([Path(sys.executable).name, "-m", "sb3_skilltree", *argv])
            print(
                f"interrupted at step {error.num_timesteps} of {error.total_timesteps} of node {error.node!r} (checkpoint "
                f"in {error.checkpoint_dir}); rerun the same command to resume:\n  {command}",
                file=sys.stderr,
            )
            return 130
        print(f"trained {len(manifest['nodes'])} nodes; manifest in {out}")
        return 0
    if args.command == "record-video":
        return _record_video(args)
    if args.command == "push":
        return _push(args)
    return _courses(args.out, args.seed)


if __name__ == "__main__":
    sys.exit(main())

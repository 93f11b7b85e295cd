"""The main job: the shipped skill tree on Steps-v1 against each of its skills alone and flat DDPG, paired by layout.

``python -m sb3_skilltree demo`` (``make demo``) loads the tree shipped in ``sb3_skilltree/pretrained/``
(``tree_v1``: a DQN over ``walk_v1`` and ``jump_v1``, trained by ``trees/steps_v1_tree.yml``), each of its skills and,
when shipped, flat DDPG trained on the course at the tree's whole budget; evaluates them on the same seeded layouts
of ``SkillTree/CheetahSteps-v1`` (a walker cannot clear its tall boxes; a jumper alone is too slow for its time
limit); prints their figures and the tree's success margins over each, paired by layout; and writes
``demo_out/demo.png`` (a filmstrip of the tree, the skill it ran along the course, and where it runs the jumper over
all layouts), ``demo_out/demo.mp4`` and ``demo.gif`` (the video extra and a GL backend) and
``demo_out/results.json``.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th

from sb3_skilltree.common.paths import PRETRAINED
from sb3_skilltree.evaluation import EpisodeStats, Predict, format_summary_table, rollout, summarize
from sb3_skilltree.experiments.choices import PLACES
from sb3_skilltree.experiments.paired import paired_difference
from sb3_skilltree.experiments.training import EVAL_SEED, evaluate_actor
from sb3_skilltree.options import Skill, load_skill
from sb3_skilltree.options.training_chain import chain_steps, training_chain
from sb3_skilltree.video import record_video

COURSE = "SkillTree/CheetahSteps-v1"
TREE = "tree_v1"
SKILLS = ("walk_v1", "jump_v1")
#: Flat DDPG on the course at the tree's whole budget (``python -m sb3_skilltree.experiments steps_v1 --export ddpg_equal
#: 0 FILE``); its row is left out until shipped.
BASELINE = "flat_ddpg_v1"


def _load(name: str, pretrained: Path) -> Skill:
    path = pretrained / f"{name}.skill.pt"
    if not path.is_file():
        raise FileNotFoundError(f"{path} is missing: the shipped skills are made by the commands in docs/results.md")
    return load_skill(path)


def _predictor(skill: Skill) -> Predict:
    """Deterministic low-level actions of a skill (a whole tree included)."""

    def predict(obs: np.ndarray) -> np.ndarray:
        return skill.predict(obs, deterministic=True)[0]

    return predict


def write_figure(
    tree: Skill, path: Path, seed: int, place_counts: dict[str, dict[str, int]] | None = None, frames: int = 8
) -> Path:
    """A filmstrip of the tree on one seeded layout, the skill it ran at each x position and, given ``place_counts`` (a
    :class:`~sb3_skilltree.experiments.choices.ChoiceMap`'s counts), the share of steps each place ran its last skill.

    :param tree: the meta-skill (its children's names label the timeline)
    :param path: the PNG to write
    :param seed: reset seed of the layout filmed
    :param place_counts: ``{place: {child name: steps}}`` over many layouts, for the bottom row (None: no such row)
    :param frames: filmstrip frames, evenly spaced over the episode
    :return: ``path``
    """
    os.environ.setdefault("MUJOCO_GL", "egl")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    env = gym.make(COURSE, render_mode="rgb_array", width=320, height=240)
    children = list(tree.children or ())
    choices: list[int] = []

    def record_choice(_: dict[str, Any]) -> None:
        active = tree.active_child
        choices.append(next(i for i, child in enumerate(children) if child is active) if active is not None else -1)

    tree.reset()
    episode = rollout(env, _predictor(tree), seed, record_x=True, frame_every=25, on_step=record_choice, observe=tree.observe)
    course = env.unwrapped
    env.close()
    # Show the course itself: frames until the torso is 3 m past the last obstacle (the floor is drawn to 40 m).
    course_end = max([obstacle.end for obstacle in course.obstacles] + [0.0]) + 3.0  # type: ignore[attr-defined]
    xs = np.asarray(episode.x_positions)
    on_course = [i for i in range(len(episode.frames)) if i * 25 < len(xs) and xs[i * 25] <= course_end] or [0]
    picks = np.asarray(on_course)[np.linspace(0, len(on_course) - 1, num=min(frames, len(on_course))).astype(int)]
    rows = 3 if place_counts else 2
    fig = plt.figure(figsize=(2.2 * len(picks), 7.6 if place_counts else 5.2))
    grid = fig.add_gridspec(rows, len(picks), height_ratios=[1.3, 1, 1][:rows])
    for column, index in enumerate(picks):
        axis = fig.add_subplot(grid[0, column])
        axis.imshow(episode.frames[index])
        axis.set_title(f"step {index * 25}", fontsize=8)
        axis.axis("off")
    timeline = fig.add_subplot(grid[1, :])
    names = [child.name for child in children]
    for obstacle, height in zip(course.obstacles, course.obstacle_heights, strict=True):  # type: ignore[attr-defined]
        timeline.axvspan(obstacle.x, obstacle.end, color="tab:blue", alpha=0.15)
        timeline.text(obstacle.x, 0.5 * (len(names) - 1), f"{height:.2f} m", fontsize=7)
    timeline.scatter(xs, choices, c=choices, cmap="coolwarm", s=4, vmin=0, vmax=max(len(names) - 1, 1))
    timeline.set_yticks(range(len(names)), names)
    timeline.set_ylim(-0.5, len(names) - 0.5)
    timeline.set_xlim(min(-1.0, float(xs.min(initial=0.0))), course_end + 2.0)
    timeline.set_xlabel("torso x (m)")
    timeline.set_title(
        f"skill chosen along the course (seed {seed}): cleared {episode.obstacles_cleared}/{len(course.obstacles)}, "  # type: ignore[attr-defined]
        f"success={episode.success}, flipped={episode.flipped}",
        fontsize=9,
    )
    if place_counts:
        bars = fig.add_subplot(grid[2, :])
        last = names[-1]
        places = [p for p in PLACES if sum(place_counts[p].values())]
        shares = [place_counts[p][last] / sum(place_counts[p].values()) for p in places]
        bars.bar(places, shares, color="tab:red", alpha=0.7)
        bars.set_ylim(0, 1)
        bars.set_ylabel(f"share run by {last}", fontsize=8)
        bars.set_title("over all the evaluation layouts: by distance from the nose to the next tall box", fontsize=9)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def run_demo(
    out: str | Path = "demo_out",
    episodes: int = 100,
    pretrained: str | Path = PRETRAINED,
    figure: bool = True,
    video: bool = True,
) -> dict[str, Any]:
    """Evaluate the shipped tree, its skills alone and flat DDPG on the same layouts; print and save the comparison.

    :param out: output folder
    :param episodes: layouts per controller (reset seeds 10000, 10001, ...)
    :param pretrained: folder with the ``tree_v1``, ``walk_v1``, ``jump_v1`` (and ``flat_ddpg_v1``) skill files
    :param figure: write the PNG (needs an offscreen GL backend and matplotlib)
    :param video: write the clip (needs an offscreen GL backend and the video extra)
    :return: the results (also written to ``out/results.json``)
    """
    out, pretrained = Path(out), Path(pretrained)
    th.set_num_threads(1)  # small networks, one sample at a time: extra intra-op threads only add overhead
    start = time.time()
    tree = _load(TREE, pretrained)
    controllers = {f"skill tree ({TREE}: DQN over {', '.join(SKILLS)})": tree}
    controllers.update({f"{name} alone": _load(name, pretrained) for name in SKILLS})
    if (pretrained / f"{BASELINE}.skill.pt").is_file():
        controllers["flat DDPG (whole budget)"] = _load(BASELINE, pretrained)
    # What each cost to train, every node it was built from included (the tree: its skills' whole chains too)
    budgets = {label: chain_steps(training_chain(skill)) for label, skill in controllers.items()}
    env = gym.make(COURSE)
    episodes_of: dict[str, list[EpisodeStats]] = {}
    choices = None
    for label, controller in controllers.items():
        episodes_of[label], counted = evaluate_actor(controller, env, episodes, choices=controller is tree)
        choices = counted if counted is not None else choices
    rows = {label: summarize(stats) for label, stats in episodes_of.items()}
    table = format_summary_table(rows, episodes)
    tree_label, successes = next(iter(controllers)), {k: [[float(e.success) for e in v]] for k, v in episodes_of.items()}
    margins = {
        label: paired_difference(np.array(successes[tree_label]), np.array(successes[label]))
        for label in controllers
        if label != tree_label
    }
    seconds = time.time() - start
    results = {
        "course": COURSE,
        "layouts": [EVAL_SEED, EVAL_SEED + episodes - 1],
        "summary": rows,
        "success_margins": margins,
        "budgets": budgets,
        "choices": choices,
        "evaluate_seconds": round(seconds, 1),
        "table": table,
    }
    out.mkdir(parents=True, exist_ok=True)
    (out / "results.json").write_text(json.dumps(results, indent=2))
    (out / "results.md").write_text(table + "\n")
    print(table)
    print(f"\nthe tree's success minus each other's, paired by layout (95 % bootstrap interval over the {episodes} layouts):")
    for label, (point, low, high) in margins.items():
        print(f"  vs {label}: {point:+.2f} [{low:+.2f}, {high:+.2f}]")
    print("low-level training steps: " + ", ".join(f"{label} {steps:,}" for label, steps in budgets.items()))
    print(f"  (the tree's: its skills' whole training chain, trees/steps_v1.yml, plus its meta-controller's); {seconds:.0f} s")
    if figure:
        try:
            print(f"figure -> {write_figure(tree, out / 'demo.png', seed=EVAL_SEED, place_counts=choices)}")
        except Exception as error:  # no GL backend: the table stands on its own
            print(f"could not render the figure ({type(error).__name__}: {error}); set MUJOCO_GL=egl or osmesa")
    if video:
        try:
            clip = record_video(tree, COURSE, out / "demo.mp4", seed=EVAL_SEED, max_steps=200, width=320, height=240)
            print(f"clip -> {clip.mp4} and {clip.gif}")
        except (ImportError, RuntimeError, OSError) as error:  # no video extra or no GL: the table stands on its own
            print(f"no clip: {error}")
    return results

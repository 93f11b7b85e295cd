"""The main job: shipped skills -> a DQN meta-controller on the steps course -> a comparison table and a PNG.

``python -m sb3_skilltree demo`` (``make demo``) loads the walking and jumping skills shipped in
``sb3_skilltree/pretrained/``, trains an SMDP-exact DQN meta-controller over them on ``SkillTree/CheetahSteps-v0``
(randomised step heights), then evaluates the tree, each skill alone and the flat DDPG baselines on the same
seeded layouts, prints the table and writes ``demo_out/demo.png`` (a filmstrip of the tree on the course and
the skill it chose along the way), ``demo_out/demo.mp4`` and ``demo.gif`` (a clip of the tree naming the skill
acting in each frame; the video extra and a GL backend) and ``demo_out/results.json``.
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
from stable_baselines3 import DQN
from stable_baselines3.common.monitor import Monitor

from sb3_skilltree.common.paths import PRETRAINED, hyperparams_file
from sb3_skilltree.evaluation import EpisodeStats, Predict, evaluate, format_summary_table, rollout, summarize
from sb3_skilltree.hyperparams import algorithm_kwargs
from sb3_skilltree.options import OptionsWrapper, Skill, load_skill, read_low_level_steps
from sb3_skilltree.tree.build import LowLevelStepCounter, smdp_options
from sb3_skilltree.video import record_video

COURSE = "SkillTree/CheetahSteps-v0"
SKILLS = ("walk", "jump")
#: The course settings every shipped skill and baseline trained with (trees/v0_skills.yml); the
#: meta-controller trains with them too. Evaluation uses the registered course as it is.
TRAIN_KWARGS: dict[str, Any] = {"terminate_when_flipped": True, "flip_penalty": 20.0}
BASELINES = {"flat DDPG, equal budget": "flat_ddpg_steps", "flat DDPG, meta budget only": "flat_ddpg_steps_meta_budget"}


def _load(name: str, pretrained: Path) -> Skill:
    path = pretrained / f"{name}.skill.pt"
    if not path.is_file():
        raise FileNotFoundError(f"{path} is missing: the shipped skills are made by the commands in docs/results.md")
    return load_skill(path)


def train_meta_controller(
    skills: list[Skill], meta_steps: int, option_steps: int, seed: int, progress_bar: bool
) -> tuple[DQN, OptionsWrapper, int]:
    """DQN over the skills on the steps course, with gamma^N targets (SMDPReplayBuffer).

    :return: the model, its OptionsWrapper and the low-level steps it used
    """
    kwargs, _ = algorithm_kwargs(DQN, COURSE, hyperparams_file("dqn"))
    counter = LowLevelStepCounter(gym.make(COURSE, **TRAIN_KWARGS))
    options, kwargs = smdp_options(counter, skills, option_steps, kwargs)
    model = DQN("MlpPolicy", Monitor(options), seed=seed, verbose=0, **kwargs)
    model.learn(meta_steps, progress_bar=progress_bar)
    return model, options, counter.steps


def _predictor(skill: Skill) -> Predict:
    """Deterministic low-level actions of a skill (a whole tree included)."""

    def predict(obs: np.ndarray) -> np.ndarray:
        return skill.predict(obs, deterministic=True)[0]

    return predict


def evaluate_tree(tree: Skill, episodes: int, seed: int) -> list[EpisodeStats]:
    """The whole tree as one low-level controller on the raw course (same footing as a flat agent)."""
    return evaluate(gym.make(COURSE), _predictor(tree), episodes, seed, on_episode_start=tree.reset, observe=tree.observe)


def write_figure(tree: Skill, path: Path, seed: int, frames: int = 8) -> Path:
    """A filmstrip of the tree on one seeded layout and the skill it ran at each x position."""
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
    fig = plt.figure(figsize=(2.2 * len(picks), 5.2))
    grid = fig.add_gridspec(2, len(picks), height_ratios=[1.3, 1])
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
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def run_demo(
    out: str | Path = "demo_out",
    meta_steps: int = 4000,
    option_steps: int = 10,
    episodes: int = 20,
    seed: int = 0,
    pretrained: str | Path = PRETRAINED,
    progress_bar: bool = True,
    figure: bool = True,
    video: bool = True,
) -> dict[str, Any]:
    """Train the meta-controller over the shipped skills and compare it with the flat baselines.

    :param out: output folder
    :param meta_steps: DQN training meta-steps
    :param option_steps: low-level steps per meta-step
    :param episodes: evaluation episodes per controller (seeds 10000, 10001, ...)
    :param seed: DQN seed
    :param pretrained: folder with ``walk``/``jump``/baseline ``.skill.pt`` files
    :param progress_bar: show the training progress bar
    :param figure: write the PNG (needs an offscreen GL backend and matplotlib)
    :param video: write the clip (needs an offscreen GL backend and the video extra)
    :return: the results (also written to ``out/results.json``)
    """
    out, pretrained = Path(out), Path(pretrained)
    th.manual_seed(seed)
    th.set_num_threads(1)  # small networks, one sample at a time: extra intra-op threads only add overhead
    skills = [_load(name, pretrained) for name in SKILLS]
    start = time.time()
    model, options, meta_low_level = train_meta_controller(skills, meta_steps, option_steps, seed, progress_bar)
    train_seconds = time.time() - start
    tree = Skill.from_options(model, options, "steps_tree", max_steps=1000)
    skill_budget = sum(read_low_level_steps(pretrained / f"{name}.skill.pt") for name in SKILLS)

    eval_env = gym.make(COURSE)
    rows = {f"skill tree (DQN over {', '.join(SKILLS)})": summarize(evaluate_tree(tree, episodes, 10_000))}
    budgets = {next(iter(rows)): {"with_skills": skill_budget + meta_low_level, "meta_only": meta_low_level}}
    for label, name in BASELINES.items():
        path = pretrained / f"{name}.skill.pt"
        if path.is_file():
            baseline = load_skill(path)
            rows[label] = summarize(evaluate(eval_env, _predictor(baseline), episodes, 10_000))
            budgets[label] = {"low_level_steps": read_low_level_steps(path)}
    for skill in skills:
        rows[f"{skill.name} skill alone"] = summarize(evaluate(eval_env, _predictor(skill), episodes, 10_000))
    table = format_summary_table(rows, episodes)
    results = {
        "course": COURSE,
        "meta_steps": meta_steps,
        "option_steps": option_steps,
        "seed": seed,
        "meta_low_level_steps": meta_low_level,
        "meta_train_seconds": round(train_seconds, 1),
        "budgets": budgets,
        "summary": rows,
        "table": table,
    }
    out.mkdir(parents=True, exist_ok=True)
    (out / "results.json").write_text(json.dumps(results, indent=2))
    (out / "results.md").write_text(table + "\n")
    print(table)
    print(f"meta-controller: {meta_steps} meta-steps = {meta_low_level} low-level steps in {train_seconds:.0f} s")
    for label, budget in budgets.items():
        print(f"  budget of {label}: {budget}")
    if figure:
        try:
            print(f"figure -> {write_figure(tree, out / 'demo.png', seed=10_000)}")
        except Exception as error:  # no GL backend: the table stands on its own
            print(f"could not render the figure ({type(error).__name__}: {error}); set MUJOCO_GL=egl or osmesa")
    if video:
        try:
            clip = record_video(tree, COURSE, out / "demo.mp4", seed=10_000, max_steps=250, width=320, height=240)
            print(f"clip -> {clip.mp4} and {clip.gif}")
        except (ImportError, RuntimeError, OSError) as error:  # no video extra or no GL: the table stands on its own
            print(f"no clip: {error}")
    return results

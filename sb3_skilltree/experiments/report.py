"""Report an experiment from its run folders: a markdown table (IQM and 95 % stratified bootstrap CIs over seeds)
and PNG learning curves, written to ``runs/<experiment>/report.md`` and ``report.png`` (plus ``report_budget.png``, the
curves at the whole budget, when a tree's skills or the runs an arm starts from have training steps of their own).
"""

from __future__ import annotations

import csv
import json
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from sb3_skilltree.experiments.aggregate import aggregate, ratio_ci
from sb3_skilltree.experiments.arms import Experiment, whole_budget
from sb3_skilltree.experiments.paired import choice_table, group_figures_table, paired_table, plot_choices
from sb3_skilltree.experiments.runner import RESULT, run_dir
from sb3_skilltree.experiments.training import EVAL_FIELDS

METRIC_NAMES = {
    "return": "return",
    "success": "success rate",
    "flipped": "flip rate",
    "obstacles_cleared": "obstacles cleared",
    "section_return": "return on the obstacle section",
    "section_steps": "steps on the obstacle section",
    "section_reward_per_step": "reward per step on the obstacle section",
    "tall_cleared": "tall boxes cleared",
    "low_cleared": "low boxes cleared",
    "flips_per_100m": "flips per 100 m",
    "finish_steps": "steps to finish",
}


def load_results(experiment: Experiment, runs_dir: str | Path) -> dict[str, list[dict[str, Any]]]:
    """The finished runs' ``result.json`` per arm (seeds in order; unfinished seeds are skipped).

    :param experiment: the experiment
    :param runs_dir: root of all runs
    """
    results: dict[str, list[dict[str, Any]]] = {}
    for arm in experiment.arms:
        folder = Path(runs_dir) / experiment.name / arm.name
        paths = sorted(folder.glob(f"seed*/{RESULT}"), key=lambda p: int(p.parent.name[4:]))
        runs = [json.loads(p.read_text()) for p in paths]
        # Only runs of this budget: a folder may also hold seeds run earlier with another --steps.
        results[arm.name] = [r for r in runs if r["steps"] == arm.steps]
    return results


def load_curves(experiment: Experiment, runs_dir: str | Path, seeds: list[int], arm_name: str) -> dict[int, dict[int, dict]]:
    """Evaluation rows of one arm: ``{seed: {timesteps: {metric: mean over the episodes, "low_level_steps": ...}}}``.

    :param experiment: the experiment
    :param runs_dir: root of all runs
    :param seeds: the seeds to read
    :param arm_name: the arm
    """
    curves: dict[int, dict[int, dict]] = {}
    for seed in seeds:
        path = run_dir(runs_dir, experiment, experiment.arm(arm_name), seed) / "evaluations.csv"
        if not path.is_file():
            continue
        by_step: dict[int, list[dict[str, str]]] = defaultdict(list)
        with open(path, newline="") as file:
            for row in csv.DictReader(file):
                by_step[int(row["timesteps"])].append(row)
        curves[seed] = {
            step: {
                key: float(np.mean([float(r[key]) for r in rows])) for key in rows[0] if key not in ("episode", "timesteps")
            }
            for step, rows in sorted(by_step.items())
        }
    return curves


def _budget(runs: list[dict[str, Any]]) -> str:
    """Mean low-level steps of the runs, plus what training the shipped skills they use or come from (or the runs
    they start from, ``init_from``) cost."""
    own = float(np.mean([r["low_level_steps"] for r in runs]))
    skills = int(runs[0].get("skill_training_steps", 0))
    arm = runs[0]["arm"]
    what = "earlier nodes" if arm.get("shipped") else "earlier runs" if arm.get("init_from") else "skills"
    return f"{own:.0f} (+{skills} {what} = {own + skills:.0f})" if skills else f"{own:.0f}"


def _cell(scores: list[float | None] | np.ndarray, digits: int) -> str:
    # A figure some runs do not have (no success: no time to finish) is left out; (seeds, tasks) arrays stay whole.
    values = scores if isinstance(scores, np.ndarray) else np.array([v for v in scores if v is not None], dtype=float)
    if values.size == 0:
        return "-"
    if values.shape[0] < 2:  # one run per task: no interval to give
        return f"{float(np.mean(values)):.{digits}f} (n=1, no CI)"
    point, low, high = aggregate(values)
    return f"{point:.{digits}f} [{low:.{digits}f}, {high:.{digits}f}]"


def summary_table(experiment: Experiment, results: dict[str, list[dict[str, Any]]]) -> str:
    """Markdown table: per arm, the IQM [95 % CI] over seeds of each metric's final evaluation mean.

    :param experiment: the experiment
    :param results: :func:`load_results`
    """
    header = ["arm", "seeds", "steps", "low-level steps", "wall s / run"] + [
        METRIC_NAMES.get(m, m) for m in experiment.metrics
    ]
    lines = ["| " + " | ".join(header) + " |", "|---" * len(header) + "|"]
    for arm in experiment.arms:
        runs = results.get(arm.name, [])
        if not runs:
            steps = arm.steps if arm.trains else "shipped"
            lines.append(f"| {arm.label} | 0 | {steps} | - | - |" + " - |" * len(experiment.metrics))
            continue
        cells = [
            arm.label,
            ",".join(str(r["seed"]) for r in runs),
            str(arm.steps) if arm.trains else "shipped",
            _budget(runs),
            f"{np.mean([r['wall_seconds'] for r in runs]):.0f}",
        ]
        cells += [
            _cell([r["final"][m] for r in runs], 1 if m.endswith(("return", "steps")) else 2) for m in experiment.metrics
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def group_table(experiment: Experiment, results: dict[str, list[dict[str, Any]]]) -> str | None:
    """Markdown table aggregating each ``group`` across its arms as tasks (stratified bootstrap over seeds per arm).

    :param experiment: the experiment
    :param results: :func:`load_results`
    :return: None when no arm has a group or a group's arms do not share the same finished seeds
    """
    groups: dict[str, list[str]] = defaultdict(list)
    for arm in experiment.arms:
        if arm.group is not None:
            groups[arm.group].append(arm.name)
    if not groups or all(len(names) < 2 for names in groups.values()):
        return None
    header = ["group", "arms (tasks)", "seeds"] + [METRIC_NAMES.get(m, m) for m in experiment.metrics]
    lines = ["| " + " | ".join(header) + " |", "|---" * len(header) + "|"]
    for group, names in groups.items():
        seed_sets = [tuple(r["seed"] for r in results.get(name, [])) for name in names]
        if not seed_sets[0] or any(s != seed_sets[0] for s in seed_sets):
            lines.append(f"| {group} | {len(names)} | (arms do not share finished seeds) |" + " - |" * len(experiment.metrics))
            continue
        cells = [group, str(len(names)), ",".join(map(str, seed_sets[0]))]
        for metric in experiment.metrics:
            values = [[r["final"][metric] for r in results[name]] for name in names]
            digits = 1 if metric.endswith(("return", "steps")) else 2
            if any(v is None for row in values for v in row):
                # A figure some runs lack (no finish: no steps to finish): over the runs that have it, not by arm
                cells.append(_cell([v for row in values for v in row], digits))
            else:
                cells.append(_cell(np.array(values, dtype=float).T, digits))  # (seeds, arms)
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def plot_curves(
    experiment: Experiment,
    runs_dir: str | Path,
    results: dict[str, list[dict[str, Any]]],
    path: Path,
    skills_counted: bool = False,
) -> Path:
    """Learning curves: IQM over seeds of each metric against low-level steps, with a 95 % bootstrap band.

    :param experiment: the experiment
    :param runs_dir: root of all runs
    :param results: :func:`load_results`
    :param path: the PNG to write
    :param skills_counted: put a meta-controller's curve at its whole budget (its skills' training steps added to its
        own; an ``init_from`` arm's, the runs' it starts from), so that each point faces agents that cost as many
        low-level steps
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    metrics = [m for m in experiment.metrics if m in EVAL_FIELDS]  # the figures evaluated during training
    fig, axes = plt.subplots(1, len(metrics), figsize=(4.5 * len(metrics), 3.6), squeeze=False)
    for arm in experiment.arms:
        seeds = [r["seed"] for r in results.get(arm.name, [])]
        curves = load_curves(experiment, runs_dir, seeds, arm.name)
        if not curves:
            continue
        steps = sorted(set.intersection(*(set(c) for c in curves.values())))
        if not steps:
            continue
        offset = int(results[arm.name][0].get("skill_training_steps", 0)) if skills_counted else 0
        xs = [offset + np.mean([curves[s][t]["low_level_steps"] for s in curves]) for t in steps]
        for axis, metric in zip(axes[0], metrics, strict=True):
            stats = np.array([aggregate([curves[s][t][metric] for s in curves]) for t in steps])
            (line,) = axis.plot(xs, stats[:, 0], label=arm.label)
            axis.fill_between(xs, stats[:, 1], stats[:, 2], color=line.get_color(), alpha=0.2)
    xlabel = "low-level env steps, earlier training counted" if skills_counted else "low-level env steps (this run's own)"
    for axis, metric in zip(axes[0], metrics, strict=True):
        axis.xaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda value, _: f"{value / 1000:g}k"))
        axis.set_xlabel(xlabel)
        axis.set_ylabel(f"{METRIC_NAMES.get(metric, metric)} (IQM over seeds)")
        axis.grid(alpha=0.3)
    if axes[0][0].get_legend_handles_labels()[0]:
        axes[0][0].legend(fontsize=7)
    fig.suptitle(experiment.title, fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


#: Metrics whose ratio between two arms means something (non-negative counts and rates).
RATIO_METRICS = ("obstacles_cleared", "success")


def _ratio_cell(numerator: list[float], denominator: list[float]) -> str:
    point, low, high = ratio_ci(numerator, denominator)
    if not np.isfinite(point):
        return "inf (the flat arm scored 0)"
    return f"{point:.2f}x [{low:.2f}, {high:.2f}]" if np.isfinite(high) else f"{point:.2f}x [{low:.2f}, inf]"


def ratio_table(experiment: Experiment, results: dict[str, list[dict[str, Any]]]) -> str | None:
    """Markdown table: each meta-controller's mean over seeds divided by a flat arm's, with a 95 % bootstrap
    interval (each arm's seeds resampled on their own, :func:`~sb3_skilltree.experiments.aggregate.ratio_ci`), and
    both agents' whole low-level budgets (skills' training counted). A tree faces the flat arms of no particular
    tree's budget (``budget_of`` unset: e.g. the meta-controller's budget alone) and those whose whole budget equals
    its own; the other pairs compare unequal budgets (the whole-budget plot shows them all).

    :param experiment: the experiment
    :param results: :func:`load_results`
    :return: None unless the experiment has a meta arm on a fixed clock, a flat arm that trains and a count or rate metric
    """
    # Budgets known before training only: options on a fixed clock, flat arms that train (paired_table covers the rest).
    metas = [arm for arm in experiment.arms if arm.is_meta and arm.fixed_clock]
    flats = [arm for arm in experiment.arms if not arm.is_meta and arm.trains]
    metrics = [m for m in experiment.metrics if m in RATIO_METRICS]
    if not metas or not flats or not metrics:
        return None
    header = ["ratio", "budgets", "seeds"] + [METRIC_NAMES.get(m, m) for m in metrics]
    lines = ["| " + " | ".join(header) + " |", "|---" * len(header) + "|"]
    for meta in metas:
        meta_budget = whole_budget(meta)  # reads the skill files: once per tree, not once per row
        for arm in flats:
            flat_budget = whole_budget(arm)
            if arm.budget_of is not None and flat_budget != meta_budget:
                continue
            tops, bottoms = results.get(meta.name, []), results.get(arm.name, [])
            budgets = f"{meta_budget:,} / {flat_budget:,}"
            cells = [f"{meta.label} / {arm.label}", budgets, f"{len(tops)} / {len(bottoms)}"]
            if tops and bottoms:
                cells += [_ratio_cell([r["final"][m] for r in tops], [r["final"][m] for r in bottoms]) for m in metrics]
            else:
                cells += ["-"] * len(metrics)
            lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


PAIRED_INTRO = (
    "Success, paired by layout: each meta-controller group's mean minus another group's, over the same layouts "
    "(95 % bootstrap interval resampling the layouts once for both and each side's runs):"
)
RATIO_INTRO = (
    "Each meta-controller's mean over seeds divided by each flat arm's (95 % bootstrap interval, each arm's seeds "
    "resampled separately); budgets are whole low-level step counts, the skills' training included:"
)


def _section(intro: str, body: str) -> list[str]:
    """A report section: a blank line, its sentence, a blank line, its table."""
    return ["", intro, "", body]


def write_report(experiment: Experiment, runs_dir: str | Path = "runs", figure: bool = True) -> str:
    """Write ``report.md`` (and ``report.png``, ``report_budget.png``) for ``experiment`` from whatever runs have finished.

    :param experiment: the experiment
    :param runs_dir: root of all runs
    :param figure: also plot the learning curves
    :return: the markdown text
    """
    results = load_results(experiment, runs_dir)
    out = Path(runs_dir) / experiment.name
    parts = [
        f"# {experiment.title}",
        "",
        f"Paper: {experiment.paper_claim}",
        "",
        f"Final evaluation: {experiment.final_episodes} deterministic episodes per run on seeded layouts; each cell is the "
        "interquartile mean over seeds of the per-run mean, with a 95 % stratified bootstrap interval (2000 resamples). "
        "With 2-3 seeds the IQM is the mean and the interval spans little more than the seeds' range; read it as such.",
        "",
        summary_table(experiment, results),
    ]
    groups = group_table(experiment, results)
    if groups is not None:
        intro = "Aggregated over the arms of each group (the arms are the tasks of the stratified bootstrap):"
        parts += _section(intro, groups)
    if "tall_cleared" in experiment.metrics:
        intro = "Per group (IQM over its runs, 95 % bootstrap interval stratified by arm):"
        parts += _section(intro, group_figures_table(experiment, results))
    paired = paired_table(experiment, results)
    if paired is not None:
        parts += _section(PAIRED_INTRO, paired)
    choices = choice_table(experiment, results)
    if choices is not None:
        parts += _section("Where the trees run their last skill (share of low-level steps, by place):", choices[0])
        if figure:
            png = plot_choices(choices[1], out / "choices.png", f"{experiment.name}: where each tree runs its last skill")
            parts += ["", f"![skill choices]({png.name})"]
    ratios = ratio_table(experiment, results)
    if ratios is not None:
        parts += _section(RATIO_INTRO, ratios)
    if figure and any(results.values()):
        png = plot_curves(experiment, runs_dir, results, out / "report.png")
        parts += ["", f"![learning curves]({png.name})"]
        if any(runs and runs[0].get("skill_training_steps") for runs in results.values()):
            png = plot_curves(experiment, runs_dir, results, out / "report_budget.png", skills_counted=True)
            parts += ["", "The same curves with what each run builds on (a tree's skills, earlier runs) added:", ""]
            parts += [f"![learning curves at the whole budget]({png.name})"]
    text = "\n".join(parts) + "\n"
    out.mkdir(parents=True, exist_ok=True)
    (out / "report.md").write_text(text)
    return text

"""Arms compared on the same layouts: each group's figures over its runs, paired differences, the skill-choice map.

Every run's final evaluation plays the same seeded layouts (``EVAL_SEED, EVAL_SEED + 1, ...``), so two agents can be
compared layout by layout. A *group* is the arms sharing an ``Arm.group`` (e.g. one tree over skills of three seeds),
or an arm alone. :func:`paired_difference` resamples the layouts once for both sides of a comparison and each side's
runs on their own, so the interval counts the layouts' and the seeds' spread without treating the shared layouts as
independent draws.
"""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from sb3_skilltree.common.bootstrap import check_bootstrap, percentile_interval
from sb3_skilltree.experiments.aggregate import aggregate
from sb3_skilltree.experiments.choices import PLACES
from sb3_skilltree.experiments.arms import Arm, Experiment

Results = dict[str, list[dict[str, Any]]]
#: Figures of the group table: (``final`` key, column name, digits).
GROUP_FIGURES = (
    ("success", "success", 2),
    ("tall_cleared", "tall boxes cleared", 2),
    ("low_cleared", "low boxes cleared", 2),
    ("flips_per_100m", "flips per 100 m", 2),
    ("finish_steps", "steps to finish", 1),
)


def groups_of(experiment: Experiment) -> dict[str, list[Arm]]:
    """The experiment's arms by group (an arm without a group is a group of its own), in arm order.

    :param experiment: the experiment
    """
    groups: dict[str, list[Arm]] = defaultdict(list)
    for arm in experiment.arms:
        groups[arm.group or arm.label].append(arm)
    return dict(groups)


def layout_matrix(runs: list[dict[str, Any]], key: str = "success") -> np.ndarray:
    """Per-layout scores of runs: shape ``(runs, layouts)``, from their final evaluation's episode rows.

    :param runs: results of runs evaluated on the same layouts
    :param key: an episode row's key
    :raises ValueError: no runs, or runs with different numbers of layouts
    """
    if not runs:
        raise ValueError("layout_matrix needs at least one run")
    lengths = {len(run["episodes"]) for run in runs}
    if len(lengths) != 1:
        raise ValueError(f"the runs were evaluated on different numbers of layouts: {sorted(lengths)}")
    return np.array([[float(row[key]) for row in run["episodes"]] for run in runs])


def paired_difference(
    a: np.ndarray, b: np.ndarray, confidence: float = 0.95, resamples: int = 2000, seed: int = 0
) -> tuple[float, float, float]:
    """Mean of ``a`` minus mean of ``b``, both ``(runs, layouts)`` on the same layouts, with a percentile interval.

    Each resample draws the layouts once (for both sides) and each side's runs separately, with replacement.

    :param a: one side's per-layout scores
    :param b: the other side's, on the same layouts (any number of runs)
    :param confidence: coverage in (0, 1)
    :param resamples: bootstrap resamples, >= 1
    :param seed: seed of the resampling (same seed, same interval)
    :return: ``(point, low, high)``
    :raises ValueError: different numbers of layouts, or bad ``confidence``/``resamples``
    """
    a, b = np.atleast_2d(np.asarray(a, dtype=float)), np.atleast_2d(np.asarray(b, dtype=float))
    if a.shape[1] != b.shape[1]:
        raise ValueError(f"paired scores need the same layouts: {a.shape[1]} against {b.shape[1]}")
    check_bootstrap(confidence, resamples)
    rng = np.random.default_rng(seed)
    layouts = rng.integers(0, a.shape[1], size=(resamples, a.shape[1]))
    runs_a = rng.integers(0, a.shape[0], size=(resamples, a.shape[0]))
    runs_b = rng.integers(0, b.shape[0], size=(resamples, b.shape[0]))
    # Mean over the drawn runs first (a run's per-layout scores), then over the drawn layouts.
    per_layout_a = a[runs_a].mean(axis=1)  # (resamples, layouts)
    per_layout_b = b[runs_b].mean(axis=1)
    rows = np.arange(resamples)[:, None]
    differences = (per_layout_a[rows, layouts] - per_layout_b[rows, layouts]).mean(axis=1)
    low, high = percentile_interval(differences, confidence)
    return float(a.mean() - b.mean()), low, high


def _runs(group: list[Arm], results: Results) -> list[dict[str, Any]]:
    return [run for arm in group for run in results.get(arm.name, [])]


def _figure_cell(group: list[Arm], results: Results, key: str, digits: int) -> str:
    """IQM over the group's runs [95 % bootstrap interval]: stratified by arm when every arm has 2+ runs."""
    per_arm = [[v for r in results.get(arm.name, []) if (v := r["final"].get(key)) is not None] for arm in group]
    values = [v for arm_values in per_arm for v in arm_values]
    if not values:
        return "-"
    if len(values) == 1:
        return f"{values[0]:.{digits}f} (1 run)"
    sizes = {len(v) for v in per_arm}
    scores = np.array(per_arm).T if len(sizes) == 1 and min(sizes) >= 2 else np.array(values)
    point, low, high = aggregate(scores)
    return f"{point:.{digits}f} [{low:.{digits}f}, {high:.{digits}f}]"


def group_figures_table(experiment: Experiment, results: Results) -> str:
    """Markdown table: per group, its finished runs and the IQM over them of each of :data:`GROUP_FIGURES`.

    :param experiment: the experiment
    :param results: finished runs per arm (``report.load_results``)
    """
    header = ["group", "runs"] + [name for _, name, _ in GROUP_FIGURES]
    lines = ["| " + " | ".join(header) + " |", "|---" * len(header) + "|"]
    for name, group in groups_of(experiment).items():
        cells = [name, str(len(_runs(group, results)))]
        cells += [_figure_cell(group, results, key, digits) for key, _, digits in GROUP_FIGURES]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def paired_table(experiment: Experiment, results: Results, key: str = "success") -> str | None:
    """Markdown table: each group of meta-controllers against every other group, and against the best group of
    shipped skills, by the mean difference of ``key`` paired by layout (:func:`paired_difference`).

    :param experiment: the experiment
    :param results: finished runs per arm
    :param key: an episode row's key
    :return: None without a finished meta-controller and another finished group
    """
    arms_of = groups_of(experiment)
    groups = {name: runs for name, group in arms_of.items() if (runs := _runs(group, results))}
    layouts = {name: _layouts(arms_of[name], runs) for name, runs in groups.items()}
    metas = [name for name in groups if all(a.is_meta for a in arms_of[name]) and layouts[name] is not None]
    shipped = [name for name in groups if not any(a.trains for a in arms_of[name])]
    if not metas or len(groups) < 2:
        return None
    lines = [f"| {key}: group - other | runs | difference [95 % CI] |", "|---|---|---|"]
    for meta in metas:
        a = layout_matrix(groups[meta], key)
        # Only groups judged on the very same layouts pair up (course, its kwargs and the number of episodes)
        others = [name for name in groups if name != meta and layouts[name] == layouts[meta]]
        skills = [name for name in shipped if name in others]
        if skills:
            best = max(skills, key=lambda name: float(layout_matrix(groups[name], key).mean()))
            others.remove(best)
            others.insert(0, best)
        for i, other in enumerate(others):
            point, low, high = paired_difference(a, layout_matrix(groups[other], key))
            label = f"best single skill ({other})" if skills and i == 0 else other
            counts = f"{len(groups[meta])} / {len(groups[other])}"
            lines.append(f"| {meta} - {label} | {counts} | {point:+.2f} [{low:+.2f}, {high:+.2f}] |")
        for other in sorted(set(groups) - set(others) - {meta}):
            lines.append(f"| {meta} - {other} | - | not on the same layouts |")
    return "\n".join(lines)


def _layouts(group: list[Arm], runs: list[dict[str, Any]]) -> tuple[str, str, int] | None:
    """What a group's runs were judged on: course, evaluation kwargs and number of layouts; None when they differ."""
    kinds = {(arm.course, json.dumps(arm.eval_kwargs, sort_keys=True)) for arm in group}
    lengths = {len(run["episodes"]) for run in runs}
    return (*kinds.pop(), lengths.pop()) if len(kinds) == 1 and len(lengths) == 1 else None


def choice_shares(runs: list[dict[str, Any]], child: int = 1) -> dict[str, tuple[float, float, float, int]]:
    """Per place, the share of low-level steps child ``child`` ran: ``(IQM over runs, ci_low, ci_high, steps)``.

    :param runs: results of a tree's runs (with ``choices``)
    :param child: the child's index (1: the second skill, the jumper of a walk/jump tree)
    :return: ``{place: (share, low, high, steps over all runs)}``; places no run reached are left out
    """
    shares: dict[str, tuple[float, float, float, int]] = {}
    for place in PLACES:
        per_run, steps = [], 0
        for run in runs:
            counts = list(run.get("choices", {}).get(place, {}).values())
            if counts and sum(counts) > 0:
                per_run.append(counts[child] / sum(counts))
                steps += sum(counts)
        if per_run:
            point, low, high = aggregate(per_run) if len(per_run) > 1 else (per_run[0], per_run[0], per_run[0])
            shares[place] = (point, low, high, steps)
    return shares


def choice_table(experiment: Experiment, results: Results) -> tuple[str, dict[str, dict]] | None:
    """Markdown table of :func:`choice_shares` for each group of meta-controllers whose runs counted choices.

    :param experiment: the experiment
    :param results: finished runs per arm
    :return: the table and the shares per group, or None when no run counted choices
    """
    by_group = {}
    for name, group in groups_of(experiment).items():
        runs = [run for run in _runs(group, results) if "choices" in run]
        if runs and all(a.is_meta for a in group):
            last = len(group[0].skills) - 1  # the last skill (the jumper of a walk/jump tree)
            by_group[f"{name} (share of steps run by {group[0].skills[last].split('_')[0]})"] = choice_shares(runs, last)
    if not by_group:
        return None
    lines = ["| tree | " + " | ".join(PLACES) + " |", "|---" * (len(PLACES) + 1) + "|"]
    for name, shares in by_group.items():
        cells = [f"{s[0]:.2f} [{s[1]:.2f}, {s[2]:.2f}]" if (s := shares.get(p)) else "-" for p in PLACES]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines), by_group


def plot_choices(by_group: dict[str, dict], path: Path, title: str) -> Path:
    """Bars of :func:`choice_table`'s shares per place (one colour per group), with their intervals.

    :param by_group: the shares per group
    :param path: the PNG to write
    :param title: the figure's title
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axis = plt.subplots(figsize=(7.5, 3.4))
    width = 0.8 / max(len(by_group), 1)
    for i, (name, shares) in enumerate(by_group.items()):
        xs = [j + i * width for j, p in enumerate(PLACES) if p in shares]
        values = np.array([shares[p][:3] for p in PLACES if p in shares])
        # An IQM may lie outside its percentile interval (few runs): no negative error bar
        errors = np.clip([values[:, 0] - values[:, 1], values[:, 2] - values[:, 0]], 0.0, None)
        axis.bar(xs, values[:, 0], width, label=name, yerr=errors)
    axis.set_xticks([j + 0.4 - width / 2 for j in range(len(PLACES))], PLACES, fontsize=8)
    axis.set_xlabel("where the cheetah is: distance from its nose to the next tall box, or at a low box, or past them")
    axis.set_ylabel("share of steps (IQM over runs)")
    axis.set_ylim(0, 1.05)
    axis.legend(fontsize=7)
    axis.set_title(title, fontsize=9)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


__all__ = [
    "choice_shares",
    "choice_table",
    "group_figures_table",
    "groups_of",
    "layout_matrix",
    "paired_difference",
    "paired_table",
    "plot_choices",
]

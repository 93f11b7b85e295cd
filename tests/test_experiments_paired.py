from dataclasses import replace

import numpy as np
import pytest

from sb3_skilltree.experiments import Arm, Experiment
from sb3_skilltree.experiments.paired import (
    choice_shares,
    choice_table,
    group_figures_table,
    groups_of,
    layout_matrix,
    paired_difference,
    paired_table,
)

COURSE = "SkillTree/CheetahSteps-v1"


def test_paired_difference_of_identical_scores_is_zero():
    run = np.random.default_rng(0).integers(0, 2, size=(1, 50)).astype(float)
    assert paired_difference(run, run) == (0.0, 0.0, 0.0)  # one run each, the layouts drawn once for both: no spread
    runs = np.random.default_rng(0).integers(0, 2, size=(4, 50)).astype(float)
    point, low, high = paired_difference(runs, runs)  # each side's runs drawn on their own: the seeds' spread
    assert point == 0.0 and low < 0 < high


def test_paired_difference_point_and_interval():
    rng = np.random.default_rng(1)
    easy = rng.random(80)  # how easy each layout is, for both sides
    b = (rng.random((3, 80)) < 0.6 * easy).astype(float)
    a = (rng.random((5, 80)) < 0.6 * easy + 0.3).astype(float)  # better by ~0.3 on every layout
    point, low, high = paired_difference(a, b)
    assert point == pytest.approx(a.mean() - b.mean())
    assert low < point < high and low > 0
    assert paired_difference(a, b, seed=3) == paired_difference(a, b, seed=3)
    # Pairing by layout makes the interval narrower than resampling each side's layouts on its own would.
    a1, b1 = a[:1], b[:1]
    _, low, high = paired_difference(a1, b1)
    unpaired = [a1[0, rng.integers(0, 80, 80)].mean() - b1[0, rng.integers(0, 80, 80)].mean() for _ in range(2000)]
    assert high - low < np.subtract(*np.quantile(unpaired, [0.975, 0.025]))


def test_paired_difference_needs_the_same_layouts():
    with pytest.raises(ValueError, match="same layouts: 3 against 4"):
        paired_difference(np.zeros((2, 3)), np.zeros((2, 4)))
    with pytest.raises(ValueError, match="confidence"):
        paired_difference(np.zeros((2, 3)), np.zeros((2, 3)), confidence=1.5)


def _run(successes, arm="tree", **final):
    episodes = [{"success": float(s)} for s in successes]
    return {"arm": {"name": arm}, "seed": 0, "episodes": episodes, "final": {"success": float(np.mean(successes)), **final}}


def test_layout_matrix():
    runs = [_run([1, 0, 1]), _run([0, 0, 1])]
    np.testing.assert_array_equal(layout_matrix(runs), [[1, 0, 1], [0, 0, 1]])
    with pytest.raises(ValueError, match="different numbers of layouts: \\[2, 3\\]"):
        layout_matrix([_run([1, 0]), _run([1, 0, 1])])
    with pytest.raises(ValueError, match="at least one run"):
        layout_matrix([])


def _experiment():
    tree = Arm("tree", "tree", "DQN", COURSE, 10, skills=("walk_v1", "jump_v1"), group="tree")
    walk = Arm("walk_alone", "walk alone", "DDPG", COURSE, 1, group="walk alone", shipped="walk_v1")
    jump = Arm("jump_alone", "jump alone", "DDPG", COURSE, 1, group="jump alone", shipped="jump_v1")
    flat = Arm("ddpg", "flat DDPG", "DDPG", COURSE, 100)
    return Experiment("fake", "fake", "-", (tree, walk, jump, flat))


def test_groups_and_tables():
    experiment = _experiment()
    assert list(groups_of(experiment)) == ["tree", "walk alone", "jump alone", "flat DDPG"]
    results = {
        "tree": [_run([1, 1, 0, 1], tall_cleared=0.9), _run([1, 0, 1, 1], tall_cleared=0.8)],
        "walk_alone": [_run([0, 0, 0, 0], arm="walk_alone", tall_cleared=0.0)],
        "jump_alone": [_run([0, 1, 0, 0], arm="jump_alone", tall_cleared=0.7)],
        "ddpg": [_run([0, 0, 0, 0], arm="ddpg")],
    }
    paired = paired_table(experiment, results)
    lines = paired.splitlines()
    assert lines[2].startswith("| tree - best single skill (jump alone) | 2 / 1 | +0.50 [")
    assert [line.split(" | ")[0] for line in lines[3:]] == ["| tree - walk alone", "| tree - flat DDPG"]  # jump once
    # A group judged on other layouts (another course, or fewer episodes) is named, not paired
    elsewhere = replace(experiment, arms=(*experiment.arms[:3], replace(experiment.arms[3], eval_kwargs={"num_tall": 1})))
    assert paired_table(elsewhere, results).splitlines()[-1] == "| tree - flat DDPG | - | not on the same layouts |"
    shorter = {**results, "ddpg": [_run([0, 0, 0], arm="ddpg")]}
    assert paired_table(experiment, shorter).splitlines()[-1] == "| tree - flat DDPG | - | not on the same layouts |"
    figures = group_figures_table(experiment, results)
    assert "| tree | 2 | 0.75 [" in figures and "| walk alone | 1 | 0.00 (1 run) | 0.00 (1 run) |" in figures
    assert "| flat DDPG | 1 | 0.00 (1 run) | - |" in figures  # a figure the run lacks is a dash
    assert paired_table(experiment, {"ddpg": results["ddpg"]}) is None  # no finished tree: nothing to pair
    assert choice_table(experiment, results) is None  # no run counted its choices


def test_choice_shares_per_place():
    runs = [
        {"choices": {"0-1 m": {"walk": 0, "jump": 10}, "> 5 m": {"walk": 30, "jump": 10}}},
        {"choices": {"0-1 m": {"walk": 2, "jump": 8}, "> 5 m": {"walk": 40, "jump": 0}}},
    ]
    shares = choice_shares(runs)
    assert shares["0-1 m"][0] == pytest.approx(0.9) and shares["0-1 m"][3] == 20
    assert shares["> 5 m"][0] == pytest.approx(0.125) and shares["> 5 m"][3] == 80
    assert "low box" not in shares  # no run was ever there


def test_choice_table_reports_the_last_skill_of_any_tree():
    tree = Arm("tree3", "tree3", "DQN", COURSE, 10, skills=("walk_v1", "hop_v1", "jump_v1"))
    runs = [{**_run([1], arm="tree3"), "choices": {"0-1 m": {"walk_v1": 1, "hop_v1": 5, "jump_v1": 4}}}] * 2
    table, by_group = choice_table(Experiment("fake", "fake", "-", (tree,)), {"tree3": runs})
    assert table.splitlines()[2].startswith("| tree3 (share of steps run by jump) | 0.40 [0.40, 0.40] |")
    (name,) = by_group
    assert name == "tree3 (share of steps run by jump)" and by_group[name]["0-1 m"][0] == pytest.approx(0.4)

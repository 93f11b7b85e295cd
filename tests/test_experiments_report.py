import pytest

from sb3_skilltree.experiments import get_experiment
from sb3_skilltree.experiments.report import group_table, ratio_table


def fake_results(**arms):
    """Per arm, one finished run per seed with the given final obstacles_cleared (success = half of it)."""

    def run(seed, value):
        return {"seed": seed, "final": {"obstacles_cleared": value, "success": value / 2}}

    return {name: [run(seed, value) for seed, value in enumerate(values)] for name, values in arms.items()}


def test_ratio_table_divides_the_tree_by_every_flat_arm():
    steps = get_experiment("steps")
    table = ratio_table(steps, fake_results(tree=[2.0, 2.2, 2.4], ddpg=[0.0, 0.0, 0.0], ddpg_equal=[1.0, 1.1, 1.2]))
    assert table is not None
    lines = table.splitlines()
    assert lines[0] == "| ratio | budgets | seeds | obstacles cleared | success rate |"
    assert lines[2].startswith(
        "| DQN over walk, jump / flat DDPG (meta budget) | 160,000 / 20,000 | 3 / 3 | inf (the flat arm scored 0) |"
    )
    # 2.2 / 1.1 = 2 for both metrics; the interval brackets it
    equal = lines[3].split(" | ")
    assert equal[:3] == ["| DQN over walk, jump / flat DDPG (equal budget, skills counted)", "160,000 / 160,000", "3 / 3"]
    for cell in equal[3:]:
        point, interval = cell.rstrip(" |").split("x ")
        low, high = (float(x) for x in interval.strip("[]").split(", "))
        assert float(point) == pytest.approx(2.0) and low <= 2.0 <= high


def test_ratio_table_waits_for_runs_and_skips_experiments_without_a_tree():
    table = ratio_table(get_experiment("steps_tall"), fake_results(tree=[1.0]))
    assert table is not None and table.splitlines()[2].endswith("| 1 / 0 | - | - |")
    assert ratio_table(get_experiment("walk"), fake_results(ddpg=[1.0], naf=[1.0])) is None
    # Options that end on conditions have no budget before training: steps_v1 is compared by paired_table instead.
    assert ratio_table(get_experiment("steps_v1"), fake_results(tree=[1.0], ddpg_equal=[0.5], jump_alone=[0.2])) is None


def test_ratio_table_pairs_each_tree_with_the_flat_arms_at_its_budget():
    tall = get_experiment("steps_tall")
    results = fake_results(
        tree=[1.0, 1.2],
        tree_small=[0.8, 1.0],
        tree_mid=[1.2, 1.5],
        tree_mid_s1=[0.9, 0.9],
        tree_mid_s2=[0.9, 1.8],
        tree_tiny=[0.4, 0.4],
        ddpg=[0.1, 0.1],
        ddpg_equal=[1.0, 1.2],
        ddpg_equal_small=[0.3, 0.6],
        ddpg_equal_tiny=[0.1, 0.3],
    )
    table = ratio_table(tall, results)
    assert table is not None
    rows = [line.split(" | ") for line in table.splitlines()[2:]]
    labels = {arm.name: arm.label for arm in tall.arms}
    assert set(labels) == set(results)
    # Each tree: the meta-budget arm (no budget_of) and the flat arms with the same whole budget, nothing else.
    expected = [
        ("tree", "ddpg"),
        ("tree", "ddpg_equal"),
        ("tree_small", "ddpg"),
        ("tree_small", "ddpg_equal_small"),
        ("tree_mid", "ddpg"),
        ("tree_mid", "ddpg_equal_small"),  # walk 60k + jump 10k + 10k meta-steps: the small tree's 80k
        ("tree_mid_s1", "ddpg"),
        ("tree_mid_s1", "ddpg_equal_small"),
        ("tree_mid_s2", "ddpg"),
        ("tree_mid_s2", "ddpg_equal_small"),
        ("tree_tiny", "ddpg"),
        ("tree_tiny", "ddpg_equal_tiny"),
    ]
    assert [row[0] for row in rows] == [f"| {labels[m]} / {labels[f]}" for m, f in expected]
    for (meta, flat), row in zip(expected, rows, strict=True):
        if flat != "ddpg":
            left, right = row[1].split(" / ")
            assert left == right, (meta, flat, row[1])
    # the small tree's equal-budget row: both 80k low-level steps, 0.9 / 0.45 = 2x
    small = rows[expected.index(("tree_small", "ddpg_equal_small"))]
    assert small[1] == "80,000 / 80,000" and small[3].startswith("2.00x [")
    mid = rows[expected.index(("tree_mid", "ddpg_equal_small"))]
    assert mid[1] == "80,000 / 80,000" and mid[3].startswith("3.00x [")
    tiny = rows[expected.index(("tree_tiny", "ddpg_equal_tiny"))]
    assert tiny[1] == "40,000 / 40,000" and tiny[3].startswith("2.00x [")


def test_group_table_leaves_out_a_figure_some_runs_lack():
    # The skill seeds' "walk alone" arms, one run each; a walker that never finishes has no steps to finish
    steps_v1 = get_experiment("steps_v1")
    final = {
        "success": 0.0,
        "tall_cleared": 0.1,
        "low_cleared": 0.3,
        "flips_per_100m": 1.0,
        "finish_steps": None,
        "return": 1.0,
    }
    results = {
        "walk_alone": [{"seed": 0, "final": final}],
        "walk_alone_s1": [{"seed": 0, "final": {**final, "finish_steps": 173.0}}],
        "walk_alone_s2": [{"seed": 0, "final": final}],
    }
    table = group_table(steps_v1, results)
    assert table is not None
    row = next(line for line in table.splitlines() if line.startswith("| walk alone |"))
    assert "173.0 (n=1, no CI)" in row
